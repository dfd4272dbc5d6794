//! Which clip `next` hands out: leases, completion first, a seeded order, gold clips first.

use axum::http::StatusCode;
use serde_json::{Value, json};

use crate::common::{ADMIN, TestApp};

/// An app with one clip that one annotator rates (overlap 1, one-second leases), and two annotators.
async fn one_slot() -> (TestApp, String, String) {
    let app = TestApp::new().await;
    let c = app
        .campaign(json!({"overlap": 1, "gold_rate": 0.0, "lease_seconds": 1}))
        .await;
    app.import_clips(c, 1).await;
    let a = app.annotator(c, "a").await;
    let b = app.annotator(c, "b").await;
    (app, a, b)
}

#[tokio::test]
async fn an_open_lease_is_handed_out_again_to_its_holder() {
    let (app, a, _) = one_slot().await;
    let clip = app.next(&a).await.unwrap();
    assert_eq!(app.next(&a).await.as_deref(), Some(clip.as_str()));
}

#[tokio::test]
async fn a_leased_slot_is_not_handed_to_another_annotator() {
    let (app, a, b) = one_slot().await;
    let clip = app.next(&a).await.unwrap();
    assert_eq!(app.next(&b).await, None, "the only slot is leased to a");
    let (status, err) = app.rate(&b, &clip, 0).await;
    assert_eq!(status, StatusCode::FORBIDDEN, "b was not assigned the clip: {err}");
}

#[tokio::test]
async fn an_expired_lease_returns_to_the_pool_and_its_holder_is_refused() {
    let (app, a, b) = one_slot().await;
    let clip = app.next(&a).await.unwrap();
    tokio::time::sleep(std::time::Duration::from_millis(1100)).await;
    assert_eq!(
        app.next(&b).await.as_deref(),
        Some(clip.as_str()),
        "the expired lease returned to the pool"
    );
    assert_eq!(app.rate(&b, &clip, 0).await.0, StatusCode::CREATED);
    let (status, err) = app.rate(&a, &clip, 1).await;
    assert_eq!(
        status,
        StatusCode::CONFLICT,
        "a's lease expired and the clip is full: {err}"
    );
    assert_eq!(app.next(&a).await, None);
}

#[tokio::test]
async fn k_holds_when_expired_leases_were_given_to_others() {
    let app = TestApp::new().await;
    let c = app
        .campaign(json!({"overlap": 2, "gold_rate": 0.0, "lease_seconds": 1}))
        .await;
    app.import_clips(c, 1).await;
    let mut first = Vec::new();
    for name in ["a", "b"] {
        let token = app.annotator(c, name).await;
        let clip = app.next(&token).await.unwrap();
        first.push((token, clip));
    }
    tokio::time::sleep(std::time::Duration::from_millis(1100)).await;
    let mut second = Vec::new();
    for name in ["c", "d"] {
        let token = app.annotator(c, name).await;
        let clip = app.next(&token).await.expect("the expired leases returned to the pool");
        second.push((token, clip));
    }
    for (token, clip) in &first {
        let (status, err) = app.rate(token, clip, 1).await;
        assert_eq!(status, StatusCode::CONFLICT, "{err}");
        assert_eq!(err["error"]["code"], "lease_reassigned", "{err}");
    }
    for (token, clip) in &second {
        assert_eq!(app.rate(token, clip, -1).await.0, StatusCode::CREATED);
    }
    let (_, aggregates) = app.get(&format!("/api/v1/campaigns/{c}/aggregates"), ADMIN).await;
    assert_eq!(aggregates[0]["n"], 2, "k = 2 blind ratings, no more: {aggregates}");
    assert_eq!(app.rating_rows().await, 2, "the refused ratings were never stored");
}

#[tokio::test]
async fn a_late_rating_is_kept_while_its_clip_still_has_a_free_slot() {
    let (app, a, _) = one_slot().await;
    let clip = app.next(&a).await.unwrap();
    tokio::time::sleep(std::time::Duration::from_millis(1100)).await;
    assert_eq!(
        app.rate(&a, &clip, 2).await.0,
        StatusCode::CREATED,
        "nobody else took it"
    );
}

#[tokio::test]
async fn a_clip_that_has_ratings_is_handed_out_first() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"overlap": 3, "gold_rate": 0.0})).await;
    app.import_clips(c, 12).await;
    let first = app.annotator(c, "first").await;
    let started = app.next(&first).await.unwrap();
    assert_eq!(app.rate(&first, &started, 1).await.0, StatusCode::CREATED);
    for name in ["second", "third"] {
        let token = app.annotator(c, name).await;
        assert_eq!(app.next(&token).await.as_deref(), Some(started.as_str()), "{name}");
        assert_eq!(app.rate(&token, &started, 0).await.0, StatusCode::CREATED);
    }
    let fourth = app.annotator(c, "fourth").await;
    let next = app.next(&fourth).await.unwrap();
    assert_ne!(next, started, "the clip is complete (k = 3)");
}

#[tokio::test]
async fn annotators_starting_fresh_see_the_clips_in_different_seeded_orders() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"overlap": 3, "gold_rate": 0.0})).await;
    app.import_clips(c, 11).await;
    let mut orders = Vec::new();
    for name in ["fourth", "fifth"] {
        let token = app.annotator(c, name).await;
        let mut order = Vec::new();
        while let Some(clip) = app.next(&token).await {
            assert_eq!(app.rate(&token, &clip, 0).await.0, StatusCode::CREATED);
            order.push(clip);
        }
        assert_eq!(order.len(), 11);
        orders.push(order);
    }
    assert_ne!(
        orders[0], orders[1],
        "per-annotator seeded order (11 clips: the same order by chance has p = 1/11!)"
    );
}

/// An app whose first three of eight clips are gold (value 2, tolerance 1), pausing below 0.5.
async fn with_gold() -> (TestApp, i64, Vec<String>) {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0, "gold_pause_below": 0.5})).await;
    let ids = app.import_clips(c, 8).await;
    let gold: Vec<Value> = ids[..3]
        .iter()
        .map(|id| json!({"clip_id": id, "value": 2, "tolerance": 1}))
        .collect();
    let (status, body) = app
        .post(&format!("/api/v1/campaigns/{c}/gold"), ADMIN, Value::Array(gold))
        .await;
    assert_eq!(status, StatusCode::OK, "{body}");
    (app, c, ids)
}

#[tokio::test]
async fn gold_clips_are_handed_out_first() {
    let (app, c, ids) = with_gold().await;
    let token = app.annotator(c, "careful").await;
    for _ in 0..3 {
        let clip = app.next(&token).await.unwrap();
        assert!(ids[..3].contains(&clip), "the first three assignments are gold: {clip}");
        assert_eq!(app.rate(&token, &clip, 2).await.0, StatusCode::CREATED);
    }
    assert!(app.next(&token).await.is_some(), "a good scorer goes on");
}

#[tokio::test]
async fn an_annotator_who_fails_the_gold_clips_is_paused() {
    let (app, c, _) = with_gold().await;
    let careless = app.annotator(c, "careless").await;
    for _ in 0..3 {
        let clip = app.next(&careless).await.unwrap();
        assert_eq!(app.rate(&careless, &clip, -2).await.0, StatusCode::CREATED);
    }
    let (status, err) = app.get("/api/v1/next", &careless).await;
    assert_eq!(status, StatusCode::FORBIDDEN, "{err}");
    let (_, people) = app.get(&format!("/api/v1/campaigns/{c}/annotators"), ADMIN).await;
    assert_eq!(people[0]["gold_rated"], 3);
    assert_eq!(people[0]["gold_score"], 0.0);
    assert_eq!(people[0]["paused"], true);
}
