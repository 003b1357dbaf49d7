//! One connection to a swoop server and the typed clients over it. Every
//! failure becomes one line that names the server's URL, so a user sees at
//! once which server did not answer and why.

use super::credentials::{self, Credentials};
use anyhow::{anyhow, bail, Context, Result};
use std::time::Duration;
use swoop_proto::v1::library_service_client::LibraryServiceClient;
use swoop_proto::v1::training_service_client::TrainingServiceClient;
use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::interceptor::InterceptedService;
use tonic::service::Interceptor;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint};
use tonic::{Code, Request, Status};

/// The server's default gRPC address (`swoop-server`'s default listener).
pub const DEFAULT_SERVER: &str = "http://127.0.0.1:50051";

/// How long to wait for the TCP + HTTP/2 handshake before calling a server
/// unreachable: long enough for a loaded machine, short enough for a user.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// A whole exported library travels in one message; the server allows
/// 256 MiB (its `MAX_MESSAGE_BYTES`), tonic's default would be 4 MiB.
const MAX_MESSAGE_BYTES: usize = 256 * 1024 * 1024;

/// Puts the API key on every call (`authorization: Bearer KEY`).
#[derive(Clone)]
pub struct KeyInterceptor(Option<MetadataValue<Ascii>>);

impl Interceptor for KeyInterceptor {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        if let Some(value) = &self.0 {
            request.metadata_mut().insert("authorization", value.clone());
        }
        Ok(request)
    }
}

/// The channel as every client uses it: with the key attached.
pub type AuthedChannel = InterceptedService<Channel, KeyInterceptor>;

/// A connected server: its URL (for messages), the shared HTTP/2 channel
/// and the key sent with every call.
#[derive(Clone)]
pub struct Remote {
    url: String,
    channel: Channel,
    key: KeyInterceptor,
}

impl Remote {
    /// Connect now, so an unreachable server fails before any work starts.
    /// A bare `host:port` is taken as `http://host:port`. The key and the CA
    /// file come from `--api-key` / `SWOOP_API_KEY` and `--ca-file` / `SWOOP_CA_FILE`.
    pub async fn connect(url: &str) -> Result<Remote> {
        Remote::connect_with(url, &credentials::get()).await
    }

    pub async fn connect_with(url: &str, credentials: &Credentials) -> Result<Remote> {
        let url = normalise(url)?;
        let mut endpoint = Endpoint::from_shared(url.clone())
            .map_err(|_| anyhow!("--server `{url}` is not a URL like {DEFAULT_SERVER}"))?
            .connect_timeout(CONNECT_TIMEOUT)
            .tcp_nodelay(true);
        if url.starts_with("https://") {
            let tls = match &credentials.ca_file {
                Some(path) => {
                    let pem =
                        std::fs::read(path).with_context(|| format!("cannot read the CA file {}", path.display()))?;
                    ClientTlsConfig::new().ca_certificate(Certificate::from_pem(pem))
                }
                None => ClientTlsConfig::new().with_native_roots(),
            };
            endpoint = endpoint
                .tls_config(tls)
                .map_err(|e| anyhow!("cannot set up TLS for {url}: {}", innermost(&e)))?;
        } else if credentials.ca_file.is_some() {
            bail!("--ca-file is for https:// servers; {url} is plain http");
        }
        let key = match &credentials.api_key {
            None => KeyInterceptor(None),
            Some(k) => KeyInterceptor(Some(
                format!("Bearer {}", k.trim())
                    .parse()
                    .map_err(|_| anyhow!("--api-key: the key must be printable ASCII"))?,
            )),
        };
        let channel = match tokio::time::timeout(CONNECT_TIMEOUT, endpoint.connect()).await {
            Ok(Ok(channel)) => channel,
            Ok(Err(e)) => bail!("cannot reach the swoop server at {url}: {}", innermost(&e)),
            Err(_) => bail!(
                "cannot reach the swoop server at {url}: no answer within {} s",
                CONNECT_TIMEOUT.as_secs()
            ),
        };
        Ok(Remote { url, channel, key })
    }

    pub fn url(&self) -> &str {
        &self.url
    }

    pub fn library(&self) -> LibraryServiceClient<AuthedChannel> {
        LibraryServiceClient::with_interceptor(self.channel.clone(), self.key.clone())
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES)
    }

    pub fn training(&self) -> TrainingServiceClient<AuthedChannel> {
        TrainingServiceClient::with_interceptor(self.channel.clone(), self.key.clone())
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
        Code::Unauthenticated => {
            format!("the swoop server at {url} wants an API key: {message} (set --api-key or SWOOP_API_KEY)")
        }
        Code::PermissionDenied => format!("the swoop server at {url} refused the key: {message}"),
        Code::ResourceExhausted => format!("the swoop server at {url} is full: {message}"),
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
