//! What every REST request passes before its handler: the route's access
//! rule and the caller's key, a JSON body for writes (a browser's cross-site
//! form cannot send one), the route's body limit (from `Content-Length`
//! before anything is read, and on the bytes as they arrive), a place among
//! the requests being handled (or 503 at once), and the route's timeout.

use super::error::ApiError;
use crate::app::{App, AppError};
use crate::auth::policy::{rest_access, rest_mutates};
use crate::auth::{Access, Transport};
use crate::metrics::DeniedReason;
use crate::net::Arrived;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{header, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::sync::Arc;

pub async fn guard(State(app): State<Arc<App>>, matched: MatchedPath, req: Request, next: Next) -> Response {
    let method = req.method().as_str().to_ascii_lowercase();
    let route = matched.as_str().to_string();
    let Some(access) = rest_access(&method, &route) else {
        return next.run(req).await;
    };
    let what = format!("{} {route}", req.method());
    let caller = match app.authority.check(req.headers(), access, &what, Transport::Rest) {
        Ok(caller) => caller,
        Err(e) => return deny(&app, e),
    };
    let mut req = req;
    if req.method() == Method::POST {
        if let Err(e) = json_body(&req, &what) {
            return deny(&app, e);
        }
        let limit = app.limits.body.rest(&method, &route);
        if let Some(length) = content_length(&req) {
            if length > limit as u64 {
                return deny(&app, too_large(limit, Some(length)));
            }
        }
        // Chunked bodies are counted as they arrive; the extractor turns
        // the overflow into the same 413.
        req = req.map(|body| axum::body::Body::new(http_body_util::Limited::new(body, limit)));
    }
    // Health, readiness and the contract are never shed: probes must see
    // a live server even when it is busy.
    let _permit = match access {
        Access::Open | Access::Metrics => None,
        Access::Needs(_) => match app.admit(req.extensions().get::<Arrived>().map(|a| a.0)) {
            Ok(p) => Some(p),
            Err(e) => return deny(&app, e),
        },
    };
    if rest_mutates(&method, &route) {
        let key = caller.as_ref().map_or("-", |c| c.name.as_str());
        tracing::info!(key, method = %req.method(), route = %route, "mutating request");
    }
    let timeout = app.limits.timeout_of(&route);
    match tokio::time::timeout(timeout, next.run(req)).await {
        Ok(response) => {
            // A refusal from the handler or an extractor (queue full, a
            // chunked body over the limit) is counted like the guard's own.
            if let Some(reason) = response.extensions().get::<DeniedReason>() {
                app.metrics.observe_denied("http", *reason);
            }
            response
        }
        Err(_) => deny(
            &app,
            AppError::Timeout(format!("{what} did not finish within {} s", timeout.as_secs_f64())),
        ),
    }
}

/// The refusal as our JSON error, counted by reason.
fn deny(app: &App, e: AppError) -> Response {
    if let Some(reason) = e.denied_reason() {
        app.metrics.observe_denied("http", reason);
    }
    ApiError(e).into_response()
}

fn too_large(limit: usize, length: Option<u64>) -> AppError {
    let got = length.map_or(String::new(), |n| format!(", got {n}"));
    AppError::TooLarge {
        field: "body".into(),
        message: format!("the body is over this route's limit of {limit} bytes{got}"),
    }
}

fn content_length(req: &Request) -> Option<u64> {
    req.headers()
        .get(header::CONTENT_LENGTH)?
        .to_str()
        .ok()?
        .trim()
        .parse()
        .ok()
}

/// Writes take `application/json` only (parameters such as `charset` allowed).
fn json_body(req: &Request, what: &str) -> Result<(), AppError> {
    let given = req
        .headers()
        .get(header::CONTENT_TYPE)
        .map(|v| v.to_str().unwrap_or("?"));
    let essence = given.map(|t| t.split(';').next().unwrap_or("").trim().to_ascii_lowercase());
    match essence.as_deref() {
        Some("application/json") => Ok(()),
        _ => Err(AppError::UnsupportedMediaType(format!(
            "{what} takes a JSON body: send `Content-Type: application/json` (got {})",
            given.map_or("no Content-Type".to_string(), |t| format!("`{t}`"))
        ))),
    }
}
