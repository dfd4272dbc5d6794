//! The annotation API end to end through the router: auth, assignment, ratings, reveal, reports.

mod common;

use axum::http::StatusCode;
use common::{ADMIN, TestApp, sample_clip, uuid};
use serde_json::{Value, json};

#[tokio::test]
async fn every_api_route_needs_a_token() {
    let app = TestApp::new().await;
    for (method, path) in [
        ("GET", "/api/v1/campaigns"),
        ("POST", "/api/v1/campaigns"),
        ("GET", "/api/v1/campaigns/1/aggregates"),
        ("GET", "/api/v1/next"),
        ("POST", "/api/v1/ratings"),
        ("GET", "/api/v1/clips/x/prediction"),
        ("GET", "/api/v1/me"),
    ] {
        let (status, body) = app.send(method, path, None, None, "application/json").await;
        assert_eq!(status, StatusCode::UNAUTHORIZED, "{method} {path}: {body}");
        assert_eq!(body["error"]["code"], "unauthorized");
        let (status, _) = app.send(method, path, Some("wrong"), None, "application/json").await;
        assert_eq!(status, StatusCode::UNAUTHORIZED, "{method} {path} with a wrong token");
    }
}

#[tokio::test]
async fn annotators_are_kept_out_of_admin_routes_and_others_data() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let other = app.campaign(json!({"name": "other"})).await;
    app.import_clips(c, 2).await;
    let token = app.annotator(c, "ann").await;
    for path in [
        "aggregates",
        "ratings",
        "agreement",
        "annotators",
        "export/clips.jsonl",
        "export/labels.txt",
    ] {
        let (status, body) = app.get(&format!("/api/v1/campaigns/{c}/{path}"), &token).await;
        assert_eq!(status, StatusCode::FORBIDDEN, "{path}: {body}");
    }
    let (status, _) = app.post("/api/v1/campaigns", &token, json!({"name": "mine"})).await;
    assert_eq!(status, StatusCode::FORBIDDEN);
    let (status, _) = app
        .post_text(&format!("/api/v1/campaigns/{c}/clips"), &token, sample_clip("z"))
        .await;
    assert_eq!(status, StatusCode::FORBIDDEN);
    let (status, _) = app.get(&format!("/api/v1/campaigns/{other}"), &token).await;
    assert_eq!(status, StatusCode::FORBIDDEN, "another campaign");
    let (status, list) = app.get("/api/v1/campaigns", &token).await;
    assert_eq!((status, list.as_array().unwrap().len()), (StatusCode::OK, 1));
    // The clip an annotator sees carries no labels, ratings or metrics.
    let (_, next) = app.get("/api/v1/next", &token).await;
    for key in ["label", "risk_score", "ratings", "metrics"] {
        assert!(next["clip"].get(key).is_none(), "{key} leaked: {next}");
    }
    assert_eq!(next["clip"]["frames"].as_array().unwrap().len(), 12);
}

#[tokio::test]
async fn a_rating_is_stored_once_per_submission_id() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(c, 3).await;
    let token = app.annotator(c, "ann").await;
    let clip = app.next(&token).await.unwrap();
    let body = json!({"submission_id": uuid(), "clip_id": clip, "value": 1, "phase": "blind"});
    let (first, stored) = app.post("/api/v1/ratings", &token, body.clone()).await;
    assert_eq!(first, StatusCode::CREATED, "{stored}");
    let (again, replay) = app.post("/api/v1/ratings", &token, body.clone()).await;
    assert_eq!(again, StatusCode::OK);
    assert_eq!(replay, stored);
    // The stored submission ids are reloaded from the database (as after a restart).
    app.state.write_lock().await.clear();
    let (again, replay) = app.post("/api/v1/ratings", &token, body.clone()).await;
    assert_eq!((again, &replay), (StatusCode::OK, &stored));
    assert_eq!(app.rating_rows().await, 1);
    // Another annotator, even of another campaign, cannot reuse the id.
    let other_campaign = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(other_campaign, 1).await;
    let other = app.annotator(other_campaign, "other").await;
    let other_clip = app.next(&other).await.unwrap();
    let reused = json!({"submission_id": body["submission_id"], "clip_id": other_clip, "value": 0, "phase": "blind"});
    let (status, err) = app.post("/api/v1/ratings", &other, reused).await;
    assert_eq!(status, StatusCode::CONFLICT, "{err}");
    assert_eq!(app.rating_rows().await, 1);
    // A second blind rating of the same clip needs `supersedes`; the correction keeps the history.
    let (status, err) = app.rate(&token, &clip, -1).await;
    assert_eq!(status, StatusCode::CONFLICT, "{err}");
    let fix =
        json!({"submission_id": uuid(), "clip_id": clip, "value": -1, "phase": "blind", "supersedes": stored["id"]});
    let (status, corrected) = app.post("/api/v1/ratings", &token, fix).await;
    assert_eq!(status, StatusCode::CREATED, "{corrected}");
    assert_eq!(app.rating_rows().await, 2);
    let (_, aggregates) = app.get(&format!("/api/v1/campaigns/{c}/aggregates"), ADMIN).await;
    let row = aggregates
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["clip_id"] == clip.as_str())
        .unwrap()
        .clone();
    assert_eq!(
        (row["n"].clone(), row["mean"].clone()),
        (json!(1), json!(-1.0)),
        "only the correction counts"
    );
}

#[tokio::test]
async fn the_prediction_is_revealed_only_after_the_blind_rating() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    let ids = app.import_clips(c, 2).await;
    let predictions: String = ids
        .iter()
        .map(|id| json!({"clip_id": id, "risk": 0.8, "frame_attention": [0.5, 0.5]}).to_string() + "\n")
        .collect();
    let (status, body) = app
        .post_text(&format!("/api/v1/campaigns/{c}/predictions"), ADMIN, predictions)
        .await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let token = app.annotator(c, "ann").await;
    let clip = app.next(&token).await.unwrap();
    let (status, _) = app.get(&format!("/api/v1/clips/{clip}/prediction"), &token).await;
    assert_eq!(status, StatusCode::FORBIDDEN);
    let revealed_first =
        json!({"submission_id": uuid(), "clip_id": clip, "value": 2, "phase": "revealed", "prediction_visible": true});
    let (status, _) = app.post("/api/v1/ratings", &token, revealed_first.clone()).await;
    assert_eq!(status, StatusCode::CONFLICT, "revealed before blind");
    assert_eq!(app.rate(&token, &clip, 1).await.0, StatusCode::CREATED);
    let (status, prediction) = app.get(&format!("/api/v1/clips/{clip}/prediction"), &token).await;
    assert_eq!((status, prediction["risk"].clone()), (StatusCode::OK, json!(0.8)));
    let (status, revealed) = app.post("/api/v1/ratings", &token, revealed_first).await;
    assert_eq!(status, StatusCode::CREATED, "{revealed}");
    assert_eq!(revealed["prediction_visible"], true);
}

#[tokio::test]
async fn leases_keep_clips_from_overfilling_and_expire() {
    let app = TestApp::new().await;
    let c = app
        .campaign(json!({"overlap": 1, "gold_rate": 0.0, "lease_seconds": 1}))
        .await;
    app.import_clips(c, 1).await;
    let a = app.annotator(c, "a").await;
    let b = app.annotator(c, "b").await;
    let clip = app.next(&a).await.unwrap();
    assert_eq!(
        app.next(&a).await.as_deref(),
        Some(clip.as_str()),
        "an open lease is handed out again"
    );
    assert_eq!(app.next(&b).await, None, "the only slot is leased to a");
    let (status, err) = app.rate(&b, &clip, 0).await;
    assert_eq!(status, StatusCode::FORBIDDEN, "b was not assigned the clip: {err}");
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
async fn assignment_prefers_clips_closest_to_completion_in_a_seeded_order() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"overlap": 3, "gold_rate": 0.0})).await;
    app.import_clips(c, 12).await;
    let first = app.annotator(c, "first").await;
    let started = app.next(&first).await.unwrap();
    assert_eq!(app.rate(&first, &started, 1).await.0, StatusCode::CREATED);
    // Every later annotator gets the clip that already has a rating first.
    for name in ["second", "third"] {
        let token = app.annotator(c, name).await;
        assert_eq!(app.next(&token).await.as_deref(), Some(started.as_str()), "{name}");
        assert_eq!(app.rate(&token, &started, 0).await.0, StatusCode::CREATED);
    }
    // The clip is complete (k = 3): a fourth annotator gets another one, and two annotators starting
    // fresh see the remaining clips in different orders.
    let mut orders = Vec::new();
    for name in ["fourth", "fifth"] {
        let token = app.annotator(c, name).await;
        let mut order = Vec::new();
        while let Some(clip) = app.next(&token).await {
            assert_ne!(clip, started);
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

#[tokio::test]
async fn gold_clips_come_first_and_low_scorers_are_paused() {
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
    let careless = app.annotator(c, "careless").await;
    for _ in 0..3 {
        let clip = app.next(&careless).await.unwrap();
        assert!(ids[..3].contains(&clip), "the first three assignments are gold: {clip}");
        assert_eq!(app.rate(&careless, &clip, -2).await.0, StatusCode::CREATED);
    }
    let (status, err) = app.get("/api/v1/next", &careless).await;
    assert_eq!(status, StatusCode::FORBIDDEN, "{err}");
    let (_, people) = app.get(&format!("/api/v1/campaigns/{c}/annotators"), ADMIN).await;
    assert_eq!(people[0]["gold_rated"], 3);
    assert_eq!(people[0]["gold_score"], 0.0);
    assert_eq!(people[0]["paused"], true);
}

#[tokio::test]
async fn bad_input_gets_a_json_4xx() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(c, 1).await;
    let token = app.annotator(c, "ann").await;
    let clip = app.next(&token).await.unwrap();
    let cases = [
        (
            json!({"submission_id": uuid(), "clip_id": clip, "value": 3, "phase": "blind"}),
            StatusCode::UNPROCESSABLE_ENTITY,
        ),
        (
            json!({"submission_id": uuid(), "clip_id": clip, "phase": "blind"}),
            StatusCode::UNPROCESSABLE_ENTITY,
        ),
        (
            json!({"submission_id": uuid(), "clip_id": clip, "value": "high", "phase": "blind"}),
            StatusCode::UNPROCESSABLE_ENTITY,
        ),
        (
            json!({"submission_id": "not-a-uuid", "clip_id": clip, "value": 1, "phase": "blind"}),
            StatusCode::UNPROCESSABLE_ENTITY,
        ),
        (
            json!({"submission_id": uuid(), "clip_id": clip, "value": 1, "phase": "later"}),
            StatusCode::UNPROCESSABLE_ENTITY,
        ),
        (
            json!({"submission_id": uuid(), "clip_id": "nope", "value": 1, "phase": "blind"}),
            StatusCode::FORBIDDEN,
        ),
    ];
    for (body, expected) in cases {
        let (status, err) = app.post("/api/v1/ratings", &token, body.clone()).await;
        assert_eq!(status, expected, "{body}: {err}");
        assert!(err["error"]["message"].as_str().is_some_and(|m| !m.is_empty()), "{err}");
    }
    let (status, err) = app
        .send(
            "POST",
            "/api/v1/ratings",
            Some(&token),
            Some("{not json".into()),
            "application/json",
        )
        .await;
    assert_eq!(
        (status, err["error"]["code"].clone()),
        (StatusCode::BAD_REQUEST, json!("bad_request"))
    );
    let huge = json!({"submission_id": uuid(), "clip_id": "x".repeat(100_000), "value": 1, "phase": "blind"});
    let (status, err) = app.post("/api/v1/ratings", &token, huge).await;
    assert_eq!(
        (status, err["error"]["code"].clone()),
        (StatusCode::PAYLOAD_TOO_LARGE, json!("too_large"))
    );
    let (status, _) = app.get("/api/v1/campaigns/abc", ADMIN).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    let (status, _) = app.get("/api/v1/campaigns/999", ADMIN).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    let (status, err) = app
        .post("/api/v1/campaigns", ADMIN, json!({"name": "x", "label_rule": "median"}))
        .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{err}");
    for model_file in [
        "models/a.srm",
        "//evil.example/a.srm",
        "/models/a b.srm",
        "ftp://x/a.srm",
    ] {
        let (status, err) = app
            .post(
                "/api/v1/campaigns",
                ADMIN,
                json!({"name": "x", "model_file": model_file}),
            )
            .await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{model_file}: {err}");
        assert!(
            err["error"]["message"].as_str().unwrap().starts_with("model_file:"),
            "{err}"
        );
    }
    let (status, made) = app
        .post(
            "/api/v1/campaigns",
            ADMIN,
            json!({"name": "x", "model_file": "/models/default.srm"}),
        )
        .await;
    assert_eq!(
        (status, made["model_file"].clone()),
        (StatusCode::CREATED, json!("/models/default.srm"))
    );
    assert_eq!(app.rating_rows().await, 0);
}

#[tokio::test]
async fn imports_report_bad_lines_atomically_or_skip_them() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let bad = sample_clip("bad").replace("\"fps\":10", "\"fps\":-1");
    let text = format!("{}\n{bad}\nnot json\n{}\n", sample_clip("a"), sample_clip("b"));
    let path = format!("/api/v1/campaigns/{c}/clips");
    let (status, body) = app.post_text(&path, ADMIN, text.clone()).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(body["imported"], 0);
    let errors = body["errors"].as_array().unwrap();
    assert_eq!(errors.len(), 2);
    assert_eq!(errors[0]["line"], 2);
    assert_eq!(errors[0]["message"], "body:2 (clip bad): fps: must be > 0, got -1");
    assert_eq!(errors[1]["line"], 3);
    let (_, aggregates) = app.get(&format!("/api/v1/campaigns/{c}/aggregates"), ADMIN).await;
    assert_eq!(aggregates.as_array().unwrap().len(), 0, "atomic: nothing imported");
    let (status, body) = app.post_text(&format!("{path}?mode=skip"), ADMIN, text.clone()).await;
    assert_eq!((status, body["imported"].clone()), (StatusCode::OK, json!(2)));
    let (_, body) = app
        .post_text(&format!("{path}?mode=skip"), ADMIN, sample_clip("a"))
        .await;
    assert_eq!(
        body["errors"][0]["message"],
        "clip a: clip_id already imported in this campaign"
    );
}

#[tokio::test]
async fn aggregates_put_the_stored_model_risk_next_to_the_crowd_label() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"overlap": 1, "gold_rate": 0.0})).await;
    let ids = app.import_clips(c, 3).await;
    let predictions = format!(
        "{}\n{}\n",
        json!({"clip_id": ids[0], "risk": 0.25}),
        json!({"clip_id": ids[2], "risk": 0.75})
    );
    let (status, body) = app
        .post_text(&format!("/api/v1/campaigns/{c}/predictions"), ADMIN, predictions)
        .await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let token = app.annotator(c, "ann").await;
    while let Some(clip) = app.next(&token).await {
        let value = if clip == ids[2] { 2 } else { -1 };
        assert_eq!(app.rate(&token, &clip, value).await.0, StatusCode::CREATED);
    }
    let (_, aggregates) = app.get(&format!("/api/v1/campaigns/{c}/aggregates"), ADMIN).await;
    let rows: Vec<(Value, Value)> = aggregates
        .as_array()
        .unwrap()
        .iter()
        .map(|a| (a["label"].clone(), a["model_risk"].clone()))
        .collect();
    assert_eq!(
        rows,
        [
            (json!(0), json!(0.25)),
            (json!(0), Value::Null),
            (json!(1), json!(0.75))
        ]
    );
    let (_, csv) = app
        .get(&format!("/api/v1/campaigns/{c}/aggregates?format=csv"), ADMIN)
        .await;
    let csv = csv.as_str().unwrap();
    assert!(csv.lines().nth(1).unwrap().ends_with(",0.25"), "{csv}");
    assert!(csv.lines().nth(2).unwrap().ends_with(",gt0,0,"), "{csv}");
}

#[tokio::test]
async fn reports_and_exports_follow_the_label_rule() {
    let app = TestApp::new().await;
    let c = app
        .campaign(json!({"overlap": 3, "gold_rate": 0.0, "label_rule": "ge0"}))
        .await;
    let ids = app.import_clips(c, 2).await;
    let values = [[1, 0, 0], [-2, -1, -1]];
    for (k, name) in ["a", "b", "c"].iter().enumerate() {
        let token = app.annotator(c, name).await;
        while let Some(clip) = app.next(&token).await {
            let i = ids.iter().position(|id| *id == clip).unwrap();
            assert_eq!(app.rate(&token, &clip, values[i][k]).await.0, StatusCode::CREATED);
        }
    }
    let (_, aggregates) = app.get(&format!("/api/v1/campaigns/{c}/aggregates"), ADMIN).await;
    let first = &aggregates[0];
    assert_eq!(
        (first["n"].clone(), first["median"].clone(), first["label"].clone()),
        (json!(3), json!(0.0), json!(1))
    );
    assert_eq!(first["label_rule"], "ge0");
    assert_eq!(aggregates[1]["label"], 0);
    let (status, csv) = app
        .get(&format!("/api/v1/campaigns/{c}/aggregates?format=csv"), ADMIN)
        .await;
    assert_eq!(status, StatusCode::OK);
    let csv = csv.as_str().unwrap();
    assert!(
        csv.starts_with("clip_id,gold,n,mean,median,sd,label,label_rule,open_leases,model_risk\nclip-000,false,3,"),
        "{csv}"
    );
    let (_, raw) = app.get(&format!("/api/v1/campaigns/{c}/ratings"), ADMIN).await;
    assert_eq!(raw.as_array().unwrap().len(), 6);
    let (_, jsonl) = app
        .get(&format!("/api/v1/campaigns/{c}/export/clips.jsonl"), ADMIN)
        .await;
    let clips = scenerisk_core::parse_clips("export", jsonl.as_str().unwrap()).expect("the export is valid clip JSONL");
    assert_eq!(clips.len(), 2);
    assert_eq!(clips[0].ratings.as_deref(), Some(&[1, 0, 0][..]));
    assert_eq!(clips[0].label, Some(1));
    assert_eq!(clips[0].metrics.as_ref().unwrap()["crowd_label_rule"], "ge0");
    let (_, labels) = app
        .get(&format!("/api/v1/campaigns/{c}/export/labels.txt"), ADMIN)
        .await;
    assert_eq!(
        labels.as_str().unwrap(),
        "# label rule: ge0 (risky if mean rating >= 0)\n# clip_id: mean rating (3 decimals), ratings, label (1 = risky under the rule)\n\
         clip-000: 0.333, 3, 1\nclip-001: -1.333, 3, 0\n"
    );
    let (_, agreement) = app.get(&format!("/api/v1/campaigns/{c}/agreement"), ADMIN).await;
    assert!(agreement["alpha_interval"].as_f64().unwrap() > 0.5, "{agreement}");
    assert_eq!(agreement["annotators"].as_array().unwrap().len(), 3);
}

#[tokio::test]
async fn invites_join_and_the_admin_token_bootstrap() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let (_, invite) = app
        .post(&format!("/api/v1/campaigns/{c}/invites?max_uses=1"), ADMIN, json!({}))
        .await;
    assert!(
        invite["url"]
            .as_str()
            .unwrap()
            .starts_with("http://scenerisk.test/join/")
    );
    let token = invite["invite_token"].as_str().unwrap();
    assert_eq!(app.post_join(token, "one").await.0, StatusCode::CREATED);
    assert_eq!(app.post_join(token, "two").await.0, StatusCode::FORBIDDEN, "used up");
    assert_eq!(app.post_join("forged", "three").await.0, StatusCode::UNAUTHORIZED);
    let db = app.state.db();
    assert_eq!(
        scenerisk_server::auth::ensure_admin_token(db, None).await.unwrap(),
        scenerisk_server::auth::AdminToken::Stored,
        "an admin token exists"
    );
}

#[tokio::test]
async fn joins_are_rate_limited_per_client() {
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

#[tokio::test]
async fn one_group_commit_batch_keeps_every_rating_rule() {
    use sqlx::Row;
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0})).await;
    app.import_clips(c, 4).await;
    let token = app.annotator(c, "ann").await;
    let first = app.next(&token).await.unwrap();
    let (_, second) = app.get(&format!("/api/v1/next?skip={first}"), &token).await;
    let second = second["clip_id"].as_str().unwrap().to_owned();
    let blind = |clip: &str| json!({"submission_id": uuid(), "clip_id": clip, "value": 2, "phase": "blind"});
    let a = blind(&first);
    let revealed = json!({"submission_id": uuid(), "clip_id": first, "value": 1, "phase": "revealed"});
    // Sent together, these share a group-commit batch (in some order): the resend must find the
    // first send whether it is still queued or already written, and the revealed rating must see
    // the blind one if it comes after it.
    let (a1, a2, b, after) = tokio::join!(
        app.post("/api/v1/ratings", &token, a.clone()),
        app.post("/api/v1/ratings", &token, a),
        app.post("/api/v1/ratings", &token, blind(&second)),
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
    let (status, err) = app.post("/api/v1/ratings", &token, blind(&first)).await;
    assert_eq!(status, StatusCode::CONFLICT, "a second blind rating of a clip: {err}");
    let revealed_rows = i64::from(after.0 == StatusCode::CREATED);
    assert_eq!(app.rating_rows().await, 2 + revealed_rows);
    let rows = sqlx::query(
        "SELECT a.clip_id, a.completed_at, r.received_at FROM assignments a JOIN ratings r \
         ON r.annotator_id = a.annotator_id AND r.clip_id = a.clip_id AND r.phase = 'blind' ORDER BY a.clip_id",
    )
    .fetch_all(&app.state.db().pool)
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
    // Reloaded from the database, the assignment state is the same: both clips are done.
    app.state.write_lock().await.clear();
    let third = app.next(&token).await.unwrap();
    assert!(third != first && third != second, "{third} was handed out again");
}
