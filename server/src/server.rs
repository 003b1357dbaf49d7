//! Starting and stopping the whole service: store, index, workers and both
//! listeners. Used by the `swoop-server` binary and by `swoop demo`.

use crate::app::App;
use crate::auth::{Authority, KeySource};
use crate::limits::Limits;
use crate::metrics::Metrics;
use crate::net::{self, Connections, Listening};
use crate::store::Store;
use crate::training::duty::DEFAULT_DUTY;
use crate::training::{spawn_workers, WorkerConfig, Workers};
use anyhow::{bail, Context};
use axum::http::HeaderValue;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio::task::JoinHandle;

/// The certificate chain and key both listeners serve TLS with.
#[derive(Debug, Clone)]
pub struct TlsFiles {
    pub cert: PathBuf,
    pub key: PathBuf,
}

#[derive(Debug, Clone)]
pub struct ServerConfig {
    pub database: String,
    pub grpc_addr: SocketAddr,
    pub http_addr: SocketAddr,
    pub workers: usize,
    pub lease: Duration,
    /// Maneuvers of one job learned in parallel; 0 means the machine's
    /// cores but one (kept for serving) divided among the workers.
    pub threads_per_job: usize,
    /// Share of a core each training thread may use while vehicles ask (`training::duty`).
    pub training_duty: f64,
    /// Where the API keys come from (none: authentication off).
    pub keys: KeySource,
    /// `/metrics` needs a `reader` key.
    pub metrics_requires_key: bool,
    /// Serve a non-loopback address with no keys.
    pub insecure: bool,
    pub tls: Option<TlsFiles>,
    /// Browser origins allowed by CORS (none: CORS off).
    pub cors_origins: Vec<String>,
    pub limits: Limits,
}

impl ServerConfig {
    /// A server on `database` with both listeners on ephemeral loopback
    /// ports, no keys and the default limits but one (`swoop demo`, tests):
    /// it shares its process and runtime with the caller's own work (the
    /// demo flies vehicles beside it), so it sheds only past a 10 s lag.
    pub fn local(database: impl Into<String>) -> ServerConfig {
        ServerConfig {
            database: database.into(),
            grpc_addr: SocketAddr::from(([127, 0, 0, 1], 0)),
            http_addr: SocketAddr::from(([127, 0, 0, 1], 0)),
            workers: 1,
            lease: Duration::from_secs(15),
            threads_per_job: 0,
            training_duty: DEFAULT_DUTY,
            keys: KeySource::default(),
            metrics_requires_key: false,
            insecure: false,
            tls: None,
            cors_origins: Vec::new(),
            limits: Limits {
                max_queue_wait: Duration::from_secs(10),
                ..Limits::default()
            },
        }
    }
}

/// A started service. Dropping it does not stop it; call `shutdown`.
pub struct RunningServer {
    pub grpc_addr: SocketAddr,
    pub http_addr: SocketAddr,
    pub app: Arc<App>,
    stop: watch::Sender<bool>,
    grpc: JoinHandle<()>,
    http: JoinHandle<()>,
    workers: Workers,
}

/// With no keys, only loopback (or `--insecure`): otherwise anyone who
/// reaches the port could wipe the library.
/// Training threads per job when the configuration leaves it to the
/// machine: its cores but one, which serving keeps, divided among the
/// workers; at least one each.
fn default_threads_per_job(cores: usize, workers: usize) -> usize {
    (cores.saturating_sub(1) / workers.max(1)).max(1)
}

fn check_exposure(config: &ServerConfig, authority: &Authority) -> anyhow::Result<()> {
    if authority.enabled() {
        return Ok(());
    }
    let exposed: Vec<String> = [config.grpc_addr, config.http_addr]
        .iter()
        .filter(|a| !a.ip().is_loopback())
        .map(|a| a.to_string())
        .collect();
    if exposed.is_empty() {
        return Ok(());
    }
    if !config.insecure {
        bail!(
            "refusing to listen on {} with no API keys: set SWOOP_API_KEYS or [[api_keys]] in the config, \
             listen on 127.0.0.1, or pass --insecure",
            exposed.join(" and ")
        );
    }
    tracing::warn!(addresses = %exposed.join(" "), "--insecure: serving a non-loopback address with no API keys; anyone who reaches it can change or wipe the library");
    Ok(())
}

/// Open the store, load the index, bind both listeners, start the workers.
pub async fn start(config: ServerConfig) -> anyhow::Result<RunningServer> {
    let authority = Authority::new(config.keys.clone(), config.metrics_requires_key).map_err(anyhow::Error::msg)?;
    check_exposure(&config, &authority)?;
    let cors_origins = config
        .cors_origins
        .iter()
        .map(|o| HeaderValue::from_str(o).with_context(|| format!("CORS origin `{o}` is not a valid header value")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let tls = match &config.tls {
        Some(files) => Some(net::tls::acceptor(&files.cert, &files.key)?),
        None => None,
    };
    let nofile = net::rlimit::raise_nofile();
    let mut limits = config.limits.clone();
    limits.max_connections = net::rlimit::connection_cap(limits.max_connections, nofile);

    let store = Store::open(&config.database)
        .await
        .with_context(|| format!("cannot open the database {}", config.database))?;
    let metrics = Arc::new(Metrics::new());
    let app = App::new(store, Arc::clone(&metrics), authority, limits.clone()).await?;
    let grpc_listener = TcpListener::bind(config.grpc_addr)
        .await
        .with_context(|| format!("cannot listen for gRPC on {}", config.grpc_addr))?;
    let http_listener = TcpListener::bind(config.http_addr)
        .await
        .with_context(|| format!("cannot listen for HTTP on {}", config.http_addr))?;
    let grpc_addr = grpc_listener.local_addr()?;
    let http_addr = http_listener.local_addr()?;
    let (stop, _) = watch::channel(false);

    let listening = Listening {
        transport: "grpc",
        tls,
        limits: Arc::clone(&app.limits),
        connections: Connections::new(limits.max_connections),
        metrics,
        shutdown: stop.subscribe(),
    };
    let grpc_service = crate::grpc::service(Arc::clone(&app)).await?;
    let grpc = tokio::spawn(net::serve(grpc_listener, grpc_service, listening.clone()));
    let router = crate::rest::router(Arc::clone(&app), &cors_origins);
    let http = tokio::spawn(net::serve(
        http_listener,
        router,
        Listening {
            transport: "http",
            ..listening
        },
    ));
    let workers = spawn_workers(
        Arc::clone(&app),
        WorkerConfig {
            workers: config.workers,
            lease: config.lease,
            threads_per_job: match config.threads_per_job {
                0 => default_threads_per_job(
                    std::thread::available_parallelism().map_or(1, |n| n.get()),
                    config.workers,
                ),
                n => n,
            },
            training_duty: config.training_duty,
        },
    );
    tracing::info!(
        %grpc_addr,
        %http_addr,
        tls = config.tls.is_some(),
        api_keys = app.authority.key_count(),
        max_connections = limits.max_connections,
        workers = config.workers,
        database = %config.database,
        "swoop-server started"
    );
    if !app.authority.enabled() {
        tracing::warn!("no API keys configured: authentication is off");
    }
    Ok(RunningServer {
        grpc_addr,
        http_addr,
        app,
        stop,
        grpc,
        http,
        workers,
    })
}

impl RunningServer {
    /// Graceful stop: stop accepting, let in-flight requests finish (open
    /// watch streams end), give running jobs back to the queue after their
    /// current maneuver, and checkpoint the database.
    pub async fn shutdown(self) -> anyhow::Result<()> {
        tracing::info!("shutting down");
        self.app.begin_shutdown();
        let _ = self.stop.send(true);
        self.workers.shutdown().await;
        let grpc = self.grpc.await;
        let http = self.http.await;
        self.app.store.checkpoint().await?;
        self.app.store.close().await;
        grpc.context("gRPC server task")?;
        http.context("HTTP server task")?;
        tracing::info!("stopped");
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_leaves_a_core_to_serving() {
        assert_eq!(default_threads_per_job(1, 1), 1);
        assert_eq!(default_threads_per_job(2, 1), 1);
        assert_eq!(default_threads_per_job(8, 1), 7);
        assert_eq!(default_threads_per_job(8, 2), 3);
        assert_eq!(default_threads_per_job(2, 4), 1, "every worker gets a thread");
    }
}
