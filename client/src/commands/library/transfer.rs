//! `swoop library export FILE` / `import FILE`: the whole library as the
//! portable swoop-library file, byte for byte as the server writes it,
//! streamed both ways (never the whole file in memory).

use crate::output::{emit, emit_json};
use crate::remote::Remote;
use anyhow::{bail, Context, Result};
use bytes::Bytes;
use serde::Serialize;
use std::io::{Read, Write};
use std::path::Path;
use swoop_proto::v1 as pb;

#[derive(Serialize)]
struct ExportView {
    server: String,
    file: String,
    bytes: u64,
    maneuvers: u64,
    primitives: u64,
}

#[derive(Serialize)]
struct ImportView {
    server: String,
    file: String,
    replace: bool,
    /// Maneuvers stored (the file's, less duplicates).
    maneuvers: u64,
    /// Primitives stored with them.
    primitives: u64,
    /// Maneuvers skipped because the library already held their state.
    duplicates: u64,
    maneuver_ids: Vec<i64>,
}

/// Bytes per message of a streamed import: far below any message limit.
const IMPORT_CHUNK_BYTES: usize = 1024 * 1024;
/// Chunks read ahead of the network.
const CHUNKS_AHEAD: usize = 4;

/// Bytes written between two `sync_data` calls while an export arrives: the
/// disk's writes then overlap the transfer, where the kernel would hold the
/// whole file dirty and write it all in the final sync.
const EXPORT_SYNC_BYTES: u64 = 32 * 1024 * 1024;
/// Chunks received and not yet written (one MiB each).
const CHUNKS_BEHIND: usize = 32;

/// Writes the export stream to a temporary file beside `file` as it
/// arrives (on a blocking thread, so receiving goes on while it writes),
/// renamed to `file` once the whole file came (a failure leaves no half
/// file); the counts come with the stream's last chunk.
pub async fn export(remote: &Remote, file: &Path, json: bool) -> Result<()> {
    let dir = match file.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let cannot_write = || format!("cannot write library {}", file.display());
    let out = tempfile::Builder::new()
        .prefix(".swoop-export-")
        .tempfile_in(dir)
        .with_context(cannot_write)?;
    let mut stream = remote
        .library()
        .export_library_stream(pb::ExportLibraryRequest {})
        .await
        .map_err(|e| remote.error(e))?
        .into_inner();
    let (chunks_tx, mut chunks_rx) = tokio::sync::mpsc::channel::<Bytes>(CHUNKS_BEHIND);
    let writer = tokio::task::spawn_blocking(move || -> std::io::Result<tempfile::NamedTempFile> {
        let mut out = out;
        let mut unsynced = 0u64;
        while let Some(data) = chunks_rx.blocking_recv() {
            out.write_all(&data)?;
            unsynced += data.len() as u64;
            if unsynced >= EXPORT_SYNC_BYTES {
                out.as_file().sync_data()?;
                unsynced = 0;
            }
        }
        Ok(out)
    });
    let mut bytes = 0u64;
    let mut totals = None;
    let received: Result<()> = async {
        while let Some(chunk) = stream.message().await.map_err(|e| remote.error(e))? {
            bytes += chunk.data.len() as u64;
            if chunk.totals.is_some() {
                totals = chunk.totals;
            }
            if chunks_tx.send(chunk.data).await.is_err() {
                // The writer stopped: its error is the answer.
                break;
            }
        }
        Ok(())
    }
    .await;
    drop(chunks_tx);
    let out = writer
        .await
        .context("the export's file writer stopped")?
        .with_context(cannot_write)?;
    received?;
    let Some(totals) = totals else {
        bail!(
            "the export from {} ended before its last chunk: nothing written",
            remote.url()
        );
    };
    if totals.bytes != bytes {
        bail!(
            "the export from {} carried {bytes} bytes, its last chunk says {}: nothing written",
            remote.url(),
            totals.bytes
        );
    }
    // Only a whole file is synced and named (a failed export's temporary
    // file is just deleted), off the runtime's threads like its writes.
    let target = file.to_path_buf();
    tokio::task::spawn_blocking(move || -> Result<()> {
        out.as_file().sync_all()?;
        out.persist(&target)?;
        Ok(())
    })
    .await
    .context("the export's file writer stopped")?
    .with_context(cannot_write)?;
    let view = ExportView {
        server: remote.url().to_string(),
        file: file.display().to_string(),
        bytes,
        maneuvers: totals.maneuvers,
        primitives: totals.primitives,
    };
    if json {
        return emit_json(&view);
    }
    emit(&format!(
        "exported {} maneuvers ({} primitives, {} bytes) from {} to {}\n",
        view.maneuvers, view.primitives, view.bytes, view.server, view.file
    ))?;
    Ok(())
}

/// Streams the file from disk in chunks (read on a blocking thread); the
/// server parses and checks it as it arrives, so a bad file gets its message.
pub async fn import(remote: &Remote, file: &Path, replace: bool, json: bool) -> Result<()> {
    let cannot_read = || format!("cannot read library {}", file.display());
    let mut input = std::fs::File::open(file).with_context(cannot_read)?;
    if input.metadata().with_context(cannot_read)?.is_dir() {
        bail!("cannot read library {}: it is a directory", file.display());
    }
    let (chunks_tx, chunks_rx) = tokio::sync::mpsc::channel(CHUNKS_AHEAD);
    let reader = tokio::task::spawn_blocking(move || -> std::io::Result<()> {
        let mut first = true;
        loop {
            let mut data = vec![0u8; IMPORT_CHUNK_BYTES];
            let mut filled = 0;
            while filled < data.len() {
                match input.read(&mut data[filled..]) {
                    Ok(0) => break,
                    Ok(n) => filled += n,
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    Err(e) => return Err(e),
                }
            }
            if filled == 0 && !first {
                return Ok(());
            }
            data.truncate(filled);
            let chunk = pb::ImportLibraryChunk {
                data: data.into(),
                replace,
            };
            if chunks_tx.blocking_send(chunk).is_err() || filled < IMPORT_CHUNK_BYTES {
                // The call ended (its answer says why), or the file did.
                return Ok(());
            }
            first = false;
        }
    });
    let answer = remote
        .library()
        .import_library_stream(tokio_stream::wrappers::ReceiverStream::new(chunks_rx))
        .await;
    // A file that failed to read is the error, whatever the server made of the cut stream.
    reader
        .await
        .context("the file reader stopped")?
        .with_context(cannot_read)?;
    let answer = answer.map_err(|e| remote.error(e))?.into_inner();
    let view = ImportView {
        server: remote.url().to_string(),
        file: file.display().to_string(),
        replace,
        maneuvers: answer.maneuvers,
        primitives: answer.primitives,
        duplicates: answer.duplicates,
        maneuver_ids: answer.maneuver_ids,
    };
    if json {
        return emit_json(&view);
    }
    let ids = match (view.maneuver_ids.first(), view.maneuver_ids.last()) {
        (Some(a), Some(b)) if a != b => format!(" (ids {a}..{b})"),
        (Some(a), _) => format!(" (id {a})"),
        _ => String::new(),
    };
    let duplicates = match view.duplicates {
        0 => String::new(),
        n => format!("; {n} maneuvers skipped, the library already held them"),
    };
    emit(&format!(
        "imported {} maneuvers{ids} with {} primitives from {} into {}{}{duplicates}\n",
        view.maneuvers,
        view.primitives,
        view.file,
        view.server,
        if replace { ", replacing the library" } else { "" }
    ))?;
    Ok(())
}
