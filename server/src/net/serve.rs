//! One listener's accept loop and each connection's life: TCP_NODELAY,
//! the TLS handshake (bounded), HTTP/1.1 and HTTP/2 on the same port
//! (gRPC is HTTP/2), header-read timeout and keep-alive pings, and closing
//! on idleness, eviction or shutdown — gracefully, so requests in flight
//! finish.

use super::connections::{ConnHandle, Connections};
use super::tracked::Tracked;
use crate::limits::Limits;
use crate::metrics::{DeniedReason, Metrics};
use bytes::Bytes;
use http::{Request, Response};
use hyper::body::Incoming;
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto;
use std::convert::Infallible;
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;
use tokio::task::JoinSet;
use tokio_rustls::TlsAcceptor;

/// How often a connection looks at its idle time: a quarter of the
/// timeout, within these bounds (thousands of connections each wake this often).
const IDLE_CHECK_MIN: Duration = Duration::from_millis(250);
const IDLE_CHECK_MAX: Duration = Duration::from_secs(5);
/// An evicted or idle connection gets this long to finish what it is writing.
const CLOSE_GRACE: Duration = Duration::from_secs(5);

/// What a listener needs besides its socket.
#[derive(Clone)]
pub struct Listening {
    /// "http" or "grpc": the transport label of the denial counter.
    pub transport: &'static str,
    pub tls: Option<TlsAcceptor>,
    pub limits: Arc<Limits>,
    pub connections: Arc<Connections>,
    pub metrics: Arc<Metrics>,
    pub shutdown: watch::Receiver<bool>,
}

/// Until the server begins to shut down (the watch's guard is not `Send`,
/// so it must not live in the select's state).
async fn stopped(shutdown: &mut watch::Receiver<bool>) {
    let _ = shutdown.wait_for(|s| *s).await;
}

trait Io: AsyncRead + AsyncWrite + Send + Unpin {}
impl<T: AsyncRead + AsyncWrite + Send + Unpin> Io for T {}

/// Accept until shutdown, then wait for every connection to close.
pub async fn serve<S, RB>(listener: TcpListener, service: S, on: Listening)
where
    S: tower::Service<Request<Incoming>, Response = Response<RB>, Error = Infallible> + Clone + Send + Sync + 'static,
    S::Future: Send + 'static,
    RB: http_body::Body<Data = Bytes> + Send + 'static,
    RB::Error: Into<Box<dyn std::error::Error + Send + Sync>>,
{
    let mut tasks = JoinSet::new();
    let mut shutdown = on.shutdown.clone();
    loop {
        tokio::select! {
            _ = stopped(&mut shutdown) => break,
            accepted = listener.accept() => match accepted {
                Ok((stream, _peer)) => match on.connections.admit() {
                    Ok(handle) => {
                        if handle.evicted_another {
                            on.metrics.observe_denied(on.transport, DeniedReason::ConnectionCap);
                        }
                        tasks.spawn(connection(stream, handle, service.clone(), on.clone()));
                    }
                    Err(_) => {
                        // Every connection is busy: refuse this one at once.
                        on.metrics.observe_denied(on.transport, DeniedReason::ConnectionCap);
                        drop(stream);
                    }
                },
                Err(e) => {
                    // Out of descriptors or a transient accept failure: the
                    // cap should prevent the former; back off a little.
                    tracing::warn!(transport = on.transport, error = %e, "accept failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
            },
            Some(_) = tasks.join_next(), if !tasks.is_empty() => {}
        }
    }
    drop(listener);
    while tasks.join_next().await.is_some() {}
}

async fn connection<S, RB>(stream: TcpStream, handle: ConnHandle, service: S, mut on: Listening)
where
    S: tower::Service<Request<Incoming>, Response = Response<RB>, Error = Infallible> + Clone + Send + Sync + 'static,
    S::Future: Send + 'static,
    RB: http_body::Body<Data = Bytes> + Send + 'static,
    RB::Error: Into<Box<dyn std::error::Error + Send + Sync>>,
{
    // A vehicle's sequential lookups must not wait on Nagle's algorithm.
    let _ = stream.set_nodelay(true);
    let limits = Arc::clone(&on.limits);
    let io: Box<dyn Io> = match &on.tls {
        None => Box::new(stream),
        Some(acceptor) => match tokio::time::timeout(limits.tls_handshake_timeout, acceptor.accept(stream)).await {
            Ok(Ok(tls)) => Box::new(tls),
            Ok(Err(e)) => {
                tracing::debug!(transport = on.transport, error = %e, "TLS handshake failed");
                return;
            }
            Err(_) => {
                tracing::debug!(transport = on.transport, "TLS handshake timed out");
                return;
            }
        },
    };
    let mut builder = auto::Builder::new(TokioExecutor::new());
    builder
        .http1()
        .timer(TokioTimer::new())
        .header_read_timeout(limits.header_read_timeout)
        .keep_alive(true);
    builder
        .http2()
        .timer(TokioTimer::new())
        .keep_alive_interval(limits.keepalive_interval)
        .keep_alive_timeout(limits.keepalive_timeout)
        .max_concurrent_streams(256);
    let service = Tracked {
        inner: service,
        conn: Arc::clone(&handle.state),
    };
    let conn = builder.serve_connection_with_upgrades(TokioIo::new(io), service);
    tokio::pin!(conn);
    let state = Arc::clone(&handle.state);
    let idle_timeout = limits.idle_timeout;
    let check = (idle_timeout / 4).clamp(IDLE_CHECK_MIN, IDLE_CHECK_MAX);
    let idle = async {
        loop {
            tokio::time::sleep(check).await;
            if state.idle_for() >= idle_timeout {
                return;
            }
        }
    };
    let grace = tokio::select! {
        result = conn.as_mut() => {
            if let Err(e) = result {
                tracing::debug!(transport = on.transport, error = %e, "connection ended with an error");
            }
            return;
        }
        _ = idle => CLOSE_GRACE,
        _ = handle.state.evicted() => CLOSE_GRACE,
        // Shutting down: requests in flight get their full time to finish.
        _ = stopped(&mut on.shutdown) => limits.transfer_timeout,
    };
    conn.as_mut().graceful_shutdown();
    if tokio::time::timeout(grace, conn.as_mut()).await.is_err() {
        tracing::debug!(transport = on.transport, "connection closed before it finished");
    }
}
