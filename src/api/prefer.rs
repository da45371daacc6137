//! The `Prefer` request header (RFC 7240), as far as the service honours
//! it: `wait=N`, "I would rather wait N seconds for the answer than poll
//! for it" (`POST /v1/gaits`). The wait is capped at [`MAX_WAIT`].
//!
//! As RFC 7240 asks, preferences the server does not know, or a `wait`
//! whose value is not delta-seconds, are ignored (not an error), the first
//! `wait` counts when there are several, and a response that honoured it
//! says so with `Preference-Applied: wait=N` ([`applied`]).

use std::time::Duration;

use axum::http::{HeaderMap, HeaderName, HeaderValue};

/// The longest `Prefer: wait` honoured; longer waits are cut to it.
pub const MAX_WAIT: Duration = Duration::from_secs(10);

/// `Preference-Applied` (RFC 7240 §3).
pub const PREFERENCE_APPLIED: HeaderName = HeaderName::from_static("preference-applied");

/// The `wait` preference of a request, capped at [`MAX_WAIT`]; `None`
/// without a valid one.
pub fn wait(headers: &HeaderMap) -> Option<Duration> {
    for value in headers.get_all("prefer") {
        let Ok(value) = value.to_str() else { continue };
        for preference in split_outside_quotes(value, ',') {
            // The preference's own token and value come before any `;`
            // parameter.
            let head = split_outside_quotes(preference, ';').next().unwrap_or("");
            let (token, value) = match head.split_once('=') {
                Some((token, value)) => (token.trim(), Some(value.trim())),
                None => (head.trim(), None),
            };
            if !token.eq_ignore_ascii_case("wait") {
                continue;
            }
            // The first `wait` counts, valid or not.
            let value = value.map(|v| v.strip_prefix('"').and_then(|v| v.strip_suffix('"')).unwrap_or(v));
            return value
                .and_then(delta_seconds)
                .map(|s| Duration::from_secs(s).min(MAX_WAIT));
        }
    }
    None
}

/// `1*DIGIT` (RFC 9111 delta-seconds): too many digits is as long as
/// possible.
fn delta_seconds(text: &str) -> Option<u64> {
    if text.is_empty() || !text.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    Some(text.parse().unwrap_or(u64::MAX))
}

/// Splits at `separator` except inside a quoted string.
fn split_outside_quotes(text: &str, separator: char) -> impl Iterator<Item = &str> {
    let mut quoted = false;
    let mut escaped = false;
    text.split(move |c: char| {
        if escaped {
            escaped = false;
            return false;
        }
        match c {
            '\\' if quoted => escaped = true,
            '"' => quoted = !quoted,
            c if c == separator && !quoted => return true,
            _ => {}
        }
        false
    })
}

/// The `Preference-Applied` header of an honoured wait.
pub fn applied(wait: Duration) -> (HeaderName, HeaderValue) {
    let value = HeaderValue::from_str(&format!("wait={}", wait.as_secs())).expect("digits");
    (PREFERENCE_APPLIED, value)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wait_of(values: &[&str]) -> Option<u64> {
        let mut headers = HeaderMap::new();
        for v in values {
            headers.append("prefer", HeaderValue::from_str(v).unwrap());
        }
        wait(&headers).map(|d| d.as_secs())
    }

    #[test]
    fn wait_is_read_as_rfc_7240_says() {
        assert_eq!(wait_of(&[]), None);
        assert_eq!(wait_of(&["wait=3"]), Some(3));
        assert_eq!(wait_of(&["WAIT = 3"]), Some(3));
        assert_eq!(wait_of(&["wait=\"4\""]), Some(4));
        assert_eq!(wait_of(&["respond-async, wait=5"]), Some(5));
        assert_eq!(wait_of(&["handling=lenient; x=\"a,wait=9\", wait=2; foo"]), Some(2));
        assert_eq!(wait_of(&["return=minimal", "wait=1"]), Some(1));
        assert_eq!(wait_of(&["wait=0"]), Some(0));
        // Capped.
        assert_eq!(wait_of(&["wait=11"]), Some(MAX_WAIT.as_secs()));
        assert_eq!(wait_of(&["wait=99999999999999999999999"]), Some(MAX_WAIT.as_secs()));
        // Invalid values are ignored, and so are later duplicates.
        for bad in ["wait", "wait=", "wait=-1", "wait=1.5", "wait=soon", "wait=1s"] {
            assert_eq!(wait_of(&[bad]), None, "{bad}");
        }
        assert_eq!(wait_of(&["wait=x, wait=3"]), None);
        assert_eq!(wait_of(&["wait=2, wait=3"]), Some(2));
        assert_eq!(wait_of(&["waiting=3"]), None);
    }

    #[test]
    fn the_applied_header_names_the_wait() {
        let (name, value) = applied(Duration::from_secs(7));
        assert_eq!(name.as_str(), "preference-applied");
        assert_eq!(value, "wait=7");
    }
}
