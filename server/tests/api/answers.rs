//! The reveal's answer is stored on its own, once, and exported beside the blind rating; the
//! watched time and the full-play setting are kept; `next` says whether a prediction is stored;
//! reads are compressed, writes are not.

use axum::body::Body;
use axum::http::{Request, StatusCode, header};
use serde_json::{Value, json};
use tower::ServiceExt;

use crate::common::{ADMIN, TestApp, blind_rating, uuid};

/// An app with one campaign of two clips and an annotator holding one of them: (app, campaign, token, clip).
async fn clip_held() -> (TestApp, i64, String, String) {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(c, 2).await;
    let token = app.annotator(c, "ann").await;
    let clip = app.next(&token).await.unwrap();
    (app, c, token, clip)
}

fn answer(clip: &str, yes: bool) -> Value {
    json!({"submission_id": uuid(), "clip_id": clip, "explains_risk": yes})
}

/// The exported rows of `clip` as (phase, explains_risk).
async fn exported(app: &TestApp, c: i64, clip: &str) -> Vec<(String, Value)> {
    let (status, rows) = app.get(&format!("/api/v1/campaigns/{c}/ratings"), ADMIN).await;
    assert_eq!(status, StatusCode::OK, "{rows}");
    rows.as_array()
        .unwrap()
        .iter()
        .filter(|r| r["clip_id"] == clip)
        .map(|r| (r["phase"].as_str().unwrap().to_owned(), r["explains_risk"].clone()))
        .collect()
}

#[tokio::test]
async fn an_answer_before_the_blind_rating_is_a_conflict() {
    let (app, _, token, clip) = clip_held().await;
    let (status, body) = app.post("/api/v1/answers", &token, answer(&clip, true)).await;
    assert_eq!(status, StatusCode::CONFLICT, "{body}");
}

#[tokio::test]
async fn an_answer_without_a_second_rating_is_exported_on_the_blind_row() {
    let (app, c, token, clip) = clip_held().await;
    assert_eq!(app.rate(&token, &clip, 1).await.0, StatusCode::CREATED);
    let (status, body) = app.post("/api/v1/answers", &token, answer(&clip, true)).await;
    assert_eq!(status, StatusCode::CREATED, "{body}");
    assert_eq!(exported(&app, c, &clip).await, vec![("blind".to_owned(), json!(true))]);
}

#[tokio::test]
async fn an_answer_sent_twice_is_stored_once() {
    let (app, _, token, clip) = clip_held().await;
    assert_eq!(app.rate(&token, &clip, 1).await.0, StatusCode::CREATED);
    let body = answer(&clip, false);
    let (first, stored) = app.post("/api/v1/answers", &token, body.clone()).await;
    let (again, replayed) = app.post("/api/v1/answers", &token, body).await;
    assert_eq!((first, again), (StatusCode::CREATED, StatusCode::OK));
    assert_eq!(stored, replayed, "the resend is answered with the stored row");
}

#[tokio::test]
async fn a_changed_answer_is_the_one_exported() {
    let (app, c, token, clip) = clip_held().await;
    assert_eq!(app.rate(&token, &clip, 1).await.0, StatusCode::CREATED);
    for yes in [true, false] {
        assert_eq!(
            app.post("/api/v1/answers", &token, answer(&clip, yes)).await.0,
            StatusCode::CREATED
        );
    }
    assert_eq!(exported(&app, c, &clip).await, vec![("blind".to_owned(), json!(false))]);
}

#[tokio::test]
async fn another_annotators_answer_id_is_a_conflict() {
    let (app, c, token, clip) = clip_held().await;
    assert_eq!(app.rate(&token, &clip, 1).await.0, StatusCode::CREATED);
    let body = answer(&clip, true);
    assert_eq!(
        app.post("/api/v1/answers", &token, body.clone()).await.0,
        StatusCode::CREATED
    );
    let other = app.annotator(c, "other").await;
    let theirs = app.next(&other).await.unwrap();
    assert_eq!(app.rate(&other, &theirs, 0).await.0, StatusCode::CREATED);
    let mut reused = body;
    reused["clip_id"] = json!(theirs);
    assert_eq!(
        app.post("/api/v1/answers", &other, reused).await.0,
        StatusCode::CONFLICT
    );
}

#[tokio::test]
async fn the_watched_time_is_stored_and_exported() {
    let (app, c, token, clip) = clip_held().await;
    let mut rating = blind_rating(&clip, -1);
    rating["watched_ms"] = json!(3600);
    let (status, stored) = app.post("/api/v1/ratings", &token, rating).await;
    assert_eq!(
        (status, stored["watched_ms"].clone()),
        (StatusCode::CREATED, json!(3600))
    );
    let (_, rows) = app
        .get(&format!("/api/v1/campaigns/{c}/ratings?format=csv"), ADMIN)
        .await;
    let csv = rows.as_str().unwrap();
    assert!(csv.lines().next().unwrap().ends_with(",watched_ms"), "{csv}");
    assert!(csv.lines().nth(1).unwrap().ends_with(",3600"), "{csv}");
}

#[tokio::test]
async fn a_negative_watched_time_is_refused() {
    let (app, _, token, clip) = clip_held().await;
    let mut rating = blind_rating(&clip, -1);
    rating["watched_ms"] = json!(-5);
    let (status, body) = app.post("/api/v1/ratings", &token, rating).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(
        body["error"]["message"].as_str().unwrap().starts_with("watched_ms:"),
        "{body}"
    );
}

#[tokio::test]
async fn a_campaign_keeps_its_full_play_setting() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"require_full_play": true})).await;
    let (_, campaign) = app.get(&format!("/api/v1/campaigns/{c}"), ADMIN).await;
    assert_eq!(campaign["require_full_play"], true);
    let plain = app.campaign(json!({})).await;
    let (_, campaign) = app.get(&format!("/api/v1/campaigns/{plain}"), ADMIN).await;
    assert_eq!(campaign["require_full_play"], false, "off by default");
}

#[tokio::test]
async fn next_says_whether_a_prediction_is_stored() {
    let (app, c, token, clip) = clip_held().await;
    let (_, held) = app.get("/api/v1/next", &token).await;
    assert_eq!(
        (held["clip_id"].as_str(), held["has_prediction"].clone()),
        (Some(clip.as_str()), json!(false))
    );
    let prediction = json!({"clip_id": clip, "risk": 0.3}).to_string();
    let (status, body) = app
        .post_text(&format!("/api/v1/campaigns/{c}/predictions"), ADMIN, prediction)
        .await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let (_, held) = app.get("/api/v1/next", &token).await;
    assert_eq!(held["has_prediction"], true, "the kept view is renewed: {held}");
}

/// The `Content-Encoding` of `request` sent with `Accept-Encoding: gzip`.
async fn encoding(app: &TestApp, request: Request<Body>) -> Option<String> {
    let response = app.router.clone().oneshot(request).await.unwrap();
    assert!(response.status().is_success(), "{:?}", response.status());
    response
        .headers()
        .get(header::CONTENT_ENCODING)
        .map(|v| v.to_str().unwrap().to_owned())
}

#[tokio::test]
async fn a_clip_from_next_is_sent_compressed() {
    let (app, _, token, _) = clip_held().await;
    let request = Request::get("/api/v1/next")
        .header(header::AUTHORIZATION, format!("Bearer {token}"))
        .header(header::ACCEPT_ENCODING, "gzip")
        .body(Body::empty())
        .unwrap();
    assert_eq!(encoding(&app, request).await.as_deref(), Some("gzip"));
}

#[tokio::test]
async fn a_join_that_returns_a_token_is_not_compressed() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let (_, invite) = app
        .post(&format!("/api/v1/campaigns/{c}/invites"), ADMIN, json!({}))
        .await;
    let body = json!({"invite_token": invite["invite_token"], "name": "a name long enough to be worth compressing"});
    let request = Request::post("/api/v1/join")
        .header(header::CONTENT_TYPE, "application/json")
        .header(header::ACCEPT_ENCODING, "gzip")
        .body(Body::from(body.to_string()))
        .unwrap();
    assert_eq!(encoding(&app, request).await, None);
}
