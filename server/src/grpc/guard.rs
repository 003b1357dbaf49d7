//! What every gRPC call passes before its service: the method's access rule
//! and the caller's key (metadata `authorization: Bearer KEY`), the method's
//! own message limit (counted on the bytes as they arrive), a place among
//! the requests being handled (or UNAVAILABLE at once), and its timeout
//! (the server's, or the client's `grpc-timeout` if shorter).

use super::error::{status, REASON_KEY};
use crate::app::{App, AppError};
use crate::auth::policy::{grpc_access, grpc_mutates};
use crate::auth::{Access, Transport};
use crate::metrics::DeniedReason;
use crate::net::Arrived;
use bytes::Bytes;
use http::{Request, Response};
use http_body::{Body as HttpBody, Frame};
use std::convert::Infallible;
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;
use tonic::body::Body;
use tonic::Status;
use tower::{Layer, Service, ServiceExt};

#[derive(Clone)]
pub struct GuardLayer {
    pub app: Arc<App>,
}

impl<S> Layer<S> for GuardLayer {
    type Service = Guard<S>;

    fn layer(&self, inner: S) -> Guard<S> {
        Guard {
            inner,
            app: Arc::clone(&self.app),
        }
    }
}

#[derive(Clone)]
pub struct Guard<S> {
    inner: S,
    app: Arc<App>,
}

fn refuse(app: &App, e: AppError) -> Response<Body> {
    if let Some(reason) = e.denied_reason() {
        app.metrics.observe_denied("grpc", reason);
    }
    status(e).into_http()
}

/// `grpc-timeout`: an integer and a unit (H, M, S, m, u, n).
fn client_timeout(req: &Request<impl Sized>) -> Option<Duration> {
    let value = req.headers().get("grpc-timeout")?.to_str().ok()?;
    let (digits, unit) = value.split_at(value.len().checked_sub(1)?);
    let n: u64 = digits.parse().ok()?;
    Some(match unit {
        "H" => Duration::from_secs(n.saturating_mul(3600)),
        "M" => Duration::from_secs(n.saturating_mul(60)),
        "S" => Duration::from_secs(n),
        "m" => Duration::from_millis(n),
        "u" => Duration::from_micros(n),
        "n" => Duration::from_nanos(n),
        _ => return None,
    })
}

impl<S, B> Service<Request<B>> for Guard<S>
where
    S: Service<Request<Body>, Response = Response<Body>, Error = Infallible> + Clone + Send + 'static,
    S::Future: Send + 'static,
    B: HttpBody<Data = Bytes> + Send + 'static,
    B::Error: Into<Box<dyn std::error::Error + Send + Sync>>,
{
    type Response = Response<Body>;
    type Error = Infallible;
    type Future = Pin<Box<dyn Future<Output = Result<Response<Body>, Infallible>> + Send>>;

    fn poll_ready(&mut self, _cx: &mut Context<'_>) -> Poll<Result<(), Infallible>> {
        Poll::Ready(Ok(()))
    }

    fn call(&mut self, req: Request<B>) -> Self::Future {
        let app = Arc::clone(&self.app);
        let inner = self.inner.clone();
        Box::pin(async move {
            let path = req.uri().path().to_string();
            let access = grpc_access(&path);
            let caller = match app.authority.check(req.headers(), access, &path, Transport::Grpc) {
                Ok(c) => c,
                Err(e) => return Ok(refuse(&app, e)),
            };
            let _permit = match access {
                Access::Open | Access::Metrics => None,
                Access::Needs(_) => match app.admit(req.extensions().get::<Arrived>().map(|a| a.0)) {
                    Ok(p) => Some(p),
                    Err(e) => return Ok(refuse(&app, e)),
                },
            };
            if grpc_mutates(&path) {
                let key = caller.as_ref().map_or("-", |c| c.name.as_str());
                tracing::info!(key, rpc = %path, "mutating request");
            }
            let limit = app.limits.body.grpc(&path);
            let (parts, body) = req.into_parts();
            let counted = Counted {
                inner: body,
                seen: 0,
                limit,
                app: Arc::clone(&app),
                path: path.clone(),
            };
            let req = Request::from_parts(parts, Body::new(counted));
            let ours = app.limits.timeout_of(&path);
            let timeout = client_timeout(&req).map_or(ours, |theirs| theirs.min(ours));
            match tokio::time::timeout(timeout, inner.oneshot(req)).await {
                Ok(Ok(response)) => {
                    // A refusal from the service itself (queue full, replace
                    // while jobs run) is counted like the guard's own.
                    let reason = response.headers().get(REASON_KEY).and_then(|v| v.to_str().ok());
                    if let Some(reason) = reason.and_then(DeniedReason::parse) {
                        app.metrics.observe_denied("grpc", reason);
                    }
                    Ok(response)
                }
                Ok(Err(never)) => match never {},
                Err(_) => Ok(refuse(
                    &app,
                    AppError::Timeout(format!("{path} did not finish within {} s", timeout.as_secs_f64())),
                )),
            }
        })
    }
}

pin_project_lite::pin_project! {
    /// A request body that fails with RESOURCE_EXHAUSTED once it carries
    /// more than the method's limit; tonic hands that status to the caller.
    struct Counted<B> {
        #[pin]
        inner: B,
        seen: usize,
        limit: usize,
        app: Arc<App>,
        path: String,
    }
}

impl<B> HttpBody for Counted<B>
where
    B: HttpBody<Data = Bytes>,
    B::Error: Into<Box<dyn std::error::Error + Send + Sync>>,
{
    type Data = Bytes;
    type Error = Status;

    fn poll_frame(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Result<Frame<Bytes>, Status>>> {
        let this = self.project();
        match this.inner.poll_frame(cx) {
            Poll::Ready(Some(Ok(frame))) => {
                if let Some(data) = frame.data_ref() {
                    *this.seen += data.len();
                    if *this.seen > *this.limit {
                        this.app.metrics.observe_denied("grpc", DeniedReason::TooLarge);
                        return Poll::Ready(Some(Err(Status::resource_exhausted(format!(
                            "the request to {} is over its limit of {} bytes",
                            this.path, this.limit
                        )))));
                    }
                }
                Poll::Ready(Some(Ok(frame)))
            }
            Poll::Ready(Some(Err(e))) => Poll::Ready(Some(Err(Status::from_error(e.into())))),
            other => other.map(|_| None),
        }
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }
}
