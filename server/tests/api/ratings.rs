//! Ratings are stored once per submission id and never overwritten.

use axum::http::StatusCode;
use serde_json::json;

use crate::common::{ADMIN, TestApp, blind_rating, uuid};

/// An app with one campaign of three clips and an annotator holding its first clip.
async fn holding_a_clip() -> (TestApp, i64, String, String) {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(c, 3).await;
    let token = app.annotator(c, "ann").await;
    let clip = app.next(&token).await.unwrap();
    (app, c, token, clip)
}

#[tokio::test]
async fn a_resent_rating_answers_with_the_stored_row() {
    let (app, _, token, clip) = holding_a_clip().await;
    let body = blind_rating(&clip, 1);
    let (first, stored) = app.post("/api/v1/ratings", &token, body.clone()).await;
    assert_eq!(first, StatusCode::CREATED, "{stored}");
    let (again, replay) = app.post("/api/v1/ratings", &token, body).await;
    assert_eq!((again, replay), (StatusCode::OK, stored));
    assert_eq!(app.rating_rows().await, 1);
}

#[tokio::test]
async fn a_resend_after_a_restart_finds_the_stored_row() {
    let (app, _, token, clip) = holding_a_clip().await;
    let body = blind_rating(&clip, 1);
    let (_, stored) = app.post("/api/v1/ratings", &token, body.clone()).await;
    // The stored submission ids are reloaded from the database, as after a restart.
    app.state.write_lock().await.clear();
    let (again, replay) = app.post("/api/v1/ratings", &token, body).await;
    assert_eq!((again, replay), (StatusCode::OK, stored));
    assert_eq!(app.rating_rows().await, 1);
}

#[tokio::test]
async fn another_annotator_of_another_campaign_cannot_reuse_a_submission_id() {
    let (app, _, token, clip) = holding_a_clip().await;
    let body = blind_rating(&clip, 1);
    assert_eq!(
        app.post("/api/v1/ratings", &token, body.clone()).await.0,
        StatusCode::CREATED
    );
    let other_campaign = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(other_campaign, 1).await;
    let other = app.annotator(other_campaign, "other").await;
    let other_clip = app.next(&other).await.unwrap();
    let reused = json!({"submission_id": body["submission_id"], "clip_id": other_clip, "value": 0, "phase": "blind"});
    let (status, err) = app.post("/api/v1/ratings", &other, reused).await;
    assert_eq!(status, StatusCode::CONFLICT, "{err}");
    assert_eq!(app.rating_rows().await, 1);
}

#[tokio::test]
async fn a_second_blind_rating_of_a_clip_without_supersedes_is_a_conflict() {
    let (app, _, token, clip) = holding_a_clip().await;
    assert_eq!(app.rate(&token, &clip, 1).await.0, StatusCode::CREATED);
    let (status, err) = app.rate(&token, &clip, -1).await;
    assert_eq!(status, StatusCode::CONFLICT, "{err}");
    assert_eq!(app.rating_rows().await, 1);
}

#[tokio::test]
async fn a_correction_keeps_the_history_and_only_it_counts() {
    let (app, c, token, clip) = holding_a_clip().await;
    let (_, stored) = app.post("/api/v1/ratings", &token, blind_rating(&clip, 1)).await;
    let fix =
        json!({"submission_id": uuid(), "clip_id": clip, "value": -1, "phase": "blind", "supersedes": stored["id"]});
    let (status, corrected) = app.post("/api/v1/ratings", &token, fix).await;
    assert_eq!(status, StatusCode::CREATED, "{corrected}");
    assert_eq!(app.rating_rows().await, 2, "the corrected rating is kept");
    let (_, aggregates) = app.get(&format!("/api/v1/campaigns/{c}/aggregates"), ADMIN).await;
    let row = aggregates
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["clip_id"] == clip.as_str())
        .unwrap()
        .clone();
    assert_eq!(
        (row["n"].clone(), row["mean"].clone()),
        (json!(1), json!(-1.0)),
        "only the correction counts"
    );
}
