//! Invite links, joining, the join limiter and the admin token.

use axum::http::StatusCode;
use serde_json::json;

use crate::common::{ADMIN, TestApp};

/// A campaign's one-use invite token.
async fn one_use_invite(app: &TestApp) -> String {
    let c = app.campaign(json!({})).await;
    let (_, invite) = app
        .post(&format!("/api/v1/campaigns/{c}/invites?max_uses=1"), ADMIN, json!({}))
        .await;
    assert!(
        invite["url"]
            .as_str()
            .unwrap()
            .starts_with("http://scenerisk.test/join/"),
        "{invite}"
    );
    invite["invite_token"].as_str().unwrap().to_owned()
}

#[tokio::test]
async fn a_one_use_invite_admits_one_annotator() {
    let app = TestApp::new().await;
    let token = one_use_invite(&app).await;
    assert_eq!(app.post_join(&token, "one").await.0, StatusCode::CREATED);
    assert_eq!(app.post_join(&token, "two").await.0, StatusCode::FORBIDDEN, "used up");
}

#[tokio::test]
async fn a_forged_invite_is_unauthorized() {
    let app = TestApp::new().await;
    assert_eq!(app.post_join("forged", "three").await.0, StatusCode::UNAUTHORIZED);
}

#[tokio::test]
async fn a_started_server_keeps_the_stored_admin_token() {
    let app = TestApp::new().await;
    assert_eq!(
        scenerisk_server::auth::ensure_admin_token(app.state.db(), None)
            .await
            .unwrap(),
        scenerisk_server::auth::AdminToken::Stored,
        "an admin token exists"
    );
}

#[tokio::test]
async fn failed_joins_beyond_the_limit_are_refused_per_client() {
    let app = TestApp::new().await;
    let mut statuses = Vec::new();
    for _ in 0..scenerisk_server::JOINS_PER_MINUTE + 5 {
        statuses.push(app.post_join("forged", "x").await.0);
    }
    let limited = statuses.iter().filter(|s| **s == StatusCode::TOO_MANY_REQUESTS).count();
    assert_eq!(limited, 5, "{statuses:?}");
    assert!(
        statuses[..scenerisk_server::JOINS_PER_MINUTE as usize]
            .iter()
            .all(|s| *s == StatusCode::UNAUTHORIZED)
    );
}
