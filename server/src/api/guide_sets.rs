//! `PUT /api/v1/sessions/{id}/guides`: several guides at once (docs/blending.md).

use super::AppState;
use super::error::{ApiError, ErrorBody};
use super::extract::{ApiJson, Operator};
use crate::session::{GuideSetState, SetMember};
use axum::Json;
use axum::Router;
use axum::extract::State;
use axum::routing::put;
use vguide_shared::protocol::{
    BlendMode, GuideSelector, MAX_GUIDES, SessionState, SetGuidesRequest,
};

pub fn routes() -> Router<AppState> {
    Router::new().route("/sessions/{id}/guides", put(set_guides))
}

/// Checks a request before anything is loaded; returns the offending field.
fn validate(req: &SetGuidesRequest) -> Result<(), ApiError> {
    let n = req.guides.len();
    if req.library.is_some() && n > 0 {
        return Err(ApiError::field(
            "library",
            "give `guides` or `library`, not both",
        ));
    }
    if req.library.is_some() {
        return check_blend(req, None);
    }
    if n == 0 || n > MAX_GUIDES {
        return Err(ApiError::field(
            "guides",
            format!("give 1 to {MAX_GUIDES} guides, got {n}"),
        ));
    }
    check_blend(req, Some(n))?;
    for (i, g) in req.guides.iter().enumerate() {
        if req.guides[..i].iter().any(|o| o.id == g.id) {
            return Err(ApiError::field(
                format!("guides[{i}].id"),
                format!("guide {} is already in the set", g.id),
            ));
        }
    }
    Ok(())
}

/// `single` takes one guide (`n`: the count, when known before loading a library); the
/// blend's numbers are in range.
fn check_blend(req: &SetGuidesRequest, n: Option<usize>) -> Result<(), ApiError> {
    if let (BlendMode::Single, Some(n)) = (req.blend, n)
        && n != 1
    {
        return Err(ApiError::field(
            "blend",
            format!("`single` follows one guide, got {n}: use `probabilistic` or `nearest`"),
        ));
    }
    req.params()
        .validate()
        .map_err(|(field, why)| ApiError::field(field, why))
}

/// The guides a request names: its `guides`, or every guide of its `library` (following
/// their new versions).
async fn members(state: &AppState, req: &SetGuidesRequest) -> Result<Vec<SetMember>, ApiError> {
    let selectors: Vec<(String, GuideSelector)> = match req.library {
        None => req
            .guides
            .iter()
            .enumerate()
            .map(|(i, g)| (format!("guides[{i}].id"), *g))
            .collect(),
        Some(id) => {
            let lib = state.libraries.get_named("library", id).await?;
            let n = lib.guides.len();
            if n == 0 || n > MAX_GUIDES {
                return Err(ApiError::field(
                    "library",
                    format!(
                        "library {id} has {n} guides; a session follows 1 to {MAX_GUIDES} \
                         (finish a demonstration with {{\"library\": {id}}} to add one)"
                    ),
                ));
            }
            check_blend(req, Some(n))?;
            lib.guides
                .iter()
                .map(|&g| {
                    (
                        "library".to_string(),
                        GuideSelector {
                            id: g,
                            version: None,
                        },
                    )
                })
                .collect()
        }
    };
    let mut members = Vec::with_capacity(selectors.len());
    for (field, g) in selectors {
        let guide = state.guides.load_named(&field, g.id, g.version).await?;
        members.push(SetMember {
            guide,
            follow: g.version.is_none(),
        });
    }
    Ok(members)
}

/// Follow several guides at once, each with its own virtual mechanism, their wrenches blended
/// by `blend` (`single`: one guide; `probabilistic`: w_i ∝ exp(−d_i²/2σ²); `nearest`: the
/// nearest with hysteresis), kept passive by an energy tank. A guide given without `version`
/// follows its new versions. `{"library": id}` instead of `guides` follows every guide of
/// that library, and demonstrations the viewer finishes are clustered into it.
/// `PUT …/guide` replaces the set with one guide.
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
    let set = GuideSetState {
        members: members(&state, &req).await?,
        params: req.params(),
        library: req.library,
    };
    state.teaching.attach_set(&s, set).await?;
    s.settle().await?;
    state.persistence.changed();
    Ok(Json(s.current_state().await))
}
