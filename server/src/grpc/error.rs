//! AppError → gRPC status, in one place. The offending field travels in the
//! message (`field: message`) and in the `swoop-field` metadata entry; a
//! refusal (shed, full, too large, …) names its reason in `swoop-reason`.

use crate::app::AppError;
use tonic::{Code, Status};

/// Metadata entry naming why a request was refused (`queue_full`, …): the
/// reason label of `swoop_requests_denied_total`, for clients and the guard.
pub const REASON_KEY: &str = "swoop-reason";

pub fn status(e: AppError) -> Status {
    let code = match &e {
        AppError::InvalidArgument { .. } => Code::InvalidArgument,
        AppError::NotFound { .. } => Code::NotFound,
        AppError::Unavailable(_) | AppError::Overloaded(_) => Code::Unavailable,
        AppError::Unauthenticated(_) => Code::Unauthenticated,
        AppError::PermissionDenied(_) => Code::PermissionDenied,
        AppError::TooLarge { .. } | AppError::Exhausted(..) => Code::ResourceExhausted,
        // gRPC bodies are protobuf by construction; kept for completeness.
        AppError::UnsupportedMediaType(_) => Code::InvalidArgument,
        AppError::Conflict(_) => Code::FailedPrecondition,
        AppError::Timeout(_) => Code::DeadlineExceeded,
        AppError::Internal(_) => Code::Internal,
    };
    let mut status = Status::new(code, e.to_string());
    if let Some(field) = e.field() {
        if let Ok(v) = field.parse() {
            status.metadata_mut().insert("swoop-field", v);
        }
    }
    if let Some(reason) = e.denied_reason() {
        status
            .metadata_mut()
            .insert(REASON_KEY, tonic::metadata::MetadataValue::from_static(reason.as_str()));
    }
    status
}
