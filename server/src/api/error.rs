//! The one error type of the HTTP API: `{ "error": { "code", "message", "details"? } }`
//! with a precise status. Every domain error (sessions, guides, teaching, storage, access) is
//! mapped to HTTP here, once.

use crate::auth::AuthError;
use crate::guides::GuidesError;
use crate::session::SessionError;
use crate::storage::StorageError;
use crate::teaching::TeachError;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use serde_json::{Value, json};
use vguide_shared::GuideError;

/// An API error: status, machine-readable code, human message, optional details
/// (`details.field` names the offending field).
#[derive(Debug, Clone)]
pub struct ApiError {
    pub status: StatusCode,
    pub code: &'static str,
    pub message: String,
    pub details: Option<Value>,
}

impl ApiError {
    pub fn new(status: StatusCode, code: &'static str, message: impl Into<String>) -> Self {
        Self {
            status,
            code,
            message: message.into(),
            details: None,
        }
    }

    /// 422 naming `field`.
    pub fn field(field: impl Into<String>, message: impl Into<String>) -> Self {
        let field = field.into();
        Self {
            status: StatusCode::UNPROCESSABLE_ENTITY,
            code: "invalid_field",
            message: message.into(),
            details: Some(json!({ "field": field })),
        }
    }

    pub fn not_found(what: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, "not_found", what)
    }

    pub fn conflict(code: &'static str, message: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, code, message)
    }

    pub fn bad_request(code: &'static str, message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, code, message)
    }

    pub fn internal(message: impl Into<String>) -> Self {
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", message)
    }

    pub fn with_details(mut self, details: Value) -> Self {
        self.details = Some(details);
        self
    }
}

/// The body of every error response.
#[derive(Serialize, utoipa::ToSchema)]
pub struct ErrorBody {
    pub error: ErrorObject,
}

/// `{ code, message, details? }`.
#[derive(Serialize, utoipa::ToSchema)]
pub struct ErrorObject {
    pub code: String,
    pub message: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub details: Option<Value>,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if self.status.is_server_error() {
            tracing::error!(code = self.code, message = %self.message, "request failed");
        }
        let body = ErrorBody {
            error: ErrorObject {
                code: self.code.to_string(),
                message: self.message,
                details: self.details,
            },
        };
        (self.status, axum::Json(body)).into_response()
    }
}

impl From<GuideError> for ApiError {
    fn from(e: GuideError) -> Self {
        let field = e.field();
        let code = match e {
            GuideError::IndexOutOfRange { .. } => {
                return ApiError::new(StatusCode::NOT_FOUND, "key_point_not_found", e.to_string())
                    .with_details(json!({ "field": field }));
            }
            GuideError::TooManyKeyPoints { .. } => "too_many_key_points",
            _ => "invalid_field",
        };
        ApiError {
            status: StatusCode::UNPROCESSABLE_ENTITY,
            code,
            message: e.to_string(),
            details: Some(json!({ "field": field })),
        }
    }
}

impl From<StorageError> for ApiError {
    fn from(e: StorageError) -> Self {
        match e {
            StorageError::NotFound { id } => ApiError::not_found(format!("guide {id} not found")),
            StorageError::Conflict { latest, .. } => {
                ApiError::conflict("version_conflict", e.to_string())
                    .with_details(json!({ "latest_version": latest }))
            }
            StorageError::Unavailable { .. } => ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "store_unavailable",
                e.to_string(),
            ),
            other => ApiError::internal(other.to_string()),
        }
    }
}

impl From<AuthError> for ApiError {
    fn from(e: AuthError) -> Self {
        if e.is_missing() {
            ApiError::new(StatusCode::UNAUTHORIZED, "unauthorized", e.to_string())
        } else {
            ApiError::new(StatusCode::FORBIDDEN, "forbidden", e.to_string())
        }
    }
}

impl From<SessionError> for ApiError {
    fn from(e: SessionError) -> Self {
        let message = e.to_string();
        match e {
            SessionError::NotFound { .. } => ApiError::not_found(message),
            SessionError::QueueFull => ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "command_queue_full",
                message,
            ),
            SessionError::NotManual => ApiError::conflict("not_manual", message),
            SessionError::AlreadyRunning { .. } => ApiError::conflict("session_exists", message),
            SessionError::InvalidInput { field, reason } => ApiError::field(field, reason),
            SessionError::TooManySessions { .. } => {
                ApiError::new(StatusCode::TOO_MANY_REQUESTS, "too_many_sessions", message)
            }
            SessionError::RuntimeFull => {
                ApiError::new(StatusCode::SERVICE_UNAVAILABLE, "runtime_full", message)
            }
            SessionError::StepFailed(_) => ApiError::internal(message),
            SessionError::ExternalPlant { .. } => ApiError::conflict("external_plant", message),
            SessionError::BridgeUnavailable(_) => ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "bridge_unavailable",
                message,
            ),
        }
    }
}

impl From<crate::recorder::RecorderError> for ApiError {
    fn from(e: crate::recorder::RecorderError) -> Self {
        use crate::recorder::RecorderError as R;
        let message = e.to_string();
        match e {
            R::AlreadyRecording { recording, .. } => {
                ApiError::conflict("already_recording", message)
                    .with_details(json!({ "recording": recording }))
            }
            R::NotRecording { .. } => ApiError::conflict("not_recording", message),
            R::NotFound { .. } => ApiError::not_found(message),
            R::InProgress { .. } => ApiError::conflict("recording_in_progress", message),
            R::Invalid { field, reason } => ApiError::field(field, reason),
            R::BudgetExhausted { used_mb, budget_mb } => ApiError::new(
                StatusCode::INSUFFICIENT_STORAGE,
                "recordings_budget_exhausted",
                message,
            )
            .with_details(json!({ "used_mb": used_mb, "budget_mb": budget_mb })),
            R::Io { .. } => ApiError::internal(message),
        }
    }
}

impl From<GuidesError> for ApiError {
    fn from(e: GuidesError) -> Self {
        let message = e.to_string();
        match e {
            GuidesError::NotFound { .. } | GuidesError::VersionNotFound { .. } => {
                ApiError::not_found(message)
            }
            GuidesError::Conflict { latest, .. } => ApiError::conflict("version_conflict", message)
                .with_details(json!({ "latest_version": latest })),
            GuidesError::Invalid(g) => g.into(),
            GuidesError::InvalidInput { field, reason } => ApiError::field(field, reason),
            GuidesError::InUse { sessions, .. } => ApiError::conflict("guide_in_use", message)
                .with_details(json!({ "sessions": sessions })),
            GuidesError::Storage(s) => s.into(),
            GuidesError::Compute(_) => ApiError::internal(message),
        }
    }
}

impl From<crate::library::LibraryError> for ApiError {
    fn from(e: crate::library::LibraryError) -> Self {
        use crate::library::LibraryError as L;
        let message = e.to_string();
        match e {
            L::NotFound { .. } => ApiError::not_found(message),
            L::InvalidInput { field, reason } => ApiError::field(field, reason),
            L::Storage(s) => s.into(),
        }
    }
}

impl From<TeachError> for ApiError {
    fn from(e: TeachError) -> Self {
        let message = e.to_string();
        match e {
            TeachError::WrongMode => ApiError::conflict("wrong_mode", message),
            TeachError::RecordingInProgress { .. } | TeachError::GuideChangeDuringRecording => {
                ApiError::conflict("recording_in_progress", message)
            }
            TeachError::NoGuide | TeachError::NoVirtualMechanism => {
                ApiError::conflict("no_guide", message)
            }
            TeachError::TooClose { .. } => ApiError::conflict("too_close", message),
            TeachError::NotSampling => ApiError::conflict("not_sampling", message),
            TeachError::NoRecording | TeachError::EmptyRecording => {
                ApiError::conflict("no_recording", message)
            }
            TeachError::TooFewKeyPoints { .. } => ApiError::conflict("too_few_key_points", message),
            TeachError::InvalidInput { field, reason } => ApiError::field(field, reason),
            TeachError::Access(a) => a.into(),
            TeachError::Guides(g) => g.into(),
            TeachError::Library(l) => l.into(),
            TeachError::Session(s) => s.into(),
            TeachError::Storage(s) => s.into(),
        }
    }
}
