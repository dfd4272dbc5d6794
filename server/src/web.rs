//! Delivery of the built web app (`dist/`): precompressed brotli or gzip siblings where the
//! browser accepts them (see [`crate::precompress`]), compression on the fly for what has none,
//! SPA fallback to `index.html` (status 404 for a path that is no page of the app, core's
//! [`Page`]), and cache headers: trunk's content-hashed assets
//! (`scenerisk-app-<hash>_bg.wasm`, `.js`, `.css`) are immutable for a year, everything else
//! (`index.html`, `models/*.srm`, clips, the on-demand WebGPU module) is revalidated on every use
//! (`no-cache` with `Last-Modified`, answered 304 while unchanged).

use std::path::Path;

use axum::Router;
use axum::extract::Request;
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::Response;
use scenerisk_core::wire::Page;
use tower::ServiceExt;
use tower_http::compression::CompressionLayer;
use tower_http::services::{ServeDir, ServeFile};
use tower_http::set_header::SetResponseHeader;

/// `Cache-Control` of content-hashed assets: a new build has new names.
pub const IMMUTABLE: &str = "public, max-age=31536000, immutable";
/// `Cache-Control` of everything else: reuse only after revalidation.
pub const REVALIDATE: &str = "no-cache";

/// Whether `path`'s file name carries trunk's content hash: `NAME-HASH.EXT` or
/// `NAME-HASH_bg.wasm`, HASH 8–16 lower-case hex digits (trunk writes a 64-bit hash in hex
/// without leading zeros), EXT `js`, `wasm` or `css`.
pub fn is_content_hashed(path: &str) -> bool {
    let name = path.rsplit('/').next().unwrap_or(path);
    let Some((stem, ext)) = name.rsplit_once('.') else {
        return false;
    };
    if !matches!(ext, "js" | "wasm" | "css") {
        return false;
    }
    let stem = stem.strip_suffix("_bg").unwrap_or(stem);
    let Some((_, hash)) = stem.rsplit_once('-') else {
        return false;
    };
    (8..=16).contains(&hash.len()) && hash.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

/// Adds `Cache-Control` (unless the SPA fallback already set it) and `Vary: Accept-Encoding`.
async fn cache_headers(request: Request, next: Next) -> Response {
    let hashed = is_content_hashed(request.uri().path());
    let mut response = next.run(request).await;
    let ok = response.status().is_success() || response.status() == axum::http::StatusCode::NOT_MODIFIED;
    let policy = if hashed && ok { IMMUTABLE } else { REVALIDATE };
    let headers = response.headers_mut();
    headers
        .entry(header::CACHE_CONTROL)
        .or_insert(HeaderValue::from_static(policy));
    if !headers.contains_key(header::VARY) {
        headers.insert(header::VARY, HeaderValue::from_static("accept-encoding"));
    }
    response
}

/// The web app in `dist` as a router without routes (for `Router::fallback_service`).
pub fn service(dist: &Path) -> Router {
    // Any path that is not a file gets index.html, never cached unrevalidated (even where the
    // path looks like a hashed asset that no longer exists); the app then shows the page, or
    // "Page not found" with a 404 status where the path is no page.
    let index = ServeFile::new(dist.join("index.html"))
        .precompressed_br()
        .precompressed_gzip();
    let page = tower::service_fn(move |request: Request| {
        let known = Page::of(request.uri().path()).is_some();
        let index = index.clone();
        async move {
            let mut response = index.oneshot(request).await?;
            if !known && response.status().is_success() {
                *response.status_mut() = StatusCode::NOT_FOUND;
            }
            Ok::<_, std::convert::Infallible>(response)
        }
    });
    let spa = SetResponseHeader::overriding(page, header::CACHE_CONTROL, HeaderValue::from_static(REVALIDATE));
    let files = ServeDir::new(dist)
        .precompressed_br()
        .precompressed_gzip()
        .fallback(spa);
    Router::new()
        .fallback_service(files)
        .layer(CompressionLayer::new())
        .layer(middleware::from_fn(cache_headers))
}

#[cfg(test)]
mod tests {
    use super::is_content_hashed;

    #[test]
    fn trunk_hashed_names_are_recognised() {
        assert!(is_content_hashed("/scenerisk-app-3f0c9ab1d2e4f567_bg.wasm"));
        assert!(is_content_hashed("/scenerisk-app-3f0c9ab1d2e4f567.js"));
        assert!(is_content_hashed("/styles-9ab1d2e4f567.css"));
        assert!(!is_content_hashed("/scenerisk-webgpu_bg.wasm"));
        assert!(!is_content_hashed("/scenerisk-webgpu.js"));
        assert!(!is_content_hashed("/index.html"));
        assert!(!is_content_hashed("/models/default.srm"));
        assert!(
            !is_content_hashed("/app-3F0C9AB1D2E4F567.js"),
            "upper case is not trunk's"
        );
        assert!(!is_content_hashed("/join/3f0c9ab1d2e4f567"));
        assert!(!is_content_hashed("/"));
    }
}
