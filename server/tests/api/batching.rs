//! Requests that share one group-commit batch keep every rating rule.

use axum::http::StatusCode;
use serde_json::json;

use crate::common::{TestApp, blind_rating, uuid};

/// What one batch of four concurrent sends left: the app, the annotator, its two clips, and the
/// status of the revealed rating sent with them.
struct Batch {
    app: TestApp,
    token: String,
    first: String,
    second: String,
    revealed: StatusCode,
}

/// Sends, at once, a blind rating of the first clip twice (one resend), a blind rating of the
/// second clip and a revealed rating of the first; checks each answer.
async fn one_batch() -> Batch {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(c, 4).await;
    let token = app.annotator(c, "ann").await;
    let first = app.next(&token).await.unwrap();
    let (_, second) = app.get(&format!("/api/v1/next?skip={first}"), &token).await;
    let second = second["clip_id"].as_str().unwrap().to_owned();
    let a = blind_rating(&first, 2);
    let revealed = json!({"submission_id": uuid(), "clip_id": first, "value": 1, "phase": "revealed"});
    // Sent together, these share a group-commit batch (in some order): the resend must find the
    // first send whether it is still queued or already written, and the revealed rating must see
    // the blind one if it comes after it.
    let (a1, a2, b, after) = tokio::join!(
        app.post("/api/v1/ratings", &token, a.clone()),
        app.post("/api/v1/ratings", &token, a),
        app.post("/api/v1/ratings", &token, blind_rating(&second, 2)),
        app.post("/api/v1/ratings", &token, revealed),
    );
    let mut sends = [a1.0, a2.0];
    sends.sort();
    assert_eq!(sends, [StatusCode::OK, StatusCode::CREATED], "{} / {}", a1.1, a2.1);
    assert_eq!(a1.1, a2.1, "the resend answers with the stored row");
    assert_eq!(b.0, StatusCode::CREATED, "{}", b.1);
    assert!(
        [StatusCode::CREATED, StatusCode::CONFLICT].contains(&after.0),
        "revealed: {:?} {}",
        after.0,
        after.1
    );
    Batch {
        app,
        token,
        first,
        second,
        revealed: after.0,
    }
}

#[tokio::test]
async fn a_batch_stores_each_submission_once() {
    let batch = one_batch().await;
    let revealed_rows = i64::from(batch.revealed == StatusCode::CREATED);
    assert_eq!(batch.app.rating_rows().await, 2 + revealed_rows);
}

#[tokio::test]
async fn after_a_batch_a_second_blind_rating_of_its_clip_is_a_conflict() {
    let batch = one_batch().await;
    let (status, err) = batch
        .app
        .post("/api/v1/ratings", &batch.token, blind_rating(&batch.first, 2))
        .await;
    assert_eq!(status, StatusCode::CONFLICT, "a second blind rating of a clip: {err}");
}

#[tokio::test]
async fn a_batch_completes_each_assignment_when_its_blind_rating_arrived() {
    use sqlx::Row;
    let batch = one_batch().await;
    let rows = sqlx::query(
        "SELECT a.clip_id, a.completed_at, r.received_at FROM assignments a JOIN ratings r \
         ON r.annotator_id = a.annotator_id AND r.clip_id = a.clip_id AND r.phase = 'blind' ORDER BY a.clip_id",
    )
    .fetch_all(&batch.app.state.db().pool)
    .await
    .unwrap();
    assert_eq!(rows.len(), 2);
    for row in rows {
        let (completed, received): (Option<i64>, i64) = (row.try_get(1).unwrap(), row.try_get(2).unwrap());
        assert_eq!(
            completed,
            Some(received),
            "assignment completed when its blind rating arrived"
        );
    }
}

#[tokio::test]
async fn the_assignment_state_reloaded_after_a_batch_is_the_same() {
    let batch = one_batch().await;
    batch.app.state.write_lock().await.clear();
    let third = batch.app.next(&batch.token).await.unwrap();
    assert!(
        third != batch.first && third != batch.second,
        "{third} was handed out again"
    );
}
