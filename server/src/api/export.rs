//! `GET /api/v1/guides/{id}/versions/{version}/export`: a guide version for other controllers,
//! as JSON, CSV or MCAP (docs/export.md). The sampling and the writing run on the compute pool.

use super::AppState;
use super::error::{ApiError, ErrorBody};
use super::extract::{ApiPath, ApiQuery};
use crate::guides::export::{export, export_s_values, to_csv, to_mcap};
use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use vguide_shared::protocol::GuideExport;

/// The export's file format.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum ExportFormat {
    /// `GuideExport` as one JSON document (`application/json`).
    #[default]
    Json,
    /// The same rows as CSV (`text/csv`), three `#` comment lines and a header first.
    Csv,
    /// An MCAP file (`application/x-mcap`): the export, a Foxglove scene and poses.
    Mcap,
}

/// What to export.
#[derive(Debug, Default, Deserialize, utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[serde(deny_unknown_fields)]
pub struct ExportQuery {
    /// `json` (default), `csv` or `mcap`.
    pub format: Option<ExportFormat>,
    /// Spacing of the samples in s, m (default 0.005; 0.0001 ‥ 1, at most 100 000 samples).
    #[param(minimum = 0.0001, maximum = 1.0)]
    pub step_m: Option<f64>,
}

/// Default `step_m`, m.
pub const DEFAULT_STEP_M: f64 = 0.005;

/// Export a version: dense samples (s, t, position, orientation `[w, x, y, z]`, J_s) every
/// `step_m` and at s_max, the key points with their s, t and J_s, and the parameterization.
#[utoipa::path(get, path = "/api/v1/guides/{id}/versions/{version}/export", tag = "guides",
    params(("id" = i64, Path, minimum = 1), ("version" = u32, Path, minimum = 1), ExportQuery),
    responses(
        (status = 200, description = "The export; `Content-Disposition: attachment`",
         content((GuideExport = "application/json"), (String = "text/csv"),
                 (Vec<u8> = "application/x-mcap"))),
        (status = 400, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 422, body = ErrorBody)))]
pub async fn export_version(
    State(state): State<AppState>,
    ApiPath((id, version)): ApiPath<(i64, u32)>,
    ApiQuery(q): ApiQuery<ExportQuery>,
) -> Result<Response, ApiError> {
    let format = q.format.unwrap_or_default();
    let step_m = q.step_m.unwrap_or(DEFAULT_STEP_M);
    let g = state.guides.load(id, Some(version)).await?;
    let s = export_s_values(g.active.spline.s_max(), step_m)?;
    let body = state
        .guides
        .compute()
        .run(move || {
            let e = export(&g, step_m, &s);
            match format {
                ExportFormat::Json => serde_json::to_vec(&e).map_err(|e| e.to_string()),
                ExportFormat::Csv => Ok(to_csv(&e).into_bytes()),
                ExportFormat::Mcap => to_mcap(&e, &g.version.created_at).map_err(|e| e.to_string()),
            }
        })
        .await
        .map_err(|e| ApiError::internal(e.to_string()))?
        .map_err(|e| ApiError::internal(format!("could not write the export: {e}")))?;
    let (mime, ext) = match format {
        ExportFormat::Json => ("application/json", "json"),
        ExportFormat::Csv => ("text/csv; charset=utf-8", "csv"),
        ExportFormat::Mcap => ("application/x-mcap", "mcap"),
    };
    let disposition = format!("attachment; filename=\"guide-{id}-v{version}.{ext}\"");
    Ok((
        [
            (header::CONTENT_TYPE, mime.to_string()),
            (header::CONTENT_DISPOSITION, disposition),
        ],
        body,
    )
        .into_response())
}
