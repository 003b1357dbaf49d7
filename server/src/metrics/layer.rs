//! A tower layer that records every request of a transport into [`Metrics`]:
//! its route, its status and the time from `call` to response headers. One
//! type serves axum (`Router::layer`) and tonic (`Server::builder().layer`);
//! only how route and status are read differs.

use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{ready, Context, Poll};
use std::time::Instant;

use axum::extract::MatchedPath;
use http::{HeaderMap, Request, Response};
use pin_project_lite::pin_project;
use tower::{Layer, Service};

use super::Metrics;

/// Route label of HTTP requests that matched no route: recording their raw
/// paths would let any client grow the label set without bound.
pub const UNMATCHED: &str = "unmatched";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Transport {
    Http,
    Grpc,
}

impl Transport {
    fn label(self) -> &'static str {
        match self {
            Transport::Http => "http",
            Transport::Grpc => "grpc",
        }
    }
}

/// Records requests into [`Metrics`]; `MetricsLayer::http` for the axum
/// router, `MetricsLayer::grpc` for the tonic server.
#[derive(Clone, Debug)]
pub struct MetricsLayer {
    metrics: Arc<Metrics>,
    transport: Transport,
}

impl MetricsLayer {
    /// Route = axum's matched path template (put the layer on the `Router`
    /// with `.layer(..)` so routing has run), else "unmatched"; status = the
    /// HTTP status code.
    pub fn http(metrics: Arc<Metrics>) -> Self {
        Self {
            metrics,
            transport: Transport::Http,
        }
    }

    /// Route = the gRPC method path; status = the `grpc-status` code name.
    pub fn grpc(metrics: Arc<Metrics>) -> Self {
        Self {
            metrics,
            transport: Transport::Grpc,
        }
    }
}

impl<S> Layer<S> for MetricsLayer {
    type Service = MetricsService<S>;

    fn layer(&self, inner: S) -> Self::Service {
        MetricsService {
            inner,
            metrics: Arc::clone(&self.metrics),
            transport: self.transport,
        }
    }
}

/// The service made by [`MetricsLayer`].
#[derive(Clone, Debug)]
pub struct MetricsService<S> {
    inner: S,
    metrics: Arc<Metrics>,
    transport: Transport,
}

impl<S, B, ResBody> Service<Request<B>> for MetricsService<S>
where
    S: Service<Request<B>, Response = Response<ResBody>>,
{
    type Response = Response<ResBody>;
    type Error = S::Error;
    type Future = ResponseFuture<S::Future>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, req: Request<B>) -> Self::Future {
        let route = match self.transport {
            Transport::Http => req.extensions().get::<MatchedPath>().map_or(UNMATCHED, |p| p.as_str()),
            // tonic routes by service, so a MatchedPath there would be
            // "/pkg.Service/{*rest}"; the URI path names the method.
            Transport::Grpc => req.uri().path(),
        }
        .to_owned();
        let pending = Pending {
            metrics: Arc::clone(&self.metrics),
            transport: self.transport,
            route,
            start: Instant::now(),
        };
        ResponseFuture {
            inner: self.inner.call(req),
            pending: Some(pending),
        }
    }
}

pin_project! {
    /// Future of [`MetricsService`]: the inner future, recorded when it
    /// resolves, or as cancelled if dropped before.
    pub struct ResponseFuture<F> {
        #[pin]
        inner: F,
        pending: Option<Pending>,
    }

    impl<F> PinnedDrop for ResponseFuture<F> {
        fn drop(this: Pin<&mut Self>) {
            // Still pending: the future was dropped unfinished (client went
            // away, an outer timeout fired). Count it rather than lose it.
            if let Some(pending) = this.project().pending.take() {
                let status = match pending.transport {
                    Transport::Http => "cancelled",
                    Transport::Grpc => "CANCELLED",
                };
                pending.finish(status);
            }
        }
    }
}

impl<F, ResBody, E> Future for ResponseFuture<F>
where
    F: Future<Output = Result<Response<ResBody>, E>>,
{
    type Output = F::Output;

    fn poll(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Self::Output> {
        let this = self.project();
        let result = ready!(this.inner.poll(cx));
        if let Some(pending) = this.pending.take() {
            match &result {
                Ok(response) => pending.finish_with(response),
                Err(_) => pending.finish("error"),
            }
        }
        Poll::Ready(result)
    }
}

/// What a request needs to be recorded once its status is known.
struct Pending {
    metrics: Arc<Metrics>,
    transport: Transport,
    route: String,
    start: Instant,
}

impl Pending {
    /// HTTP status codes are three digits, so their label set is bounded.
    fn finish_with<B>(self, response: &Response<B>) {
        match self.transport {
            Transport::Http => self.finish(response.status().as_str()),
            Transport::Grpc => self.finish(grpc_status_name(response.headers())),
        }
    }

    fn finish(self, status: &str) {
        // tonic answers every unknown service or method with UNIMPLEMENTED,
        // and the path is the client's choice: fold those into one series.
        let unknown_method = self.transport == Transport::Grpc && status == "UNIMPLEMENTED";
        let route = if unknown_method { UNMATCHED } else { &self.route };
        let seconds = self.start.elapsed().as_secs_f64();
        self.metrics
            .observe_request(self.transport.label(), route, status, seconds);
    }
}

/// gRPC code names by number (the gRPC spec's table, 0..=16).
const GRPC_CODES: [&str; 17] = [
    "OK",
    "CANCELLED",
    "UNKNOWN",
    "INVALID_ARGUMENT",
    "DEADLINE_EXCEEDED",
    "NOT_FOUND",
    "ALREADY_EXISTS",
    "PERMISSION_DENIED",
    "RESOURCE_EXHAUSTED",
    "FAILED_PRECONDITION",
    "ABORTED",
    "OUT_OF_RANGE",
    "UNIMPLEMENTED",
    "INTERNAL",
    "UNAVAILABLE",
    "DATA_LOSS",
    "UNAUTHENTICATED",
];

/// A `grpc-status` in the response headers means a trailers-only response
/// (an error, usually); success sends it in trailers, after the headers we
/// see here, so its absence means OK. Unparsable or unknown codes are
/// UNKNOWN, as a gRPC client would read them.
fn grpc_status_name(headers: &HeaderMap) -> &'static str {
    match headers.get("grpc-status") {
        None => "OK",
        Some(value) => value
            .to_str()
            .ok()
            .and_then(|s| s.trim().parse::<usize>().ok())
            .and_then(|code| GRPC_CODES.get(code).copied())
            .unwrap_or("UNKNOWN"),
    }
}

#[cfg(test)]
mod tests {
    use super::super::check::parse;
    use super::*;
    use std::convert::Infallible;

    /// `swoop_requests_total` of one series, 0 if absent, read back through
    /// the exposition parser.
    fn requests(m: &Metrics, transport: &str, route: &str, status: &str) -> f64 {
        let labels = [("transport", transport), ("route", route), ("status", status)];
        parse(&m.render(&Default::default()))
            .unwrap()
            .sum("swoop_requests_total", &labels)
    }

    fn total(m: &Metrics) -> f64 {
        parse(&m.render(&Default::default()))
            .unwrap()
            .sum("swoop_requests_total", &[])
    }

    /// `ServiceExt::oneshot` without tower's `util` feature.
    async fn send<S, B>(svc: &mut S, req: Request<B>) -> Result<S::Response, S::Error>
    where
        S: Service<Request<B>>,
    {
        std::future::poll_fn(|cx| svc.poll_ready(cx)).await?;
        svc.call(req).await
    }

    fn req(path: &str) -> Request<()> {
        Request::builder().uri(path).body(()).unwrap()
    }

    /// An inner service answering with the status and headers named in the path.
    fn echo() -> impl Service<Request<()>, Response = Response<()>, Error = Infallible> + Clone {
        tower::service_fn(|req: Request<()>| async move {
            let mut res = Response::new(());
            if let Some(code) = req.uri().query().and_then(|q| q.strip_prefix("http=")) {
                *res.status_mut() = code.parse().unwrap();
            }
            if let Some(code) = req.uri().query().and_then(|q| q.strip_prefix("grpc=")) {
                res.headers_mut().insert("grpc-status", code.parse().unwrap());
            }
            Ok::<_, Infallible>(res)
        })
    }

    #[tokio::test]
    async fn http_without_matched_path_is_unmatched() {
        let m = Arc::new(Metrics::new());
        let mut svc = MetricsLayer::http(Arc::clone(&m)).layer(echo());
        send(&mut svc, req("/v1/maneuvers/7")).await.unwrap();
        let res = send(&mut svc, req("/whatever?http=404")).await.unwrap();
        assert_eq!(res.status(), 404, "response passed through");
        assert_eq!(requests(&m, "http", "unmatched", "200"), 1.0);
        assert_eq!(requests(&m, "http", "unmatched", "404"), 1.0);
        assert_eq!(total(&m), 2.0, "raw paths never become labels");
    }

    #[tokio::test]
    async fn grpc_status_comes_from_the_header() {
        let m = Arc::new(Metrics::new());
        let mut svc = MetricsLayer::grpc(Arc::clone(&m)).layer(echo());
        let lookup = "/swoop.v1.LibraryService/Lookup";
        send(&mut svc, req(lookup)).await.unwrap();
        send(&mut svc, req(&format!("{lookup}?grpc=0"))).await.unwrap();
        send(&mut svc, req(&format!("{lookup}?grpc=3"))).await.unwrap();
        send(&mut svc, req(&format!("{lookup}?grpc=16"))).await.unwrap();
        send(&mut svc, req(&format!("{lookup}?grpc=99"))).await.unwrap();
        send(&mut svc, req(&format!("{lookup}?grpc=x"))).await.unwrap();
        assert_eq!(
            requests(&m, "grpc", lookup, "OK"),
            2.0,
            "absent header (status in trailers) and 0"
        );
        assert_eq!(requests(&m, "grpc", lookup, "INVALID_ARGUMENT"), 1.0);
        assert_eq!(requests(&m, "grpc", lookup, "UNAUTHENTICATED"), 1.0);
        assert_eq!(
            requests(&m, "grpc", lookup, "UNKNOWN"),
            2.0,
            "out of range or unparsable"
        );
    }

    #[test]
    fn grpc_code_table_matches_tonic() {
        for (number, name) in GRPC_CODES.iter().enumerate() {
            // tonic's Debug is CamelCase ("InvalidArgument"); the wire name is SCREAMING_SNAKE.
            let camel = format!("{:?}", tonic::Code::from_i32(number as i32));
            let mut snake = String::new();
            for (i, c) in camel.chars().enumerate() {
                if c.is_ascii_uppercase() && i > 0 {
                    snake.push('_');
                }
                snake.push(c.to_ascii_uppercase());
            }
            assert_eq!(snake, *name, "code {number}");
        }
    }

    #[tokio::test]
    async fn grpc_unknown_methods_share_one_series() {
        let m = Arc::new(Metrics::new());
        let mut svc = MetricsLayer::grpc(Arc::clone(&m)).layer(echo());
        send(&mut svc, req("/no.Such/Method?grpc=12")).await.unwrap();
        send(&mut svc, req("/random/junk?grpc=12")).await.unwrap();
        assert_eq!(requests(&m, "grpc", UNMATCHED, "UNIMPLEMENTED"), 2.0);
        assert_eq!(total(&m), 2.0);
    }

    #[tokio::test]
    async fn inner_errors_pass_through_and_count_as_error() {
        let m = Arc::new(Metrics::new());
        let failing = tower::service_fn(|_: Request<()>| async { Err::<Response<()>, _>("store unavailable") });
        for layer in [MetricsLayer::http(Arc::clone(&m)), MetricsLayer::grpc(Arc::clone(&m))] {
            let mut svc = layer.layer(failing);
            assert_eq!(send(&mut svc, req("/x.S/M")).await.unwrap_err(), "store unavailable");
        }
        assert_eq!(requests(&m, "http", UNMATCHED, "error"), 1.0);
        assert_eq!(requests(&m, "grpc", "/x.S/M", "error"), 1.0);
    }

    #[tokio::test]
    async fn dropped_requests_count_as_cancelled() {
        let m = Arc::new(Metrics::new());
        let never = tower::service_fn(|_: Request<()>| std::future::pending::<Result<Response<()>, Infallible>>());
        let mut svc = MetricsLayer::grpc(Arc::clone(&m)).layer(never);
        let slow = svc.call(req("/x.S/Slow"));
        assert!(tokio::time::timeout(std::time::Duration::from_millis(5), slow)
            .await
            .is_err());
        assert_eq!(requests(&m, "grpc", "/x.S/Slow", "CANCELLED"), 1.0);
        assert_eq!(total(&m), 1.0, "recorded exactly once");
    }

    #[tokio::test]
    async fn durations_cover_the_wait_for_headers() {
        let m = Arc::new(Metrics::new());
        let slow = tower::service_fn(|_: Request<()>| async {
            tokio::time::sleep(std::time::Duration::from_millis(30)).await;
            Ok::<_, Infallible>(Response::new(()))
        });
        let mut svc = MetricsLayer::http(Arc::clone(&m)).layer(slow);
        send(&mut svc, req("/")).await.unwrap();
        let e = parse(&m.render(&Default::default())).unwrap();
        let sum = e.sum("swoop_request_duration_seconds_sum", &[]);
        // Only lower bounds: a loaded machine may oversleep, never undersleep.
        assert!(sum >= 0.03, "{sum}");
        let le = |b: &str| e.sum("swoop_request_duration_seconds_bucket", &[("le", b)]);
        assert_eq!((le("0.025"), le("+Inf")), (0.0, 1.0), "30 ms is above the 0.025 bucket");
    }

    #[tokio::test]
    async fn axum_router_reports_route_templates() {
        use axum::{body::Body, routing::get, Router};
        let m = Arc::new(Metrics::new());
        let mut app = Router::new()
            .route("/v1/maneuvers/{id}", get(|| async { "ok" }))
            .layer(MetricsLayer::http(Arc::clone(&m)));
        for path in ["/v1/maneuvers/1", "/v1/maneuvers/2", "/nope/3"] {
            send(&mut app, Request::get(path).body(Body::empty()).unwrap())
                .await
                .unwrap();
        }
        let post = Request::post("/v1/maneuvers/1").body(Body::empty()).unwrap();
        send(&mut app, post).await.unwrap();
        assert_eq!(requests(&m, "http", "/v1/maneuvers/{id}", "200"), 2.0);
        assert_eq!(requests(&m, "http", "/v1/maneuvers/{id}", "405"), 1.0);
        assert_eq!(
            requests(&m, "http", UNMATCHED, "404"),
            1.0,
            "the fallback has no template"
        );
    }

    #[tokio::test]
    async fn tonic_server_reports_methods_and_codes() {
        use tonic_health::pb::{health_client::HealthClient, HealthCheckRequest};
        let m = Arc::new(Metrics::new());
        let (_reporter, health) = tonic_health::server::health_reporter();
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let server = tonic::transport::Server::builder()
            .layer(MetricsLayer::grpc(Arc::clone(&m)))
            .add_service(health)
            .serve_with_incoming_shutdown(tonic::transport::server::TcpIncoming::from(listener), async {
                let _ = stopped.await;
            });
        let server = tokio::spawn(server);

        let channel = tonic::transport::Endpoint::from_shared(format!("http://{addr}"))
            .unwrap()
            .connect()
            .await
            .unwrap();
        let mut client = HealthClient::new(channel);
        client
            .check(HealthCheckRequest { service: String::new() })
            .await
            .unwrap();
        let missing = client
            .check(HealthCheckRequest { service: "nope".into() })
            .await
            .unwrap_err();
        assert_eq!(missing.code(), tonic::Code::NotFound);

        let check = "/grpc.health.v1.Health/Check";
        assert_eq!(requests(&m, "grpc", check, "OK"), 1.0);
        assert_eq!(requests(&m, "grpc", check, "NOT_FOUND"), 1.0);
        stop.send(()).unwrap();
        drop(client);
        server.await.unwrap().unwrap();
    }
}
