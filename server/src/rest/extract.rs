//! Request extractors whose rejections are our JSON errors naming the field,
//! instead of axum's plain-text ones.

use super::error::ApiError;
use crate::app::AppError;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use serde::de::DeserializeOwned;

/// A JSON body; a malformed one is a 400 naming the path of the bad field.
pub struct Body<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for Body<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, ApiError> {
        let RawBody(bytes) = RawBody::from_request(req, state).await?;
        let text = if bytes.is_empty() { &b"{}"[..] } else { &bytes[..] };
        let de = &mut serde_json::Deserializer::from_slice(text);
        serde_path_to_error::deserialize(de).map(Body).map_err(|e| {
            let path = known_path(e.path());
            let inner = e.into_inner();
            // serde names a missing field in its message, not in the path.
            let message = inner.to_string();
            let field = match message
                .strip_prefix("missing field `")
                .and_then(|m| m.split('`').next())
            {
                Some(missing) if path == "." => missing.to_string(),
                Some(missing) => format!("{path}.{missing}"),
                None if path == "." => "body".to_string(),
                None => path,
            };
            ApiError(AppError::invalid(field, message))
        })
    }
}

/// The body's bytes, read whole; over the route's limit (a body without
/// `Content-Length`, counted as it arrives) a JSON 413 like the guard's.
pub struct RawBody(pub axum::body::Bytes);

impl<S: Send + Sync> FromRequest<S> for RawBody {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, ApiError> {
        let bytes = axum::body::Bytes::from_request(req, state).await.map_err(|e| {
            if e.status() == axum::http::StatusCode::PAYLOAD_TOO_LARGE {
                AppError::TooLarge {
                    field: "body".into(),
                    message: "the body is over this route's limit".into(),
                }
            } else {
                AppError::invalid("body", format!("cannot read the request body: {e}"))
            }
        })?;
        Ok(RawBody(bytes))
    }
}

/// The path up to the first segment serde could not name (`?`, as when the
/// body ends early: `{"state": {` fails at `state.?`), so the field is the
/// innermost one known; "." when none is.
fn known_path(path: &serde_path_to_error::Path) -> String {
    use serde_path_to_error::Segment;
    let mut out = String::new();
    for segment in path.iter() {
        match segment {
            Segment::Unknown => break,
            Segment::Seq { index } => out.push_str(&format!("[{index}]")),
            Segment::Map { key } | Segment::Enum { variant: key } => {
                if !out.is_empty() {
                    out.push('.');
                }
                out.push_str(key);
            }
        }
    }
    if out.is_empty() {
        ".".into()
    } else {
        out
    }
}

/// Query parameters, rejected the same way.
pub struct Query<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for Query<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _state: &S) -> Result<Self, ApiError> {
        let query = parts.uri.query().unwrap_or("");
        serde_urlencoded_like(query).map(Query)
    }
}

fn serde_urlencoded_like<T: DeserializeOwned>(query: &str) -> Result<T, ApiError> {
    let de = serde_urlencoded::Deserializer::new(form_urlencoded::parse(query.as_bytes()));
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let message = e.into_inner().to_string();
        let field = if path == "." {
            message.split('`').nth(1).unwrap_or("query").to_string()
        } else {
            path
        };
        ApiError(AppError::invalid(field, format!("query parameter: {message}")))
    })
}
