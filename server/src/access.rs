//! What every request passes on its way in, so that no client can take the server from others:
//! the access log (one line per request, the client and the route, invite tokens redacted; 408,
//! 413, 429 and 503 as warnings), a cap on one client's requests in flight, early 413s from
//! `Content-Length`, the server-wide budget of import bodies, and the security headers.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use axum::extract::{Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use base64::Engine;
use sha2::{Digest, Sha256};
use tracing::Instrument;

use crate::AppState;
use crate::auth::{ClientKey, request_client};
use crate::error::ApiError;

/// How a path is written to the log: the invite token of `/join/{token}` is replaced.
pub fn loggable_path(path: &str) -> String {
    match path.strip_prefix("/join/") {
        Some(token) if !token.is_empty() => "/join/<invite>".to_owned(),
        _ => path.chars().take(256).collect(),
    }
}

/// One line per request, inside a span naming the method, the route and the client (so a 4xx
/// cause logged at `debug` says whose request it was); the answers that protect the server from a
/// client (408, 413, 429, 503) at `warn`.
pub async fn access_log(State(state): State<AppState>, mut request: Request, next: Next) -> Response {
    let client = request_client(&state, request.extensions(), request.headers());
    request.extensions_mut().insert(ClientKey(client.clone()));
    let method = request.method().clone();
    let path = loggable_path(request.uri().path());
    let span = tracing::info_span!("request", %method, %path, %client);
    let started = Instant::now();
    let response = next.run(request).instrument(span.clone()).await;
    let status = response.status().as_u16();
    let latency_ms = started.elapsed().as_secs_f64() * 1e3;
    let _entered = span.enter();
    match status {
        408 | 413 | 429 | 503 => tracing::warn!(status, latency_ms, "refused to protect the server"),
        _ => tracing::info!(status, latency_ms, "request"),
    }
    response
}

/// Open things (connections, requests in flight) per client key, each counted while its
/// [`Held`] lives; shared by the per-client caps at accept and on requests.
#[derive(Clone, Default)]
pub struct ClientCounts(Arc<Mutex<HashMap<String, usize>>>);

/// One thing of a client counted in [`ClientCounts`] until dropped.
pub struct Held(ClientCounts, String);

impl ClientCounts {
    /// Counts one more for `client`, or `None` when it already holds `cap`.
    pub fn hold(&self, client: String, cap: usize) -> Option<Held> {
        let mut counts = self.0.lock().unwrap_or_else(|p| p.into_inner());
        let open = counts.entry(client.clone()).or_default();
        if *open >= cap {
            return None;
        }
        *open += 1;
        Some(Held(self.clone(), client))
    }
}

impl Drop for Held {
    fn drop(&mut self) {
        let mut counts = self.0.0.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(open) = counts.get_mut(&self.1) {
            *open -= 1;
            if *open == 0 {
                counts.remove(&self.1);
            }
        }
    }
}

/// A 429 once the client already has the per-client number of requests in flight (IPv4 address
/// or IPv6 /64, the `X-Forwarded-For` entry behind a trusted proxy).
pub async fn per_client(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let client = request_client(&state, request.extensions(), request.headers());
    let Some(_held) = state.in_flight().hold(client, state.limits().max_requests_per_client) else {
        return too_many("too many requests at once from your network; retry in a few seconds");
    };
    next.run(request).await
}

/// A JSON 429 with `Retry-After: 5`.
pub fn too_many(message: &str) -> Response {
    retry_later(
        ApiError::new(StatusCode::TOO_MANY_REQUESTS, "rate_limited", message),
        "5",
    )
}

/// `error` answered with `Retry-After: seconds`.
fn retry_later(error: ApiError, seconds: &'static str) -> Response {
    let mut response = error.into_response();
    response
        .headers_mut()
        .insert(header::RETRY_AFTER, HeaderValue::from_static(seconds));
    response
}

/// The length a request announces: its `Content-Length` (hyper's body reports it as its exact
/// size), if any.
fn announced_length(request: &Request) -> Option<u64> {
    use axum::body::HttpBody;
    let header = request.headers().get(header::CONTENT_LENGTH);
    header
        .and_then(|v| v.to_str().ok()?.parse().ok())
        .or_else(|| request.body().size_hint().exact())
}

/// A 413 before any of the body is read when `Content-Length` exceeds the route's `limit`.
pub async fn early_413(State(limit): State<usize>, request: Request, next: Next) -> Response {
    match announced_length(&request) {
        Some(length) if length > limit as u64 => ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "too_large",
            format!("the body has {length} bytes; this route takes at most {limit}"),
        )
        .into_response(),
        _ => next.run(request).await,
    }
}

/// Import bodies being read or parsed at once, in KiB, across the server.
pub const IMPORT_BUDGET_KIB: u32 = 512 * 1024;

/// Holds the import's share of [`IMPORT_BUDGET_KIB`] (its `Content-Length`, or the whole import
/// limit when it sends none) while it runs; a 503 with `Retry-After` when the budget is spent.
pub async fn import_budget(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let bytes = announced_length(&request).unwrap_or(crate::IMPORT_LIMIT as u64);
    let kib = u32::try_from(bytes.div_ceil(1024))
        .unwrap_or(u32::MAX)
        .clamp(1, IMPORT_BUDGET_KIB);
    let Ok(_permit) = Arc::clone(state.import_budget()).try_acquire_many_owned(kib) else {
        let busy = "the server is reading other imports; retry in a minute";
        return retry_later(ApiError::new(StatusCode::SERVICE_UNAVAILABLE, "busy", busy), "60");
    };
    next.run(request).await
}

/// The Content-Security-Policy the web app works under: its own scripts (and trunk's inline
/// start-up script, by hash), WebAssembly compilation, inline style attributes, model files and
/// camera frames from the server or any `https:` origin, no framing, plugins or base changes.
pub fn content_security_policy(inline_scripts: &[String]) -> String {
    let hashes: String = inline_scripts
        .iter()
        .map(|script| {
            let digest = Sha256::digest(script.as_bytes());
            format!(" 'sha256-{}'", base64::engine::general_purpose::STANDARD.encode(digest))
        })
        .collect();
    format!(
        "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'{hashes}; style-src 'self' 'unsafe-inline'; \
         img-src 'self' data: blob: https:; connect-src 'self' https:; worker-src 'self'; \
         object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'"
    )
}

/// The contents of every inline `<script>` (one without `src`) of an HTML page.
pub fn inline_scripts(html: &str) -> Vec<String> {
    let mut scripts = Vec::new();
    let mut rest = html;
    while let Some(start) = rest.find("<script") {
        let after = &rest[start..];
        let Some(open_end) = after.find('>') else { break };
        let tag = &after[..open_end];
        let body = &after[open_end + 1..];
        let Some(close) = body.find("</script>") else { break };
        if !tag.contains(" src=") {
            scripts.push(body[..close].to_owned());
        }
        rest = &body[close..];
    }
    scripts
}

/// The security headers of every answer: `(name, value)`; HSTS only when TLS is in front.
pub fn security_headers(csp: &str, hsts: bool) -> Vec<(header::HeaderName, HeaderValue)> {
    let mut headers = vec![
        (
            header::CONTENT_SECURITY_POLICY,
            HeaderValue::from_str(csp).expect("the policy is ASCII"),
        ),
        (header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY")),
        (header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff")),
        (header::REFERRER_POLICY, HeaderValue::from_static("no-referrer")),
    ];
    if hsts {
        headers.push((
            header::STRICT_TRANSPORT_SECURITY,
            HeaderValue::from_static("max-age=31536000"),
        ));
    }
    headers
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invite_tokens_never_reach_the_log() {
        assert_eq!(loggable_path("/join/3f0c9a"), "/join/<invite>");
        assert_eq!(loggable_path("/api/v1/next"), "/api/v1/next");
    }

    #[test]
    fn inline_scripts_are_found_and_external_ones_skipped() {
        let html = r#"<script src="/a.js"></script><script type="module">init('/x.wasm');</script>"#;
        assert_eq!(inline_scripts(html), ["init('/x.wasm');"]);
    }

    #[test]
    fn the_policy_allows_wasm_and_each_inline_script_by_hash() {
        let csp = content_security_policy(&["alert(1)".to_owned()]);
        assert!(csp.contains("'wasm-unsafe-eval'"), "{csp}");
        // sha256("alert(1)") in base64, as browsers compute it.
        assert!(
            csp.contains("'sha256-bhHHL3z2vDgxUt0W3dWQOrprscmda2Y5pLsLg4GF+pI='"),
            "{csp}"
        );
        assert!(csp.contains("frame-ancestors 'none'"), "{csp}");
    }
}
