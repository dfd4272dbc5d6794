//! Bad input gets a JSON 4xx that says what is wrong, and stores nothing.

use axum::http::StatusCode;
use serde_json::{Value, json};

use crate::common::{ADMIN, TestApp, uuid};

/// An app with one clip held by an annotator.
async fn holding_a_clip() -> (TestApp, String, String) {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(c, 1).await;
    let token = app.annotator(c, "ann").await;
    let clip = app.next(&token).await.unwrap();
    (app, token, clip)
}

/// Asserts the error body has a non-empty message.
fn has_message(err: &Value) {
    assert!(err["error"]["message"].as_str().is_some_and(|m| !m.is_empty()), "{err}");
}

#[tokio::test]
async fn an_invalid_rating_body_is_a_422_and_stores_nothing() {
    let (app, token, clip) = holding_a_clip().await;
    for body in [
        json!({"submission_id": uuid(), "clip_id": clip, "value": 3, "phase": "blind"}),
        json!({"submission_id": uuid(), "clip_id": clip, "phase": "blind"}),
        json!({"submission_id": uuid(), "clip_id": clip, "value": "high", "phase": "blind"}),
        json!({"submission_id": "not-a-uuid", "clip_id": clip, "value": 1, "phase": "blind"}),
        json!({"submission_id": uuid(), "clip_id": clip, "value": 1, "phase": "later"}),
    ] {
        let (status, err) = app.post("/api/v1/ratings", &token, body.clone()).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{body}: {err}");
        has_message(&err);
    }
    assert_eq!(app.rating_rows().await, 0);
}

#[tokio::test]
async fn a_rating_of_an_unknown_clip_is_forbidden() {
    let (app, token, _) = holding_a_clip().await;
    let body = json!({"submission_id": uuid(), "clip_id": "nope", "value": 1, "phase": "blind"});
    let (status, err) = app.post("/api/v1/ratings", &token, body).await;
    assert_eq!(status, StatusCode::FORBIDDEN, "{err}");
    has_message(&err);
}

#[tokio::test]
async fn malformed_json_is_a_400() {
    let (app, token, _) = holding_a_clip().await;
    let (status, err) = app
        .send(
            "POST",
            "/api/v1/ratings",
            Some(&token),
            Some("{not json".into()),
            "application/json",
        )
        .await;
    assert_eq!(
        (status, err["error"]["code"].clone()),
        (StatusCode::BAD_REQUEST, json!("bad_request"))
    );
}

#[tokio::test]
async fn a_body_over_the_limit_is_a_413() {
    let (app, token, _) = holding_a_clip().await;
    let huge = json!({"submission_id": uuid(), "clip_id": "x".repeat(100_000), "value": 1, "phase": "blind"});
    let (status, err) = app.post("/api/v1/ratings", &token, huge).await;
    assert_eq!(
        (status, err["error"]["code"].clone()),
        (StatusCode::PAYLOAD_TOO_LARGE, json!("too_large"))
    );
}

#[tokio::test]
async fn a_campaign_id_that_is_no_number_is_a_400_and_an_unknown_one_a_404() {
    let app = TestApp::new().await;
    let (status, _) = app.get("/api/v1/campaigns/abc", ADMIN).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    let (status, _) = app.get("/api/v1/campaigns/999", ADMIN).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn an_unknown_label_rule_is_a_422() {
    let app = TestApp::new().await;
    let (status, err) = app
        .post("/api/v1/campaigns", ADMIN, json!({"name": "x", "label_rule": "median"}))
        .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{err}");
}

#[tokio::test]
async fn a_model_file_that_is_neither_a_path_here_nor_an_http_url_is_a_422_naming_the_field() {
    let app = TestApp::new().await;
    for model_file in [
        "models/a.srm",
        "//evil.example/a.srm",
        "/models/a b.srm",
        "ftp://x/a.srm",
    ] {
        let (status, err) = app
            .post(
                "/api/v1/campaigns",
                ADMIN,
                json!({"name": "x", "model_file": model_file}),
            )
            .await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{model_file}: {err}");
        assert!(
            err["error"]["message"].as_str().unwrap().starts_with("model_file:"),
            "{err}"
        );
    }
}

#[tokio::test]
async fn a_model_file_path_on_this_server_is_stored() {
    let app = TestApp::new().await;
    let (status, made) = app
        .post(
            "/api/v1/campaigns",
            ADMIN,
            json!({"name": "x", "model_file": "/models/default.srm"}),
        )
        .await;
    assert_eq!(
        (status, made["model_file"].clone()),
        (StatusCode::CREATED, json!("/models/default.srm"))
    );
}
