//! `swoop-server`: the planning service binary.

use clap::Parser;
use std::io::Write;
use swoop_server::config::Args;
use swoop_server::server::start;
use tracing_subscriber::EnvFilter;

#[tokio::main]
async fn main() {
    if let Err(e) = run().await {
        eprintln!("swoop-server: error: {e:#}");
        std::process::exit(1);
    }
}

async fn run() -> anyhow::Result<()> {
    let settings = Args::parse().resolve()?;
    let filter = EnvFilter::try_from_env("SWOOP_LOG").unwrap_or_else(|_| EnvFilter::new("info"));
    // Logs go to stderr; stdout carries only the `listening` line.
    let logs = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    if settings.json_logs {
        logs.json().init();
    } else {
        logs.init();
    }
    let server = start(settings.server).await?;
    {
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "swoop-server listening grpc={} http={}",
            server.grpc_addr, server.http_addr
        )?;
        out.flush()?;
    }
    #[cfg(unix)]
    tokio::spawn(reload_keys_on_sighup(std::sync::Arc::clone(&server.app)));
    shutdown_signal().await;
    server.shutdown().await
}

/// SIGHUP: read the API keys again (config file and `SWOOP_API_KEYS`); open
/// connections stay, and a bad file leaves the old keys in force.
#[cfg(unix)]
async fn reload_keys_on_sighup(app: std::sync::Arc<swoop_server::app::App>) {
    use tokio::signal::unix::{signal, SignalKind};
    let Ok(mut hup) = signal(SignalKind::hangup()) else {
        tracing::error!("cannot install a SIGHUP handler: keys will not be reloaded");
        return;
    };
    while hup.recv().await.is_some() {
        match app.authority.reload() {
            Ok(names) => tracing::info!(keys = %names.join(","), "API keys reloaded"),
            Err(e) => tracing::error!(error = %e, "API keys not reloaded; the previous keys stay in force"),
        }
    }
}

async fn shutdown_signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
            .expect("installing a SIGTERM handler");
        tokio::select! {
            _ = ctrl_c => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    let _ = ctrl_c.await;
}
