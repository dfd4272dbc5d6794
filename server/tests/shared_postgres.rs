//! Several servers on one PostgreSQL database (each with its own memory, as separate processes
//! have): the database alone decides assignment, so k and invites hold across them. Needs
//! `SCENERISK_TEST_POSTGRES_URL` (tests/run.sh sets it); on SQLite a second server cannot start.

mod common;

use std::collections::HashMap;

use axum::http::StatusCode;
use common::{ADMIN, TestApp};
use serde_json::json;
use sqlx::Row;

/// The app and two siblings on its PostgreSQL database, or `None` without one.
async fn three_servers() -> Option<[TestApp; 3]> {
    if std::env::var("SCENERISK_TEST_POSTGRES_URL").is_err() {
        eprintln!("skipped: set SCENERISK_TEST_POSTGRES_URL to run the shared-database tests");
        return None;
    }
    let first = TestApp::new().await;
    let (second, third) = (first.sibling().await, first.sibling().await);
    Some([first, second, third])
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn three_servers_never_fill_a_clip_beyond_k() {
    let Some(servers) = three_servers().await else { return };
    let c = servers[0].campaign(json!({"overlap": 2, "gold_rate": 0.0})).await;
    servers[0].import_clips(c, 12).await;
    let mut tokens = Vec::new();
    for i in 0..9 {
        tokens.push(servers[i % 3].annotator(c, &format!("ann-{i}")).await);
    }
    // Every annotator asks every server in turn, concurrently, until nothing is left.
    let work = tokens.iter().enumerate().map(|(i, token)| {
        let servers = &servers;
        async move {
            let mut rated = 0;
            for round in 0..20 {
                let server = &servers[(i + round) % 3];
                let Some(clip) = server.next(token).await else { break };
                let (status, body) = servers[(i + round + 1) % 3].rate(token, &clip, 1).await;
                assert_eq!(status, StatusCode::CREATED, "{body}");
                rated += 1;
            }
            rated
        }
    });
    let rated: usize = futures::future::join_all(work).await.into_iter().sum();
    assert_eq!(rated, 24, "12 clips × k = 2, every slot filled once");
    let rows = sqlx::query("SELECT clip_id, COUNT(*) FROM ratings GROUP BY clip_id")
        .fetch_all(&servers[0].state.db().pool)
        .await
        .unwrap();
    let per_clip: HashMap<String, i64> = rows.iter().map(|r| (r.get(0), r.get(1))).collect();
    assert_eq!(per_clip.len(), 12);
    assert!(per_clip.values().all(|&n| n == 2), "{per_clip:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn three_servers_keep_dynamic_overlap_between_min_and_max() {
    let Some(servers) = three_servers().await else { return };
    let c = servers[0]
        .campaign(json!({"dynamic_overlap": {"min": 2, "max": 4}, "gold_rate": 0.0}))
        .await;
    let clips = servers[0].import_clips(c, 6).await;
    let mut tokens = Vec::new();
    for i in 0..10 {
        tokens.push(servers[i % 3].annotator(c, &format!("ann-{i}")).await);
    }
    // Clips 0..3 split their raters (+2 / −2 by annotator) and need more than min; 3..6 agree.
    let work = tokens.iter().enumerate().map(|(i, token)| {
        let (servers, clips) = (&servers, &clips);
        async move {
            for round in 0..12 {
                let Some(clip) = servers[(i + round) % 3].next(token).await else {
                    break;
                };
                let split = clips.iter().position(|c| *c == clip).unwrap() < 3;
                let value = if split && i % 2 == 1 { -2 } else { 2 };
                let (status, body) = servers[(i + round + 1) % 3].rate(token, &clip, value).await;
                assert_eq!(status, StatusCode::CREATED, "{body}");
            }
        }
    });
    futures::future::join_all(work).await;
    let rows = sqlx::query("SELECT clip_id, COUNT(*) FROM ratings GROUP BY clip_id ORDER BY clip_id")
        .fetch_all(&servers[0].state.db().pool)
        .await
        .unwrap();
    let per_clip: Vec<i64> = rows.iter().map(|r| r.get(1)).collect();
    assert_eq!(per_clip.len(), 6, "{per_clip:?}");
    assert!(
        per_clip.iter().all(|n| (2..=4).contains(n)),
        "min 2, max 4: {per_clip:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn late_ratings_on_expired_leases_never_push_a_clip_beyond_k_across_servers() {
    let Some(servers) = three_servers().await else { return };
    let c = servers[0]
        .campaign(json!({"overlap": 2, "gold_rate": 0.0, "lease_seconds": 1}))
        .await;
    servers[0].import_clips(c, 1).await;
    let mut holders = Vec::new();
    for (i, server) in servers[..2].iter().enumerate() {
        let token = server.annotator(c, &format!("away-{i}")).await;
        let clip = server.next(&token).await.unwrap();
        holders.push((token, clip));
    }
    tokio::time::sleep(std::time::Duration::from_millis(1100)).await;
    for i in 0..2 {
        let token = servers[2 - i].annotator(c, &format!("new-{i}")).await;
        let clip = servers[2 - i]
            .next(&token)
            .await
            .expect("the expired leases were handed out again");
        holders.push((token, clip));
    }
    // All four send at once, each through another server than the one that leased the clip.
    let sends = holders
        .iter()
        .enumerate()
        .map(|(i, (token, clip))| servers[(i + 1) % 3].rate(token, clip, 1));
    let answers = futures::future::join_all(sends).await;
    let accepted = answers.iter().filter(|(s, _)| *s == StatusCode::CREATED).count();
    assert_eq!(accepted, 2, "{answers:?}");
    assert!(
        answers[..2]
            .iter()
            .all(|(s, b)| *s == StatusCode::CONFLICT && b["error"]["code"] == "lease_reassigned")
    );
    let blind: i64 = sqlx::query("SELECT COUNT(*) FROM ratings WHERE phase = 'blind'")
        .fetch_one(&servers[0].state.db().pool)
        .await
        .unwrap()
        .get(0);
    assert_eq!(blind, 2, "k = 2");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_one_use_invite_admits_one_annotator_across_servers() {
    let Some(servers) = three_servers().await else { return };
    let c = servers[0].campaign(json!({})).await;
    let (_, invite) = servers[0]
        .post(&format!("/api/v1/campaigns/{c}/invites?max_uses=1"), ADMIN, json!({}))
        .await;
    let invite = invite["invite_token"].as_str().unwrap();
    let joins = (0..9).map(|i| servers[i % 3].post_join(invite, "racer"));
    let statuses: Vec<StatusCode> = futures::future::join_all(joins)
        .await
        .into_iter()
        .map(|(status, _)| status)
        .collect();
    let admitted = statuses.iter().filter(|s| **s == StatusCode::CREATED).count();
    assert_eq!(admitted, 1, "{statuses:?}");
    assert!(
        statuses
            .iter()
            .all(|s| *s == StatusCode::CREATED || *s == StatusCode::FORBIDDEN),
        "{statuses:?}"
    );
}

#[tokio::test]
async fn a_server_sees_annotators_and_clips_added_through_another() {
    let Some([first, second, _]) = three_servers().await else {
        return;
    };
    let c = first.campaign(json!({"overlap": 1, "gold_rate": 0.0})).await;
    first.import_clips(c, 1).await;
    let early = first.annotator(c, "early").await;
    assert!(
        second.next(&early).await.is_some(),
        "the second server loads the campaign"
    );
    // Both changes go through the first server, after the second cached the campaign.
    let late = first.annotator(c, "late").await;
    let text = common::sample_clip("added-later") + "\n";
    let (status, body) = first
        .post_text(&format!("/api/v1/campaigns/{c}/clips"), ADMIN, text)
        .await;
    assert_eq!(status, StatusCode::OK, "{body}");
    assert_eq!(second.next(&late).await.as_deref(), Some("added-later"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn racing_joins_with_one_external_id_on_three_servers_make_one_annotator() {
    let Some(servers) = three_servers().await else { return };
    let c = servers[0].campaign(json!({})).await;
    let invite = servers[0].invite(c, "").await;
    let ids = json!({"external_id": "PID-race", "study_id": "S", "session_id": "X"});
    let joins = servers
        .iter()
        .cycle()
        .take(6)
        .map(|server| server.join_with(&invite, ids.clone()));
    let joined = futures::future::join_all(joins).await;
    let created = joined
        .iter()
        .filter(|(status, _)| *status == StatusCode::CREATED)
        .count();
    let resumed = joined.iter().filter(|(status, _)| *status == StatusCode::OK).count();
    assert_eq!((created, resumed), (1, 5), "{joined:?}");
    assert!(
        joined
            .iter()
            .all(|(_, body)| body["annotator_id"] == joined[0].1["annotator_id"])
    );
    let rows: i64 = sqlx::query("SELECT COUNT(*) FROM annotators WHERE campaign_id = $1")
        .bind(c)
        .fetch_one(&servers[0].state.db().pool)
        .await
        .unwrap()
        .get(0);
    assert_eq!(rows, 1);
}
