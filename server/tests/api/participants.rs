//! Participants from crowd platforms: ids from the study link, resuming by id.

use axum::http::StatusCode;
use serde_json::json;

use crate::common::{ADMIN, TestApp};

/// Prolific's three ids for participant `pid`.
fn prolific(pid: &str) -> serde_json::Value {
    json!({"external_id": pid, "study_id": "study-1", "session_id": format!("session-{pid}")})
}

#[tokio::test]
async fn joining_again_with_the_same_external_id_resumes_the_annotator() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(c, 3).await;
    let invite = app.invite(c, "").await;
    let (status, first) = app.join_with(&invite, prolific("5f0a")).await;
    assert_eq!(status, StatusCode::CREATED, "{first}");
    assert_eq!(
        (first["resumed"].as_bool(), first["name"].as_str()),
        (Some(false), Some("5f0a"))
    );
    let held = app.next(first["token"].as_str().unwrap()).await.unwrap();
    let (status, again) = app.join_with(&invite, prolific("5f0a")).await;
    assert_eq!(status, StatusCode::OK, "{again}");
    assert_eq!(again["resumed"], true);
    assert_eq!(again["annotator_id"], first["annotator_id"], "the same annotator");
    assert_ne!(again["token"], first["token"], "a fresh token");
    let token = again["token"].as_str().unwrap();
    assert_eq!(app.next(token).await.as_deref(), Some(held.as_str()), "its held clip");
    assert_eq!(app.rate(token, &held, 1).await.0, StatusCode::CREATED);
    assert_eq!(
        app.get("/api/v1/me", first["token"].as_str().unwrap()).await.0,
        StatusCode::OK,
        "the earlier token stays valid"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn two_racing_joins_with_one_external_id_make_one_annotator() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let invite = app.invite(c, "").await;
    let (a, b) = tokio::join!(
        app.join_with(&invite, prolific("racer")),
        app.join_with(&invite, prolific("racer"))
    );
    let mut statuses = [a.0.as_u16(), b.0.as_u16()];
    statuses.sort_unstable();
    assert_eq!(statuses, [200, 201], "{} {}", a.1, b.1);
    assert_eq!(a.1["annotator_id"], b.1["annotator_id"]);
    let (_, people) = app.get(&format!("/api/v1/campaigns/{c}/annotators"), ADMIN).await;
    assert_eq!(people.as_array().unwrap().len(), 1, "{people}");
}

#[tokio::test]
async fn a_resume_uses_no_invite_slot() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let invite = app.invite(c, "?max_uses=1").await;
    assert_eq!(app.join_with(&invite, prolific("only")).await.0, StatusCode::CREATED);
    assert_eq!(
        app.join_with(&invite, prolific("only")).await.0,
        StatusCode::OK,
        "resumed"
    );
    assert_eq!(
        app.join_with(&invite, prolific("other")).await.0,
        StatusCode::FORBIDDEN,
        "a new participant needs a slot"
    );
}

#[tokio::test]
async fn one_external_id_in_two_campaigns_is_two_annotators() {
    let app = TestApp::new().await;
    let (c1, c2) = (app.campaign(json!({})).await, app.campaign(json!({})).await);
    let (_, one) = app.join_with(&app.invite(c1, "").await, prolific("same")).await;
    let (status, two) = app.join_with(&app.invite(c2, "").await, prolific("same")).await;
    assert_eq!(status, StatusCode::CREATED, "{two}");
    assert_ne!(one["annotator_id"], two["annotator_id"]);
}

#[tokio::test]
async fn an_unfilled_placeholder_id_is_refused_by_name() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let invite = app.invite(c, "").await;
    let (status, body) = app
        .join_with(&invite, json!({"external_id": "{{%PROLIFIC_PID%}}"}))
        .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(
        body["error"]["message"].as_str().unwrap().starts_with("external_id:"),
        "{body}"
    );
    let long = "x".repeat(129);
    let (status, body) = app.join_with(&invite, json!({"session_id": long})).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(
        body["error"]["message"].as_str().unwrap().starts_with("session_id:"),
        "{body}"
    );
}

#[tokio::test]
async fn a_revoked_participant_cannot_resume() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let invite = app.invite(c, "").await;
    let (_, joined) = app.join_with(&invite, prolific("gone")).await;
    let id = joined["annotator_id"].as_i64().unwrap();
    let (status, _) = app
        .post(
            &format!("/api/v1/campaigns/{c}/annotators/{id}/revoke"),
            ADMIN,
            json!({}),
        )
        .await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(app.join_with(&invite, prolific("gone")).await.0, StatusCode::FORBIDDEN);
}

#[tokio::test]
async fn the_annotators_report_lists_external_ids() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let invite = app.invite(c, "").await;
    app.join_with(&invite, prolific("listed")).await;
    app.join_with(&invite, json!({"name": "no id"})).await;
    let (_, people) = app.get(&format!("/api/v1/campaigns/{c}/annotators"), ADMIN).await;
    let ids: Vec<_> = people
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["external_id"].clone())
        .collect();
    assert_eq!(ids, [json!("listed"), json!(null)]);
}
