//! DNS-rebinding guard (docs/architecture.md §11, issue 12 finding 11): a request's `Host` must
//! name this server. A page at `http://rebind.evil.example:PORT` whose name was re-pointed at
//! 127.0.0.1 is same-origin with itself, so an `Origin` = `Host` check passes it; checking the
//! `Host` against the names the server is known by does not.
//!
//! Allowed: IP literals (a rebinding attack needs a DNS name), `localhost`, the host of
//! `--advertise-url` and the hosts of `--allowed-origin`. A request without `Host` passes
//! (HTTP/1.0 clients; a browser always sends one).

use super::AppState;
use super::error::ApiError;
use axum::extract::{Request, State};
use axum::http::{StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

/// The host part of a URL (`scheme://host[:port]/…`), lowercase, or `None`.
pub fn url_host(url: &str) -> Option<String> {
    let rest = url.split_once("://").map_or(url, |(_, r)| r);
    let authority = rest.split(['/', '?', '#']).next()?;
    let authority = authority.rsplit_once('@').map_or(authority, |(_, a)| a);
    host_name(authority)
}

/// The host of a `Host` header value (`name[:port]`, `[v6][:port]`), lowercase, without a
/// trailing dot.
pub fn host_name(authority: &str) -> Option<String> {
    let name = if let Some(v6) = authority.strip_prefix('[') {
        v6.split_once(']')?.0
    } else {
        authority.rsplit_once(':').map_or(authority, |(h, _)| h)
    };
    let name = name.trim_end_matches('.').to_ascii_lowercase();
    (!name.is_empty()).then_some(name)
}

/// The names (besides IP literals and `localhost`) this server answers to.
pub fn known_names(advertise_url: Option<&str>, allowed_origins: &[String]) -> Vec<String> {
    advertise_url
        .into_iter()
        .chain(allowed_origins.iter().map(String::as_str))
        .filter(|o| *o != "*")
        .filter_map(url_host)
        .collect()
}

/// Whether `host` (a `Host` header value) names this server.
pub fn host_allowed(host: &str, known: &[String]) -> bool {
    let Some(name) = host_name(host) else {
        return false;
    };
    name.parse::<std::net::IpAddr>().is_ok()
        || name == "localhost"
        || name.ends_with(".localhost")
        || known.contains(&name)
}

/// Middleware: 421 Misdirected Request, in the JSON error format, for a foreign `Host`.
pub async fn check_host(State(state): State<AppState>, req: Request, next: Next) -> Response {
    if let Some(host) = req.headers().get(header::HOST) {
        let ok = host
            .to_str()
            .is_ok_and(|h| host_allowed(h, &state.known_hosts));
        if !ok {
            let shown = String::from_utf8_lossy(host.as_bytes()).into_owned();
            return ApiError::new(
                StatusCode::MISDIRECTED_REQUEST,
                "host_not_allowed",
                format!(
                    "Host `{shown}` is not a name of this server; reach it by IP address, \
                     localhost, or the name given with --advertise-url / --allowed-origin"
                ),
            )
            .into_response();
        }
    }
    next.run(req).await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hosts_are_parsed_and_checked() {
        assert_eq!(
            host_name("Example.COM.:8080").as_deref(),
            Some("example.com")
        );
        assert_eq!(host_name("[::1]:8080").as_deref(), Some("::1"));
        assert_eq!(
            url_host("https://user@vguide.lab:443/x").as_deref(),
            Some("vguide.lab")
        );
        let known = known_names(
            Some("https://vguide.lab"),
            &["http://ui.lab:3000".into(), "*".into()],
        );
        assert_eq!(known, vec!["vguide.lab".to_string(), "ui.lab".to_string()]);
        for ok in [
            "127.0.0.1:8080",
            "[::1]:1",
            "10.0.0.5",
            "localhost:8080",
            "vguide.lab",
            "ui.lab:9",
        ] {
            assert!(host_allowed(ok, &known), "{ok}");
        }
        for bad in [
            "rebind.evil.example:8080",
            "vguide.lab.evil.example",
            "",
            ":80",
        ] {
            assert!(!host_allowed(bad, &known), "{bad}");
        }
    }
}
