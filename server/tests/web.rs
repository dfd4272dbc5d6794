//! Delivery of the built web app through the router (`tower::ServiceExt::oneshot`): encodings,
//! cache headers, revalidation and the SPA fallback, over a small `dist/` precompressed the way
//! `scenerisk serve` does at start.

use std::io::Read;
use std::path::Path;

use axum::Router;
use axum::body::{Body, to_bytes};
use axum::http::{HeaderMap, Request, StatusCode, header};
use scenerisk_server::{AppState, db, precompress, router, web};
use tower::ServiceExt;

const WASM: &str = "/scenerisk-app-3f0c9ab1d2e4f567_bg.wasm";
const MODEL: &str = "/models/default.srm";

/// Compressible bytes standing for a file of `n` bytes.
fn content(seed: &str, n: usize) -> Vec<u8> {
    seed.bytes().cycle().take(n).collect()
}

fn index_html() -> Vec<u8> {
    let mut page = format!("<!doctype html><script type=\"module\">import init from '/x.js'; init('{WASM}');</script>");
    page.push_str(&"<!-- padding -->".repeat(100));
    page.into_bytes()
}

/// A dist/ like trunk's: index.html, a hashed wasm module, the model; precompressed if asked.
fn write_dist(dir: &Path, precompressed: bool) {
    std::fs::create_dir_all(dir.join("models")).unwrap();
    std::fs::write(dir.join("index.html"), index_html()).unwrap();
    std::fs::write(dir.join(&WASM[1..]), content("\0asm wasm module ", 20_000)).unwrap();
    std::fs::write(dir.join(&MODEL[1..]), content("weights 0.25 -1.5 ", 30_000)).unwrap();
    if precompressed {
        precompress::precompress_dir(dir).unwrap();
    }
}

/// The router over a fresh SQLite database and a `dist/` written by [`write_dist`].
async fn app(precompressed: bool) -> (Router, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let dist = dir.path().join("dist");
    write_dist(&dist, precompressed);
    let db = db::connect(&db::sqlite_url(dir.path())).await.unwrap();
    let state = AppState::new(db, "http://scenerisk.test", scenerisk_server::JOINS_PER_MINUTE);
    (router(state, Some(dist)), dir)
}

/// GET `path` with the given request headers; status, response headers and body as sent.
async fn get(app: &Router, path: &str, headers: &[(header::HeaderName, &str)]) -> (StatusCode, HeaderMap, Vec<u8>) {
    let mut req = Request::builder().uri(path);
    for (name, value) in headers {
        req = req.header(name, *value);
    }
    let resp = app.clone().oneshot(req.body(Body::empty()).unwrap()).await.unwrap();
    let (parts, body) = resp.into_parts();
    let bytes = to_bytes(body, usize::MAX).await.unwrap().to_vec();
    (parts.status, parts.headers, bytes)
}

fn browser() -> [(header::HeaderName, &'static str); 1] {
    [(header::ACCEPT_ENCODING, "br, gzip")]
}

fn value(headers: &HeaderMap, name: header::HeaderName) -> &str {
    headers.get(name).and_then(|v| v.to_str().ok()).unwrap_or("")
}

fn unbrotli(bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    brotli::BrotliDecompress(&mut &bytes[..], &mut out).unwrap();
    out
}

#[tokio::test]
async fn a_browser_that_accepts_br_and_gzip_gets_the_precompressed_brotli_file() {
    let (app, dir) = app(true).await;
    let (status, headers, body) = get(&app, WASM, &browser()).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(value(&headers, header::CONTENT_ENCODING), "br");
    assert_eq!(value(&headers, header::CONTENT_TYPE), "application/wasm");
    assert_eq!(value(&headers, header::VARY), "accept-encoding");
    let sibling = std::fs::read(dir.path().join(format!("dist{WASM}.br"))).unwrap();
    assert_eq!(body, sibling, "the precompressed file, as written at start");
    assert_eq!(unbrotli(&body), content("\0asm wasm module ", 20_000));
}

#[tokio::test]
async fn a_browser_that_accepts_only_gzip_gets_gzip() {
    let (app, _dir) = app(true).await;
    let (_, headers, body) = get(&app, WASM, &[(header::ACCEPT_ENCODING, "gzip")]).await;
    assert_eq!(value(&headers, header::CONTENT_ENCODING), "gzip");
    let mut raw = Vec::new();
    flate2::read::GzDecoder::new(&body[..]).read_to_end(&mut raw).unwrap();
    assert_eq!(raw, content("\0asm wasm module ", 20_000));
}

#[tokio::test]
async fn a_client_that_accepts_no_encoding_gets_the_file_as_it_is() {
    let (app, _dir) = app(true).await;
    let (_, headers, body) = get(&app, WASM, &[]).await;
    assert!(headers.get(header::CONTENT_ENCODING).is_none(), "{headers:?}");
    assert_eq!(body, content("\0asm wasm module ", 20_000));
}

#[tokio::test]
async fn files_without_a_precompressed_sibling_are_compressed_on_the_fly() {
    let (app, _dir) = app(false).await;
    let (status, headers, body) = get(&app, MODEL, &browser()).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(value(&headers, header::CONTENT_ENCODING), "br");
    assert_eq!(unbrotli(&body), content("weights 0.25 -1.5 ", 30_000));
}

#[tokio::test]
async fn content_hashed_assets_are_cached_for_a_year_as_immutable() {
    let (app, _dir) = app(true).await;
    let (_, headers, _) = get(&app, WASM, &browser()).await;
    assert_eq!(value(&headers, header::CACHE_CONTROL), web::IMMUTABLE);
    assert_eq!(web::IMMUTABLE, "public, max-age=31536000, immutable");
}

#[tokio::test]
async fn index_html_is_revalidated_on_every_use() {
    let (app, _dir) = app(true).await;
    let (status, headers, body) = get(&app, "/", &browser()).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(value(&headers, header::CACHE_CONTROL), "no-cache");
    assert_eq!(value(&headers, header::CONTENT_ENCODING), "br");
    assert!(headers.contains_key(header::LAST_MODIFIED), "{headers:?}");
    assert_eq!(unbrotli(&body), index_html());
}

#[tokio::test]
async fn a_revalidated_unchanged_index_html_is_304() {
    let (app, _dir) = app(true).await;
    let (_, first, _) = get(&app, "/", &browser()).await;
    let since = value(&first, header::LAST_MODIFIED).to_owned();
    let (status, headers, body) = get(
        &app,
        "/",
        &[
            (header::ACCEPT_ENCODING, "br, gzip"),
            (header::IF_MODIFIED_SINCE, &since),
        ],
    )
    .await;
    assert_eq!(status, StatusCode::NOT_MODIFIED);
    assert!(body.is_empty());
    assert_eq!(value(&headers, header::CACHE_CONTROL), "no-cache");
}

#[tokio::test]
async fn model_files_are_sent_compressed_and_revalidated() {
    let (app, _dir) = app(true).await;
    let (_, headers, body) = get(&app, MODEL, &browser()).await;
    assert_eq!(value(&headers, header::CONTENT_ENCODING), "br");
    assert_eq!(value(&headers, header::CACHE_CONTROL), "no-cache");
    assert!(body.len() < 30_000 / 10, "{} bytes as sent", body.len());
    let since = value(&headers, header::LAST_MODIFIED).to_owned();
    let (status, _, _) = get(&app, MODEL, &[(header::IF_MODIFIED_SINCE, &since)]).await;
    assert_eq!(status, StatusCode::NOT_MODIFIED);
}

#[tokio::test]
async fn app_routes_get_index_html_revalidated() {
    let (app, _dir) = app(true).await;
    let (status, headers, body) = get(&app, "/join/9ab1", &[]).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(value(&headers, header::CONTENT_TYPE), "text/html");
    assert_eq!(value(&headers, header::CACHE_CONTROL), "no-cache");
    assert_eq!(body, index_html());
}

#[tokio::test]
async fn a_path_that_is_no_page_gets_the_app_with_status_404() {
    let (app, _dir) = app(true).await;
    let (status, headers, body) = get(&app, "/no-such-page", &[]).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert_eq!(value(&headers, header::CONTENT_TYPE), "text/html");
    assert_eq!(body, index_html(), "the app says \"Page not found\"");
}

#[tokio::test]
async fn a_missing_model_file_is_404() {
    let (app, _dir) = app(true).await;
    let (status, _, _) = get(&app, "/models/missing.srm", &browser()).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn a_missing_hashed_asset_is_not_cached_as_immutable() {
    let (app, _dir) = app(true).await;
    let (_, headers, _) = get(&app, "/scenerisk-app-0123456789abcdef_bg.wasm", &browser()).await;
    assert_eq!(
        value(&headers, header::CACHE_CONTROL),
        "no-cache",
        "the SPA fallback's index.html"
    );
}

#[tokio::test]
async fn api_routes_keep_their_json_errors() {
    let (app, _dir) = app(true).await;
    let (status, headers, _) = get(&app, "/api/v1/campaigns", &browser()).await;
    assert_eq!(status, StatusCode::UNAUTHORIZED);
    assert!(headers.get(header::CACHE_CONTROL).is_none(), "{headers:?}");
}

#[tokio::test]
async fn every_answer_carries_the_security_headers() {
    let (app, _dir) = app(false).await;
    for path in ["/", "/api/v1/me", "/api/v1/no-such-route", WASM] {
        let (_, headers, _) = get(&app, path, &[]).await;
        assert_eq!(value(&headers, header::X_FRAME_OPTIONS), "DENY", "{path}");
        assert_eq!(value(&headers, header::X_CONTENT_TYPE_OPTIONS), "nosniff", "{path}");
        assert_eq!(value(&headers, header::REFERRER_POLICY), "no-referrer", "{path}");
        let csp = value(&headers, header::CONTENT_SECURITY_POLICY);
        assert!(
            csp.contains("frame-ancestors 'none'") && csp.contains("'wasm-unsafe-eval'"),
            "{path}: {csp}"
        );
        assert!(
            headers.get(header::STRICT_TRANSPORT_SECURITY).is_none(),
            "no HSTS without TLS in front"
        );
    }
}

#[tokio::test]
async fn the_policy_allows_the_pages_inline_start_up_script_by_its_hash() {
    use base64::Engine;
    use sha2::Digest;
    let (app, _dir) = app(false).await;
    let (_, headers, page) = get(&app, "/", &[]).await;
    let page = String::from_utf8(page).unwrap();
    let script = &page[page.find("<script type=\"module\">").unwrap() + 22..page.find("</script>").unwrap()];
    let hash = base64::engine::general_purpose::STANDARD.encode(sha2::Sha256::digest(script.as_bytes()));
    let csp = value(&headers, header::CONTENT_SECURITY_POLICY);
    assert!(csp.contains(&format!("'sha256-{hash}'")), "{csp}");
}
