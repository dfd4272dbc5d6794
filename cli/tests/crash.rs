//! Crash safety: `scenerisk serve` is SIGKILLed under load; after a restart on the same data dir
//! every acknowledged rating is present and the SQLite file passes an integrity check.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde_json::{Value, json};

mod common;

const ADMIN: &str = "crash-test-admin";

/// Sends a request; (status, JSON body or null).
async fn call(req: reqwest::RequestBuilder) -> Result<(u16, Value), reqwest::Error> {
    let resp = req.send().await?;
    let status = resp.status().as_u16();
    Ok((status, resp.json().await.unwrap_or(Value::Null)))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn acknowledged_ratings_survive_a_sigkill() {
    let dir = tempfile::tempdir().unwrap();
    let common::Served {
        child: mut server,
        _stdout,
        base,
    } = common::start_server(dir.path(), ADMIN);
    let api = format!("{base}/api/v1");
    let client = reqwest::Client::new();
    let (_, campaign) = call(
        client
            .post(format!("{api}/campaigns"))
            .bearer_auth(ADMIN)
            .json(&json!({"name": "crash", "gold_rate": 0.0})),
    )
    .await
    .unwrap();
    let id = campaign["id"].as_i64().unwrap();
    let sample = include_str!("../../core/samples/lane-change.jsonl").trim();
    let clips: String = (0..300)
        .map(|i| sample.replacen("sample-0001", &format!("c{i:04}"), 1) + "\n")
        .collect();
    let (status, _) = call(
        client
            .post(format!("{api}/campaigns/{id}/clips"))
            .bearer_auth(ADMIN)
            .body(clips),
    )
    .await
    .unwrap();
    assert_eq!(status, 200);
    let acknowledged = Arc::new(Mutex::new(Vec::<String>::new()));
    let mut tasks = Vec::new();
    for _ in 0..8 {
        let (_, invite) = call(client.post(format!("{api}/campaigns/{id}/invites")).bearer_auth(ADMIN))
            .await
            .unwrap();
        let (_, joined) = call(
            client
                .post(format!("{api}/join"))
                .json(&json!({"invite_token": invite["invite_token"]})),
        )
        .await
        .unwrap();
        let token = joined["token"].as_str().unwrap().to_owned();
        let (client, api, acknowledged) = (client.clone(), api.clone(), acknowledged.clone());
        tasks.push(tokio::spawn(async move {
            loop {
                let Ok((200, next)) = call(client.get(format!("{api}/next")).bearer_auth(&token)).await else {
                    return;
                };
                let Some(clip) = next["clip_id"].as_str() else { return };
                let submission = uuid::Uuid::new_v4().to_string();
                let body = json!({"submission_id": submission, "clip_id": clip, "value": 1, "phase": "blind"});
                match call(client.post(format!("{api}/ratings")).bearer_auth(&token).json(&body)).await {
                    Ok((201, _)) => acknowledged.lock().unwrap().push(submission),
                    _ => return,
                }
            }
        }));
    }
    tokio::time::sleep(Duration::from_millis(1500)).await;
    server.kill().expect("SIGKILL the server");
    server.wait().unwrap();
    for task in tasks {
        task.await.unwrap();
    }
    let acknowledged = acknowledged.lock().unwrap().clone();
    assert!(
        acknowledged.len() > 20,
        "the load ran before the kill ({} acknowledged)",
        acknowledged.len()
    );

    let common::Served {
        child: mut server,
        _stdout,
        base,
    } = common::start_server(dir.path(), ADMIN);
    let (status, ratings) = call(
        client
            .get(format!("{base}/api/v1/campaigns/{id}/ratings"))
            .bearer_auth(ADMIN),
    )
    .await
    .unwrap();
    assert_eq!(status, 200);
    let stored: std::collections::HashSet<&str> = ratings
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|r| r["submission_id"].as_str())
        .collect();
    let missing: Vec<_> = acknowledged.iter().filter(|s| !stored.contains(s.as_str())).collect();
    assert!(
        missing.is_empty(),
        "{} of {} acknowledged ratings lost",
        missing.len(),
        acknowledged.len()
    );
    server.kill().unwrap();
    server.wait().unwrap();
    sqlx::any::install_default_drivers();
    let pool = sqlx::AnyPool::connect(&scenerisk_server::db::sqlite_url(dir.path()))
        .await
        .unwrap();
    let check: String = sqlx::Row::get(
        &sqlx::query("PRAGMA integrity_check").fetch_one(&pool).await.unwrap(),
        0,
    );
    assert_eq!(check, "ok");
}
