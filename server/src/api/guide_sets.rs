//! `PUT /api/v1/sessions/{id}/guides`: several guides at once (docs/blending.md).

use super::AppState;
use super::error::{ApiError, ErrorBody};
use super::extract::{ApiJson, Operator};
use crate::session::{GuideSetState, SetMember};
use axum::Json;
use axum::Router;
use axum::extract::State;
use axum::routing::put;
use vguide_shared::protocol::{BlendMode, MAX_GUIDES, SessionState, SetGuidesRequest};

pub fn routes() -> Router<AppState> {
    Router::new().route("/sessions/{id}/guides", put(set_guides))
}

/// Checks a request before anything is loaded; returns the offending field.
fn validate(req: &SetGuidesRequest) -> Result<(), ApiError> {
    let n = req.guides.len();
    if n == 0 || n > MAX_GUIDES {
        return Err(ApiError::field(
            "guides",
            format!("give 1 to {MAX_GUIDES} guides, got {n}"),
        ));
    }
    if req.blend == BlendMode::Single && n != 1 {
        return Err(ApiError::field(
            "blend",
            format!("`single` follows one guide, got {n}: use `probabilistic` or `nearest`"),
        ));
    }
    for (i, g) in req.guides.iter().enumerate() {
        if req.guides[..i].iter().any(|o| o.id == g.id) {
            return Err(ApiError::field(
                format!("guides[{i}].id"),
                format!("guide {} is already in the set", g.id),
            ));
        }
    }
    req.params()
        .validate()
        .map_err(|(field, why)| ApiError::field(field, why))
}

/// Follow several guides at once, each with its own virtual mechanism, their wrenches blended
/// by `blend` (`single`: one guide; `probabilistic`: w_i ∝ exp(−d_i²/2σ²); `nearest`: the
/// nearest with hysteresis), kept passive by an energy tank. A guide given without `version`
/// follows its new versions. `PUT …/guide` replaces the set with one guide.
#[utoipa::path(put, path = "/api/v1/sessions/{id}/guides", tag = "sessions", params(("id" = String, Path)),
    request_body = SetGuidesRequest, security(("operator_token" = [])),
    responses((status = 200, body = SessionState), (status = 422, body = ErrorBody),
              (status = 409, body = ErrorBody, description = "A recording is in progress")))]
pub async fn set_guides(
    State(state): State<AppState>,
    Operator(s): Operator,
    ApiJson(req): ApiJson<SetGuidesRequest>,
) -> Result<Json<SessionState>, ApiError> {
    validate(&req)?;
    let mut members = Vec::with_capacity(req.guides.len());
    for (i, g) in req.guides.iter().enumerate() {
        let field = format!("guides[{i}].id");
        let guide = state.guides.load_named(&field, g.id, g.version).await?;
        members.push(SetMember {
            guide,
            follow: g.version.is_none(),
        });
    }
    let set = GuideSetState {
        members,
        params: req.params(),
    };
    state.teaching.attach_set(&s, set).await?;
    s.settle().await?;
    state.persistence.changed();
    Ok(Json(s.current_state().await))
}
