//! The network edge shared by both listeners: our own accept loop, so the
//! connection cap, eviction, idle and header timeouts, keep-alive pings,
//! TCP_NODELAY and TLS are the same for REST and gRPC.

mod connections;
pub mod rlimit;
mod serve;
pub mod tls;
mod tracked;

pub use connections::{ConnHandle, Connections, Full, RequestGuard};
pub use serve::{serve, Listening};
pub use tracked::Arrived;
