//! The server's settings: command-line flags, else `SWOOP_*` environment
//! variables, else the `--config` TOML file, else the defaults.

use crate::server::ServerConfig;
use anyhow::{bail, Context};
use clap::Parser;
use serde::Deserialize;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Debug, Parser)]
#[command(
    name = "swoop-server",
    version,
    about = "The swoop planning service: gRPC and REST over a SQLite library"
)]
pub struct Args {
    /// SQLite database URL (created if missing).
    #[arg(long, env = "SWOOP_DATABASE")]
    pub database: Option<String>,
    /// gRPC listen address (port 0: any free port).
    #[arg(long, env = "SWOOP_GRPC_ADDR")]
    pub grpc_addr: Option<SocketAddr>,
    /// HTTP (REST) listen address (port 0: any free port).
    #[arg(long, env = "SWOOP_HTTP_ADDR")]
    pub http_addr: Option<SocketAddr>,
    /// Training workers (jobs learned at once).
    #[arg(long, env = "SWOOP_WORKERS")]
    pub workers: Option<usize>,
    /// Maneuvers of one job learned in parallel (0: the cores divided among the workers).
    #[arg(long, env = "SWOOP_JOB_THREADS")]
    pub job_threads: Option<usize>,
    /// Training-job lease in seconds: how soon a job whose worker died is taken over.
    #[arg(long, env = "SWOOP_LEASE_S")]
    pub lease_s: Option<f64>,
    /// Log format.
    #[arg(long, env = "SWOOP_LOG_FORMAT", value_parser = ["text", "json"])]
    pub log_format: Option<String>,
    /// TOML file with any of: database, grpc_addr, http_addr, workers, job_threads, lease_s, log_format.
    #[arg(long, env = "SWOOP_CONFIG")]
    pub config: Option<PathBuf>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSettings {
    database: Option<String>,
    grpc_addr: Option<SocketAddr>,
    http_addr: Option<SocketAddr>,
    workers: Option<usize>,
    job_threads: Option<usize>,
    lease_s: Option<f64>,
    log_format: Option<String>,
}

/// Everything the binary needs, resolved.
#[derive(Debug, Clone)]
pub struct Settings {
    pub server: ServerConfig,
    pub json_logs: bool,
}

impl Args {
    pub fn resolve(self) -> anyhow::Result<Settings> {
        let file = match &self.config {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("cannot read config file {}", path.display()))?;
                toml::from_str::<FileSettings>(&text)
                    .with_context(|| format!("invalid config file {}", path.display()))?
            }
            None => FileSettings::default(),
        };
        let workers = self.workers.or(file.workers).unwrap_or(1);
        if workers == 0 || workers > 64 {
            bail!("workers must be in [1, 64], got {workers}");
        }
        let job_threads = self.job_threads.or(file.job_threads).unwrap_or(0);
        if job_threads > 256 {
            bail!("job_threads must be at most 256, got {job_threads}");
        }
        let lease_s = self.lease_s.or(file.lease_s).unwrap_or(15.0);
        if !(lease_s.is_finite() && (0.5..=3600.0).contains(&lease_s)) {
            bail!("lease_s must be in [0.5, 3600] seconds, got {lease_s}");
        }
        let log_format = self.log_format.or(file.log_format).unwrap_or_else(|| "text".into());
        if log_format != "text" && log_format != "json" {
            bail!("log_format must be `text` or `json`, got `{log_format}`");
        }
        Ok(Settings {
            server: ServerConfig {
                database: self
                    .database
                    .or(file.database)
                    .unwrap_or_else(|| "sqlite://swoop.db".into()),
                grpc_addr: self
                    .grpc_addr
                    .or(file.grpc_addr)
                    .unwrap_or_else(|| "0.0.0.0:50051".parse().expect("a valid address")),
                http_addr: self
                    .http_addr
                    .or(file.http_addr)
                    .unwrap_or_else(|| "0.0.0.0:8080".parse().expect("a valid address")),
                workers,
                lease: Duration::from_secs_f64(lease_s),
                threads_per_job: job_threads,
            },
            json_logs: log_format == "json",
        })
    }
}
