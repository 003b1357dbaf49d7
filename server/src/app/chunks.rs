//! Blocking `io::Read` and `io::Write` over bounded channels of byte chunks:
//! how a parser or a file writer on a blocking thread meets a body streamed
//! by the async side, with at most a few chunks in memory between them.

use bytes::{Bytes, BytesMut};
use std::io::{self, Read, Write};
use tokio::sync::mpsc;

/// What the async side hands the reader.
pub enum Piece {
    Data(Bytes),
    /// The upload broke (over its cap, the connection dropped): the read
    /// fails instead of seeing an early end.
    Failed,
}

/// Reads the chunks in order; the end of the channel is the end of the input.
/// Call only from a blocking thread (it blocks on the channel).
pub struct ChannelReader {
    pieces: mpsc::Receiver<Piece>,
    current: Bytes,
}

impl ChannelReader {
    pub fn new(pieces: mpsc::Receiver<Piece>) -> Self {
        ChannelReader {
            pieces,
            current: Bytes::new(),
        }
    }
}

impl Read for ChannelReader {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        while self.current.is_empty() {
            match self.pieces.blocking_recv() {
                Some(Piece::Data(bytes)) => self.current = bytes,
                Some(Piece::Failed) => return Err(io::Error::other("the upload failed")),
                None => return Ok(0),
            }
        }
        let n = buf.len().min(self.current.len());
        buf[..n].copy_from_slice(&self.current.split_to(n));
        Ok(n)
    }
}

/// Collects written bytes into chunks of `chunk_bytes` and sends each when
/// full; a receiver that went away is a write error, which stops the writer.
/// Call only from a blocking thread.
pub struct ChunkWriter<T> {
    out: mpsc::Sender<T>,
    wrap: fn(Bytes) -> T,
    buffer: BytesMut,
    chunk_bytes: usize,
    /// Bytes written so far.
    pub written_bytes: u64,
}

impl<T> ChunkWriter<T> {
    pub fn new(out: mpsc::Sender<T>, wrap: fn(Bytes) -> T, chunk_bytes: usize) -> Self {
        ChunkWriter {
            out,
            wrap,
            buffer: BytesMut::with_capacity(chunk_bytes),
            chunk_bytes,
            written_bytes: 0,
        }
    }

    fn send(&mut self) -> io::Result<()> {
        let chunk = self.buffer.split().freeze();
        self.buffer.reserve(self.chunk_bytes);
        self.out
            .blocking_send((self.wrap)(chunk))
            .map_err(|_| io::Error::new(io::ErrorKind::BrokenPipe, "the receiver went away"))
    }

    /// What is left in the buffer, not yet sent (the caller sends it last, with whatever it adds).
    pub fn into_rest(self) -> (Bytes, mpsc::Sender<T>) {
        (self.buffer.freeze(), self.out)
    }
}

impl<T> Write for ChunkWriter<T> {
    fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        self.buffer.extend_from_slice(bytes);
        self.written_bytes += bytes.len() as u64;
        if self.buffer.len() >= self.chunk_bytes {
            self.send()?;
        }
        Ok(bytes.len())
    }

    /// Flushing sends nothing early: chunks go out full, the rest with [`ChunkWriter::into_rest`].
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_pass_through_in_order_and_in_chunks() {
        let (tx, rx) = mpsc::channel(4);
        let writer = std::thread::spawn(move || {
            let mut w = ChunkWriter::new(tx, Piece::Data, 10);
            for i in 0..100u8 {
                w.write_all(&[i; 3]).unwrap();
            }
            let (rest, tx) = w.into_rest();
            tx.blocking_send(Piece::Data(rest)).unwrap();
        });
        let mut text = Vec::new();
        ChannelReader::new(rx).read_to_end(&mut text).unwrap();
        writer.join().unwrap();
        let expected: Vec<u8> = (0..100u8).flat_map(|i| [i; 3]).collect();
        assert_eq!(text, expected);
    }

    #[test]
    fn a_failed_upload_is_a_read_error() {
        let (tx, rx) = mpsc::channel(4);
        tx.try_send(Piece::Data(Bytes::from_static(b"{\"a\""))).unwrap();
        tx.try_send(Piece::Failed).unwrap();
        let mut text = Vec::new();
        let e = ChannelReader::new(rx).read_to_end(&mut text).unwrap_err();
        assert_eq!(e.to_string(), "the upload failed");
        assert_eq!(text, b"{\"a\"");
    }

    #[test]
    fn a_writer_whose_receiver_left_fails() {
        let (tx, rx) = mpsc::channel::<Piece>(1);
        drop(rx);
        let mut w = ChunkWriter::new(tx, Piece::Data, 4);
        assert!(w.write_all(b"12345678").is_err());
    }
}
