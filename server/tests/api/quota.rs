//! Crowd studies: the quota, the completion code (only once finished), the time limit and the
//! screened-out end.

use axum::http::StatusCode;
use serde_json::{Value, json};

use crate::common::{ADMIN, TestApp};

/// A study of `clips` plain clips with quota `quota`, code `CODE-42` and a completion URL.
async fn study(clips: usize, quota: i64) -> (TestApp, i64) {
    let app = TestApp::new().await;
    let c = app
        .campaign(
            json!({"gold_rate": 0.0, "overlap": 1, "quota": quota, "completion_code": "CODE-42",
            "completion_url": "https://app.prolific.com/submissions/complete?cc=CODE-42"}),
        )
        .await;
    app.import_clips(c, clips).await;
    (app, c)
}

/// Rates `n` clips as `token`, each the clip `next` hands out.
async fn rate_clips(app: &TestApp, token: &str, n: usize) {
    for _ in 0..n {
        let clip = app.next(token).await.expect("a clip");
        assert_eq!(app.rate(token, &clip, 1).await.0, StatusCode::CREATED);
    }
}

#[tokio::test]
async fn next_says_done_once_the_quota_is_rated() {
    let (app, c) = study(5, 2).await;
    let token = app.annotator(c, "p").await;
    rate_clips(&app, &token, 2).await;
    let (status, body) = app.get("/api/v1/next", &token).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(
        (body["done"].as_bool(), body["state"].as_str()),
        (Some(true), Some("finished")),
        "{body}"
    );
}

#[tokio::test]
async fn the_last_clip_of_the_quota_is_not_prefetched_beyond_it() {
    let (app, c) = study(5, 2).await;
    let token = app.annotator(c, "p").await;
    rate_clips(&app, &token, 1).await;
    let held = app.next(&token).await.unwrap();
    let (_, body) = app.get(&format!("/api/v1/next?skip={held}"), &token).await;
    assert_eq!(
        (body["done"].as_bool(), body["state"].as_str()),
        (Some(true), Some("rating")),
        "{body}"
    );
    let (_, me) = app.get("/api/v1/me", &token).await;
    assert_eq!(
        (me["state"].as_str(), me["completion_code"].as_str()),
        (Some("rating"), None),
        "{me}"
    );
}

#[tokio::test]
async fn the_code_is_given_only_after_the_quota() {
    let (app, c) = study(5, 2).await;
    let token = app.annotator(c, "p").await;
    rate_clips(&app, &token, 1).await;
    let (_, me) = app.get("/api/v1/me", &token).await;
    assert_eq!(
        (me["rated"].as_i64(), me["state"].as_str()),
        (Some(1), Some("rating")),
        "{me}"
    );
    assert_eq!(
        (&me["completion_code"], &me["completion_url"]),
        (&Value::Null, &Value::Null)
    );
    let (_, campaign) = app.get(&format!("/api/v1/campaigns/{c}"), &token).await;
    assert_eq!(
        campaign["completion_code"],
        Value::Null,
        "not through the campaign either: {campaign}"
    );
    rate_clips(&app, &token, 1).await;
    let (_, me) = app.get("/api/v1/me", &token).await;
    assert_eq!(
        (me["state"].as_str(), me["completion_code"].as_str()),
        (Some("finished"), Some("CODE-42")),
        "{me}"
    );
    assert_eq!(
        me["completion_url"],
        "https://app.prolific.com/submissions/complete?cc=CODE-42"
    );
}

#[tokio::test]
async fn the_automatic_redirect_comes_with_the_code_only() {
    let app = TestApp::new().await;
    let c = app
        .campaign(json!({"gold_rate": 0.0, "quota": 1, "completion_code": "GO",
            "completion_url": "https://app.prolific.com/submissions/complete?cc=GO", "completion_redirect_seconds": 5}))
        .await;
    app.import_clips(c, 2).await;
    let token = app.annotator(c, "p").await;
    let (_, me) = app.get("/api/v1/me", &token).await;
    assert_eq!(me["redirect_seconds"], Value::Null, "{me}");
    rate_clips(&app, &token, 1).await;
    let (_, me) = app.get("/api/v1/me", &token).await;
    assert_eq!(
        (me["completion_code"].as_str(), me["redirect_seconds"].as_i64()),
        (Some("GO"), Some(5)),
        "{me}"
    );
    let (status, body) = app
        .post(
            "/api/v1/campaigns",
            ADMIN,
            json!({"name": "x", "completion_redirect_seconds": 5}),
        )
        .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .starts_with("completion_redirect_seconds:"),
        "{body}"
    );
}

#[tokio::test]
async fn a_study_with_nothing_left_finishes_the_participant() {
    let (app, c) = study(2, 10).await;
    let token = app.annotator(c, "p").await;
    rate_clips(&app, &token, 2).await;
    let (_, body) = app.get("/api/v1/next", &token).await;
    assert_eq!(body["state"], "finished", "{body}");
    let (_, me) = app.get("/api/v1/me", &token).await;
    assert_eq!(me["completion_code"], "CODE-42", "{me}");
}

#[tokio::test]
async fn a_participant_screened_out_by_gold_gets_the_message_and_no_code() {
    let app = TestApp::new().await;
    let c = app
        .campaign(
            json!({"gold_rate": 0.0, "gold_pause_below": 0.5, "quota": 3, "completion_code": "NOPE",
            "screened_out_message": "Thanks; please return the study."}),
        )
        .await;
    let ids = app.import_clips(c, 6).await;
    let gold: Vec<Value> = ids[..3].iter().map(|id| json!({"clip_id": id, "value": 2})).collect();
    assert_eq!(
        app.post(&format!("/api/v1/campaigns/{c}/gold"), ADMIN, Value::Array(gold))
            .await
            .0,
        StatusCode::OK
    );
    let token = app.annotator(c, "careless").await;
    for _ in 0..3 {
        let clip = app.next(&token).await.unwrap();
        assert_eq!(app.rate(&token, &clip, -2).await.0, StatusCode::CREATED);
    }
    let (_, me) = app.get("/api/v1/me", &token).await;
    assert_eq!(me["state"], "screened_out", "{me}");
    assert_eq!(me["message"], "Thanks; please return the study.");
    assert_eq!(me["completion_code"], Value::Null, "the quota was rated, but no code");
}

#[tokio::test]
async fn the_time_limit_ends_the_study_without_a_code() {
    let app = TestApp::new().await;
    let c = app
        .campaign(json!({"gold_rate": 0.0, "quota": 3, "time_limit_minutes": 1, "completion_code": "LATE"}))
        .await;
    app.import_clips(c, 4).await;
    let token = app.annotator(c, "slow").await;
    // The annotator joined two minutes ago (before the campaign's ledger was first loaded).
    sqlx::query("UPDATE annotators SET created_at = created_at - 120000")
        .execute(&app.state.db().pool)
        .await
        .unwrap();
    let (_, body) = app.get("/api/v1/next", &token).await;
    assert_eq!(
        (body["done"].as_bool(), body["state"].as_str()),
        (Some(true), Some("time_up")),
        "{body}"
    );
    let (_, me) = app.get("/api/v1/me", &token).await;
    assert_eq!(
        (me["state"].as_str(), &me["completion_code"]),
        (Some("time_up"), &Value::Null)
    );
}

#[tokio::test]
async fn study_settings_out_of_bounds_are_refused_by_name() {
    let app = TestApp::new().await;
    for (setting, field) in [
        (json!({"quota": 0}), "quota"),
        (json!({"time_limit_minutes": 20000}), "time_limit_minutes"),
        (json!({"completion_code": "has space"}), "completion_code"),
        (json!({"completion_url": "javascript:alert(1)"}), "completion_url"),
    ] {
        let mut body = json!({"name": "study"});
        body.as_object_mut()
            .unwrap()
            .extend(setting.as_object().unwrap().clone());
        let (status, answer) = app.post("/api/v1/campaigns", ADMIN, body).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{setting}");
        let message = answer["error"]["message"].as_str().unwrap();
        assert!(message.starts_with(&format!("{field}:")), "{message}");
    }
}
