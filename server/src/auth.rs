//! Tokens: operator tokens of sessions and the server's optional API token
//! (docs/architecture.md, "Access").

/// Why a caller is not allowed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum AuthError {
    /// No operator token was presented for a call that needs one.
    #[error(
        "this call needs the session's operator token: `Authorization: Bearer <operator_token>`"
    )]
    MissingOperatorToken,
    /// The presented token is not the session's operator token.
    #[error("the token is not this session's operator token")]
    WrongOperatorToken,
    /// A guide write needs the server's API token and none was presented.
    #[error("guide mutations need the server's API token: `Authorization: Bearer <token>`")]
    MissingApiToken,
    /// The presented API token is wrong.
    #[error("wrong API token")]
    WrongApiToken,
    /// The session was created without the server's API token: it may teach, but the guide
    /// its recording would make (or the version a refinement would add) is not written.
    #[error(
        "this session was created without the server's API token, so it cannot write guides: \
         create the session with `Authorization: Bearer <api_token>` to finish recordings"
    )]
    SessionNotGuideWriter,
}

impl AuthError {
    /// True for "no credentials" (401), false for "wrong credentials" (403).
    pub fn is_missing(self) -> bool {
        matches!(self, Self::MissingOperatorToken | Self::MissingApiToken)
    }
}

/// Constant-time comparison of two tokens.
pub fn tokens_equal(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
}

/// `bytes` random bytes as lowercase hex (UUID v4 randomness).
pub fn random_hex(bytes: usize) -> String {
    let mut s = String::with_capacity(bytes * 2);
    while s.len() < bytes * 2 {
        s.push_str(&uuid::Uuid::new_v4().simple().to_string());
    }
    s.truncate(bytes * 2);
    s
}

/// With an API token configured, `presented` must be it.
pub fn check_api_token(expected: Option<&str>, presented: Option<&str>) -> Result<(), AuthError> {
    let Some(expected) = expected else {
        return Ok(());
    };
    match presented {
        None => Err(AuthError::MissingApiToken),
        Some(t) if tokens_equal(t, expected) => Ok(()),
        Some(_) => Err(AuthError::WrongApiToken),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens() {
        assert!(tokens_equal("abc", "abc"));
        assert!(!tokens_equal("abc", "abd"));
        assert!(!tokens_equal("abc", "abcd"));
        assert_eq!(random_hex(16).len(), 32);
        assert_ne!(random_hex(16), random_hex(16));
        assert_eq!(check_api_token(None, None), Ok(()));
        assert_eq!(
            check_api_token(Some("t"), None),
            Err(AuthError::MissingApiToken)
        );
        assert_eq!(
            check_api_token(Some("t"), Some("u")),
            Err(AuthError::WrongApiToken)
        );
        assert_eq!(check_api_token(Some("t"), Some("t")), Ok(()));
    }
}
