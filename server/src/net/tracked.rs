//! A connection's service: counts each request as in flight from its
//! arrival until its response body ends (a watch stream stays in flight as
//! long as it is open), which is what the idle timeout and eviction read.
//! It also stamps each request with the time it arrived ([`Arrived`]), so
//! the guards can tell how long it waited for a worker thread.

use super::connections::{ConnState, RequestGuard};
use bytes::Bytes;
use http::{Request, Response};
use http_body::{Body, Frame, SizeHint};
use hyper::body::Incoming;
use std::convert::Infallible;
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Instant;
use tower::ServiceExt;

/// When the connection handed the request over (a request extension). The
/// time from here to the guard is time spent waiting for a runtime thread:
/// CPU-bound handlers never await, so a saturated server queues requests
/// there, where a count of requests in flight cannot see them.
#[derive(Debug, Clone, Copy)]
pub struct Arrived(pub Instant);

pub struct Tracked<S> {
    pub inner: S,
    pub conn: Arc<ConnState>,
}

pin_project_lite::pin_project! {
    /// A response body that holds its request's guard until it ends.
    pub struct TrackedBody<B> {
        #[pin]
        inner: B,
        guard: Option<RequestGuard>,
    }
}

impl<B: Body<Data = Bytes>> Body for TrackedBody<B> {
    type Data = Bytes;
    type Error = B::Error;

    fn poll_frame(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Result<Frame<Bytes>, B::Error>>> {
        let this = self.project();
        let polled = this.inner.poll_frame(cx);
        if let Poll::Ready(None) = polled {
            this.guard.take();
        }
        polled
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.inner.size_hint()
    }
}

impl<S, RB> hyper::service::Service<Request<Incoming>> for Tracked<S>
where
    S: tower::Service<Request<Incoming>, Response = Response<RB>, Error = Infallible> + Clone + Send + 'static,
    S::Future: Send + 'static,
    RB: Body<Data = Bytes> + Send + 'static,
{
    type Response = Response<TrackedBody<RB>>;
    type Error = Infallible;
    type Future = Pin<Box<dyn Future<Output = Result<Self::Response, Infallible>> + Send>>;

    fn call(&self, mut req: Request<Incoming>) -> Self::Future {
        req.extensions_mut().insert(Arrived(Instant::now()));
        let guard = RequestGuard::new(&self.conn);
        let svc = self.inner.clone();
        Box::pin(async move {
            let response = svc.oneshot(req).await?;
            Ok(response.map(|inner| TrackedBody {
                inner,
                guard: Some(guard),
            }))
        })
    }
}
