//! The REST transport (axum) over the application layer.

mod error;
mod extract;
mod guard;
mod handlers;
pub mod openapi;
pub mod schema;

pub use error::ApiError;

use crate::app::App;
use crate::metrics::MetricsLayer;
use axum::extract::DefaultBodyLimit;
use axum::http::{header, HeaderName, HeaderValue, Method};
use axum::routing::{get, post};
use axum::Router;
use handlers as h;
use std::sync::Arc;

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

/// The REST router. `cors_origins`: origins allowed to call from a browser
/// (none: no CORS headers at all, so browsers keep other sites out).
pub fn router(app: Arc<App>, cors_origins: &[HeaderValue]) -> Router {
    let metrics = MetricsLayer::http(Arc::clone(&app.metrics));
    let router = Router::new()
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
        // Keys, content type, body limits, shedding and timeouts: per route.
        .route_layer(axum::middleware::from_fn_with_state(Arc::clone(&app), guard::guard))
        .fallback(h::not_found)
        .method_not_allowed_fallback(h::method_not_allowed)
        // The guard limits each route's body; this default would cap all at 2 MB.
        .layer(DefaultBodyLimit::disable());
    let router = if cors_origins.is_empty() {
        router
    } else {
        router.layer(
            tower_http::cors::CorsLayer::new()
                .allow_origin(cors_origins.to_vec())
                .allow_methods([Method::GET, Method::POST, Method::DELETE])
                .allow_headers([
                    header::AUTHORIZATION,
                    header::CONTENT_TYPE,
                    HeaderName::from_static("x-api-key"),
                ])
                .max_age(std::time::Duration::from_secs(600)),
        )
    };
    router
        // One span per request (method, path, status, latency at DEBUG:
        // `SWOOP_LOG=tower_http=debug` shows them).
        .layer(tower_http::trace::TraceLayer::new_for_http())
        .layer(metrics)
        .with_state(app)
}
