//! The operator's controls: invite links listed with their joins and revocable, annotators
//! revocable, the admin token replaced on start or rotated through the API.

use axum::http::StatusCode;
use scenerisk_server::{AppState, auth, router};
use serde_json::json;

use crate::common::{ADMIN, TestApp};

/// A campaign with one clip (overlap 1) and a fresh invite; (campaign, invite token, invite id).
async fn campaign_with_invite(app: &TestApp) -> (i64, String, String) {
    let c = app.campaign(json!({"overlap": 1, "gold_rate": 0.0})).await;
    app.import_clips(c, 1).await;
    let (status, invite) = app
        .post(&format!("/api/v1/campaigns/{c}/invites"), ADMIN, json!({}))
        .await;
    assert_eq!(status, StatusCode::CREATED, "{invite}");
    (
        c,
        invite["invite_token"].as_str().unwrap().to_owned(),
        invite["invite_id"].as_str().unwrap().to_owned(),
    )
}

#[tokio::test]
async fn the_invite_list_counts_each_links_joins_without_showing_the_token() {
    let app = TestApp::new().await;
    let (c, token, id) = campaign_with_invite(&app).await;
    for name in ["a", "b"] {
        assert_eq!(app.post_join(&token, name).await.0, StatusCode::CREATED);
    }
    let (status, list) = app.get(&format!("/api/v1/campaigns/{c}/invites"), ADMIN).await;
    assert_eq!(status, StatusCode::OK, "{list}");
    assert_eq!(
        list,
        json!([{"invite_id": id, "joins": 2, "max_uses": null,
        "created_at": list[0]["created_at"], "revoked_at": null}])
    );
    assert!(!list.to_string().contains(&token), "{list}");
}

#[tokio::test]
async fn a_revoked_invite_admits_nobody_and_says_so() {
    let app = TestApp::new().await;
    let (c, token, id) = campaign_with_invite(&app).await;
    let (status, body) = app
        .post(&format!("/api/v1/campaigns/{c}/invites/{id}/revoke"), ADMIN, json!({}))
        .await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let (status, body) = app.post_join(&token, "late").await;
    assert_eq!(status, StatusCode::FORBIDDEN);
    assert!(body["error"]["message"].as_str().unwrap().contains("revoked"), "{body}");
    let check = json!({"invite_token": token});
    assert_eq!(
        app.post("/api/v1/invites/check", "", check).await.0,
        StatusCode::FORBIDDEN
    );
}

#[tokio::test]
async fn a_revoked_annotator_is_locked_out_its_lease_freed_and_its_ratings_kept() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"overlap": 1, "gold_rate": 0.0})).await;
    let clips = app.import_clips(c, 2).await;
    let gone = app.annotator(c, "gone").await;
    let rated = app.next(&gone).await.unwrap();
    assert_eq!(app.rate(&gone, &rated, 2).await.0, StatusCode::CREATED);
    let held = app.next(&gone).await.unwrap();
    let (_, me) = app.get("/api/v1/me", &gone).await;
    let path = format!("/api/v1/campaigns/{c}/annotators/{}/revoke", me["annotator_id"]);
    let (status, body) = app.post(&path, ADMIN, json!({})).await;
    assert_eq!(
        (status, &body["released_leases"]),
        (StatusCode::OK, &json!(1)),
        "{body}"
    );
    assert_eq!(app.get("/api/v1/me", &gone).await.0, StatusCode::UNAUTHORIZED);
    let other = app.annotator(c, "other").await;
    assert_eq!(
        app.next(&other).await.as_deref(),
        Some(held.as_str()),
        "the lease was freed"
    );
    let (_, aggregates) = app.get(&format!("/api/v1/campaigns/{c}/aggregates"), ADMIN).await;
    let kept = aggregates
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["clip_id"] == rated.as_str());
    assert_eq!(kept.unwrap()["n"], 1, "{aggregates}");
    assert_eq!(clips.len(), 2);
}

#[tokio::test]
async fn a_rotated_admin_token_replaces_the_old_one() {
    let app = TestApp::new().await;
    let (status, body) = app.post("/api/v1/admin/rotate-token", ADMIN, json!({})).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let new = body["admin_token"].as_str().unwrap();
    assert_eq!(app.get("/api/v1/campaigns", ADMIN).await.0, StatusCode::UNAUTHORIZED);
    assert_eq!(app.get("/api/v1/campaigns", new).await.0, StatusCode::OK);
}

#[tokio::test]
async fn starting_with_a_new_admin_token_retires_the_stored_one() {
    let mut restarted = TestApp::new().await;
    auth::ensure_admin_token(restarted.state.db(), Some("the-new-admin-token"))
        .await
        .unwrap();
    // A restarted server: a fresh state (and token memory) over the same database.
    let state = AppState::new(restarted.state.db().clone(), "http://scenerisk.test", 20);
    restarted.router = router(state, None);
    assert_eq!(
        restarted.get("/api/v1/campaigns", ADMIN).await.0,
        StatusCode::UNAUTHORIZED
    );
    assert_eq!(
        restarted.get("/api/v1/campaigns", "the-new-admin-token").await.0,
        StatusCode::OK
    );
}

#[tokio::test]
async fn successful_joins_from_one_client_are_limited_too() {
    let app = TestApp::new().await;
    let (_, token, _) = campaign_with_invite(&app).await;
    let mut statuses = Vec::new();
    for i in 0..scenerisk_server::SUCCESSFUL_JOINS_PER_MINUTE + 2 {
        statuses.push(app.post_join(&token, &format!("member {i}")).await.0);
    }
    let limited = statuses.iter().filter(|s| **s == StatusCode::TOO_MANY_REQUESTS).count();
    assert_eq!(limited, 2, "{statuses:?}");
}
