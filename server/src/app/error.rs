//! The application's errors. Each transport maps them once: REST to a status
//! and `{"error": {"code", "message", "field"}}`, gRPC to a `Status`.

use crate::metrics::DeniedReason;
use crate::store::StoreError;

#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// Bad input; `field` is the path of the offending field (`state.shape_m[2].x`).
    #[error("{field}: {message}")]
    InvalidArgument { field: String, message: String },
    #[error("{what} {id} not found")]
    NotFound { what: &'static str, id: String },
    /// The request is valid but the server cannot do it now (e.g. shutting down).
    #[error("{0}")]
    Unavailable(String),
    /// No key, or a key the server does not know.
    #[error("{0}")]
    Unauthenticated(String),
    /// A known key whose role is not enough; the message names the role needed.
    #[error("{0}")]
    PermissionDenied(String),
    /// A body or message over its limit; `field` names what was too large.
    #[error("{field}: {message}")]
    TooLarge { field: String, message: String },
    /// A mutating REST request whose body is not `application/json`.
    #[error("{0}")]
    UnsupportedMediaType(String),
    /// The request conflicts with the server's state (a replace while jobs run).
    #[error("{0}")]
    Conflict(String),
    /// A bounded resource is full (the job queue, the watch streams: the
    /// reason says which); retry later.
    #[error("{1}")]
    Exhausted(DeniedReason, String),
    /// Shed at once because the server is at its concurrency limit.
    #[error("{0}")]
    Overloaded(String),
    /// The request did not finish within the server's per-request timeout.
    #[error("{0}")]
    Timeout(String),
    #[error("internal error: {0}")]
    Internal(String),
}

impl AppError {
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> AppError {
        AppError::InvalidArgument {
            field: field.into(),
            message: message.into(),
        }
    }

    pub fn not_found(what: &'static str, id: impl ToString) -> AppError {
        AppError::NotFound {
            what,
            id: id.to_string(),
        }
    }

    /// Stable machine-readable code, the same words as gRPC's codes.
    pub fn code(&self) -> &'static str {
        match self {
            AppError::InvalidArgument { .. } => "INVALID_ARGUMENT",
            AppError::NotFound { .. } => "NOT_FOUND",
            AppError::Unavailable(_) | AppError::Overloaded(_) => "UNAVAILABLE",
            AppError::Unauthenticated(_) => "UNAUTHENTICATED",
            AppError::PermissionDenied(_) => "PERMISSION_DENIED",
            AppError::TooLarge { .. } | AppError::Exhausted(..) => "RESOURCE_EXHAUSTED",
            AppError::UnsupportedMediaType(_) => "UNSUPPORTED_MEDIA_TYPE",
            AppError::Conflict(_) => "FAILED_PRECONDITION",
            AppError::Timeout(_) => "DEADLINE_EXCEEDED",
            AppError::Internal(_) => "INTERNAL",
        }
    }

    /// The refusal reason counted in `swoop_requests_denied_total`, for
    /// the errors that refuse a request before or instead of its work.
    pub fn denied_reason(&self) -> Option<DeniedReason> {
        Some(match self {
            AppError::Unauthenticated(_) => DeniedReason::Unauthenticated,
            AppError::PermissionDenied(_) => DeniedReason::Forbidden,
            AppError::Overloaded(_) => DeniedReason::Overloaded,
            AppError::TooLarge { .. } => DeniedReason::TooLarge,
            AppError::UnsupportedMediaType(_) => DeniedReason::UnsupportedMediaType,
            AppError::Timeout(_) => DeniedReason::Timeout,
            AppError::Conflict(_) => DeniedReason::Conflict,
            AppError::Exhausted(reason, _) => *reason,
            _ => return None,
        })
    }

    pub fn field(&self) -> Option<&str> {
        match self {
            AppError::InvalidArgument { field, .. } | AppError::TooLarge { field, .. } => Some(field),
            _ => None,
        }
    }
}

impl From<StoreError> for AppError {
    fn from(e: StoreError) -> Self {
        if let StoreError::Busy = e {
            // Not a failure: the caller may retry.
            return AppError::Unavailable(e.to_string());
        }
        // Logged here, once, with the detail; callers get a plain message.
        tracing::error!(error = %e, "store failure");
        AppError::Internal(e.to_string())
    }
}

pub type AppResult<T> = Result<T, AppError>;
