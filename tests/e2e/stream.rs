//! Streamed library import and export against the real binary: a library
//! larger than the old 256 MiB message limit goes in over REST and gRPC and
//! comes back byte-identical (compared by hash, never held in memory here),
//! the server's peak memory grows by less than the file; bad streams (a
//! malformed byte midway, an invalid maneuver, a wrong format, a stream that
//! ends early, one over the cap) are refused naming the problem and store
//! nothing.

use crate::support::*;
use bytes::Bytes;
use futures::StreamExt;
use reqwest::Method;
use sha2::{Digest, Sha256};
use std::cell::Cell;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::rc::Rc;
use swoop_core::library::{Closure, Library, LibraryWriter};
use swoop_core::synth::{turn_families, Distribution, Synth, SynthSpec};
use swoop_core::vehicle::Vehicle;
use swoop_proto::v1 as pb;
use tonic::Code;

/// Bigger than the 256 MiB a whole library could be in one message.
const BIG_FILE_BYTES: u64 = 260 * 1024 * 1024;
/// Bytes per chunk the tests send.
const CHUNK_BYTES: usize = 1024 * 1024;

fn spec(maneuvers: usize, actions: Option<usize>) -> SynthSpec {
    SynthSpec {
        maneuvers,
        distribution: Distribution::Catalog,
        seed: 12,
        actions_per_maneuver: actions,
        closure: Closure::default(),
    }
}

/// Counts what passes into the file.
struct Counting<W> {
    inner: W,
    bytes: Rc<Cell<u64>>,
}

impl<W: Write> Write for Counting<W> {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(b)?;
        self.bytes.set(self.bytes.get() + n as u64);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// A synthetic library file of at least `min_bytes` (10 actions per
/// maneuver), written one maneuver at a time; its maneuver count.
fn synth_file(path: &Path, min_bytes: u64) -> usize {
    let families = turn_families(&Vehicle::fpv250()).expect("turn families");
    let synth = Synth::new(spec(usize::MAX, Some(10)), &families).expect("a synth");
    let file = std::io::BufWriter::new(std::fs::File::create(path).expect("create the file"));
    let bytes = Rc::new(Cell::new(0));
    let counting = Counting {
        inner: file,
        bytes: Rc::clone(&bytes),
    };
    let mut w = LibraryWriter::new(counting).expect("write");
    for m in synth {
        w.push(&m).expect("write");
        if bytes.get() >= min_bytes {
            break;
        }
    }
    let n = w.count();
    w.finish().expect("finish");
    n
}

fn sha256_file(path: &Path) -> (String, u64) {
    let mut f = std::fs::File::open(path).expect("open");
    let mut hash = Sha256::new();
    let mut buf = vec![0u8; CHUNK_BYTES];
    let mut total = 0u64;
    loop {
        let n = f.read(&mut buf).expect("read");
        if n == 0 {
            break;
        }
        hash.update(&buf[..n]);
        total += n as u64;
    }
    let hex: String = hash.finalize().iter().map(|b| format!("{b:02x}")).collect();
    (hex, total)
}

/// The file's bytes as a stream of chunks read on a blocking thread.
fn file_chunks(path: &Path) -> impl futures::Stream<Item = std::io::Result<Bytes>> + Send + 'static {
    let (tx, rx) = tokio::sync::mpsc::channel(4);
    let path = path.to_path_buf();
    tokio::task::spawn_blocking(move || {
        let mut f = std::fs::File::open(&path).expect("open");
        loop {
            let mut buf = vec![0u8; CHUNK_BYTES];
            let n = f.read(&mut buf).expect("read");
            if n == 0 {
                return;
            }
            buf.truncate(n);
            if tx.blocking_send(Ok(Bytes::from(buf))).is_err() {
                return;
            }
        }
    });
    tokio_stream::wrappers::ReceiverStream::new(rx)
}

async fn rest_import(server: &Server, body: reqwest::Body, replace: bool) -> (StatusCode, serde_json::Value) {
    let resp = server
        .http()
        .post(server.url(&format!("/v1/library/import?replace={replace}")))
        .header("content-type", "application/json")
        .body(body)
        .timeout(std::time::Duration::from_secs(900))
        .send()
        .await
        .expect("the import answers");
    let status = resp.status();
    let text = resp.text().await.expect("the answer's body");
    let v = serde_json::from_str(&text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"));
    (status, v)
}

/// GET /v1/library/export into `path`, chunk by chunk.
async fn rest_export(server: &Server, path: &Path) {
    let mut resp = server
        .http()
        .get(server.url("/v1/library/export"))
        .timeout(std::time::Duration::from_secs(900))
        .send()
        .await
        .expect("the export answers");
    assert_eq!(resp.status(), StatusCode::OK);
    assert!(
        resp.content_length().is_none(),
        "the export is chunked, not one sized body"
    );
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).expect("create"));
    while let Some(chunk) = resp.chunk().await.expect("a chunk of the export") {
        f.write_all(&chunk).expect("write");
    }
    f.flush().expect("flush");
}

/// ImportLibraryStream of these chunks (`replace` on the first message).
async fn grpc_import(
    server: &Server,
    chunks: impl futures::Stream<Item = Bytes> + Send + 'static,
    replace: bool,
) -> Result<pb::ImportLibraryResponse, tonic::Status> {
    let messages = chunks.enumerate().map(move |(i, data)| pb::ImportLibraryChunk {
        data,
        replace: replace && i == 0,
    });
    let mut lib = server.library();
    lib.import_library_stream(messages).await.map(|r| r.into_inner())
}

/// ExportLibraryStream into `path`; the totals of its last chunk.
async fn grpc_export(server: &Server, path: &Path) -> pb::ExportTotals {
    let mut stream = server
        .library()
        .export_library_stream(pb::ExportLibraryRequest {})
        .await
        .expect("the export stream opens")
        .into_inner();
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).expect("create"));
    let mut totals = None;
    let mut chunks = 0;
    while let Some(chunk) = stream.message().await.expect("a chunk of the export") {
        assert!(totals.is_none(), "totals come with the last chunk only");
        assert!(
            chunk.data.len() <= 2 * CHUNK_BYTES,
            "a chunk of {} bytes",
            chunk.data.len()
        );
        f.write_all(&chunk.data).expect("write");
        totals = chunk.totals;
        chunks += 1;
    }
    f.flush().expect("flush");
    assert!(chunks >= 1);
    totals.expect("the last chunk carries the totals")
}

fn file_stream_of(path: &Path) -> impl futures::Stream<Item = Bytes> + Send + 'static {
    file_chunks(path).map(|r| r.expect("read the file"))
}

/// One transport's round trip on a fresh server: import the file (the
/// server's peak memory must grow by less than the file), export it, import
/// the export with replace, export again: every file the same bytes.
async fn round_trip(dir: &TestDir, original: &Path, maneuvers: usize, transport: &str) {
    let (original_hash, file_bytes) = sha256_file(original);
    let mut server = Server::start(dir).await;
    let import = |path: PathBuf, replace: bool| {
        let server = &server;
        async move {
            match transport {
                "rest" => {
                    let (status, v) =
                        rest_import(server, reqwest::Body::wrap_stream(file_chunks(&path)), replace).await;
                    assert_eq!(status, StatusCode::OK, "{v}");
                    let ids = v["maneuver_ids"].as_array().map(|a| a.len() as u64);
                    (v["maneuvers"].as_u64(), v["primitives"].as_u64(), ids)
                }
                _ => {
                    let a = grpc_import(server, file_stream_of(&path), replace)
                        .await
                        .expect("the gRPC import");
                    (Some(a.maneuvers), Some(a.primitives), Some(a.maneuver_ids.len() as u64))
                }
            }
        }
    };
    let export = |path: PathBuf| {
        let server = &server;
        async move {
            match transport {
                "rest" => rest_export(server, &path).await,
                _ => {
                    let totals = grpc_export(server, &path).await;
                    assert_eq!(
                        (totals.maneuvers, totals.primitives, totals.bytes),
                        (maneuvers as u64, 10 * maneuvers as u64, file_bytes)
                    );
                }
            }
        }
    };
    let n = Some(maneuvers as u64);
    let expected = (n, Some(10 * maneuvers as u64), n);

    let peak_before_kib = server.peak_rss_kib();
    assert_eq!(import(original.to_path_buf(), false).await, expected, "{transport}");
    let grown_kib = server.peak_rss_kib().saturating_sub(peak_before_kib);
    eprintln!("{transport} import: peak RSS grew by {} MiB", grown_kib / 1024);
    assert!(
        grown_kib * 1024 < file_bytes,
        "{transport}: the server's peak memory grew by {grown_kib} KiB for a file of {file_bytes} bytes: held whole?"
    );

    let a = dir.path().join(format!("{transport}-a.json"));
    export(a.clone()).await;
    assert_eq!(
        sha256_file(&a),
        (original_hash.clone(), file_bytes),
        "{transport} export"
    );
    let peak_before_kib = server.peak_rss_kib();
    assert_eq!(import(a.clone(), true).await, expected, "{transport} --replace");
    // The old index serves lookups until the new one is swapped in: both are held a moment.
    let grown_kib = server.peak_rss_kib().saturating_sub(peak_before_kib);
    eprintln!(
        "{transport} import --replace: peak RSS grew by {} MiB",
        grown_kib / 1024
    );
    let b = dir.path().join(format!("{transport}-b.json"));
    export(b.clone()).await;
    assert_eq!(
        sha256_file(&b),
        (original_hash, file_bytes),
        "{transport} export after --replace"
    );
    let (_, stats) = server.get_json("/v1/stats").await;
    assert_eq!(stats["maneuvers"].as_u64(), n, "{stats}");
    assert_eq!(stats["index_maneuvers"].as_u64(), n, "{stats}");
    std::fs::remove_file(a).ok();
    std::fs::remove_file(b).ok();
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_library_over_256_mib_streams_in_and_out_byte_identical_over_rest_and_grpc() {
    let files = TestDir::new();
    let original = files.path().join("big.swooplib.json");
    let path = original.clone();
    let maneuvers = tokio::task::spawn_blocking(move || synth_file(&path, BIG_FILE_BYTES))
        .await
        .unwrap();
    let file_bytes = std::fs::metadata(&original).unwrap().len();
    assert!(file_bytes > 256 * 1024 * 1024, "{file_bytes} bytes");
    eprintln!("{maneuvers} maneuvers, {file_bytes} bytes");
    for transport in ["rest", "grpc"] {
        round_trip(&TestDir::new(), &original, maneuvers, transport).await;
    }
}

/// A small library with several actions per maneuver.
fn small_library() -> Library {
    let families = turn_families(&Vehicle::fpv250()).expect("turn families");
    Library {
        maneuvers: Synth::new(spec(8, Some(3)), &families).expect("a synth").collect(),
    }
}

/// `text` in chunks of `n` bytes.
fn pieces(text: &str, n: usize) -> Vec<Bytes> {
    text.as_bytes().chunks(n).map(Bytes::copy_from_slice).collect()
}

fn rest_body(chunks: Vec<Bytes>) -> reqwest::Body {
    reqwest::Body::wrap_stream(futures::stream::iter(chunks.into_iter().map(Ok::<_, std::io::Error>)))
}

/// Bad files, each with what its refusal must say.
fn bad_files(good: &Library) -> Vec<(&'static str, String, &'static str)> {
    let text = good.to_json();
    let mid = text.len() / 2;
    let mut invalid = good.clone();
    invalid.maneuvers[3].actions[1].primitive.duration_s = 60.0;
    let mut far = good.clone();
    far.maneuvers[5].state.entry_speed_mps = 1e6;
    vec![
        (
            "malformed JSON midway",
            format!("{}}}{}", &text[..mid], &text[mid..]),
            "malformed library library_json",
        ),
        ("an invalid maneuver", invalid.to_json(), "maneuvers[3].actions[1]"),
        (
            "a state out of bounds",
            far.to_json(),
            "maneuvers[5].state.entry_speed_mps",
        ),
        (
            "a wrong format",
            text.replace("\"swoop-library\"", "\"zip\""),
            "field `format` must be \"swoop-library\"",
        ),
        ("a stream that ends early", text[..mid].to_string(), "EOF while parsing"),
        ("an empty stream", String::new(), "EOF while parsing"),
    ]
}

async fn library_is(server: &Server, expected: &str, what: &str) {
    let (status, text) = server.send(Method::GET, "/v1/library/export", None).await;
    assert_eq!(status, StatusCode::OK);
    assert!(text == expected, "{what}: the library changed");
    let (_, stats) = server.get_json("/v1/stats").await;
    assert_eq!(stats["index_maneuvers"], stats["maneuvers"], "{what}: {stats}");
}

#[tokio::test]
async fn bad_streams_are_refused_naming_the_problem_and_store_nothing() {
    let dir = TestDir::new();
    let options = Options {
        args: ["--max-import-bytes", "200000"].map(String::from).to_vec(),
        ..Options::default()
    };
    let mut server = Server::start_with(&dir, options).await;
    let good = small_library();
    let (status, v) = rest_import(&server, rest_body(pieces(&good.to_json(), 700)), false).await;
    assert_eq!(status, StatusCode::OK, "{v}");
    let stored = good.to_json();
    library_is(&server, &stored, "the good import").await;

    for (what, file, says) in bad_files(&good) {
        for replace in [false, true] {
            let what = format!("{what} (replace={replace})");
            let (status, v) = rest_import(&server, rest_body(pieces(&file, 500)), replace).await;
            assert_eq!(status, StatusCode::BAD_REQUEST, "REST, {what}: {v}");
            assert_eq!(v["error"]["code"], "INVALID_ARGUMENT", "REST, {what}: {v}");
            assert_eq!(v["error"]["field"], "library_json", "REST, {what}: {v}");
            let message = v["error"]["message"].as_str().unwrap_or_default();
            assert!(message.contains(says), "REST, {what}: {message}");
            library_is(&server, &stored, &what).await;

            let e = grpc_import(&server, futures::stream::iter(pieces(&file, 500)), replace)
                .await
                .expect_err(&what);
            assert_eq!(e.code(), Code::InvalidArgument, "gRPC, {what}: {e:?}");
            assert!(e.message().contains(says), "gRPC, {what}: {}", e.message());
            assert_eq!(
                e.metadata().get("swoop-field").and_then(|v| v.to_str().ok()),
                Some("library_json"),
                "gRPC, {what}"
            );
            library_is(&server, &stored, &what).await;
        }
    }

    // Over the cap (200,000 bytes): a valid file, refused once it passes it.
    let families = turn_families(&Vehicle::fpv250()).expect("turn families");
    let big = Library {
        maneuvers: Synth::new(spec(60, Some(10)), &families).expect("a synth").collect(),
    }
    .to_json();
    assert!(big.len() > 200_000, "{}", big.len());
    // Over HTTP/1 the server answers at the cap and reads no further: a
    // client still sending would see a reset, so this one ends just past it.
    let (status, v) = rest_import(&server, rest_body(pieces(&big[..200_001], 4096)), true).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE, "{v}");
    assert_eq!(v["error"]["code"], "RESOURCE_EXHAUSTED", "{v}");
    let e = grpc_import(&server, futures::stream::iter(pieces(&big, 4096)), true)
        .await
        .expect_err("over the cap");
    assert_eq!(e.code(), Code::ResourceExhausted, "{e:?}");
    assert!(e.message().contains("200000"), "{}", e.message());
    library_is(&server, &stored, "over the cap").await;

    // `replace` belongs to the first message.
    let mut messages: Vec<pb::ImportLibraryChunk> = pieces(&stored, 300)
        .into_iter()
        .map(|data| pb::ImportLibraryChunk { data, replace: false })
        .collect();
    messages[2].replace = true;
    let e = server
        .library()
        .import_library_stream(futures::stream::iter(messages))
        .await
        .expect_err("a late replace");
    assert_eq!(e.code(), Code::InvalidArgument, "{e:?}");
    assert!(e.message().contains("replace"), "{}", e.message());
    library_is(&server, &stored, "a late replace").await;

    // A good stream after all that: the duplicates are found, nothing doubles.
    let answer = grpc_import(&server, futures::stream::iter(pieces(&stored, 333)), false)
        .await
        .expect("a good import");
    assert_eq!((answer.maneuvers, answer.duplicates), (0, 8));
    library_is(&server, &stored, "a repeated import").await;
    server.stop().await;
}

#[tokio::test]
async fn the_streamed_export_is_the_unary_one_chunk_by_chunk() {
    let dir = TestDir::new();
    let mut server = Server::start(&dir).await;
    // Empty first: a file with no maneuvers, with totals.
    let empty: PathBuf = dir.path().join("empty.json");
    let totals = grpc_export(&server, &empty).await;
    assert_eq!((totals.maneuvers, totals.primitives), (0, 0));
    assert_eq!(std::fs::read_to_string(&empty).unwrap(), Library::default().to_json());

    let good = small_library();
    let answer = grpc_import(&server, futures::stream::iter(pieces(&good.to_json(), 1000)), true)
        .await
        .expect("a good import");
    assert_eq!(answer.maneuvers, 8);
    assert_eq!(answer.primitives, 24);
    let streamed = dir.path().join("streamed.json");
    let totals = grpc_export(&server, &streamed).await;
    let unary = server
        .library()
        .export_library(pb::ExportLibraryRequest {})
        .await
        .expect("the unary export")
        .into_inner()
        .library_json;
    let streamed = std::fs::read_to_string(&streamed).unwrap();
    assert_eq!(streamed, unary);
    assert_eq!(streamed, good.to_json());
    assert_eq!(
        (totals.maneuvers, totals.primitives, totals.bytes),
        (8, 24, unary.len() as u64)
    );
    let (status, rest) = server.send(Method::GET, "/v1/library/export", None).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(rest, unary);
    server.stop().await;
}
