//! `POST /api/v1/invites/check`: what the join page asks before showing the form.

mod common;

use axum::body::Body;
use axum::http::StatusCode;
use common::{ADMIN, TestApp};
use serde_json::{Value, json};

async fn check(app: &TestApp, token: &str) -> (StatusCode, Value) {
    let body = Body::from(json!({"invite_token": token}).to_string());
    app.send("POST", "/api/v1/invites/check", None, Some(body), "application/json")
        .await
}

#[tokio::test]
async fn an_invite_is_checked_without_being_used() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"name": "phones"})).await;
    let (_, invite) = app
        .post(&format!("/api/v1/campaigns/{c}/invites?max_uses=1"), ADMIN, json!({}))
        .await;
    let token = invite["invite_token"].as_str().unwrap();
    for _ in 0..2 {
        assert_eq!(
            check(&app, token).await,
            (StatusCode::OK, json!({"campaign": "phones", "uses_left": 1})),
            "checking uses nothing up"
        );
    }
    assert_eq!(app.post_join(token, "one").await.0, StatusCode::CREATED);
    let (status, body) = check(&app, token).await;
    assert_eq!(status, StatusCode::FORBIDDEN, "{body}");
    assert_eq!(body["error"]["message"], "this invite link has been used up");
    let (status, body) = check(&app, "forged").await;
    assert_eq!(status, StatusCode::UNAUTHORIZED, "{body}");
    assert_eq!(body["error"]["message"], "unknown invite token");
    let (_, open) = app
        .post(&format!("/api/v1/campaigns/{c}/invites"), ADMIN, json!({}))
        .await;
    let (status, body) = check(&app, open["invite_token"].as_str().unwrap()).await;
    assert_eq!(
        (status, body["uses_left"].clone()),
        (StatusCode::OK, Value::Null),
        "unlimited"
    );
}

#[tokio::test]
async fn unknown_invites_count_against_the_join_limit() {
    let app = TestApp::new().await;
    for _ in 0..scenerisk_server::JOINS_PER_MINUTE {
        assert_eq!(check(&app, "forged").await.0, StatusCode::UNAUTHORIZED);
    }
    let (status, body) = check(&app, "forged").await;
    assert_eq!(status, StatusCode::TOO_MANY_REQUESTS, "{body}");
    assert_eq!(
        app.post_join("forged", "x").await.0,
        StatusCode::TOO_MANY_REQUESTS,
        "one budget"
    );
}
