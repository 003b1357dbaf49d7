//! A library file imported as it streams in (REST body, gRPC stream): never
//! the whole file nor its parsed library in memory. Three stages, joined by
//! bounded channels: the transport's chunks (counted against the cap) → a
//! parser on a blocking thread (core's streaming reader, checked maneuver by
//! maneuver, columns prepared in batches) → the store's batched writes in
//! one transaction, committed only once the whole file parsed and passed.

use super::chunks::{ChannelReader, Piece};
use super::input::check_imported;
use super::{App, AppError, AppResult, ImportSummary};
use crate::index::IndexedManeuver;
use crate::store::{ImportBatch, ImportTx};
use bytes::Bytes;
use futures::{Stream, StreamExt};
use std::sync::Arc;
use swoop_core::library::{read_maneuvers, ReadError, ReadOptions};
use tokio::sync::mpsc;

/// Chunks of the body waiting for the parser.
const CHUNKS_IN_FLIGHT: usize = 8;
/// Maneuvers per batch from the parser to the store.
const BATCH_MANEUVERS: usize = 1024;
/// Batches waiting for the store.
const BATCHES_IN_FLIGHT: usize = 2;

/// An import read whole and written, not yet committed.
struct Written {
    import: ImportTx,
    /// What the index takes once the commit succeeded.
    stored: Vec<IndexedManeuver>,
    summary: ImportSummary,
    replace: bool,
    started: std::time::Instant,
    written_s: f64,
}

/// How the body's stream ended, from the pump's side.
enum Pumped {
    /// Read to its end (the parser may have stopped early: the rest was drained).
    Whole,
    /// Drained past the cap after the parser had already stopped: its error is the answer.
    Abandoned,
}

impl App {
    /// Stores the maneuvers of the library file `body` streams, as
    /// [`App::import`] does (same checks, messages and answer), holding at
    /// most a few chunks and batches at a time; over `max_import_bytes` is
    /// a `TooLarge` naming the cap. `body`'s errors end the import with
    /// them, and nothing is stored.
    pub async fn import_stream<S>(self: &Arc<Self>, body: S, replace: bool) -> AppResult<ImportSummary>
    where
        S: Stream<Item = AppResult<Bytes>> + Send + Unpin + 'static,
    {
        let writes = Arc::clone(&self.library_writes).lock_owned().await;
        let mut ending = EndImportIfDropped(Some(Arc::clone(self)));
        let written = match self.write_streamed(body, replace).await {
            Ok(written) => written,
            Err(e) => {
                self.store.end_import().await?;
                ending.0 = None;
                return Err(e);
            }
        };
        // The file is whole and written: from here the import lands even if
        // its request is dropped (a timeout, a client gone), so the store
        // and the index never disagree. Its task holds the library's writes
        // until the import's settings are put back.
        ending.0 = None;
        let app = Arc::clone(self);
        let finishing = tokio::spawn(async move {
            let finished = app.commit_streamed(written).await;
            let ended = app.store.end_import().await;
            drop(writes);
            let summary = finished?;
            ended?;
            Ok(summary)
        });
        finishing
            .await
            .map_err(|e| AppError::Internal(format!("import commit: {e}")))?
    }

    /// The body read, checked and written into the import's transaction:
    /// what is left is its commit.
    async fn write_streamed<S>(self: &Arc<Self>, body: S, replace: bool) -> AppResult<Written>
    where
        S: Stream<Item = AppResult<Bytes>> + Send + Unpin + 'static,
    {
        if replace {
            self.refuse_replace_while_jobs_run().await?;
        }
        let started = std::time::Instant::now();
        let (pieces_tx, pieces_rx) = mpsc::channel(CHUNKS_IN_FLIGHT);
        let cap_bytes = self.limits.body.import_bytes as u64;
        let mut pump = AbortOnDrop(tokio::spawn(pump(body, pieces_tx, cap_bytes)));
        let (batches_tx, mut batches_rx) = mpsc::channel(BATCHES_IN_FLIGHT);
        let parser = tokio::task::spawn_blocking(move || parse(ChannelReader::new(pieces_rx), batches_tx));

        let mut import = self.store.begin_import(replace).await;
        let mut stored: Vec<IndexedManeuver> = Vec::new();
        let mut ids: Vec<i64> = Vec::new();
        let mut duplicates = 0u64;
        let mut written: AppResult<()> = Ok(());
        while let Some(batch) = batches_rx.recv().await {
            let Ok(tx) = import.as_mut() else { break };
            match tx.write(batch).await {
                Ok(w) => {
                    stored.extend(w.stored.into_iter().map(IndexedManeuver::without_details));
                    ids.extend(w.ids);
                    duplicates += w.duplicates.len() as u64;
                }
                Err(e) => {
                    written = Err(e.into());
                    break;
                }
            }
        }
        // The parser sees the channel close and stops, if it has not yet.
        drop(batches_rx);
        let parsed = parser
            .await
            .map_err(|e| AppError::Internal(format!("import parser: {e}")))?;
        let pumped = (&mut pump.0)
            .await
            .map_err(|e| AppError::Internal(format!("import body reader: {e}")))?;
        // The first cause wins: the upload breaking, then the store, then the file.
        let pumped = pumped?;
        let import = import?;
        written?;
        if let (Pumped::Abandoned, Ok(_)) = (&pumped, &parsed) {
            return Err(AppError::Internal("the import stopped reading its body".into()));
        }
        parsed?;
        let summary = ImportSummary {
            maneuvers: stored.len() as u64,
            primitives: stored.iter().map(|m| m.actions.len() as u64).sum(),
            duplicates,
            maneuver_ids: ids,
        };
        Ok(Written {
            import,
            stored,
            summary,
            replace,
            started,
            written_s: started.elapsed().as_secs_f64(),
        })
    }

    /// Commits a written import and puts its maneuvers into the index.
    async fn commit_streamed(self: &Arc<Self>, written: Written) -> AppResult<ImportSummary> {
        let Written {
            import,
            stored,
            summary,
            replace,
            started,
            written_s,
        } = written;
        // The index's new segments are built (CPU work, on the blocking
        // pool) while the commit runs, and go live only once it succeeded.
        let (commit_done, committed) = tokio::sync::oneshot::channel::<bool>();
        let app = Arc::clone(self);
        let indexed = tokio::task::spawn_blocking(move || {
            let went_live = || committed.blocking_recv().unwrap_or(false);
            if replace {
                // Everything stored now is what this import wrote.
                app.index.replace_all_when(stored, went_live);
            } else {
                app.index.insert_when(stored, went_live);
            }
            super::give_back_freed_memory();
        });
        let commit = import.commit().await;
        let committed_s = started.elapsed().as_secs_f64();
        let _ = commit_done.send(commit.is_ok());
        indexed
            .await
            .map_err(|e| AppError::Internal(format!("index update: {e}")))?;
        commit?;
        // Where an import's time went: the body read and written, the commit, the index.
        tracing::info!(
            maneuvers = summary.maneuvers,
            duplicates = summary.duplicates,
            replace,
            written_s,
            commit_s = committed_s - written_s,
            // The index's build beside the commit, and what it took after.
            index_s = started.elapsed().as_secs_f64() - committed_s,
            "library imported (streamed)"
        );
        Ok(summary)
    }

    /// A replace while jobs run would leave their next results in the new
    /// library: refused, naming them. Call with `library_writes` held, so
    /// no worker commits in between.
    pub(super) async fn refuse_replace_while_jobs_run(&self) -> AppResult<()> {
        let busy = self.store.running_job_ids().await?;
        if busy.is_empty() {
            return Ok(());
        }
        let ids: Vec<String> = busy.iter().map(|id| id.to_string()).collect();
        Err(AppError::Conflict(format!(
            "cannot replace the library while jobs are running (jobs {}); cancel them or wait until they end",
            ids.join(", ")
        )))
    }
}

/// An import's request dropped before its file was whole and written (its
/// client gone, its timeout; after that the import finishes on its own):
/// the write connection's import settings (no foreign keys, no
/// checkpoints, the big page cache) are put back by a task of their own,
/// which waits for the library's writes like any import.
struct EndImportIfDropped(Option<Arc<App>>);

impl Drop for EndImportIfDropped {
    fn drop(&mut self) {
        let Some(app) = self.0.take() else { return };
        tokio::spawn(async move {
            let _writes = app.library_writes.lock().await;
            if let Err(e) = app.store.end_import().await {
                tracing::warn!(error = %e, "could not end a dropped import; its settings stay until a restart");
            }
        });
    }
}

/// A spawned task that ends with the import: a request cut off (its
/// timeout, a client gone) stops reading its body, and the parser then sees
/// the end of its input and stops too.
struct AbortOnDrop<T>(tokio::task::JoinHandle<T>);

impl<T> Drop for AbortOnDrop<T> {
    fn drop(&mut self) {
        self.0.abort();
    }
}

/// Hands the body's chunks to the parser, counting them against the cap.
/// Once the parser has stopped (its error is the answer) the rest of the
/// body is read and dropped, so an HTTP/1 client still sending it gets the
/// answer instead of a reset; past the cap the reading stops.
async fn pump<S>(mut body: S, pieces: mpsc::Sender<Piece>, cap_bytes: u64) -> AppResult<Pumped>
where
    S: Stream<Item = AppResult<Bytes>> + Unpin,
{
    let mut seen_bytes = 0u64;
    let mut parser_stopped = false;
    while let Some(chunk) = body.next().await {
        let chunk = match chunk {
            Ok(chunk) => chunk,
            Err(_) if parser_stopped => return Ok(Pumped::Abandoned),
            Err(e) => return fail(&pieces, e).await,
        };
        seen_bytes += chunk.len() as u64;
        if seen_bytes > cap_bytes {
            if parser_stopped {
                return Ok(Pumped::Abandoned);
            }
            let message =
                format!("the library file is over the import limit of {cap_bytes} bytes (--max-import-bytes)");
            return fail(
                &pieces,
                AppError::TooLarge {
                    field: "body".into(),
                    message,
                },
            )
            .await;
        }
        if !parser_stopped && pieces.send(Piece::Data(chunk)).await.is_err() {
            parser_stopped = true;
        }
    }
    Ok(Pumped::Whole)
}

/// Tells the parser the upload broke, and why to the caller.
async fn fail(pieces: &mpsc::Sender<Piece>, e: AppError) -> AppResult<Pumped> {
    let _ = pieces.send(Piece::Failed).await;
    Err(e)
}

/// The parser's stage (blocking thread): maneuvers checked as core and the
/// server check them, sent on in prepared batches; the count when the whole
/// file was read and is valid.
fn parse(input: ChannelReader, batches: mpsc::Sender<ImportBatch>) -> AppResult<usize> {
    let writer_gone = || AppError::Internal("the import's store writer stopped".into());
    let mut batch = Vec::with_capacity(BATCH_MANEUVERS);
    let options = ReadOptions {
        whole_float_integers: true,
    };
    let count = read_maneuvers(input, "library_json", options, |at, m| {
        check_imported(at, &m)?;
        batch.push(m);
        if batch.len() == BATCH_MANEUVERS {
            let full = std::mem::replace(&mut batch, Vec::with_capacity(BATCH_MANEUVERS));
            batches
                .blocking_send(ImportBatch::new(full))
                .map_err(|_| writer_gone())?;
        }
        Ok(())
    })
    .map_err(|e| match e {
        ReadError::Library(e) => AppError::invalid("library_json", e.to_string()),
        ReadError::Stopped(e) => e,
    })?;
    if !batch.is_empty() {
        batches
            .blocking_send(ImportBatch::new(batch))
            .map_err(|_| writer_gone())?;
    }
    Ok(count)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::auth::Authority;
    use crate::limits::Limits;
    use crate::metrics::Metrics;
    use crate::store::Store;
    use std::time::Duration;

    /// An app over a fresh store in `dir`, open to everyone.
    async fn fresh_app(dir: &tempfile::TempDir) -> (Store, Arc<App>) {
        let url = format!("sqlite://{}", dir.path().join("swoop.db").display());
        let store = Store::open(&url).await.unwrap();
        let app = App::new(
            store.clone(),
            Arc::new(Metrics::new()),
            Authority::open(),
            Limits::default(),
        )
        .await
        .unwrap();
        (store, app)
    }

    /// A stream of `file` in small chunks that says, on `consumed`, when it
    /// has been read to its end.
    fn signalling_body(
        file: Vec<u8>,
        consumed: tokio::sync::oneshot::Sender<()>,
    ) -> impl Stream<Item = AppResult<Bytes>> + Send + Unpin + 'static {
        let chunks: Vec<AppResult<Bytes>> = file.chunks(4096).map(|c| Ok(Bytes::copy_from_slice(c))).collect();
        let mut consumed = Some(consumed);
        let end = futures::stream::poll_fn(move |_| {
            if let Some(tx) = consumed.take() {
                let _ = tx.send(());
            }
            std::task::Poll::Ready(None)
        });
        Box::pin(futures::stream::iter(chunks).chain(end))
    }

    /// An import whose request is dropped at any point after its body was
    /// read (a timeout, a client gone) lands whole or not at all, and the
    /// index holds exactly what the store holds: once the file is written,
    /// the commit and the index's update finish in a task of their own.
    #[tokio::test]
    async fn an_import_dropped_after_its_body_leaves_the_store_and_the_index_agreeing() {
        let dir = tempfile::tempdir().unwrap();
        let (store, app) = fresh_app(&dir).await;
        let families = swoop_core::synth::turn_families(&swoop_core::vehicle::Vehicle::default()).unwrap();
        // Another file each time: a file already stored would be all duplicates.
        let file = |seed: u64| {
            let spec = swoop_core::synth::SynthSpec {
                maneuvers: 600,
                distribution: swoop_core::synth::Distribution::Clustered,
                seed,
                actions_per_maneuver: None,
                closure: swoop_core::library::Closure::default(),
            };
            let maneuvers: Vec<_> = swoop_core::synth::Synth::new(spec, &families).unwrap().collect();
            swoop_core::library::Library { maneuvers }.to_json().into_bytes()
        };
        for half_ms in 0..40u64 {
            let before = store.stats().await.unwrap().maneuvers;
            let (consumed_tx, consumed_rx) = tokio::sync::oneshot::channel();
            let import = app.import_stream(signalling_body(file(half_ms), consumed_tx), false);
            tokio::select! {
                done = import => {
                    done.unwrap();
                }
                _ = async {
                    consumed_rx.await.unwrap();
                    tokio::time::sleep(Duration::from_micros(500 * half_ms)).await;
                } => {}
            }
            // Whatever still runs for the import holds the library's writes.
            drop(app.library_writes.lock().await);
            let after = store.stats().await.unwrap().maneuvers;
            assert!(
                after == before || after == before + 600,
                "{before} -> {after} at {half_ms}"
            );
            assert_eq!(
                app.index.maneuver_count() as u64,
                after,
                "the index and the store after a drop {half_ms} half-ms after the body's end"
            );
        }
    }

    /// An import whose request is dropped midway (a client gone, a timeout)
    /// leaves no import setting on the write connection: the library's
    /// later writes check foreign keys and checkpoint their WAL again.
    #[tokio::test]
    async fn a_dropped_import_puts_the_write_connections_settings_back() {
        let dir = tempfile::tempdir().unwrap();
        let (store, app) = fresh_app(&dir).await;
        // The start of a file, then a body that never goes on.
        let head = futures::stream::iter([Ok(Bytes::from_static(
            b"{\"format\": \"swoop-library\", \"maneuvers\": [",
        ))]);
        let body = head.chain(futures::stream::pending());
        let dropped = tokio::time::timeout(Duration::from_millis(300), app.import_stream(Box::pin(body), false)).await;
        assert!(dropped.is_err(), "the import ended: {dropped:?}");
        let mut settings = (0, 0);
        for _ in 0..250 {
            settings = (
                store.write_pragma("foreign_keys").await.unwrap(),
                store.write_pragma("wal_autocheckpoint").await.unwrap(),
            );
            if settings == (1, 1000) {
                break;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        assert_eq!(settings, (1, 1000), "(foreign keys, WAL pages between checkpoints)");
        // And the library takes the next import.
        let file = Bytes::from_static(b"{\"format\": \"swoop-library\", \"version\": 1, \"maneuvers\": []}");
        let next = app
            .import_stream(Box::pin(futures::stream::iter([Ok(file)])), false)
            .await;
        assert_eq!(next.unwrap().maneuvers, 0);
    }
}
