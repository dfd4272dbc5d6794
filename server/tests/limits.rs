//! Every number and text a client sends is bounded, and the database stays the truth: bounds on
//! campaigns, invites, clips and ratings; saturating lease arithmetic; paused annotators; safe
//! exports; JSON 405s; the join limiter's keys. Runs on SQLite and, with
//! `SCENERISK_TEST_POSTGRES_URL`, on PostgreSQL.

mod common;

use std::net::IpAddr;

use axum::http::StatusCode;
use common::{ADMIN, TestApp, sample_clip};
use scenerisk_server::auth::client_key;
use serde_json::{Value, json};

/// Posts a campaign with `field` set to `value`; returns the status and the error message.
async fn create_with(app: &TestApp, field: &str, value: Value) -> (StatusCode, String) {
    let mut body = json!({"name": "bounds"});
    body[field] = value;
    let (status, answer) = app.post("/api/v1/campaigns", ADMIN, body).await;
    (
        status,
        answer["error"]["message"].as_str().unwrap_or_default().to_owned(),
    )
}

#[tokio::test]
async fn campaign_numbers_out_of_bounds_get_a_422_naming_the_field() {
    let app = TestApp::new().await;
    for (field, value) in [
        ("lease_seconds", json!(i64::MAX)),
        ("lease_seconds", json!(0)),
        ("lease_seconds", json!(-5)),
        ("overlap", json!(0)),
        ("overlap", json!(51)),
        ("gold_rate", json!(1.5)),
        ("gold_pause_below", json!(-0.1)),
        ("gold_pause_below", json!(2)),
        ("name", json!("   ")),
        ("name", json!("a\u{7}b")),
        ("name", json!("x".repeat(201))),
    ] {
        let (status, message) = create_with(&app, field, value.clone()).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{field} = {value}: {message}");
        assert!(
            message.starts_with(&format!("{field}:")),
            "{field} = {value}: {message}"
        );
    }
    let (status, message) = create_with(&app, "lease_seconds", json!(7 * 24 * 3600)).await;
    assert_eq!(status, StatusCode::CREATED, "a week is allowed: {message}");
}

#[tokio::test]
async fn invite_uses_must_be_between_one_and_a_million() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    for uses in ["0", "-1", "1000001"] {
        let path = format!("/api/v1/campaigns/{c}/invites?max_uses={uses}");
        let (status, body) = app.post(&path, ADMIN, json!({})).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "max_uses={uses}: {body}");
        assert!(
            body["error"]["message"].as_str().unwrap().starts_with("max_uses:"),
            "{body}"
        );
    }
    let (status, _) = app
        .post(
            &format!("/api/v1/campaigns/{c}/invites?max_uses=1000000"),
            ADMIN,
            json!({}),
        )
        .await;
    assert_eq!(status, StatusCode::CREATED);
}

#[tokio::test]
async fn a_huge_stored_lease_saturates_instead_of_wrapping_into_the_past() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"overlap": 1, "gold_rate": 0.0})).await;
    app.import_clips(c, 3).await;
    // A row written before the bound existed.
    sqlx::query("UPDATE campaigns SET lease_seconds = $1 WHERE id = $2")
        .bind(i64::MAX)
        .bind(c)
        .execute(&app.state.db().pool)
        .await
        .unwrap();
    app.state.write_lock().await.clear();
    let token = app.annotator(c, "ann").await;
    let (status, first) = app.get("/api/v1/next", &token).await;
    assert_eq!(status, StatusCode::OK, "{first}");
    assert_eq!(first["lease_expires_at"], i64::MAX, "{first}");
    // The lease is open, so the same clip comes back instead of a new one.
    let (_, again) = app.get("/api/v1/next", &token).await;
    assert_eq!(again["clip_id"], first["clip_id"]);
}

#[tokio::test]
async fn a_paused_annotator_cannot_rate_the_clips_it_holds() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(c, 2).await;
    let token = app.annotator(c, "ann").await;
    let clip = app.next(&token).await.unwrap();
    sqlx::query("UPDATE annotators SET paused = 1")
        .execute(&app.state.db().pool)
        .await
        .unwrap();
    app.state.write_lock().await.clear();
    let (status, body) = app.rate(&token, &clip, 1).await;
    assert_eq!(status, StatusCode::FORBIDDEN, "{body}");
    assert!(
        body["error"]["message"].as_str().unwrap().starts_with("paused:"),
        "{body}"
    );
    assert_eq!(app.rating_rows().await, 0);
}

#[tokio::test]
async fn the_nil_uuid_is_not_a_submission_id() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(c, 1).await;
    let token = app.annotator(c, "ann").await;
    let clip = app.next(&token).await.unwrap();
    let body = json!({"submission_id": uuid::Uuid::nil(), "clip_id": clip, "value": 1, "phase": "blind"});
    let (status, answer) = app.post("/api/v1/ratings", &token, body).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{answer}");
    assert!(
        answer["error"]["message"]
            .as_str()
            .unwrap()
            .starts_with("submission_id:")
    );
}

#[tokio::test]
async fn a_wrong_method_gets_a_json_405() {
    let app = TestApp::new().await;
    let (status, body) = app
        .send("DELETE", "/api/v1/campaigns", Some(ADMIN), None, "application/json")
        .await;
    assert_eq!(status, StatusCode::METHOD_NOT_ALLOWED);
    assert_eq!(body["error"]["code"], "method_not_allowed", "{body}");
}

#[tokio::test]
async fn a_model_file_with_a_backslash_is_refused() {
    let app = TestApp::new().await;
    for url in ["/\\evil.example/m.srm", "/models\\m.srm"] {
        let (status, message) = create_with(&app, "model_file", json!(url)).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{url}: {message}");
        assert!(message.starts_with("model_file:"), "{message}");
    }
}

/// The sample clip with its frames repeated (10 Hz) until it has `frames`, and `extra` objects added to the first frame.
fn big_clip(id: &str, frames: usize, extra: usize) -> String {
    let mut clip: Value = serde_json::from_str(&sample_clip(id)).unwrap();
    let first = clip["frames"][0].clone();
    clip["frames"] = (0..frames)
        .map(|i| {
            let mut frame = first.clone();
            frame["t"] = json!(i as f64 / 10.0);
            frame
        })
        .collect();
    let template = clip["frames"][0]["objects"][1].clone();
    for k in 0..extra {
        let mut object = template.clone();
        object["id"] = json!(format!("extra-{k}"));
        object["x"] = json!(100.0 + 6.0 * k as f64);
        clip["frames"][0]["objects"].as_array_mut().unwrap().push(object);
    }
    clip.to_string()
}

/// Imports `text` (atomic); returns the status and the first line error's message.
async fn import_one(app: &TestApp, campaign: i64, text: String) -> (StatusCode, String) {
    let (status, body) = app
        .post_text(&format!("/api/v1/campaigns/{campaign}/clips"), ADMIN, text)
        .await;
    let message = body["errors"][0]["message"].as_str().unwrap_or_default().to_owned();
    (status, message)
}

#[tokio::test]
async fn oversize_clips_are_refused_with_the_limit_they_break() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let (status, message) = import_one(&app, c, big_clip("long", 3_001, 0)).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(message.contains("frames: 3001 frames; at most 3000"), "{message}");
    let (status, message) = import_one(&app, c, big_clip("crowded", 2, 300)).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(message.contains("frames[0].objects:"), "{message}");
    let padded = format!(
        "{{\"pad\":\"{}\"}}",
        "x".repeat(scenerisk_server::clips::MAX_CLIP_BYTES)
    );
    let (status, message) = import_one(&app, c, padded).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(message.contains("a clip may have at most"), "{message}");
    let (status, message) = import_one(&app, c, big_clip("fine", 3_000, 0)).await;
    assert_eq!(status, StatusCode::OK, "3000 frames are allowed: {message}");
}

#[tokio::test]
async fn an_import_body_over_the_limit_gets_a_json_413() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let text = "x".repeat(scenerisk_server::IMPORT_LIMIT + 1);
    let (status, body) = app
        .post_text(&format!("/api/v1/campaigns/{c}/clips"), ADMIN, text)
        .await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(body["error"]["code"], "too_large", "{body}");
}

#[tokio::test]
async fn clip_ids_with_control_characters_are_refused() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let (status, message) = import_one(&app, c, sample_clip("a\nforged: 2, 9")).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(
        message.contains("clip_id: must not contain control characters"),
        "{message}"
    );
}

#[tokio::test]
async fn csv_cells_a_spreadsheet_would_evaluate_are_quoted_as_text() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0, "overlap": 1})).await;
    let id = "=HYPERLINK(\"http://evil.example\")";
    let (status, message) = import_one(&app, c, sample_clip(id)).await;
    assert_eq!(status, StatusCode::OK, "{message}");
    let token = app.annotator(c, "ann").await;
    let clip = app.next(&token).await.unwrap();
    assert_eq!(clip, id);
    app.rate(&token, &clip, -2).await;
    let (status, csv) = app
        .get(&format!("/api/v1/campaigns/{c}/aggregates?format=csv"), ADMIN)
        .await;
    assert_eq!(status, StatusCode::OK);
    let mut reader = csv::Reader::from_reader(csv.as_str().unwrap().as_bytes());
    let headers = reader.headers().unwrap().clone();
    let row = reader.records().next().unwrap().unwrap();
    let cell = |name: &str| row.get(headers.iter().position(|h| h == name).unwrap()).unwrap();
    assert_eq!(cell("clip_id"), format!("'{id}"));
    assert_eq!(cell("mean"), "-2.0", "numbers stay numbers");
}

#[tokio::test]
async fn successful_joins_do_not_count_against_the_join_limit() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let (_, invite) = app
        .post(&format!("/api/v1/campaigns/{c}/invites"), ADMIN, json!({}))
        .await;
    let invite = invite["invite_token"].as_str().unwrap();
    for i in 0..scenerisk_server::JOINS_PER_MINUTE + 5 {
        let (status, body) = app.post_join(invite, &format!("member {i}")).await;
        assert_eq!(status, StatusCode::CREATED, "join {i}: {body}");
    }
}

#[test]
fn the_join_limiter_keys_ipv6_clients_by_their_64_and_trusts_forwarded_for_only_when_told() {
    let ip = |s: &str| Some(s.parse::<IpAddr>().unwrap());
    assert_eq!(client_key(ip("203.0.113.7"), None, false), "203.0.113.7");
    assert_eq!(
        client_key(ip("2001:db8:1:2:aaaa::1"), None, false),
        client_key(ip("2001:db8:1:2:bbbb::9"), None, false),
        "one /64 is one client"
    );
    assert_ne!(
        client_key(ip("2001:db8:1:2::1"), None, false),
        client_key(ip("2001:db8:1:3::1"), None, false)
    );
    assert_eq!(client_key(ip("::ffff:198.51.100.4"), None, false), "198.51.100.4");
    let forwarded = Some("10.9.9.9, 198.51.100.20");
    assert_eq!(
        client_key(ip("127.0.0.1"), forwarded, false),
        "127.0.0.1",
        "untrusted header ignored"
    );
    assert_eq!(
        client_key(ip("127.0.0.1"), forwarded, true),
        "198.51.100.20",
        "the proxy's own entry"
    );
    assert_eq!(client_key(ip("127.0.0.1"), Some("garbage"), true), "127.0.0.1");
}

/// Joins with `name`; the status and the error message.
async fn join_named(app: &TestApp, name: &str) -> (StatusCode, String) {
    let c = app.campaign(json!({})).await;
    let (_, invite) = app
        .post(&format!("/api/v1/campaigns/{c}/invites"), ADMIN, json!({}))
        .await;
    let (status, body) = app.post_join(invite["invite_token"].as_str().unwrap(), name).await;
    (status, body["error"]["message"].as_str().unwrap_or_default().to_owned())
}

#[tokio::test]
async fn a_join_name_with_a_nul_or_an_escape_is_refused_naming_the_field() {
    let app = TestApp::new().await;
    for name in ["nul\u{0}name", "esc\u{1b}[31m"] {
        let (status, message) = join_named(&app, name).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{name:?}: {message}");
        assert!(message.starts_with("name:"), "{message}");
    }
}

#[tokio::test]
async fn a_join_body_over_four_kib_gets_a_413_from_its_content_length() {
    use axum::body::{Body, Bytes};
    use axum::http::{Request, header};
    use tower::ServiceExt;
    let app = TestApp::new().await;
    // The length announced as a client's header, the body never sent: nothing is read.
    let request = Request::post("/api/v1/join")
        .header(header::CONTENT_TYPE, "application/json")
        .header(header::CONTENT_LENGTH, 60_000)
        .body(Body::from_stream(futures::stream::pending::<
            Result<Bytes, std::io::Error>,
        >()))
        .unwrap();
    let answer = app.router.clone().oneshot(request).await.unwrap();
    assert_eq!(answer.status(), StatusCode::PAYLOAD_TOO_LARGE);
    let body = axum::body::to_bytes(answer.into_body(), 4096).await.unwrap();
    assert!(String::from_utf8_lossy(&body).contains("at most 4096"), "{body:?}");
}

#[tokio::test]
async fn a_sixty_thousand_character_join_name_is_refused() {
    let app = TestApp::new().await;
    let (status, message) = join_named(&app, &"n".repeat(60_000)).await;
    assert_eq!(
        status,
        StatusCode::PAYLOAD_TOO_LARGE,
        "over the join's 4 KiB: {message}"
    );
    let (status, message) = join_named(&app, &"n".repeat(1_000)).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{message}");
    assert!(message.starts_with("name:"), "{message}");
}

#[tokio::test]
async fn a_time_on_task_beyond_a_day_is_refused() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(c, 1).await;
    let token = app.annotator(c, "slow").await;
    let clip = app.next(&token).await.unwrap();
    let mut rating = common::blind_rating(&clip, 1);
    rating["time_on_task_ms"] = json!(i64::MAX);
    let (status, body) = app.post("/api/v1/ratings", &token, rating).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{body}");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .starts_with("time_on_task_ms:")
    );
}

#[tokio::test]
async fn instructions_with_a_nul_are_refused_but_newlines_are_kept() {
    let app = TestApp::new().await;
    let (status, message) = create_with(&app, "instructions", json!("a\u{0}b")).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{message}");
    assert!(message.starts_with("instructions:"), "{message}");
    let (status, message) = create_with(&app, "instructions", json!("line one\nline two")).await;
    assert_eq!(status, StatusCode::CREATED, "{message}");
}

#[tokio::test]
async fn a_media_url_with_a_nul_fails_its_line_and_the_import_stays_all_or_nothing() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let mut bad: Value = serde_json::from_str(&sample_clip("bad-media")).unwrap();
    bad["media_url"] = json!("https://cdn.example/a\u{0}.mp4");
    let text = format!("{}\n{bad}\n", sample_clip("good"));
    let (status, body) = app
        .post_text(&format!("/api/v1/campaigns/{c}/clips"), ADMIN, text)
        .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{body}");
    let message = body["errors"][0]["message"].as_str().unwrap();
    assert!(message.starts_with("body:2 (clip bad-media): media_url:"), "{message}");
    assert_eq!(body["imported"], 0);
}

#[tokio::test]
async fn a_clip_id_with_a_nul_in_a_path_gets_a_422() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let token = app.annotator(c, "probe").await;
    let (status, body) = app.get("/api/v1/clips/a%00b/prediction", &token).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{body}");
    assert!(body["error"]["message"].as_str().unwrap().starts_with("clip_id:"));
}

#[tokio::test]
async fn imports_beyond_the_servers_budget_wait_with_a_503() {
    use axum::body::{Body, Bytes};
    use axum::http::{Request, header};
    use tower::ServiceExt;
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    // Bodies announced at 200 MiB that never arrive hold their share of the 512 MiB budget.
    let announced = |router: axum::Router| {
        let body = Body::from_stream(futures::stream::pending::<Result<Bytes, std::io::Error>>());
        let request = Request::post(format!("/api/v1/campaigns/{c}/clips"))
            .header(header::AUTHORIZATION, format!("Bearer {ADMIN}"))
            .header(header::CONTENT_LENGTH, 200 * 1024 * 1024)
            .body(body)
            .unwrap();
        router.oneshot(request)
    };
    let held: Vec<_> = (0..2).map(|_| tokio::spawn(announced(app.router.clone()))).collect();
    tokio::time::sleep(std::time::Duration::from_millis(200)).await;
    let third = announced(app.router.clone()).await.unwrap();
    assert_eq!(third.status(), StatusCode::SERVICE_UNAVAILABLE);
    assert!(third.headers().contains_key(header::RETRY_AFTER));
    held.iter().for_each(tokio::task::JoinHandle::abort);
}

#[tokio::test]
async fn labels_txt_quotes_ids_that_could_forge_lines_or_fields() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"overlap": 1, "gold_rate": 0.0})).await;
    let forged = "x\": 2.000, 9, 1\u{2028}=1+1";
    let text = sample_clip(forged) + "\n";
    let (status, body) = app
        .post_text(&format!("/api/v1/campaigns/{c}/clips"), ADMIN, text)
        .await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let token = app.annotator(c, "ann").await;
    let clip = app.next(&token).await.unwrap();
    assert_eq!(app.rate(&token, &clip, 2).await.0, StatusCode::CREATED);
    let (_, labels) = app
        .get(&format!("/api/v1/campaigns/{c}/export/labels.txt"), ADMIN)
        .await;
    let labels = labels.as_str().unwrap();
    let line = labels.lines().find(|l| !l.starts_with('#')).unwrap();
    assert_eq!(labels.lines().count(), 3, "no forged line: {labels:?}");
    let (id, fields) = line.split_once(": ").unwrap();
    assert_eq!(fields, "2.000, 1, 1", "no forged field: {line}");
    assert_eq!(serde_json::from_str::<String>(id).unwrap(), forged);
}
