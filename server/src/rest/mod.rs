//! The REST transport (axum) over the application layer.

pub mod contract;
mod error;
mod extract;
mod handlers;
pub mod openapi;
pub mod schema;

pub use error::ApiError;

use crate::app::App;
use crate::metrics::MetricsLayer;
use axum::extract::DefaultBodyLimit;
use axum::routing::{get, post};
use axum::Router;
use handlers as h;
use std::sync::Arc;

/// Largest request body (an imported library file).
pub const MAX_BODY_BYTES: usize = 256 * 1024 * 1024;

/// Every route, as (method, path template), for the OpenAPI check.
pub const ROUTES: &[(&str, &str)] = &[
    ("post", "/v1/lookup"),
    ("post", "/v1/lookup/batch"),
    ("get", "/v1/stats"),
    ("get", "/v1/maneuvers"),
    ("get", "/v1/maneuvers/{id}"),
    ("get", "/v1/primitives"),
    ("get", "/v1/primitives/{id}"),
    ("post", "/v1/outcomes"),
    ("post", "/v1/plans"),
    ("post", "/v1/jobs"),
    ("get", "/v1/jobs"),
    ("get", "/v1/jobs/{id}"),
    ("delete", "/v1/jobs/{id}"),
    ("get", "/v1/jobs/{id}/events"),
    ("get", "/v1/library/export"),
    ("post", "/v1/library/import"),
    ("get", "/openapi.json"),
    ("get", "/healthz"),
    ("get", "/readyz"),
    ("get", "/metrics"),
];

pub fn router(app: Arc<App>) -> Router {
    let metrics = MetricsLayer::http(Arc::clone(&app.metrics));
    Router::new()
        .route("/v1/lookup", post(h::lookup))
        .route("/v1/lookup/batch", post(h::batch_lookup))
        .route("/v1/stats", get(h::stats))
        .route("/v1/maneuvers", get(h::list_maneuvers))
        .route("/v1/maneuvers/{id}", get(h::get_maneuver))
        .route("/v1/primitives", get(h::list_primitives))
        .route("/v1/primitives/{id}", get(h::get_primitive))
        .route("/v1/outcomes", post(h::report_outcome))
        .route("/v1/plans", post(h::plan))
        .route("/v1/jobs", post(h::submit_job).get(h::list_jobs))
        .route("/v1/jobs/{id}", get(h::get_job).delete(h::cancel_job))
        .route("/v1/jobs/{id}/events", get(h::job_events))
        .route("/v1/library/export", get(h::export))
        .route("/v1/library/import", post(h::import))
        .route("/openapi.json", get(h::openapi))
        .route("/healthz", get(h::healthz))
        .route("/readyz", get(h::readyz))
        .route("/metrics", get(h::metrics))
        .fallback(h::not_found)
        .method_not_allowed_fallback(h::method_not_allowed)
        .layer(DefaultBodyLimit::max(MAX_BODY_BYTES))
        // One span per request (method, path, status, latency at DEBUG:
        // `SWOOP_LOG=tower_http=debug` shows them).
        .layer(tower_http::trace::TraceLayer::new_for_http())
        .layer(metrics)
        .with_state(app)
}
