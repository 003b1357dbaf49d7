//! The OpenAPI 3.1 document of the REST API, generated from the handlers'
//! `#[utoipa::path]` annotations and the request and answer types, so it
//! cannot drift from them. Security and the errors every operation shares
//! are added from data: the one role table of [`crate::auth::policy`] and
//! `shared_errors`. Tests check that every route is in it.

use super::handlers::{self as h, TAG_LIBRARY, TAG_OPS, TAG_PLANNING, TAG_TRAINING};
use super::schema;
use crate::auth::{policy, Access, Role};
use std::sync::OnceLock;
use utoipa::openapi::header::HeaderBuilder;
use utoipa::openapi::path::{Operation, PathItem};
use utoipa::openapi::schema::{ObjectBuilder, Type};
use utoipa::openapi::security::{ApiKey, ApiKeyValue, Http, HttpAuthScheme, SecurityRequirement, SecurityScheme};
use utoipa::openapi::{ContentBuilder, Ref, RefOr, ResponseBuilder};
use utoipa::{Modify, OpenApi};

/// Header an API key may be sent in (the other way is `Authorization: Bearer`).
pub const API_KEY_HEADER: &str = "x-api-key";

#[derive(OpenApi)]
#[openapi(
    info(
        title = "swoop",
        description = "The REST API of the swoop service: the library of learned maneuvers and its confidence switch, \
            the baseline planner, and training jobs. The same operations are offered over gRPC (proto/swoop/v1). \
            Units are SI and carried in field names (m, s, rad, m/s); degrees only where a name says so. \
            3-vectors are JSON arrays [x, y, z]. Optional answer fields are present and null when unset. Request \
            bodies are JSON (`application/json`) and reject unknown fields; integer fields take whole-number floats \
            (`1.0`). Errors are `{\"error\": {\"code\", \"message\", \"field\"?}}`.\n\n\
            Authentication: an API key, as `Authorization: Bearer <key>` or `x-api-key: <key>`. Each key has a role; \
            each operation says the role it needs (`Role: reader`, `vehicle` or `operator`), and a role includes the \
            ones before it. Health, readiness, metrics and this document are open.",
        license(name = "Apache-2.0", identifier = "Apache-2.0"),
    ),
    paths(
        h::lookup,
        h::batch_lookup,
        h::stats,
        h::list_maneuvers,
        h::get_maneuver,
        h::list_primitives,
        h::get_primitive,
        h::report_outcome,
        h::plan,
        h::submit_job,
        h::list_jobs,
        h::get_job,
        h::cancel_job,
        h::job_events,
        h::export,
        h::import,
        h::openapi,
        h::healthz,
        h::readyz,
        h::metrics,
    ),
    components(schemas(
        schema::Error,
        schema::Vec3,
        schema::Vec3Input,
        crate::app::input::StateInput,
        schema::LibraryAction,
        schema::LibraryManeuver,
        schema::LibraryActionInput,
        schema::LibraryManeuverInput,
    )),
    tags(
        (name = TAG_LIBRARY, description = "The library of learned maneuvers and the confidence switch."),
        (name = TAG_PLANNING, description = "The baseline planner."),
        (name = TAG_TRAINING, description = "Training jobs."),
        (name = TAG_OPS, description = "Health, readiness, metrics and this document."),
    ),
    modifiers(&Contract)
)]
struct ApiDoc;

/// The document as JSON, generated once.
pub fn document() -> &'static str {
    static DOCUMENT: OnceLock<String> = OnceLock::new();
    DOCUMENT.get_or_init(|| {
        ApiDoc::openapi()
            .to_pretty_json()
            .expect("the OpenAPI document serialises")
    })
}

/// A documented error answer, shared by the operations that can give it.
struct SharedError {
    /// The component name under `#/components/responses`.
    name: &'static str,
    status: &'static str,
    description: &'static str,
    retry_after: bool,
}

const BAD_REQUEST: SharedError = SharedError {
    name: "InvalidArgument",
    status: "400",
    description: "INVALID_ARGUMENT: the input is malformed or out of range; `field` names the offending input.",
    retry_after: false,
};
const UNAUTHENTICATED: SharedError = SharedError {
    name: "Unauthenticated",
    status: "401",
    description: "UNAUTHENTICATED: no API key, or one the server does not know.",
    retry_after: false,
};
const PERMISSION_DENIED: SharedError = SharedError {
    name: "PermissionDenied",
    status: "403",
    description: "PERMISSION_DENIED: the key's role does not include the operation's.",
    retry_after: false,
};
const NOT_FOUND: SharedError = SharedError {
    name: "NotFound",
    status: "404",
    description: "NOT_FOUND: no record with that id.",
    retry_after: false,
};
const CONFLICT: SharedError = SharedError {
    name: "FailedPrecondition",
    status: "409",
    description: "FAILED_PRECONDITION: the service's state forbids it (replacing the library while a job runs; an outcome key already counted for another report).",
    retry_after: false,
};
const TOO_LARGE: SharedError = SharedError {
    name: "BodyTooLarge",
    status: "413",
    description: "RESOURCE_EXHAUSTED: the request body is larger than the server takes.",
    retry_after: false,
};
const UNSUPPORTED_MEDIA_TYPE: SharedError = SharedError {
    name: "UnsupportedMediaType",
    status: "415",
    description: "UNSUPPORTED_MEDIA_TYPE: the body is not `application/json`.",
    retry_after: false,
};
const TOO_MANY: SharedError = SharedError {
    name: "ResourceExhausted",
    status: "429",
    description: "RESOURCE_EXHAUSTED: a limit is reached (the job queue is full, or too many watch streams are open); \
                  try again later.",
    retry_after: true,
};
const INTERNAL: SharedError = SharedError {
    name: "Internal",
    status: "500",
    description: "INTERNAL: the server failed (the store did not answer); the detail is in its log.",
    retry_after: false,
};
const UNAVAILABLE: SharedError = SharedError {
    name: "Unavailable",
    status: "503",
    description: "UNAVAILABLE: the server is shedding load, shutting down, or busy with a long write to the library \
                  (an import); retry after `Retry-After` seconds when given.",
    retry_after: true,
};

const ALL_ERRORS: [&SharedError; 10] = [
    &BAD_REQUEST,
    &UNAUTHENTICATED,
    &PERMISSION_DENIED,
    &NOT_FOUND,
    &CONFLICT,
    &TOO_LARGE,
    &UNSUPPORTED_MEDIA_TYPE,
    &TOO_MANY,
    &INTERNAL,
    &UNAVAILABLE,
];

/// The shared errors an operation can answer, as the server (with its
/// authentication and limits) gives them: which follows from the method,
/// the path, its role and whether it takes input.
fn shared_errors(method: &str, path: &str, role: Option<Role>, takes_input: bool) -> Vec<&'static SharedError> {
    let mut out = Vec::new();
    if takes_input {
        out.push(&BAD_REQUEST);
    }
    if role.is_some() {
        out.extend([&UNAUTHENTICATED, &PERMISSION_DENIED]);
    }
    // By id, and the two operations naming another record in their input.
    if path.contains("{id}") || matches!((method, path), ("get", "/v1/primitives") | ("post", "/v1/outcomes")) {
        out.push(&NOT_FOUND);
    }
    if matches!(
        (method, path),
        ("post", "/v1/library/import") | ("post", "/v1/outcomes")
    ) {
        out.push(&CONFLICT);
    }
    if method == "post" {
        out.extend([&TOO_LARGE, &UNSUPPORTED_MEDIA_TYPE]);
    }
    if matches!((method, path), ("post", "/v1/jobs") | ("get", "/v1/jobs/{id}/events")) {
        out.push(&TOO_MANY);
    }
    // Everything but liveness and this document reads the store.
    if !matches!(path, "/healthz" | "/openapi.json") {
        out.push(&INTERNAL);
    }
    if role.is_some() {
        out.push(&UNAVAILABLE);
    }
    out
}

fn operations(item: &mut PathItem) -> impl Iterator<Item = (&'static str, &mut Operation)> {
    [
        ("get", item.get.as_mut()),
        ("put", item.put.as_mut()),
        ("post", item.post.as_mut()),
        ("delete", item.delete.as_mut()),
        ("patch", item.patch.as_mut()),
    ]
    .into_iter()
    .filter_map(|(m, op)| op.map(|op| (m, op)))
}

/// The role the document declares for a route: none for open routes and
/// for `/metrics`, whose key is a deployment choice.
fn required_role(access: Access) -> Option<Role> {
    match access {
        Access::Needs(role) => Some(role),
        Access::Open | Access::Metrics => None,
    }
}

/// Adds what the derives cannot: security schemes and each operation's
/// role (from [`policy::rest_access`]), the shared error answers, and the
/// "exactly one of" rule of a plan's world.
struct Contract;

impl Modify for Contract {
    fn modify(&self, doc: &mut utoipa::openapi::OpenApi) {
        let components = doc.components.get_or_insert_with(Default::default);
        components.add_security_scheme("bearer", SecurityScheme::Http(Http::new(HttpAuthScheme::Bearer)));
        components.add_security_scheme(
            "api_key",
            SecurityScheme::ApiKey(ApiKey::Header(ApiKeyValue::new(API_KEY_HEADER))),
        );
        for e in ALL_ERRORS {
            let mut response = ResponseBuilder::new().description(e.description).content(
                "application/json",
                ContentBuilder::new()
                    .schema(Some(Ref::from_schema_name("Error")))
                    .build(),
            );
            if e.retry_after {
                response = response.header(
                    "Retry-After",
                    HeaderBuilder::new()
                        .schema(ObjectBuilder::new().schema_type(Type::Integer).minimum(Some(0)))
                        .description(Some("Seconds to wait before trying again."))
                        .build(),
                );
            }
            components
                .responses
                .insert(e.name.to_string(), RefOr::T(response.build()));
        }
        if let Some(plan) = components.schemas.remove("PlanRequest") {
            let one = |name: &str, t: Type| {
                ObjectBuilder::new()
                    .property(name, ObjectBuilder::new().schema_type(t))
                    .required(name)
            };
            let plan = schema::exactly_one_of(plan, [one("course", Type::String), one("obstacles", Type::Object)]);
            components.schemas.insert("PlanRequest".into(), plan);
        }

        for (path, item) in doc.paths.paths.iter_mut() {
            for (method, op) in operations(item) {
                let access = policy::rest_access(method, path)
                    .unwrap_or_else(|| panic!("{method} {path} is documented but not in the role table"));
                let needed = required_role(access);
                let role = match access {
                    Access::Needs(role) => role.as_str(),
                    Access::Open => "none (open)",
                    Access::Metrics => "none (open unless the server sets `metrics_requires_key`, then reader)",
                };
                let description = op.description.take().map_or(String::new(), |d| d + "\n\n");
                op.description = Some(format!("{description}Role: {role}"));
                if needed.is_some() {
                    op.security = Some(vec![
                        SecurityRequirement::new("bearer", Vec::<String>::new()),
                        SecurityRequirement::new("api_key", Vec::<String>::new()),
                    ]);
                }
                let takes_input = op.request_body.is_some() || op.parameters.as_ref().is_some_and(|p| !p.is_empty());
                for e in shared_errors(method, path, needed, takes_input) {
                    op.responses
                        .responses
                        .entry(e.status.to_string())
                        .or_insert_with(|| RefOr::Ref(Ref::from_response_name(e.name)));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::document;
    use serde_json::Value;
    use std::collections::{BTreeMap, BTreeSet};

    const METHODS: [&str; 8] = ["get", "put", "post", "delete", "options", "head", "patch", "trace"];

    fn doc() -> Value {
        serde_json::from_str(document()).expect("the document is JSON")
    }

    fn paths(doc: &Value) -> &serde_json::Map<String, Value> {
        doc["paths"].as_object().expect("`paths` is an object")
    }

    /// Every (method, path, operation) of the document.
    fn operations(doc: &Value) -> Vec<(String, String, &Value)> {
        let mut out = Vec::new();
        for (path, item) in paths(doc) {
            let item = item
                .as_object()
                .unwrap_or_else(|| panic!("path item {path} is not an object"));
            for (key, op) in item {
                if METHODS.contains(&key.as_str()) {
                    out.push((key.clone(), path.clone(), op));
                }
            }
        }
        out
    }

    /// Every `$ref` string anywhere in `v`.
    fn refs<'a>(v: &'a Value, out: &mut Vec<&'a str>) {
        match v {
            Value::Object(map) => {
                for (k, v) in map {
                    match (k.as_str(), v) {
                        ("$ref", Value::String(r)) => out.push(r),
                        _ => refs(v, out),
                    }
                }
            }
            Value::Array(items) => items.iter().for_each(|v| refs(v, out)),
            _ => {}
        }
    }

    /// Resolve a local JSON pointer (`#/components/schemas/X`).
    fn resolve<'a>(doc: &'a Value, reference: &str) -> Option<&'a Value> {
        let pointer = reference.strip_prefix('#')?;
        let pointer = pointer.replace("~1", "/").replace("~0", "~");
        doc.pointer(&pointer)
    }

    #[test]
    fn document_is_json_and_openapi_3_1() {
        let doc = doc();
        let version = doc["openapi"].as_str().expect("`openapi` is a string");
        assert!(version.starts_with("3.1."), "openapi version {version} is not 3.1.x");
        assert!(doc["info"]["title"].is_string() && doc["info"]["version"].is_string());
        assert!(doc["paths"].is_object() && doc["components"]["schemas"].is_object());
    }

    #[test]
    fn every_route_is_documented_with_its_method() {
        let doc = doc();
        let paths = paths(&doc);
        for (method, path) in super::super::ROUTES {
            let item = paths
                .get(*path)
                .unwrap_or_else(|| panic!("route {path} is missing from the document"));
            assert!(
                item.get(*method).is_some_and(Value::is_object),
                "route {} {path} is missing its `{method}` operation",
                method.to_uppercase()
            );
        }
    }

    #[test]
    fn every_documented_operation_is_a_route() {
        let doc = doc();
        let routes: BTreeSet<(&str, &str)> = super::super::ROUTES.iter().copied().collect();
        for (method, path, _) in operations(&doc) {
            assert!(
                routes.contains(&(method.as_str(), path.as_str())),
                "the document has {} {path}, which is not in ROUTES",
                method.to_uppercase()
            );
        }
        let route_paths: BTreeSet<&str> = routes.iter().map(|(_, p)| *p).collect();
        for path in paths(&doc).keys() {
            assert!(route_paths.contains(path.as_str()), "stale path {path} in the document");
        }
    }

    #[test]
    fn every_ref_resolves() {
        let doc = doc();
        let mut all = Vec::new();
        refs(&doc, &mut all);
        assert!(!all.is_empty());
        for r in all {
            assert!(r.starts_with("#/components/"), "$ref {r} is not a local component");
            assert!(resolve(&doc, r).is_some(), "$ref {r} does not resolve");
        }
    }

    #[test]
    fn operation_ids_are_unique_and_present() {
        let doc = doc();
        let mut seen: BTreeMap<String, String> = BTreeMap::new();
        for (method, path, op) in operations(&doc) {
            let here = format!("{} {path}", method.to_uppercase());
            let id = op["operationId"]
                .as_str()
                .unwrap_or_else(|| panic!("{here} has no operationId"));
            assert!(op["summary"].is_string(), "{here} has no summary");
            assert!(op["responses"].is_object(), "{here} has no responses");
            if let Some(other) = seen.insert(id.to_string(), here.clone()) {
                panic!("operationId {id} is used by both {other} and {here}");
            }
        }
    }

    #[test]
    fn path_parameters_are_declared() {
        let doc = doc();
        for (method, path, op) in operations(&doc) {
            let templated: BTreeSet<&str> = path
                .split('/')
                .filter_map(|s| s.strip_prefix('{').and_then(|s| s.strip_suffix('}')))
                .collect();
            let declared: BTreeSet<&str> = op["parameters"]
                .as_array()
                .map(|ps| {
                    ps.iter()
                        .map(|p| match p["$ref"].as_str() {
                            Some(r) => resolve(&doc, r).expect("parameter $ref resolves"),
                            None => p,
                        })
                        .filter(|p| p["in"] == "path")
                        .filter_map(|p| p["name"].as_str())
                        .collect()
                })
                .unwrap_or_default();
            assert_eq!(templated, declared, "{} {path}: path parameters", method.to_uppercase());
        }
    }

    #[test]
    fn security_and_roles_follow_the_contract() {
        use super::{policy, required_role};
        let doc = doc();
        for (method, path, op) in operations(&doc) {
            let here = format!("{} {path}", method.to_uppercase());
            let role = required_role(policy::rest_access(&method, &path).expect("in the table"));
            let description = op["description"].as_str().unwrap_or("");
            let status = |s: &str| op["responses"].get(s).is_some();
            match role {
                Some(role) => {
                    assert!(description.ends_with(&format!("Role: {role}")), "{here}: {description}");
                    let security = op["security"]
                        .as_array()
                        .unwrap_or_else(|| panic!("{here}: no security"));
                    let schemes: BTreeSet<&str> = security
                        .iter()
                        .flat_map(|s| s.as_object().unwrap().keys().map(String::as_str))
                        .collect();
                    assert_eq!(schemes, BTreeSet::from(["api_key", "bearer"]), "{here}");
                    for s in ["401", "403", "503"] {
                        assert!(status(s), "{here}: no {s}");
                    }
                }
                None => {
                    assert!(op.get("security").is_none(), "{here} is open but has security");
                    assert!(!status("401") && !status("503") || path == "/readyz", "{here}");
                }
            }
            if method == "post" {
                for s in ["400", "413", "415"] {
                    assert!(status(s), "{here}: no {s}");
                }
            }
            if path.contains("{id}") {
                assert!(status("404") && status("400"), "{here}: no 404 / 400");
            }
        }
        for scheme in ["bearer", "api_key"] {
            assert!(doc["components"]["securitySchemes"][scheme].is_object(), "{scheme}");
        }
        let unavailable = &doc["components"]["responses"]["Unavailable"];
        assert!(unavailable["headers"]["Retry-After"].is_object(), "{unavailable}");
        let import = &doc["paths"]["/v1/library/import"]["post"]["responses"];
        assert!(import["409"].is_object());
        for (method, path) in [("post", "/v1/jobs"), ("get", "/v1/jobs/{id}/events")] {
            assert!(
                doc["paths"][path][method]["responses"]["429"].is_object(),
                "{method} {path}"
            );
        }
    }

    #[test]
    fn the_event_stream_is_documented() {
        let doc = doc();
        let ok = &doc["paths"]["/v1/jobs/{id}/events"]["get"]["responses"]["200"]["content"];
        let schema = &ok["text/event-stream"]["schema"];
        let event = resolve(&doc, schema["$ref"].as_str().expect("a $ref")).unwrap();
        assert_eq!(
            event["properties"]["event"]["enum"],
            serde_json::json!(["job", "error"])
        );
    }
}
