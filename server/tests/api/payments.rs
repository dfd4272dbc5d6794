//! The payment report: per participant, ids, work, times and the approve/review suggestion.

use axum::http::StatusCode;
use serde_json::{Value, json};

use crate::common::{ADMIN, TestApp};

/// A study of 8 plain clips, quota `quota`, with a completion code.
async fn study(quota: i64) -> (TestApp, i64, String) {
    let app = TestApp::new().await;
    let c = app
        .campaign(json!({"gold_rate": 0.0, "quota": quota, "completion_code": "PAY-1"}))
        .await;
    app.import_clips(c, 8).await;
    let invite = app.invite(c, "").await;
    (app, c, invite)
}

/// Joins as Prolific participant `pid`; its token.
async fn participant(app: &TestApp, invite: &str, pid: &str) -> String {
    let ids = json!({"external_id": pid, "study_id": "STUDY", "session_id": format!("S-{pid}")});
    let (_, joined) = app.join_with(invite, ids).await;
    joined["token"].as_str().unwrap().to_owned()
}

/// Rates the clips `next` hands out with `values`, in order.
async fn rate_values(app: &TestApp, token: &str, values: &[i64]) {
    for &value in values {
        let clip = app.next(token).await.unwrap();
        assert_eq!(app.rate(token, &clip, value).await.0, StatusCode::CREATED);
    }
}

/// The report's JSON rows.
async fn report(app: &TestApp, c: i64) -> Vec<Value> {
    let (status, rows) = app.get(&format!("/api/v1/campaigns/{c}/participants"), ADMIN).await;
    assert_eq!(status, StatusCode::OK, "{rows}");
    rows.as_array().unwrap().clone()
}

#[tokio::test]
async fn a_finished_participant_is_reported_with_ids_times_and_approve() {
    let (app, c, invite) = study(2).await;
    let token = participant(&app, &invite, "PID1").await;
    rate_values(&app, &token, &[1, -1]).await;
    let (_, me) = app.get("/api/v1/me", &token).await;
    assert_eq!(me["completion_code"], "PAY-1");
    let rows = report(&app, c).await;
    let row = &rows[0];
    assert_eq!(
        (&row["external_id"], &row["study_id"], &row["session_id"]),
        (&json!("PID1"), &json!("STUDY"), &json!("S-PID1"))
    );
    assert_eq!(
        (row["blind_ratings"].as_u64(), row["total_time_on_task_ms"].as_i64()),
        (Some(2), Some(8400))
    );
    assert_eq!(row["median_time_on_task_ms"], 4200);
    assert!(row["completed_at"].is_i64() && row["code_shown_at"].is_i64(), "{row}");
    assert!(row["started_at"].as_i64().unwrap() <= row["completed_at"].as_i64().unwrap());
    assert_eq!(
        (row["suggestion"].as_str(), row["reasons"].as_str()),
        (Some("approve"), Some(""))
    );
}

#[tokio::test]
async fn an_unfinished_participant_is_flagged_for_review() {
    let (app, c, invite) = study(3).await;
    let token = participant(&app, &invite, "PID2").await;
    rate_values(&app, &token, &[0]).await;
    let row = &report(&app, c).await[0];
    assert_eq!(
        (row["suggestion"].as_str(), row["reasons"].as_str()),
        (Some("review"), Some("did not finish"))
    );
    assert_eq!(row["code_shown_at"], Value::Null);
}

#[tokio::test]
async fn straight_lining_is_flagged_for_review() {
    let (app, c, invite) = study(5).await;
    let token = participant(&app, &invite, "PID3").await;
    rate_values(&app, &token, &[2, 2, 2, 2, 2]).await;
    app.get("/api/v1/me", &token).await;
    let row = &report(&app, c).await[0];
    assert_eq!(row["straight_lined"], true);
    assert_eq!(
        (row["suggestion"].as_str(), row["reasons"].as_str()),
        (Some("review"), Some("the same value on every clip"))
    );
}

#[tokio::test]
async fn the_payment_report_comes_as_csv() {
    let (app, c, invite) = study(2).await;
    participant(&app, &invite, "PID4").await;
    let (status, text) = app
        .get(&format!("/api/v1/campaigns/{c}/participants?format=csv"), ADMIN)
        .await;
    assert_eq!(status, StatusCode::OK);
    let text = text.as_str().unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with("annotator_id,name,external_id,study_id,session_id,blind_ratings,"),
        "{header}"
    );
    assert!(header.ends_with(",suggestion,reasons"), "{header}");
    let row = lines.next().unwrap();
    assert!(
        row.contains(",PID4,STUDY,S-PID4,0,") && row.ends_with(",review,did not finish"),
        "{row}"
    );
}

#[tokio::test]
async fn the_payment_report_is_for_the_owner_only() {
    let (app, c, invite) = study(2).await;
    let token = participant(&app, &invite, "PID5").await;
    let (status, _) = app.get(&format!("/api/v1/campaigns/{c}/participants"), &token).await;
    assert_eq!(status, StatusCode::FORBIDDEN);
}
