//! Starting and stopping the whole service: store, index, workers and both
//! listeners. Used by the `swoop-server` binary and by `swoop demo`.

use crate::app::App;
use crate::metrics::Metrics;
use crate::store::Store;
use crate::training::{spawn_workers, WorkerConfig, Workers};
use anyhow::Context;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio::task::JoinHandle;

#[derive(Debug, Clone)]
pub struct ServerConfig {
    pub database: String,
    pub grpc_addr: SocketAddr,
    pub http_addr: SocketAddr,
    pub workers: usize,
    pub lease: Duration,
    /// Maneuvers of one job learned in parallel; 0 means the machine's
    /// cores divided among the workers.
    pub threads_per_job: usize,
}

/// A started service. Dropping it does not stop it; call `shutdown`.
pub struct RunningServer {
    pub grpc_addr: SocketAddr,
    pub http_addr: SocketAddr,
    pub app: Arc<App>,
    stop: watch::Sender<bool>,
    grpc: JoinHandle<Result<(), tonic::transport::Error>>,
    http: JoinHandle<std::io::Result<()>>,
    workers: Workers,
}

/// Open the store, load the index, bind both listeners, start the workers.
pub async fn start(config: ServerConfig) -> anyhow::Result<RunningServer> {
    let store = Store::open(&config.database)
        .await
        .with_context(|| format!("cannot open the database {}", config.database))?;
    let app = App::new(store, Arc::new(Metrics::new())).await?;
    let grpc_listener = TcpListener::bind(config.grpc_addr)
        .await
        .with_context(|| format!("cannot listen for gRPC on {}", config.grpc_addr))?;
    let http_listener = TcpListener::bind(config.http_addr)
        .await
        .with_context(|| format!("cannot listen for HTTP on {}", config.http_addr))?;
    let grpc_addr = grpc_listener.local_addr()?;
    let http_addr = http_listener.local_addr()?;
    let (stop, _) = watch::channel(false);

    let routes = crate::grpc::routes(Arc::clone(&app)).await?;
    let mut grpc_stop = stop.subscribe();
    let grpc = tokio::spawn(
        tonic::transport::Server::builder()
            // A handler that has not answered in this time is cut off with
            // CANCELLED; streams (WatchJob) count only until their first reply.
            .timeout(Duration::from_secs(120))
            .trace_fn(|req| tracing::debug_span!("grpc", method = %req.uri().path()))
            .layer(crate::grpc::metrics_layer(&app))
            .add_routes(routes)
            .serve_with_incoming_shutdown(
                tokio_stream::wrappers::TcpListenerStream::new(grpc_listener),
                async move {
                    let _ = grpc_stop.wait_for(|s| *s).await;
                },
            ),
    );
    let mut http_stop = stop.subscribe();
    let router = crate::rest::router(Arc::clone(&app));
    let http = tokio::spawn(async move {
        axum::serve(http_listener, router)
            .with_graceful_shutdown(async move {
                let _ = http_stop.wait_for(|s| *s).await;
            })
            .await
    });
    let workers = spawn_workers(
        Arc::clone(&app),
        WorkerConfig {
            workers: config.workers,
            lease: config.lease,
            threads_per_job: match config.threads_per_job {
                0 => {
                    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
                    (cores / config.workers.max(1)).max(1)
                }
                n => n,
            },
        },
    );
    tracing::info!(%grpc_addr, %http_addr, workers = config.workers, database = %config.database, "swoop-server started");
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
        grpc.context("gRPC server task")?.context("gRPC server")?;
        http.context("HTTP server task")?.context("HTTP server")?;
        tracing::info!("stopped");
        Ok(())
    }
}
