//! Every bound the server keeps, with its default: what one request, one
//! connection and the whole process may take. Stated in the README with the
//! setting that changes each.

use std::time::Duration;

/// Largest body of each kind of request, in bytes, enforced before parsing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BodyLimits {
    /// One lookup, an outcome report, a job submission: small JSON.
    pub small_bytes: usize,
    /// A batch lookup (up to `MAX_BATCH_LOOKUPS` states).
    pub batch_bytes: usize,
    /// A plan with an inline obstacle world.
    pub plan_bytes: usize,
    /// An imported library file, whole: a streamed REST body or gRPC
    /// `ImportLibraryStream` (a unary `ImportLibrary` message is also held
    /// to [`MAX_LIBRARY_MESSAGE_BYTES`]). A cap, not a buffer: the file is
    /// never held, but one import is one transaction and its disk.
    pub import_bytes: usize,
}

/// Largest single gRPC message of a whole library (unary `ImportLibrary`,
/// `ExportLibrary`): tonic holds a message whole, so this bounds memory.
pub const MAX_LIBRARY_MESSAGE_BYTES: usize = 256 * 1024 * 1024;
/// Largest message of a streamed import (a chunk); clients send ~1 MiB.
pub const MAX_CHUNK_MESSAGE_BYTES: usize = 16 * 1024 * 1024;
/// Default cap of an imported library: 16 GiB, about seven million
/// maneuvers, far past any fleet's library, still a bound on one transaction.
pub const DEFAULT_IMPORT_BYTES: usize = 16 << 30;

impl Default for BodyLimits {
    fn default() -> Self {
        BodyLimits {
            small_bytes: 64 * 1024,
            batch_bytes: 8 * 1024 * 1024,
            plan_bytes: 1024 * 1024,
            import_bytes: DEFAULT_IMPORT_BYTES,
        }
    }
}

impl BodyLimits {
    /// The limit of a REST route (axum template) by method.
    pub fn rest(&self, method: &str, route: &str) -> usize {
        match (method, route) {
            ("post", "/v1/library/import") => self.import_bytes,
            ("post", "/v1/lookup/batch") => self.batch_bytes,
            ("post", "/v1/plans") => self.plan_bytes,
            _ => self.small_bytes,
        }
    }

    /// A whole library in one gRPC message: the import cap, within tonic's bound.
    pub fn library_message_bytes(&self) -> usize {
        self.import_bytes.min(MAX_LIBRARY_MESSAGE_BYTES)
    }

    /// The largest message any library method decodes or encodes (the
    /// service-wide bound; the guard holds each method to its own).
    pub fn library_service_message_bytes(&self) -> usize {
        self.library_message_bytes().max(MAX_CHUNK_MESSAGE_BYTES)
    }

    /// The limit of a gRPC request by method path: one message, or for the
    /// streamed import all of its messages (the cap plus their framing; the
    /// import counts the file's bytes against the cap itself).
    pub fn grpc(&self, path: &str) -> usize {
        match path.rsplit('/').next() {
            Some("ImportLibraryStream") => self.import_bytes.saturating_add(self.import_bytes / 64 + 64 * 1024),
            Some("ImportLibrary") => self.library_message_bytes(),
            Some("BatchLookup") => self.batch_bytes,
            Some("Plan") => self.plan_bytes,
            _ => self.small_bytes,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    pub body: BodyLimits,
    /// Open connections over both listeners; clamped below the descriptor limit at start.
    pub max_connections: usize,
    /// Requests being handled at once over both transports; the excess is shed (503 / UNAVAILABLE).
    pub max_concurrent_requests: usize,
    /// A request that waited longer than this for a thread is shed the same way.
    pub max_queue_wait: Duration,
    /// A request (to its response headers) that takes longer is cut off.
    pub request_timeout: Duration,
    /// The same for library import and export, which move whole files.
    pub transfer_timeout: Duration,
    /// A connection with no request in flight for this long is closed.
    pub idle_timeout: Duration,
    /// An HTTP/1 request's headers must arrive within this.
    pub header_read_timeout: Duration,
    /// A TLS handshake must finish within this.
    pub tls_handshake_timeout: Duration,
    /// HTTP/2 keep-alive pings on both listeners, and how long to wait for the answer.
    pub keepalive_interval: Duration,
    pub keepalive_timeout: Duration,
    /// Jobs waiting in the queue (queued, not yet running); more is 429 / RESOURCE_EXHAUSTED.
    pub max_queued_jobs: u64,
    /// Open job watch streams (SSE and gRPC WatchJob); more is 429 / RESOURCE_EXHAUSTED.
    pub max_watch_streams: usize,
    /// Occupancy-grid voxels being planned at once over all plan requests.
    pub max_plan_voxels_in_flight: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            body: BodyLimits::default(),
            max_connections: 4096,
            max_concurrent_requests: 256,
            // Far above any request's own wait on a healthy server; an
            // admitted request has queued at most this long.
            max_queue_wait: Duration::from_millis(100),
            request_timeout: Duration::from_secs(30),
            transfer_timeout: Duration::from_secs(600),
            idle_timeout: Duration::from_secs(120),
            header_read_timeout: Duration::from_secs(10),
            tls_handshake_timeout: Duration::from_secs(10),
            keepalive_interval: Duration::from_secs(30),
            keepalive_timeout: Duration::from_secs(10),
            max_queued_jobs: 64,
            max_watch_streams: 256,
            // Two of the largest grids a plan may ask for (`MAX_GRID_VOXELS`).
            max_plan_voxels_in_flight: 40_000_000,
        }
    }
}

impl Limits {
    /// The time a REST route or an RPC may take.
    pub fn timeout_of(&self, route_or_rpc: &str) -> Duration {
        let transfer = route_or_rpc.starts_with("/v1/library/")
            || route_or_rpc.ends_with("/ImportLibrary")
            || route_or_rpc.ends_with("/ExportLibrary")
            || route_or_rpc.ends_with("/ImportLibraryStream")
            || route_or_rpc.ends_with("/ExportLibraryStream");
        if transfer {
            self.transfer_timeout
        } else {
            self.request_timeout
        }
    }
}
