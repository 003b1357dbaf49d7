//! The REST handlers: each turns its request into the application's input,
//! calls the same function gRPC calls, and answers with the record as JSON.

use super::error::{ApiError, ApiResult};
use super::extract::{Body, Query};
use crate::app::input::{
    BatchLookupInput, ImportInput, ListJobsInput, ListManeuversInput, ListPrimitivesInput, LookupInput, PlanInput,
    RangeInput, ReportOutcomeInput, SubmitJobInput,
};
use crate::app::{App, AppError, LookupAnswer, PlanAnswer};
use crate::model::{JobRecord, LibraryStats, ManeuverRecord, PrimitiveRecord};
use axum::extract::{Path, State};
use axum::http::{header, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::Json;
use futures::{Stream, StreamExt};
use serde::Deserialize;
use serde_json::{json, Value};
use std::convert::Infallible;
use std::sync::Arc;

type AppState = State<Arc<App>>;

/// Path ids are parsed here so a bad one is our 400, not axum's text.
fn path_id(raw: &str) -> Result<i64, ApiError> {
    raw.parse::<i64>()
        .map_err(|_| ApiError(AppError::invalid("id", format!("`{raw}` is not an integer id"))))
}

pub async fn lookup(State(app): AppState, Body(input): Body<LookupInput>) -> ApiResult<Json<LookupAnswer>> {
    Ok(Json(app.lookup(&input)?))
}

pub async fn batch_lookup(State(app): AppState, Body(input): Body<BatchLookupInput>) -> ApiResult<Json<Value>> {
    let results = app.batch_lookup(&input).await?;
    Ok(Json(json!({ "results": results })))
}

pub async fn stats(State(app): AppState) -> ApiResult<Json<LibraryStats>> {
    Ok(Json(app.stats().await?))
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ManeuverQuery {
    #[serde(default)]
    page_size: u32,
    #[serde(default)]
    page_token: String,
    min_entry_speed_mps: Option<f64>,
    max_entry_speed_mps: Option<f64>,
    min_turn_angle_deg: Option<f64>,
    max_turn_angle_deg: Option<f64>,
    min_altitude_change_m: Option<f64>,
    max_altitude_change_m: Option<f64>,
    job_id: Option<i64>,
}

/// A range error names `turn_angle_deg.min`, the gRPC field; here the
/// caller wrote the query parameter `min_turn_angle_deg`.
fn range_as_query(e: AppError) -> ApiError {
    match e {
        AppError::InvalidArgument { field, message } => {
            let field = match field.rsplit_once('.') {
                Some((name, end @ ("min" | "max"))) => format!("{end}_{name}"),
                _ => match field.as_str() {
                    "entry_speed_mps" | "turn_angle_deg" | "altitude_change_m" | "q" => {
                        format!("min_{field}")
                    }
                    _ => field,
                },
            };
            ApiError(AppError::InvalidArgument { field, message })
        }
        other => ApiError(other),
    }
}

pub async fn list_maneuvers(State(app): AppState, Query(q): Query<ManeuverQuery>) -> ApiResult<Json<Value>> {
    let input = ListManeuversInput {
        page_size: q.page_size,
        page_token: q.page_token,
        entry_speed_mps: RangeInput {
            min: q.min_entry_speed_mps,
            max: q.max_entry_speed_mps,
        },
        turn_angle_deg: RangeInput {
            min: q.min_turn_angle_deg,
            max: q.max_turn_angle_deg,
        },
        altitude_change_m: RangeInput {
            min: q.min_altitude_change_m,
            max: q.max_altitude_change_m,
        },
        job_id: q.job_id,
    };
    let page = app.list_maneuvers(&input).await.map_err(range_as_query)?;
    Ok(Json(
        json!({ "maneuvers": page.items, "next_page_token": page.next_page_token }),
    ))
}

pub async fn get_maneuver(State(app): AppState, Path(id): Path<String>) -> ApiResult<Json<ManeuverRecord>> {
    Ok(Json(app.get_maneuver(path_id(&id)?).await?))
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PrimitiveQuery {
    maneuver_id: Option<i64>,
    #[serde(default)]
    page_size: u32,
    #[serde(default)]
    page_token: String,
    min_q: Option<f64>,
    max_q: Option<f64>,
}

pub async fn list_primitives(State(app): AppState, Query(q): Query<PrimitiveQuery>) -> ApiResult<Json<Value>> {
    let input = ListPrimitivesInput {
        maneuver_id: q.maneuver_id,
        page_size: q.page_size,
        page_token: q.page_token,
        q: RangeInput {
            min: q.min_q,
            max: q.max_q,
        },
    };
    let page = app.list_primitives(&input).await.map_err(range_as_query)?;
    Ok(Json(
        json!({ "primitives": page.items, "next_page_token": page.next_page_token }),
    ))
}

pub async fn get_primitive(State(app): AppState, Path(id): Path<String>) -> ApiResult<Json<PrimitiveRecord>> {
    Ok(Json(app.get_primitive(path_id(&id)?).await?))
}

pub async fn report_outcome(
    State(app): AppState,
    Body(input): Body<ReportOutcomeInput>,
) -> ApiResult<Json<PrimitiveRecord>> {
    Ok(Json(app.report_outcome(&input).await?))
}

pub async fn plan(State(app): AppState, Body(input): Body<PlanInput>) -> ApiResult<Json<PlanAnswer>> {
    Ok(Json(app.plan(input).await?))
}

pub async fn submit_job(State(app): AppState, Body(input): Body<SubmitJobInput>) -> ApiResult<Response> {
    let job = app.submit_job(&input).await?;
    let location = format!("/v1/jobs/{}", job.id);
    Ok((StatusCode::CREATED, [(header::LOCATION, location)], Json(job)).into_response())
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct JobQuery {
    #[serde(default)]
    page_size: u32,
    #[serde(default)]
    page_token: String,
    #[serde(default)]
    state: String,
}

pub async fn list_jobs(State(app): AppState, Query(q): Query<JobQuery>) -> ApiResult<Json<Value>> {
    let input = ListJobsInput {
        page_size: q.page_size,
        page_token: q.page_token,
        state: q.state,
    };
    let page = app.list_jobs(&input).await?;
    Ok(Json(
        json!({ "jobs": page.items, "next_page_token": page.next_page_token }),
    ))
}

pub async fn get_job(State(app): AppState, Path(id): Path<String>) -> ApiResult<Json<JobRecord>> {
    Ok(Json(app.get_job(path_id(&id)?).await?))
}

pub async fn cancel_job(State(app): AppState, Path(id): Path<String>) -> ApiResult<Json<JobRecord>> {
    Ok(Json(app.cancel_job(path_id(&id)?).await?))
}

/// Server-sent events: one `job` event with the job now, one per change,
/// the stream ends after the terminal state.
pub async fn job_events(
    State(app): AppState,
    Path(id): Path<String>,
) -> ApiResult<Sse<impl Stream<Item = Result<Event, Infallible>>>> {
    let stream = app.watch_job(path_id(&id)?).await?;
    let events = stream.map(|r| {
        Ok(match r {
            Ok(job) => Event::default()
                .event("job")
                .json_data(&job)
                .unwrap_or_else(|_| Event::default().event("error").data("cannot serialise the job")),
            Err(e) => Event::default().event("error").data(e.to_string()),
        })
    });
    Ok(Sse::new(events).keep_alive(KeepAlive::default()))
}

pub async fn export(State(app): AppState) -> ApiResult<Response> {
    let file = app.export().await?;
    Ok((
        [
            (header::CONTENT_TYPE, "application/json"),
            (
                header::CONTENT_DISPOSITION,
                "attachment; filename=\"library.swooplib.json\"",
            ),
        ],
        file,
    )
        .into_response())
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ImportQuery {
    #[serde(default)]
    replace: bool,
}

/// The body is the library file itself (as `export` gives it).
pub async fn import(
    State(app): AppState,
    Query(q): Query<ImportQuery>,
    body: axum::body::Bytes,
) -> ApiResult<Json<Value>> {
    let library_json = String::from_utf8(body.to_vec())
        .map_err(|e| AppError::invalid("library_json", format!("the library file is not UTF-8: {e}")))?;
    let (ids, primitives) = app
        .import(&ImportInput {
            library_json,
            replace: q.replace,
        })
        .await?;
    Ok(Json(
        json!({ "maneuvers": ids.len(), "primitives": primitives, "maneuver_ids": ids }),
    ))
}

pub async fn healthz() -> &'static str {
    "ok\n"
}

pub async fn readyz(State(app): AppState) -> Response {
    if *app.shutting_down.borrow() {
        return (
            StatusCode::SERVICE_UNAVAILABLE,
            Json(json!({ "status": "unavailable", "reason": "shutting down" })),
        )
            .into_response();
    }
    match app.stats().await {
        Ok(_) => (StatusCode::OK, Json(json!({ "status": "ready" }))).into_response(),
        Err(e) => (
            StatusCode::SERVICE_UNAVAILABLE,
            Json(json!({ "status": "unavailable", "reason": e.to_string() })),
        )
            .into_response(),
    }
}

pub async fn metrics(State(app): AppState) -> ApiResult<Response> {
    let gauges = app.gauges().await?;
    Ok((
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")],
        app.metrics.render(&gauges),
    )
        .into_response())
}

pub async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/json")], super::openapi::DOCUMENT).into_response()
}

pub async fn not_found(uri: axum::http::Uri) -> ApiError {
    ApiError(AppError::not_found("route", uri.path()))
}

pub async fn method_not_allowed(method: axum::http::Method, uri: axum::http::Uri) -> Response {
    let body = json!({ "error": {
        "code": "METHOD_NOT_ALLOWED",
        "message": format!("{} is not allowed on {}", method, uri.path()),
    }});
    (StatusCode::METHOD_NOT_ALLOWED, Json(body)).into_response()
}
