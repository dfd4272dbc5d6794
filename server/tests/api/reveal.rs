//! The model's prediction is shown only after the blind rating is stored.

use axum::http::StatusCode;
use serde_json::json;

use crate::common::{ADMIN, TestApp, uuid};

/// An app whose two clips have a stored prediction, and an annotator holding one of them.
async fn predicted_clip_held() -> (TestApp, String, String) {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    let ids = app.import_clips(c, 2).await;
    let predictions: String = ids
        .iter()
        .map(|id| json!({"clip_id": id, "risk": 0.8, "frame_attention": [0.5, 0.5]}).to_string() + "\n")
        .collect();
    let (status, body) = app
        .post_text(&format!("/api/v1/campaigns/{c}/predictions"), ADMIN, predictions)
        .await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let token = app.annotator(c, "ann").await;
    let clip = app.next(&token).await.unwrap();
    (app, token, clip)
}

/// A revealed rating body with a fresh submission id.
fn revealed(clip: &str) -> serde_json::Value {
    json!({"submission_id": uuid(), "clip_id": clip, "value": 2, "phase": "revealed", "prediction_visible": true})
}

#[tokio::test]
async fn the_prediction_is_refused_before_the_blind_rating() {
    let (app, token, clip) = predicted_clip_held().await;
    let (status, _) = app.get(&format!("/api/v1/clips/{clip}/prediction"), &token).await;
    assert_eq!(status, StatusCode::FORBIDDEN);
}

#[tokio::test]
async fn the_prediction_is_given_after_the_blind_rating() {
    let (app, token, clip) = predicted_clip_held().await;
    assert_eq!(app.rate(&token, &clip, 1).await.0, StatusCode::CREATED);
    let (status, prediction) = app.get(&format!("/api/v1/clips/{clip}/prediction"), &token).await;
    assert_eq!((status, prediction["risk"].clone()), (StatusCode::OK, json!(0.8)));
}

#[tokio::test]
async fn a_revealed_rating_before_the_blind_one_is_a_conflict() {
    let (app, token, clip) = predicted_clip_held().await;
    let (status, _) = app.post("/api/v1/ratings", &token, revealed(&clip)).await;
    assert_eq!(status, StatusCode::CONFLICT, "revealed before blind");
}

#[tokio::test]
async fn a_revealed_rating_after_the_blind_one_is_stored_with_its_visibility() {
    let (app, token, clip) = predicted_clip_held().await;
    assert_eq!(app.rate(&token, &clip, 1).await.0, StatusCode::CREATED);
    let (status, stored) = app.post("/api/v1/ratings", &token, revealed(&clip)).await;
    assert_eq!(status, StatusCode::CREATED, "{stored}");
    assert_eq!(stored["prediction_visible"], true);
}

#[tokio::test]
async fn a_refused_revealed_rating_is_accepted_when_sent_again_after_the_blind_one() {
    let (app, token, clip) = predicted_clip_held().await;
    let early = revealed(&clip);
    assert_eq!(
        app.post("/api/v1/ratings", &token, early.clone()).await.0,
        StatusCode::CONFLICT
    );
    assert_eq!(app.rate(&token, &clip, 1).await.0, StatusCode::CREATED);
    let (status, stored) = app.post("/api/v1/ratings", &token, early).await;
    assert_eq!(
        status,
        StatusCode::CREATED,
        "a refusal stores nothing under its id: {stored}"
    );
}
