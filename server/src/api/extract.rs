//! Extractors whose rejections are [`ApiError`]s (JSON bodies, queries, paths), and the
//! access extractors: [`Operator`] (the operator of the session in the path) and
//! [`GuideWriter`] (the server's API token, when one is set). Access is checked before the
//! body is read, so a call without credentials is 401/403 whatever its body.

use super::AppState;
use super::error::ApiError;
use crate::session::Session;
use axum::extract::rejection::{BytesRejection, QueryRejection};
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::request::Parts;
use axum::http::{HeaderMap, StatusCode, header};
use serde::de::DeserializeOwned;
use std::sync::Arc;

/// The `Authorization: Bearer …` token, if any.
pub fn bearer(headers: &HeaderMap) -> Option<&str> {
    headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| {
            v.strip_prefix("Bearer ")
                .or_else(|| v.strip_prefix("bearer "))
        })
        .map(str::trim)
}

/// The session named by the path's `{id}`, with the caller proven to be its operator
/// (`Authorization: Bearer <operator_token>`).
pub struct Operator(pub Arc<Session>);

impl FromRequestParts<AppState> for Operator {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let ApiPath(id) = ApiPath::<String>::from_request_parts(parts, state).await?;
        let s = state.sessions.get(&id)?;
        s.authorize(bearer(&parts.headers))?;
        Ok(Operator(s))
    }
}

/// A caller allowed to write guides: anyone without `--api-token`, else its bearer.
pub struct GuideWriter;

impl FromRequestParts<AppState> for GuideWriter {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        crate::auth::check_api_token(state.config.api_token.as_deref(), bearer(&parts.headers))?;
        Ok(GuideWriter)
    }
}

/// Whether a body failed because it did not arrive in time (`RequestBodyTimeoutLayer`).
fn timed_out(e: &BytesRejection) -> bool {
    let mut source: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(err) = source {
        if err.is::<tower_http::timeout::TimeoutError>() {
            return true;
        }
        source = err.source();
    }
    false
}

/// JSON body extractor whose rejections are [`ApiError`]s: 415 without a JSON content type,
/// 413 over the body limit, 400 for malformed JSON, 422 naming the field for a type error.
pub struct ApiJson<T>(pub T);

/// Reads a JSON request body: `Ok(None)` for an empty body without a content type when
/// `allow_empty`, 415 for another content type, 413 over the body limit.
async fn json_body<S: Send + Sync>(
    req: Request,
    state: &S,
    allow_empty: bool,
) -> Result<Option<bytes::Bytes>, ApiError> {
    let content_type = req
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .map(str::to_owned);
    let bytes = bytes::Bytes::from_request(req, state)
        .await
        .map_err(|e: BytesRejection| {
            if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::new(
                    StatusCode::PAYLOAD_TOO_LARGE,
                    "body_too_large",
                    e.body_text(),
                )
            } else if timed_out(&e) {
                ApiError::new(
                    StatusCode::REQUEST_TIMEOUT,
                    "body_timeout",
                    "the request body did not arrive within --body-timeout-s",
                )
            } else {
                ApiError::bad_request("bad_body", e.body_text())
            }
        })?;
    let empty = bytes.iter().all(u8::is_ascii_whitespace);
    match content_type {
        Some(ct) if is_json_media_type(&ct) => Ok((!(empty && allow_empty)).then_some(bytes)),
        None if empty && allow_empty => Ok(None),
        _ => Err(ApiError::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported_media_type",
            if allow_empty {
                "expected `Content-Type: application/json` or an empty body"
            } else {
                "expected `Content-Type: application/json`"
            },
        )),
    }
}

impl<S, T> FromRequest<S> for ApiJson<T>
where
    S: Send + Sync,
    T: DeserializeOwned,
{
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let bytes = json_body(req, state, false).await?.unwrap_or_default();
        parse_json(&bytes).map(ApiJson)
    }
}

/// `application/json`, with parameters (`; charset=utf-8`) but not `application/jsonx`.
fn is_json_media_type(content_type: &str) -> bool {
    content_type
        .split(';')
        .next()
        .is_some_and(|t| t.trim().eq_ignore_ascii_case("application/json"))
}

/// Deserializes with the path of the failing field: 400 `malformed_json` only when the body
/// is not JSON at all; a JSON body that does not fit is 422 naming the field (an array one
/// element too long included: serde calls that "trailing characters"), and every request body
/// is an object (serde would read a struct from an array: `[null, null]` created a session).
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    let value: serde_json::Value = serde_json::from_slice(bytes).map_err(|inner| {
        // A number JSON cannot hold in f64 (e.g. 1e999): a bad value, not bad syntax.
        if inner.to_string().starts_with("number out of range") {
            let de = &mut serde_json::Deserializer::from_slice(bytes);
            let path = serde_path_to_error::deserialize::<_, T>(de)
                .err()
                .map_or_else(|| "body".to_string(), |e| field_of(e.path().to_string()));
            ApiError::field(path, inner.to_string())
        } else {
            ApiError::bad_request("malformed_json", format!("malformed JSON: {inner}"))
        }
    })?;
    if !value.is_object() {
        return Err(ApiError::field("body", "must be a JSON object"));
    }
    let de = &mut serde_json::Deserializer::from_slice(bytes);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = field_of(e.path().to_string());
        let inner = e.into_inner();
        let message = if inner.to_string().starts_with("trailing characters") {
            "too many elements".to_string()
        } else {
            inner.to_string()
        };
        ApiError::field(path, message)
    })
}

fn field_of(path: String) -> String {
    if path == "." { "body".into() } else { path }
}

/// Query-string extractor with [`ApiError`] rejections (400 naming the parameter).
pub struct ApiQuery<T>(pub T);

impl<S, T> FromRequestParts<S> for ApiQuery<T>
where
    S: Send + Sync,
    T: DeserializeOwned,
{
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut axum::http::request::Parts,
        state: &S,
    ) -> Result<Self, Self::Rejection> {
        axum::extract::Query::<T>::from_request_parts(parts, state)
            .await
            .map(|q| ApiQuery(q.0))
            .map_err(|e: QueryRejection| ApiError::bad_request("invalid_query", e.body_text()))
    }
}

/// Path extractor with [`ApiError`] rejections (400, or 404 for an id that cannot exist).
pub struct ApiPath<T>(pub T);

impl<S, T> FromRequestParts<S> for ApiPath<T>
where
    S: Send + Sync,
    T: DeserializeOwned + Send,
{
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut axum::http::request::Parts,
        state: &S,
    ) -> Result<Self, Self::Rejection> {
        axum::extract::Path::<T>::from_request_parts(parts, state)
            .await
            .map(|p| ApiPath(p.0))
            .map_err(|e| ApiError::bad_request("invalid_path", e.body_text()))
    }
}

/// A JSON body that may be absent: an empty body gives `T::default()` (e.g. `POST …/record`).
pub struct OptionalJson<T>(pub T);

impl<S, T> FromRequest<S> for OptionalJson<T>
where
    S: Send + Sync,
    T: DeserializeOwned + Default,
{
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        match json_body(req, state, true).await? {
            Some(bytes) => parse_json(&bytes).map(OptionalJson),
            None => Ok(OptionalJson(T::default())),
        }
    }
}
