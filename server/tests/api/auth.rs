//! Who may call what.

use axum::http::StatusCode;
use serde_json::json;

use crate::common::{TestApp, sample_clip};

/// Every route of the API, by method and path, that needs a token.
const ROUTES: [(&str, &str); 7] = [
    ("GET", "/api/v1/campaigns"),
    ("POST", "/api/v1/campaigns"),
    ("GET", "/api/v1/campaigns/1/aggregates"),
    ("GET", "/api/v1/next"),
    ("POST", "/api/v1/ratings"),
    ("GET", "/api/v1/clips/x/prediction"),
    ("GET", "/api/v1/me"),
];

#[tokio::test]
async fn a_request_without_a_token_is_unauthorized() {
    let app = TestApp::new().await;
    for (method, path) in ROUTES {
        let (status, body) = app.send(method, path, None, None, "application/json").await;
        assert_eq!(status, StatusCode::UNAUTHORIZED, "{method} {path}: {body}");
        assert_eq!(body["error"]["code"], "unauthorized");
    }
}

#[tokio::test]
async fn a_wrong_token_is_unauthorized() {
    let app = TestApp::new().await;
    for (method, path) in ROUTES {
        let (status, _) = app.send(method, path, Some("wrong"), None, "application/json").await;
        assert_eq!(status, StatusCode::UNAUTHORIZED, "{method} {path} with a wrong token");
    }
}

#[tokio::test]
async fn an_annotator_cannot_read_reports_or_exports() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let token = app.annotator(c, "ann").await;
    for path in [
        "aggregates",
        "ratings",
        "agreement",
        "annotators",
        "export/clips.jsonl",
        "export/labels.txt",
    ] {
        let (status, body) = app.get(&format!("/api/v1/campaigns/{c}/{path}"), &token).await;
        assert_eq!(status, StatusCode::FORBIDDEN, "{path}: {body}");
    }
}

#[tokio::test]
async fn an_annotator_cannot_create_campaigns_or_import_clips() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let token = app.annotator(c, "ann").await;
    let (status, _) = app.post("/api/v1/campaigns", &token, json!({"name": "mine"})).await;
    assert_eq!(status, StatusCode::FORBIDDEN);
    let (status, _) = app
        .post_text(&format!("/api/v1/campaigns/{c}/clips"), &token, sample_clip("z"))
        .await;
    assert_eq!(status, StatusCode::FORBIDDEN);
}

#[tokio::test]
async fn an_annotator_sees_only_its_own_campaign() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let other = app.campaign(json!({"name": "other"})).await;
    let token = app.annotator(c, "ann").await;
    let (status, _) = app.get(&format!("/api/v1/campaigns/{other}"), &token).await;
    assert_eq!(status, StatusCode::FORBIDDEN, "another campaign");
    let (status, list) = app.get("/api/v1/campaigns", &token).await;
    assert_eq!((status, list.as_array().unwrap().len()), (StatusCode::OK, 1));
}

#[tokio::test]
async fn the_clip_an_annotator_gets_carries_no_labels_ratings_or_metrics() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    app.import_clips(c, 2).await;
    let token = app.annotator(c, "ann").await;
    let (_, next) = app.get("/api/v1/next", &token).await;
    for key in ["label", "risk_score", "ratings", "metrics"] {
        assert!(next["clip"].get(key).is_none(), "{key} leaked: {next}");
    }
    assert_eq!(next["clip"]["frames"].as_array().unwrap().len(), 12);
}
