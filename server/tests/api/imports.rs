//! Clip imports: all or nothing by default, or the good lines with `?mode=skip`.

use axum::http::StatusCode;
use serde_json::json;

use crate::common::{ADMIN, TestApp, sample_clip};

/// Two good clips around a clip that fails validation and a line that is no JSON.
fn mixed_lines() -> String {
    let bad = sample_clip("bad").replace("\"fps\":10", "\"fps\":-1");
    format!("{}\n{bad}\nnot json\n{}\n", sample_clip("a"), sample_clip("b"))
}

#[tokio::test]
async fn an_atomic_import_with_bad_lines_imports_nothing_and_names_each_line() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let (status, body) = app
        .post_text(&format!("/api/v1/campaigns/{c}/clips"), ADMIN, mixed_lines())
        .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(body["imported"], 0);
    let errors = body["errors"].as_array().unwrap();
    assert_eq!(errors.len(), 2);
    assert_eq!(errors[0]["line"], 2);
    assert_eq!(errors[0]["message"], "body:2 (clip bad): fps: must be > 0, got -1");
    assert_eq!(errors[1]["line"], 3);
    let (_, aggregates) = app.get(&format!("/api/v1/campaigns/{c}/aggregates"), ADMIN).await;
    assert_eq!(aggregates.as_array().unwrap().len(), 0, "atomic: nothing imported");
}

#[tokio::test]
async fn a_skip_import_keeps_the_good_lines() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let (status, body) = app
        .post_text(&format!("/api/v1/campaigns/{c}/clips?mode=skip"), ADMIN, mixed_lines())
        .await;
    assert_eq!((status, body["imported"].clone()), (StatusCode::OK, json!(2)));
}

#[tokio::test]
async fn a_clip_id_already_in_the_campaign_is_reported() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let path = format!("/api/v1/campaigns/{c}/clips?mode=skip");
    assert_eq!(app.post_text(&path, ADMIN, sample_clip("a")).await.0, StatusCode::OK);
    let (_, body) = app.post_text(&path, ADMIN, sample_clip("a")).await;
    assert_eq!(
        body["errors"][0]["message"],
        "clip a: clip_id already imported in this campaign"
    );
}
