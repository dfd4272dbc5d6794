//! Attention checks: gold clips marked as such, scored apart from gold accuracy; failing the
//! campaign's limit of them pauses (screens out) a participant.

use axum::http::StatusCode;
use serde_json::{Value, json};

use crate::common::{ADMIN, TestApp};

/// A campaign whose first two of six clips are attention checks (answer +2) and the third a
/// plain gold clip (answer -2); `settings` added.
async fn with_checks(settings: Value) -> (TestApp, i64, Vec<String>) {
    let app = TestApp::new().await;
    let mut body = json!({"gold_rate": 0.0});
    body.as_object_mut()
        .unwrap()
        .extend(settings.as_object().unwrap().clone());
    let c = app.campaign(body).await;
    let ids = app.import_clips(c, 6).await;
    let marks = json!([
        {"clip_id": ids[0], "value": 2, "attention": true},
        {"clip_id": ids[1], "value": 2, "attention": true},
        {"clip_id": ids[2], "value": -2},
    ]);
    let (status, body) = app.post(&format!("/api/v1/campaigns/{c}/gold"), ADMIN, marks).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    (app, c, ids)
}

/// Rates the three gold clips as `token` (the first three assignments, in the annotator's own
/// order): attention checks with `check`, the gold clip right; stops early once `next` refuses
/// (paused).
async fn rate_gold(app: &TestApp, token: &str, ids: &[String], check: i64) {
    for _ in 0..3 {
        let (status, next) = app.get("/api/v1/next", token).await;
        if status == StatusCode::FORBIDDEN {
            return;
        }
        let clip = next["clip_id"].as_str().unwrap().to_owned();
        let value = if clip == ids[2] { -2 } else { check };
        assert_eq!(app.rate(token, &clip, value).await.0, StatusCode::CREATED);
    }
}

#[tokio::test]
async fn attention_checks_are_reported_apart_from_gold_accuracy() {
    let (app, c, ids) = with_checks(json!({})).await;
    let token = app.annotator(c, "p").await;
    rate_gold(&app, &token, &ids, -2).await;
    let (_, rows) = app.get(&format!("/api/v1/campaigns/{c}/participants"), ADMIN).await;
    let row = &rows[0];
    assert_eq!(
        (row["gold_rated"].as_u64(), row["gold_score"].as_f64()),
        (Some(1), Some(1.0)),
        "{row}"
    );
    assert_eq!(
        (row["attention_rated"].as_u64(), row["attention_failed"].as_u64()),
        (Some(2), Some(2))
    );
    assert!(
        row["reasons"]
            .as_str()
            .unwrap()
            .contains("failed 2 of 2 attention checks"),
        "{row}"
    );
    let (_, people) = app.get(&format!("/api/v1/campaigns/{c}/annotators"), ADMIN).await;
    assert_eq!(
        people[0]["gold_rated"], 1,
        "the annotators report's gold score leaves them out too"
    );
}

#[tokio::test]
async fn failing_the_limit_of_attention_checks_screens_a_participant_out() {
    let (app, c, ids) = with_checks(json!({"attention_fail_limit": 2, "quota": 3, "completion_code": "C"})).await;
    let token = app.annotator(c, "careless").await;
    rate_gold(&app, &token, &ids, -2).await;
    let (_, me) = app.get("/api/v1/me", &token).await;
    assert_eq!(
        (me["state"].as_str(), &me["completion_code"]),
        (Some("screened_out"), &Value::Null),
        "{me}"
    );
    assert_eq!(app.get("/api/v1/next", &token).await.0, StatusCode::FORBIDDEN, "paused");
}

#[tokio::test]
async fn passing_attention_checks_keeps_a_participant_rating() {
    let (app, c, ids) = with_checks(json!({"attention_fail_limit": 1})).await;
    let token = app.annotator(c, "careful").await;
    rate_gold(&app, &token, &ids, 2).await;
    assert!(app.next(&token).await.is_some());
}
