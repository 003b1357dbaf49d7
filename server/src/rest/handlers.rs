//! The REST handlers: each turns its request into the application's input,
//! calls the same function gRPC calls, and answers with the record as JSON.

use super::error::{ApiError, ApiResult};
use super::extract::{Body, Query};
use super::schema::{self, JobEvent, LibraryFile, LibraryFileInput};
use crate::app::input::{
    BatchLookupInput, ListJobsInput, ListManeuversInput, ListPrimitivesInput, LookupInput, PlanInput, RangeInput,
    ReportOutcomeInput, SubmitJobInput,
};
use crate::app::{App, AppError, LookupAnswer, PlanAnswer};
use crate::model::{JobRecord, LibraryStats, ManeuverRecord, OutcomeReceipt, PrimitiveRecord};
use axum::extract::{Path, State};
use axum::http::{header, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::Json;
use futures::{Stream, StreamExt};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::convert::Infallible;
use std::sync::Arc;
use utoipa::{IntoParams, ToSchema};

type AppState = State<Arc<App>>;

/// Tags grouping the operations in the document.
pub const TAG_LIBRARY: &str = "library";
pub const TAG_PLANNING: &str = "planning";
pub const TAG_TRAINING: &str = "training";
pub const TAG_OPS: &str = "operations";

/// The `{id}` path parameter of the by-id operations.
#[derive(Deserialize, IntoParams)]
#[into_params(parameter_in = Path)]
#[allow(dead_code)] // read as text by `path_id`, so a bad id is our 400
pub struct IdPath {
    /// The record's id, a positive integer; text that is not one is a 400 naming `id`.
    #[param(minimum = 1, maximum = 9_223_372_036_854_775_807_i64)]
    id: i64,
}

/// Path ids are parsed here so a bad one is our 400, not axum's text.
fn path_id(raw: &str) -> Result<i64, ApiError> {
    raw.parse::<i64>()
        .map_err(|_| ApiError(AppError::invalid("id", format!("`{raw}` is not an integer id"))))
}

/// Ask the confidence switch about one state
///
/// The switch's decision (eq 14): the chosen stored maneuver and primitive
/// when some stored state is ε-close with a positive-Q action, otherwise
/// the nearest stored maneuver, not confident.
#[utoipa::path(post, path = "/v1/lookup", operation_id = "lookup", tag = TAG_LIBRARY,
    request_body = LookupInput,
    responses((status = 200, description = "The decision.", body = LookupAnswer)))]
pub async fn lookup(State(app): AppState, Body(input): Body<LookupInput>) -> ApiResult<Json<LookupAnswer>> {
    Ok(Json(app.lookup(&input).await?))
}

/// The answers of a batch lookup, in the order of the states.
#[derive(Serialize, ToSchema)]
#[schema(as = BatchLookupResponse)]
pub struct BatchLookupAnswer {
    pub results: Vec<LookupAnswer>,
}

/// Ask the confidence switch about many states
///
/// One decision per state, in order, all with the same closure (no alternatives).
#[utoipa::path(post, path = "/v1/lookup/batch", operation_id = "batchLookup", tag = TAG_LIBRARY,
    request_body = BatchLookupInput,
    responses((status = 200, description = "The decisions, in the order of the states.", body = BatchLookupAnswer)))]
pub async fn batch_lookup(
    State(app): AppState,
    Body(input): Body<BatchLookupInput>,
) -> ApiResult<Json<BatchLookupAnswer>> {
    let results = app.batch_lookup(&input).await?;
    Ok(Json(BatchLookupAnswer { results }))
}

/// Library statistics
#[utoipa::path(get, path = "/v1/stats", operation_id = "getStats", tag = TAG_LIBRARY,
    responses((status = 200, description = "What the library holds.", body = LibraryStats)))]
pub async fn stats(State(app): AppState) -> ApiResult<Json<LibraryStats>> {
    Ok(Json(app.stats().await?))
}

/// Query of `GET /v1/maneuvers`: a page, filtered by inclusive ranges.
#[derive(Deserialize, Default, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct ManeuverQuery {
    /// Most items in the page, at most 1000; 0 (or absent) means 100.
    #[serde(default)]
    #[param(schema_with = schema::page_size)]
    page_size: u32,
    /// The `next_page_token` of the previous page; empty for the first.
    #[serde(default)]
    #[param(schema_with = schema::page_token)]
    page_token: String,
    /// Lowest entry speed (m/s); a min above its max is a 400.
    min_entry_speed_mps: Option<f64>,
    max_entry_speed_mps: Option<f64>,
    min_turn_angle_deg: Option<f64>,
    max_turn_angle_deg: Option<f64>,
    min_altitude_change_m: Option<f64>,
    max_altitude_change_m: Option<f64>,
    /// Only the maneuvers this training job learned.
    #[param(minimum = 1, maximum = 9_223_372_036_854_775_807_i64)]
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

/// A page of maneuvers, by id; `next_page_token` is empty on the last page.
#[derive(Serialize, ToSchema)]
#[schema(as = ListManeuversResponse)]
pub struct ManeuverPage {
    pub maneuvers: Vec<ManeuverRecord>,
    pub next_page_token: String,
}

/// List stored maneuvers
///
/// By id, without their primitives (fetch one maneuver for those).
#[utoipa::path(get, path = "/v1/maneuvers", operation_id = "listManeuvers", tag = TAG_LIBRARY,
    params(ManeuverQuery),
    responses((status = 200, description = "One page.", body = ManeuverPage)))]
pub async fn list_maneuvers(State(app): AppState, Query(q): Query<ManeuverQuery>) -> ApiResult<Json<ManeuverPage>> {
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
    Ok(Json(ManeuverPage {
        maneuvers: page.items,
        next_page_token: page.next_page_token,
    }))
}

/// Get one maneuver with its primitives
#[utoipa::path(get, path = "/v1/maneuvers/{id}", operation_id = "getManeuver", tag = TAG_LIBRARY,
    params(IdPath),
    responses((status = 200, description = "The maneuver, with its primitives.", body = ManeuverRecord)))]
pub async fn get_maneuver(State(app): AppState, Path(id): Path<String>) -> ApiResult<Json<ManeuverRecord>> {
    Ok(Json(app.get_maneuver(path_id(&id)?).await?))
}

/// Query of `GET /v1/primitives`.
#[derive(Deserialize, Default, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct PrimitiveQuery {
    /// Only this maneuver's primitives; an unknown maneuver is a 404.
    #[param(minimum = 1, maximum = 9_223_372_036_854_775_807_i64)]
    maneuver_id: Option<i64>,
    /// Most items in the page, at most 1000; 0 (or absent) means 100.
    #[serde(default)]
    #[param(schema_with = schema::page_size)]
    page_size: u32,
    /// The `next_page_token` of the previous page; empty for the first.
    #[serde(default)]
    #[param(schema_with = schema::page_token)]
    page_token: String,
    /// Lowest Q; a min above its max is a 400.
    min_q: Option<f64>,
    max_q: Option<f64>,
}

/// A page of primitives, by id.
#[derive(Serialize, ToSchema)]
#[schema(as = ListPrimitivesResponse)]
pub struct PrimitivePage {
    pub primitives: Vec<PrimitiveRecord>,
    pub next_page_token: String,
}

/// List stored primitives
#[utoipa::path(get, path = "/v1/primitives", operation_id = "listPrimitives", tag = TAG_LIBRARY,
    params(PrimitiveQuery),
    responses((status = 200, description = "One page.", body = PrimitivePage)))]
pub async fn list_primitives(State(app): AppState, Query(q): Query<PrimitiveQuery>) -> ApiResult<Json<PrimitivePage>> {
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
    Ok(Json(PrimitivePage {
        primitives: page.items,
        next_page_token: page.next_page_token,
    }))
}

/// Get one primitive
#[utoipa::path(get, path = "/v1/primitives/{id}", operation_id = "getPrimitive", tag = TAG_LIBRARY,
    params(IdPath),
    responses((status = 200, description = "The primitive.", body = PrimitiveRecord)))]
pub async fn get_primitive(State(app): AppState, Path(id): Path<String>) -> ApiResult<Json<PrimitiveRecord>> {
    Ok(Json(app.get_primitive(path_id(&id)?).await?))
}

/// Report a reward observed flying a primitive
///
/// Folds the reward into the primitive's Q (eq 7) and answers the updated
/// primitive. With a `measure`, the reward must be eq 10 of it; with a `key`,
/// a retried report is answered but not counted again (`counted: false`),
/// and a different report under a counted key is a 409.
#[utoipa::path(post, path = "/v1/outcomes", operation_id = "reportOutcome", tag = TAG_LIBRARY,
    request_body = ReportOutcomeInput,
    responses((status = 200, description = "The primitive with its new Q and visit count, and whether this report counted.", body = OutcomeReceipt)))]
pub async fn report_outcome(
    State(app): AppState,
    Body(input): Body<ReportOutcomeInput>,
) -> ApiResult<Json<OutcomeReceipt>> {
    Ok(Json(app.report_outcome(&input).await?))
}

/// Plan a trajectory and decide each turn
///
/// The baseline pipeline (A*, shortening, minimum snap, repair) for a
/// built-in course or an inline world, sampled, with each turn's maneuver
/// state and the switch's decision for it. A well-formed request can still
/// be infeasible (a start inside an obstacle, no collision-free path, too
/// many samples): that is a 400 naming the field to change.
#[utoipa::path(post, path = "/v1/plans", operation_id = "plan", tag = TAG_PLANNING,
    request_body = PlanInput,
    responses((status = 200, description = "The plan.", body = PlanAnswer)))]
pub async fn plan(State(app): AppState, Body(input): Body<PlanInput>) -> ApiResult<Json<PlanAnswer>> {
    Ok(Json(app.plan(input).await?))
}

/// Submit a training job
///
/// Queues it; a worker takes it in submission order. The answer is the job
/// as stored, with its `Location`.
#[utoipa::path(post, path = "/v1/jobs", operation_id = "submitJob", tag = TAG_TRAINING,
    request_body = SubmitJobInput,
    responses((status = 201, description = "The queued job.", body = JobRecord,
        headers(("Location" = String, description = "The job's URL, `/v1/jobs/{id}`.")))))]
pub async fn submit_job(State(app): AppState, Body(input): Body<SubmitJobInput>) -> ApiResult<Response> {
    let job = app.submit_job(&input).await?;
    let location = format!("/v1/jobs/{}", job.id);
    Ok((StatusCode::CREATED, [(header::LOCATION, location)], Json(job)).into_response())
}

/// Query of `GET /v1/jobs`: newest first.
#[derive(Deserialize, Default, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct JobQuery {
    /// Most items in the page, at most 1000; 0 (or absent) means 100.
    #[serde(default)]
    #[param(schema_with = schema::page_size)]
    page_size: u32,
    /// The `next_page_token` of the previous page; empty for the first.
    #[serde(default)]
    #[param(schema_with = schema::page_token)]
    page_token: String,
    /// Only jobs in this state; empty for all.
    #[serde(default)]
    #[param(schema_with = schema::job_state_filter)]
    state: String,
}

/// A page of jobs, newest first.
#[derive(Serialize, ToSchema)]
#[schema(as = ListJobsResponse)]
pub struct JobPage {
    pub jobs: Vec<JobRecord>,
    pub next_page_token: String,
}

/// List training jobs
#[utoipa::path(get, path = "/v1/jobs", operation_id = "listJobs", tag = TAG_TRAINING,
    params(JobQuery),
    responses((status = 200, description = "One page, newest first.", body = JobPage)))]
pub async fn list_jobs(State(app): AppState, Query(q): Query<JobQuery>) -> ApiResult<Json<JobPage>> {
    let input = ListJobsInput {
        page_size: q.page_size,
        page_token: q.page_token,
        state: q.state,
    };
    let page = app.list_jobs(&input).await?;
    Ok(Json(JobPage {
        jobs: page.items,
        next_page_token: page.next_page_token,
    }))
}

/// Get one training job
#[utoipa::path(get, path = "/v1/jobs/{id}", operation_id = "getJob", tag = TAG_TRAINING,
    params(IdPath),
    responses((status = 200, description = "The job.", body = JobRecord)))]
pub async fn get_job(State(app): AppState, Path(id): Path<String>) -> ApiResult<Json<JobRecord>> {
    Ok(Json(app.get_job(path_id(&id)?).await?))
}

/// Cancel a training job
///
/// Asks for the job to stop: a queued job is canceled at once, a running
/// one when its worker next checks; a finished job is left as it is. The
/// job stays readable. Answers the job as it is now.
#[utoipa::path(delete, path = "/v1/jobs/{id}", operation_id = "cancelJob", tag = TAG_TRAINING,
    params(IdPath),
    responses((status = 200, description = "The job, with `cancel_requested` set.", body = JobRecord)))]
pub async fn cancel_job(State(app): AppState, Path(id): Path<String>) -> ApiResult<Json<JobRecord>> {
    Ok(Json(app.cancel_job(path_id(&id)?).await?))
}

/// Watch a training job (server-sent events)
///
/// A `text/event-stream`: one `job` event with the job now, then one each
/// time it changes; the stream ends after the event carrying a terminal
/// state (succeeded, failed, canceled). Each `job` event's `data` is the
/// Job as one line of JSON. If the job cannot be read any more, or the
/// server begins shutting down, an `error` event with plain-text `data`
/// ends the stream. Comment lines are sent as keep-alives. A bad or
/// unknown id is answered before the stream starts, as a JSON error.
#[utoipa::path(get, path = "/v1/jobs/{id}/events", operation_id = "watchJob", tag = TAG_TRAINING,
    params(IdPath),
    responses((status = 200, description = "The event stream; each event is a `JobEvent`.",
        content_type = "text/event-stream", body = JobEvent)))]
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

/// Export the whole library file
///
/// Streamed (chunked) as it is read from one snapshot of the store, byte for
/// byte the file `Library::to_json` gives; a failure midway breaks the
/// response off, so a cut file is never taken for a whole one.
#[utoipa::path(get, path = "/v1/library/export", operation_id = "exportLibrary", tag = TAG_LIBRARY,
    responses((status = 200, description = "The library file of everything stored.", body = LibraryFile,
        headers(("Content-Disposition" = String, description = "`attachment; filename=\"library.swooplib.json\"`.")))))]
pub async fn export(State(app): AppState) -> ApiResult<Response> {
    let mut chunks = app.export_stream();
    // A failure before the first byte is still a JSON error with its status.
    let first = match chunks.recv().await {
        Some(first) => first?,
        None => return Err(AppError::Internal("the export ended before its first byte".into()).into()),
    };
    let rest = tokio_stream::wrappers::ReceiverStream::new(chunks);
    let body = futures::stream::iter([Ok(first)])
        .chain(rest)
        .map(|chunk| chunk.map(|c| c.bytes).map_err(std::io::Error::other));
    Ok((
        [
            (header::CONTENT_TYPE, "application/json"),
            (
                header::CONTENT_DISPOSITION,
                "attachment; filename=\"library.swooplib.json\"",
            ),
        ],
        axum::body::Body::from_stream(body),
    )
        .into_response())
}

/// Query of `POST /v1/library/import`.
#[derive(Deserialize, Default, IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct ImportQuery {
    /// Replace everything stored (true) instead of adding to it (false).
    #[serde(default)]
    replace: bool,
}

/// What an import stored.
#[derive(Serialize, ToSchema)]
#[schema(as = ImportLibraryResponse)]
pub struct ImportAnswer {
    /// Maneuvers stored (the file's, less its duplicates).
    pub maneuvers: u64,
    /// Primitives they carry.
    pub primitives: u64,
    /// Maneuvers not stored because the library already held them (the
    /// same label and, exactly, the same state); never with `replace`.
    pub duplicates: u64,
    /// Per maneuver of the file, in file order: its id; a duplicate's is the
    /// id of the stored maneuver it duplicates.
    pub maneuver_ids: Vec<i64>,
}

/// Import a library file
///
/// The body is the library file itself (as export gives it), read as it
/// streams in, parsed and checked maneuver by maneuver, never held whole
/// (so files of any size up to `--max-import-bytes` land). It lands whole or
/// not at all: nothing is committed before the whole body parsed and passed.
#[utoipa::path(post, path = "/v1/library/import", operation_id = "importLibrary", tag = TAG_LIBRARY,
    params(ImportQuery),
    request_body = LibraryFileInput,
    responses((status = 200, description = "What was stored.", body = ImportAnswer)))]
pub async fn import(
    State(app): AppState,
    Query(q): Query<ImportQuery>,
    body: axum::body::Body,
) -> ApiResult<Json<ImportAnswer>> {
    let chunks = body.into_data_stream().map(|r| r.map_err(body_error));
    let s = app.import_stream(chunks, q.replace).await?;
    Ok(Json(ImportAnswer {
        maneuvers: s.maneuvers,
        primitives: s.primitives,
        duplicates: s.duplicates,
        maneuver_ids: s.maneuver_ids,
    }))
}

/// A body that could not be read: over the route's limit (counted by the
/// guard as it arrives) is a 413, anything else a 400 saying why.
fn body_error(e: axum::Error) -> AppError {
    let inner = e.into_inner();
    let mut source: Option<&(dyn std::error::Error + 'static)> = Some(inner.as_ref());
    while let Some(s) = source {
        if s.is::<http_body_util::LengthLimitError>() {
            return AppError::TooLarge {
                field: "body".into(),
                message: "the body is over this route's limit".into(),
            };
        }
        source = s.source();
    }
    AppError::invalid("body", format!("cannot read the request body: {inner}"))
}

/// Liveness
///
/// The process answers: `ok` and a newline.
#[utoipa::path(get, path = "/healthz", operation_id = "healthz", tag = TAG_OPS,
    responses((status = 200, description = "Alive.", body = String, content_type = "text/plain")))]
pub async fn healthz() -> &'static str {
    "ok\n"
}

/// Readiness: ready, or why not.
#[derive(Serialize, ToSchema)]
pub struct Readiness {
    #[schema(schema_with = schema::readiness_status)]
    pub status: &'static str,
    /// Why it is unavailable; absent when ready.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// Readiness
///
/// Ready when the store answers and the server is not shutting down.
#[utoipa::path(get, path = "/readyz", operation_id = "readyz", tag = TAG_OPS,
    responses(
        (status = 200, description = "Ready.", body = Readiness),
        (status = 503, description = "Not ready (shutting down, or the store does not answer).", body = Readiness)))]
pub async fn readyz(State(app): AppState) -> Response {
    let unavailable = |reason: String| {
        let body = Readiness {
            status: "unavailable",
            reason: Some(reason),
        };
        (StatusCode::SERVICE_UNAVAILABLE, Json(body)).into_response()
    };
    if *app.shutting_down.borrow() {
        return unavailable("shutting down".into());
    }
    match app.stats().await {
        Ok(_) => Json(Readiness {
            status: "ready",
            reason: None,
        })
        .into_response(),
        Err(e) => unavailable(e.to_string()),
    }
}

/// Prometheus metrics
///
/// The text exposition format, version 0.0.4.
#[utoipa::path(get, path = "/metrics", operation_id = "metrics", tag = TAG_OPS,
    responses((status = 200, description = "The metrics.", body = String,
        content_type = "text/plain; version=0.0.4; charset=utf-8")))]
pub async fn metrics(State(app): AppState) -> ApiResult<Response> {
    let gauges = app.gauges().await?;
    Ok((
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")],
        app.metrics.render(&gauges),
    )
        .into_response())
}

/// This OpenAPI document
///
/// Generated from the server's own types and handlers.
#[utoipa::path(get, path = "/openapi.json", operation_id = "getOpenApi", tag = TAG_OPS,
    responses((status = 200, description = "The OpenAPI 3.1 document.", body = Object)))]
pub async fn openapi() -> Response {
    ([(header::CONTENT_TYPE, "application/json")], super::openapi::document()).into_response()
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
