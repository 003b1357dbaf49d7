//! The library file exported as a stream of chunks, byte for byte what
//! [`App::export`] gives: the store's decoded pages (one snapshot) go to a
//! blocking thread that writes the file through core's
//! `LibraryWriter` into chunks, a few of which are in memory at a time.

use super::chunks::ChunkWriter;
use super::{App, AppError, AppResult};
use bytes::Bytes;
use std::io::Write;
use std::sync::Arc;
use swoop_core::library::LibraryWriter;
use tokio::sync::mpsc;

/// Bytes per chunk of the file (the last may be shorter).
pub const EXPORT_CHUNK_BYTES: usize = 1024 * 1024;
/// Maneuvers per page read from the store.
const PAGE_MANEUVERS: u32 = 1000;
/// Chunks (and pages) waiting for the transport.
const IN_FLIGHT: usize = 4;

/// One piece of the exported file, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportChunk {
    pub bytes: Bytes,
    /// On the last chunk only: what the whole file held.
    pub totals: Option<ExportTotals>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExportTotals {
    pub maneuvers: u64,
    pub primitives: u64,
    pub bytes: u64,
}

impl App {
    /// The file's chunks as they are written; a failure midway is the
    /// stream's last item (the transport then breaks the response off, so
    /// a client never takes a cut file for a whole one). Dropping the
    /// receiver stops the export.
    pub fn export_stream(self: &Arc<Self>) -> mpsc::Receiver<AppResult<ExportChunk>> {
        let (pages_tx, pages_rx) = mpsc::channel(IN_FLIGHT);
        let (chunks_tx, chunks_rx) = mpsc::channel(IN_FLIGHT);
        let store = self.store.clone();
        tokio::spawn(async move { store.export_pages(PAGE_MANEUVERS, pages_tx).await });
        tokio::task::spawn_blocking(move || {
            if let Err(e) = write_file(pages_rx, chunks_tx.clone()) {
                let _ = chunks_tx.blocking_send(Err(e));
            }
        });
        chunks_rx
    }
}

/// The writer's stage (blocking thread).
fn write_file(
    mut pages: mpsc::Receiver<crate::store::StoreResult<crate::store::ExportPage>>,
    chunks: mpsc::Sender<AppResult<ExportChunk>>,
) -> AppResult<()> {
    let wrap: fn(Bytes) -> AppResult<ExportChunk> = |bytes| Ok(ExportChunk { bytes, totals: None });
    let io = |e: std::io::Error| AppError::Internal(format!("writing the export: {e}"));
    let mut file = LibraryWriter::new(ChunkWriter::new(chunks, wrap, EXPORT_CHUNK_BYTES)).map_err(io)?;
    let mut primitives = 0u64;
    while let Some(page) = pages.blocking_recv() {
        for m in page? {
            primitives += m.actions.len() as u64;
            file.push(&m).map_err(io)?;
        }
    }
    let maneuvers = file.count() as u64;
    let mut out = file.finish().map_err(io)?;
    out.flush().map_err(io)?;
    let bytes = out.written_bytes;
    let (rest, chunks) = out.into_rest();
    let last = ExportChunk {
        bytes: rest,
        totals: Some(ExportTotals {
            maneuvers,
            primitives,
            bytes,
        }),
    };
    // A receiver that left wanted no more.
    let _ = chunks.blocking_send(Ok(last));
    Ok(())
}
