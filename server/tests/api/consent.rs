//! Consent: accepted before any clip, stored with its time; declining ends the study.

use axum::http::StatusCode;
use serde_json::{Value, json};

use crate::common::{ADMIN, TestApp};

/// A campaign with consent text and a return URL, two clips, and one annotator's token.
async fn with_consent() -> (TestApp, i64, String) {
    let app = TestApp::new().await;
    let c = app
        .campaign(json!({"gold_rate": 0.0, "consent_text": "I agree to take part.",
            "returned_url": "https://app.prolific.com/submissions/complete?cc=RETURNED"}))
        .await;
    app.import_clips(c, 2).await;
    let token = app.annotator(c, "p").await;
    (app, c, token)
}

#[tokio::test]
async fn no_clip_is_handed_out_before_consent() {
    let (app, _, token) = with_consent().await;
    let (status, body) = app.get("/api/v1/next", &token).await;
    assert_eq!(
        (status, body["error"]["code"].as_str()),
        (StatusCode::FORBIDDEN, Some("consent_required")),
        "{body}"
    );
    let (_, me) = app.get("/api/v1/me", &token).await;
    assert_eq!(me["state"], "consent", "{me}");
}

#[tokio::test]
async fn accepting_is_stored_with_its_time_and_opens_the_clips() {
    let (app, c, token) = with_consent().await;
    assert_eq!(
        app.get("/api/v1/next", &token).await.0,
        StatusCode::FORBIDDEN,
        "the ledger is loaded"
    );
    let (status, me) = app.post("/api/v1/consent", &token, json!({"accept": true})).await;
    assert_eq!(status, StatusCode::OK, "{me}");
    assert_eq!(me["state"], "rating");
    assert!(me["consented_at"].is_i64(), "{me}");
    assert!(app.next(&token).await.is_some());
    let (_, rows) = app.get(&format!("/api/v1/campaigns/{c}/participants"), ADMIN).await;
    assert_eq!(rows[0]["consented_at"], me["consented_at"], "in the payment report");
}

#[tokio::test]
async fn declining_ends_the_study_with_the_return_url() {
    let (app, _, token) = with_consent().await;
    let (_, me) = app.post("/api/v1/consent", &token, json!({"accept": false})).await;
    assert_eq!(me["state"], "declined", "{me}");
    assert_eq!(
        me["returned_url"],
        "https://app.prolific.com/submissions/complete?cc=RETURNED"
    );
    assert_eq!(
        (&me["consented_at"], &me["completion_code"]),
        (&Value::Null, &Value::Null)
    );
    let (_, me) = app.post("/api/v1/consent", &token, json!({"accept": true})).await;
    assert_eq!(me["state"], "declined", "the first answer stands");
    assert_eq!(app.get("/api/v1/next", &token).await.0, StatusCode::FORBIDDEN);
}

#[tokio::test]
async fn a_campaign_without_consent_text_takes_no_answer() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let token = app.annotator(c, "p").await;
    assert_eq!(
        app.post("/api/v1/consent", &token, json!({"accept": true})).await.0,
        StatusCode::CONFLICT
    );
    let (status, body) = app
        .post("/api/v1/campaigns", ADMIN, json!({"name": "x", "consent_text": "  "}))
        .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(
        body["error"]["message"].as_str().unwrap().starts_with("consent_text:"),
        "{body}"
    );
}
