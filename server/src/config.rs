//! The server's settings: command-line flags, else `SWOOP_*` environment
//! variables, else the `--config` TOML file, else the defaults.

use crate::auth::KeySource;
use crate::limits::{BodyLimits, Limits};
use crate::server::{ServerConfig, TlsFiles};
use crate::training::duty::DEFAULT_DUTY;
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
    about = "The swoop planning service: gRPC and REST over a SQLite library",
    // A flag given twice takes its last value (wrappers prepend defaults).
    args_override_self = true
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
    /// Maneuvers of one job learned in parallel (0: the cores but one, divided among the workers).
    #[arg(long, env = "SWOOP_JOB_THREADS")]
    pub job_threads: Option<usize>,
    /// Share of a core each training thread may use while vehicles ask for lookups or plans (0 < share ≤ 1; 1: no pacing).
    #[arg(long, env = "SWOOP_TRAINING_DUTY")]
    pub training_duty: Option<f64>,
    /// Training-job lease in seconds: how soon a job whose worker died is taken over.
    #[arg(long, env = "SWOOP_LEASE_S")]
    pub lease_s: Option<f64>,
    /// Log format.
    #[arg(long, env = "SWOOP_LOG_FORMAT", value_parser = ["text", "json"])]
    pub log_format: Option<String>,
    /// TOML file with any of the settings here (snake_case) and `[[api_keys]]`; read again on SIGHUP for the keys.
    #[arg(long, env = "SWOOP_CONFIG")]
    pub config: Option<PathBuf>,
    /// API keys, comma-separated `name:role:secret` (roles: reader, vehicle, operator); adds to the config file's.
    #[arg(long, env = "SWOOP_API_KEYS", hide_env_values = true)]
    pub api_keys: Option<String>,
    /// Serve a non-loopback address with no API keys (anyone who reaches it can wipe the library).
    #[arg(long, env = "SWOOP_INSECURE")]
    pub insecure: bool,
    /// PEM certificate chain: both listeners serve TLS (needs --tls-key).
    #[arg(long, env = "SWOOP_TLS_CERT")]
    pub tls_cert: Option<PathBuf>,
    /// PEM private key of --tls-cert.
    #[arg(long, env = "SWOOP_TLS_KEY")]
    pub tls_key: Option<PathBuf>,
    /// `/metrics` needs a reader key.
    #[arg(long, env = "SWOOP_METRICS_REQUIRES_KEY")]
    pub metrics_requires_key: bool,
    /// A browser origin allowed by CORS (repeat for more; none: CORS off).
    #[arg(long = "cors-origin", env = "SWOOP_CORS_ORIGINS", value_delimiter = ',')]
    pub cors_origins: Vec<String>,
    /// Open connections over both listeners (default 4096, kept below the descriptor limit).
    #[arg(long, env = "SWOOP_MAX_CONNECTIONS")]
    pub max_connections: Option<usize>,
    /// Requests handled at once; the excess is refused with 503 / UNAVAILABLE (default 256).
    #[arg(long, env = "SWOOP_MAX_CONCURRENT_REQUESTS")]
    pub max_concurrent_requests: Option<usize>,
    /// Seconds a request may wait for a worker thread before it is shed with 503 / UNAVAILABLE (default 0.1).
    #[arg(long, env = "SWOOP_MAX_QUEUE_WAIT_S")]
    pub max_queue_wait_s: Option<f64>,
    /// Seconds a request may take to its response headers (default 30; import/export: 600).
    #[arg(long, env = "SWOOP_REQUEST_TIMEOUT_S")]
    pub request_timeout_s: Option<f64>,
    /// Seconds a connection may stay with no request in flight (default 120).
    #[arg(long, env = "SWOOP_IDLE_TIMEOUT_S")]
    pub idle_timeout_s: Option<f64>,
    /// Seconds an HTTP/1 request's headers may take to arrive (default 10).
    #[arg(long, env = "SWOOP_HEADER_READ_TIMEOUT_S")]
    pub header_read_timeout_s: Option<f64>,
    /// Jobs that may wait in the queue (default 64); more is 429 / RESOURCE_EXHAUSTED.
    #[arg(long, env = "SWOOP_MAX_QUEUED_JOBS")]
    pub max_queued_jobs: Option<u64>,
    /// Job watch streams open at once (default 256).
    #[arg(long, env = "SWOOP_MAX_WATCH_STREAMS")]
    pub max_watch_streams: Option<usize>,
    /// Largest imported library in bytes, streamed (REST body, gRPC ImportLibraryStream); a unary
    /// gRPC ImportLibrary message is also held to 256 MiB (default 17179869184, 16 GiB).
    #[arg(long, env = "SWOOP_MAX_IMPORT_BYTES")]
    pub max_import_bytes: Option<usize>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSettings {
    database: Option<String>,
    grpc_addr: Option<SocketAddr>,
    http_addr: Option<SocketAddr>,
    workers: Option<usize>,
    job_threads: Option<usize>,
    training_duty: Option<f64>,
    lease_s: Option<f64>,
    log_format: Option<String>,
    /// Read by `KeySource` (here so `deny_unknown_fields` accepts the table).
    #[serde(rename = "api_keys")]
    _api_keys: Option<Vec<crate::auth::KeyEntry>>,
    insecure: Option<bool>,
    tls_cert: Option<PathBuf>,
    tls_key: Option<PathBuf>,
    metrics_requires_key: Option<bool>,
    cors_origins: Option<Vec<String>>,
    max_connections: Option<usize>,
    max_concurrent_requests: Option<usize>,
    max_queue_wait_s: Option<f64>,
    request_timeout_s: Option<f64>,
    idle_timeout_s: Option<f64>,
    header_read_timeout_s: Option<f64>,
    max_queued_jobs: Option<u64>,
    max_watch_streams: Option<usize>,
    max_import_bytes: Option<usize>,
}

/// Seconds in `range`, named in the error.
fn seconds(name: &str, value: Option<f64>, default: Duration, range: (f64, f64)) -> anyhow::Result<Duration> {
    match value {
        None => Ok(default),
        Some(s) if s.is_finite() && (range.0..=range.1).contains(&s) => Ok(Duration::from_secs_f64(s)),
        Some(s) => bail!("{name} must be in [{}, {}] seconds, got {s}", range.0, range.1),
    }
}

fn count<T: PartialOrd + std::fmt::Display + Copy>(
    name: &str,
    value: Option<T>,
    default: T,
    min: T,
    max: T,
) -> anyhow::Result<T> {
    match value {
        None => Ok(default),
        Some(v) if v >= min && v <= max => Ok(v),
        Some(v) => bail!("{name} must be in [{min}, {max}], got {v}"),
    }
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
        let training_duty = self.training_duty.or(file.training_duty).unwrap_or(DEFAULT_DUTY);
        if !(training_duty > 0.0 && training_duty <= 1.0) {
            bail!("training_duty must be in (0, 1] (a share of a core), got {training_duty}");
        }
        let lease_s = self.lease_s.or(file.lease_s).unwrap_or(15.0);
        if !(lease_s.is_finite() && (0.5..=3600.0).contains(&lease_s)) {
            bail!("lease_s must be in [0.5, 3600] seconds, got {lease_s}");
        }
        let log_format = self.log_format.or(file.log_format).unwrap_or_else(|| "text".into());
        if log_format != "text" && log_format != "json" {
            bail!("log_format must be `text` or `json`, got `{log_format}`");
        }
        let defaults = Limits::default();
        let mut body = BodyLimits::default();
        body.import_bytes = count(
            "max_import_bytes",
            self.max_import_bytes.or(file.max_import_bytes),
            body.import_bytes,
            1024,
            1 << 40,
        )?;
        let limits = Limits {
            body,
            max_connections: count(
                "max_connections",
                self.max_connections.or(file.max_connections),
                defaults.max_connections,
                1,
                1_000_000,
            )?,
            max_concurrent_requests: count(
                "max_concurrent_requests",
                self.max_concurrent_requests.or(file.max_concurrent_requests),
                defaults.max_concurrent_requests,
                1,
                100_000,
            )?,
            max_queue_wait: seconds(
                "max_queue_wait_s",
                self.max_queue_wait_s.or(file.max_queue_wait_s),
                defaults.max_queue_wait,
                (0.0, 60.0),
            )?,
            request_timeout: seconds(
                "request_timeout_s",
                self.request_timeout_s.or(file.request_timeout_s),
                defaults.request_timeout,
                (0.1, 3600.0),
            )?,
            idle_timeout: seconds(
                "idle_timeout_s",
                self.idle_timeout_s.or(file.idle_timeout_s),
                defaults.idle_timeout,
                (0.1, 86_400.0),
            )?,
            header_read_timeout: seconds(
                "header_read_timeout_s",
                self.header_read_timeout_s.or(file.header_read_timeout_s),
                defaults.header_read_timeout,
                (0.1, 600.0),
            )?,
            max_queued_jobs: count(
                "max_queued_jobs",
                self.max_queued_jobs.or(file.max_queued_jobs),
                defaults.max_queued_jobs,
                1,
                1_000_000,
            )?,
            max_watch_streams: count(
                "max_watch_streams",
                self.max_watch_streams.or(file.max_watch_streams),
                defaults.max_watch_streams,
                1,
                100_000,
            )?,
            ..defaults
        };
        let tls = match (self.tls_cert.or(file.tls_cert), self.tls_key.or(file.tls_key)) {
            (Some(cert), Some(key)) => Some(TlsFiles { cert, key }),
            (None, None) => None,
            (Some(_), None) => bail!("--tls-cert needs --tls-key"),
            (None, Some(_)) => bail!("--tls-key needs --tls-cert"),
        };
        let keys = KeySource {
            config: self.config.clone(),
            list: self.api_keys.clone(),
        };
        let mut cors_origins = self.cors_origins.clone();
        if cors_origins.is_empty() {
            cors_origins = file.cors_origins.clone().unwrap_or_default();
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
                    .unwrap_or_else(|| "127.0.0.1:50051".parse().expect("a valid address")),
                http_addr: self
                    .http_addr
                    .or(file.http_addr)
                    .unwrap_or_else(|| "127.0.0.1:8080".parse().expect("a valid address")),
                workers,
                lease: Duration::from_secs_f64(lease_s),
                threads_per_job: job_threads,
                training_duty,
                keys,
                metrics_requires_key: self.metrics_requires_key || file.metrics_requires_key.unwrap_or(false),
                insecure: self.insecure || file.insecure.unwrap_or(false),
                tls,
                cors_origins,
                limits,
            },
            json_logs: log_format == "json",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn resolve(args: &[&str]) -> anyhow::Result<Settings> {
        Args::try_parse_from(std::iter::once("swoop-server").chain(args.iter().copied()))?.resolve()
    }

    #[test]
    fn the_training_duty_is_a_share_of_a_core() {
        let duty = |args: &[&str]| resolve(args).map(|s| s.server.training_duty);
        assert_eq!(duty(&[]).unwrap(), DEFAULT_DUTY);
        assert_eq!(duty(&["--training-duty", "1"]).unwrap(), 1.0);
        assert_eq!(duty(&["--training-duty", "0.05"]).unwrap(), 0.05);
        for bad in ["0", "-0.5", "1.5", "NaN", "inf"] {
            let message = duty(&[&format!("--training-duty={bad}")]).unwrap_err().to_string();
            assert!(message.contains("training_duty must be in (0, 1]"), "{bad}: {message}");
        }
        let message = duty(&["--training-duty", "a lot"]).unwrap_err().to_string();
        assert!(message.contains("--training-duty"), "{message}");
    }
}
