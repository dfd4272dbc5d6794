//! Fuzzing the JSON bodies of campaigns, ratings and imports through the router (seeded, a
//! bounded number of cases): whatever a client sends gets an answer below 500, never a panic.

mod common;

use axum::body::Body;
use axum::http::StatusCode;
use common::{ADMIN, TestApp, sample_clip};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestCaseResult, TestRunner};
use serde_json::{Map, Value, json};
use tokio::runtime::Runtime;

/// Cases per body kind.
const CASES: u32 = 300;

/// Runs `test` on `CASES` values of `strategy`, the same ones on every run, with proptest's
/// runner: a failing value is shrunk to a minimal one before the test fails.
fn check_cases<T: std::fmt::Debug>(strategy: impl Strategy<Value = T>, seed: u64, test: impl Fn(T) -> TestCaseResult) {
    let config = Config {
        cases: CASES,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    };
    if let Err(failure) = TestRunner::new(config).run(&strategy, test) {
        panic!("{failure}");
    }
}

/// A runtime for the app: proptest's runner is synchronous, so each case blocks on its request.
fn runtime() -> Runtime {
    Runtime::new().expect("a tokio runtime")
}

/// Any JSON value, with the numbers and strings that break careless code made likely.
fn any_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        prop_oneof![Just(i64::MAX), Just(i64::MIN), Just(0), Just(-1), Just(1), any::<i64>()].prop_map(Value::from),
        prop_oneof![Just(1e308), Just(-1e308), Just(5e-324), Just(0.5), any::<f64>()]
            .prop_map(|f| serde_json::Number::from_f64(f).map_or(Value::Null, Value::Number)),
        "\\PC{0,24}".prop_map(Value::from),
        Just(Value::from("00000000-0000-0000-0000-000000000000")),
        Just(Value::from("top:1e-300")),
    ];
    leaf.prop_recursive(3, 24, 4, |inner| {
        prop_oneof![
            proptest::collection::vec(inner.clone(), 0..4).prop_map(Value::Array),
            proptest::collection::btree_map("\\PC{0,8}", inner, 0..4)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// An object with some of `fields` (and sometimes an unknown one) set to any JSON value.
fn body_with(fields: &'static [&'static str]) -> impl Strategy<Value = Value> {
    let field = prop_oneof![proptest::sample::select(fields).prop_map(str::to_owned), "\\PC{0,8}"];
    proptest::collection::vec((field, any_json()), 0..6).prop_map(|pairs| {
        let mut object = Map::new();
        for (key, value) in pairs {
            object.insert(key, value);
        }
        Value::Object(object)
    })
}

/// `base` with some of its fields replaced by any JSON value.
fn mutated(base: Value, fields: &'static [&'static str]) -> impl Strategy<Value = Value> {
    proptest::collection::vec((proptest::sample::select(fields), any_json()), 1..4).prop_map(move |edits| {
        let mut body = base.clone();
        for (key, value) in edits {
            body[key] = value;
        }
        body
    })
}

const CAMPAIGN_FIELDS: &[&str] = &[
    "name",
    "instructions",
    "overlap",
    "gold_rate",
    "gold_pause_below",
    "label_rule",
    "lease_seconds",
    "model_file",
    "dynamic_overlap",
    "model_aware_order",
];
const RATING_FIELDS: &[&str] = &[
    "submission_id",
    "clip_id",
    "value",
    "phase",
    "prediction_visible",
    "explains_risk",
    "time_on_task_ms",
    "supersedes",
];
const CLIP_FIELDS: &[&str] = &[
    "clip_id",
    "source",
    "fps",
    "lane_width_m",
    "lanes",
    "ego_id",
    "frames",
    "label",
    "media_url",
];

/// Sends `body` and fails on any 5xx.
async fn below_500(app: &TestApp, path: &str, token: &str, body: String) -> TestCaseResult {
    let (status, answer) = app
        .send(
            "POST",
            path,
            Some(token),
            Some(Body::from(body.clone())),
            "application/json",
        )
        .await;
    prop_assert!(
        !status.is_server_error(),
        "{path} answered {status} to {body}: {answer}"
    );
    Ok(())
}

#[test]
fn campaign_bodies_never_get_a_5xx() {
    let rt = runtime();
    let app = rt.block_on(TestApp::new());
    let good = json!({"name": "fuzz", "overlap": 3, "gold_rate": 0.2, "lease_seconds": 60});
    let bodies = prop_oneof![body_with(CAMPAIGN_FIELDS), mutated(good, CAMPAIGN_FIELDS)];
    check_cases(bodies, 1, |body| {
        rt.block_on(below_500(&app, "/api/v1/campaigns", ADMIN, body.to_string()))
    });
}

#[test]
fn rating_bodies_never_get_a_5xx() {
    let rt = runtime();
    let (app, token, clip) = rt.block_on(async {
        let app = TestApp::new().await;
        let c = app.campaign(json!({"gold_rate": 0.0, "overlap": 50})).await;
        app.import_clips(c, 4).await;
        let token = app.annotator(c, "fuzzer").await;
        let clip = app.next(&token).await.unwrap();
        (app, token, clip)
    });
    let good = json!({"submission_id": common::uuid(), "clip_id": clip, "value": 1, "phase": "blind"});
    let bodies = prop_oneof![body_with(RATING_FIELDS), mutated(good, RATING_FIELDS)];
    check_cases(bodies, 2, |body| {
        rt.block_on(below_500(&app, "/api/v1/ratings", &token, body.to_string()))
    });
}

#[test]
fn import_lines_never_get_a_5xx_and_only_valid_clips_are_stored() {
    let rt = runtime();
    let app = rt.block_on(TestApp::new());
    let c = rt.block_on(app.campaign(json!({})));
    let sample: Value = serde_json::from_str(&sample_clip("fuzz")).unwrap();
    let path = format!("/api/v1/campaigns/{c}/clips?mode=skip");
    // Every case (shrinking's too) gets a clip id of its own, so no line is a duplicate.
    let case = std::cell::Cell::new(0);
    check_cases(mutated(sample, CLIP_FIELDS), 3, |mut line| {
        case.set(case.get() + 1);
        if line.is_object() && line["clip_id"].is_string() {
            line["clip_id"] = json!(format!("fuzz-{}-{}", case.get(), line["clip_id"].as_str().unwrap()));
        }
        rt.block_on(below_500(&app, &path, ADMIN, line.to_string()))
    });
    let (status, export) = rt.block_on(app.get(&format!("/api/v1/campaigns/{c}/aggregates"), ADMIN));
    assert_eq!(status, StatusCode::OK);
    let stored = rt
        .block_on(sqlx::query_scalar::<_, String>("SELECT clip_json FROM clips").fetch_all(&app.state.db().pool))
        .unwrap();
    assert_eq!(stored.len(), export.as_array().unwrap().len());
    assert!(
        stored.len() >= 10,
        "the fuzzer should also produce valid clips, got {}",
        stored.len()
    );
    for line in stored {
        scenerisk_core::parse_clip_line("stored", 1, &line).expect("only valid clips are stored");
    }
}
