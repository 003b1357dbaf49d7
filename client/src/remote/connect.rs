//! One connection to a swoop server and the typed clients over it. Every
//! failure becomes one line that names the server's URL, so a user sees at
//! once which server did not answer and why.

use anyhow::{anyhow, bail, Result};
use std::time::Duration;
use swoop_proto::v1::library_service_client::LibraryServiceClient;
use swoop_proto::v1::training_service_client::TrainingServiceClient;
use tonic::transport::{Channel, Endpoint};
use tonic::{Code, Status};

/// The server's default gRPC address (`swoop-server`'s default listener).
pub const DEFAULT_SERVER: &str = "http://127.0.0.1:50051";

/// How long to wait for the TCP + HTTP/2 handshake before calling a server
/// unreachable: long enough for a loaded machine, short enough for a user.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// A whole exported library travels in one message; the server allows
/// 256 MiB (its `MAX_MESSAGE_BYTES`), tonic's default would be 4 MiB.
const MAX_MESSAGE_BYTES: usize = 256 * 1024 * 1024;

/// A connected server: its URL (for messages) and the shared HTTP/2 channel.
#[derive(Clone)]
pub struct Remote {
    url: String,
    channel: Channel,
}

impl Remote {
    /// Connect now, so an unreachable server fails before any work starts.
    /// A bare `host:port` is taken as `http://host:port`.
    pub async fn connect(url: &str) -> Result<Remote> {
        let url = normalise(url)?;
        let endpoint = Endpoint::from_shared(url.clone())
            .map_err(|_| anyhow!("--server `{url}` is not a URL like {DEFAULT_SERVER}"))?
            .connect_timeout(CONNECT_TIMEOUT)
            .tcp_nodelay(true);
        let channel = match tokio::time::timeout(CONNECT_TIMEOUT, endpoint.connect()).await {
            Ok(Ok(channel)) => channel,
            Ok(Err(e)) => bail!("cannot reach the swoop server at {url}: {}", innermost(&e)),
            Err(_) => bail!(
                "cannot reach the swoop server at {url}: no answer within {} s",
                CONNECT_TIMEOUT.as_secs()
            ),
        };
        Ok(Remote { url, channel })
    }

    pub fn url(&self) -> &str {
        &self.url
    }

    pub fn library(&self) -> LibraryServiceClient<Channel> {
        LibraryServiceClient::new(self.channel.clone())
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES)
    }

    pub fn training(&self) -> TrainingServiceClient<Channel> {
        TrainingServiceClient::new(self.channel.clone())
    }

    /// A failed call as one line naming the server.
    pub fn error(&self, status: Status) -> anyhow::Error {
        anyhow!("{}", describe(&self.url, &status))
    }
}

/// `host:port` → `http://host:port`; a URL needs http(s) and a host.
fn normalise(given: &str) -> Result<String> {
    let trimmed = given.trim();
    let url = if trimmed.contains("://") {
        trimmed.to_string()
    } else {
        format!("http://{trimmed}")
    };
    let bad = || anyhow!("--server `{given}` is not a URL like {DEFAULT_SERVER}");
    let uri: tonic::codegen::http::Uri = url.parse().map_err(|_| bad())?;
    let scheme_ok = matches!(uri.scheme_str(), Some("http" | "https"));
    match uri.authority() {
        // A port, if written, must be a number (`Uri` alone accepts `h:port`).
        Some(a) if scheme_ok && !a.host().is_empty() && (a.as_str() == a.host() || a.port_u16().is_some()) => {
            Ok(format!("{}://{a}", uri.scheme_str().unwrap_or("http")))
        }
        _ => Err(bad()),
    }
}

/// The last error of a source chain: "Connection refused (os error 111)"
/// says more than tonic's outer "transport error".
fn innermost(e: &(dyn std::error::Error + 'static)) -> String {
    let mut current = e;
    while let Some(next) = current.source() {
        current = next;
    }
    current.to_string()
}

/// A gRPC status in words. The server's messages already name the field or
/// the missing thing (`maneuver 7 not found`), so they are kept verbatim.
pub fn describe(url: &str, status: &Status) -> String {
    let message = match status.message() {
        "" => status.code().description().to_string(),
        m => m.replace('\n', " "),
    };
    match status.code() {
        Code::Unavailable | Code::Unknown if is_transport(status) => {
            format!("server unreachable at {url}: {}", transport_cause(status))
        }
        Code::Unavailable => format!("the swoop server at {url} is unavailable: {message}"),
        Code::NotFound => format!("{message} on {url}"),
        Code::InvalidArgument => format!("the server at {url} refused the request: {message}"),
        Code::DeadlineExceeded => format!("the swoop server at {url} did not answer in time: {message}"),
        Code::Unimplemented => format!("the server at {url} does not offer this call (is it a swoop server?)"),
        code => format!("the swoop server at {url} failed ({code:?}): {message}"),
    }
}

/// A status made by the client's transport (no HTTP/2 answer at all), as
/// opposed to one the server sent.
fn is_transport(status: &Status) -> bool {
    std::error::Error::source(status).is_some()
}

fn transport_cause(status: &Status) -> String {
    match std::error::Error::source(status) {
        Some(source) => innermost(source),
        None => status.message().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bare_address_gets_a_scheme() {
        assert_eq!(normalise("127.0.0.1:50051").unwrap(), "http://127.0.0.1:50051");
        assert_eq!(normalise("http://h:1/").unwrap(), "http://h:1");
        assert_eq!(normalise("https://h").unwrap(), "https://h");
        for bad in ["", "  ", "http://", "ftp://h:1", "http://h:port"] {
            assert!(
                normalise(bad).unwrap_err().to_string().contains("is not a URL"),
                "{bad}"
            );
        }
    }

    #[test]
    fn not_found_keeps_the_servers_words() {
        let s = Status::not_found("maneuver 9 not found");
        assert_eq!(describe("http://x", &s), "maneuver 9 not found on http://x");
        let s = Status::invalid_argument("state.shape_m: needs 5 points");
        assert!(describe("http://x", &s).contains("http://x refused the request: state.shape_m"));
    }
}
