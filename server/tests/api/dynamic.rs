//! Dynamic overlap, the debiased label rule and the campaign's model file change: a clip gets
//! ratings until its label is settled, never more than `max`.

use axum::http::StatusCode;
use serde_json::{Value, json};

use crate::common::{ADMIN, TestApp};

/// A campaign of `clips` plain clips under dynamic overlap 3..`max` (and `extra` settings).
async fn dynamic(clips: usize, max: usize, extra: Value) -> (TestApp, i64) {
    let app = TestApp::new().await;
    let mut settings = json!({"gold_rate": 0.0, "dynamic_overlap": {"min": 3, "max": max}});
    settings
        .as_object_mut()
        .unwrap()
        .extend(extra.as_object().unwrap().clone());
    let c = app.campaign(settings).await;
    app.import_clips(c, clips).await;
    (app, c)
}

/// Annotators `names` each take the next clip and rate it with their value; the clips they got.
async fn rate_in_turn(app: &TestApp, c: i64, values: &[(&str, i64)]) -> Vec<Option<String>> {
    let mut got = Vec::new();
    for (name, value) in values {
        let token = app.annotator(c, name).await;
        let clip = app.next(&token).await;
        if let Some(clip) = &clip {
            assert_eq!(app.rate(&token, clip, *value).await.0, StatusCode::CREATED);
        }
        got.push(clip);
    }
    got
}

async fn aggregates(app: &TestApp, c: i64) -> Vec<Value> {
    let (status, body) = app.get(&format!("/api/v1/campaigns/{c}/aggregates"), ADMIN).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    body.as_array().unwrap().clone()
}

#[tokio::test]
async fn a_dynamic_campaign_stores_max_as_its_overlap_and_the_default_confidence() {
    let app = TestApp::new().await;
    let (status, body) = app
        .post(
            "/api/v1/campaigns",
            ADMIN,
            json!({"name": "d", "dynamic_overlap": {"min": 3, "max": 9}}),
        )
        .await;
    assert_eq!(status, StatusCode::CREATED, "{body}");
    assert_eq!(body["overlap"], 9);
    assert_eq!(
        body["dynamic_overlap"],
        json!({"min": 3, "max": 9, "confidence": scenerisk_core::consensus::DEFAULT_CONFIDENCE})
    );
    assert_eq!(body["model_aware_order"], false);
}

#[tokio::test]
async fn bad_dynamic_settings_get_a_422_naming_the_field() {
    let app = TestApp::new().await;
    for (settings, field) in [
        (json!({"dynamic_overlap": {"min": 5, "max": 3}}), "dynamic_overlap.max"),
        (json!({"dynamic_overlap": {"min": 0, "max": 3}}), "dynamic_overlap.min"),
        (
            json!({"dynamic_overlap": {"min": 3, "max": 9, "confidence": 1.0}}),
            "dynamic_overlap.confidence",
        ),
        (
            json!({"dynamic_overlap": {"min": 3, "max": 9}, "overlap": 5}),
            "overlap",
        ),
        (
            json!({"dynamic_overlap": {"min": 3, "max": 9}, "label_rule": "top:20"}),
            "label_rule",
        ),
        (json!({"dynamic_overlap": {"min": 3, "max": 9, "mode": "x"}}), "mode"),
    ] {
        let mut body = json!({"name": "d"});
        body.as_object_mut()
            .unwrap()
            .extend(settings.as_object().unwrap().clone());
        let (status, answer) = app.post("/api/v1/campaigns", ADMIN, body).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{answer}");
        assert!(answer.to_string().contains(field), "{field}: {answer}");
    }
}

#[tokio::test]
async fn a_clip_whose_first_three_ratings_agree_is_settled_and_handed_out_no_more() {
    let (app, c) = dynamic(1, 9, json!({})).await;
    let got = rate_in_turn(&app, c, &[("a", -2), ("b", -2), ("c", -2), ("d", -2)]).await;
    assert_eq!(got.iter().filter(|g| g.is_some()).count(), 3, "{got:?}");
    let agg = &aggregates(&app, c).await[0];
    assert_eq!(
        (agg["n"].as_i64(), agg["settled"].as_bool()),
        (Some(3), Some(true)),
        "{agg}"
    );
    assert_eq!(agg["expected_more"], 0.0);
}

#[tokio::test]
async fn a_split_clip_gets_ratings_up_to_max_and_then_none() {
    let (app, c) = dynamic(1, 5, json!({})).await;
    let values = [("a", 2), ("b", -2), ("c", 0), ("d", 1), ("e", -1), ("f", 2)];
    let got = rate_in_turn(&app, c, &values).await;
    assert_eq!(got.iter().filter(|g| g.is_some()).count(), 5, "{got:?}");
    let agg = &aggregates(&app, c).await[0];
    assert_eq!(
        (agg["n"].as_i64(), agg["settled"].as_bool()),
        (Some(5), Some(true)),
        "{agg}"
    );
}

#[tokio::test]
async fn an_unsettled_clip_shows_the_ratings_it_is_expected_to_need() {
    let (app, c) = dynamic(2, 9, json!({})).await;
    rate_in_turn(&app, c, &[("a", 2), ("b", -1)]).await;
    let rows = aggregates(&app, c).await;
    let open: Vec<&Value> = rows.iter().filter(|a| a["settled"] == false).collect();
    assert_eq!(open.len(), 2, "{rows:?}");
    assert!(
        open.iter().all(|a| a["expected_more"].as_f64().unwrap() >= 1.0),
        "{rows:?}"
    );
}

#[tokio::test]
async fn a_fixed_campaign_reports_no_settling() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"gold_rate": 0.0, "overlap": 2})).await;
    app.import_clips(c, 1).await;
    let agg = &aggregates(&app, c).await[0];
    assert_eq!((&agg["settled"], &agg["expected_more"]), (&Value::Null, &Value::Null));
}

/// Three annotators rate two clips: `bias` reads everything one point riskier than the others.
async fn biased_campaign(rule: &str) -> (TestApp, i64) {
    let app = TestApp::new().await;
    let c = app
        .campaign(json!({"gold_rate": 0.0, "overlap": 3, "label_rule": rule}))
        .await;
    let clips = app.import_clips(c, 4).await;
    for (name, shift) in [("fair-1", 0), ("fair-2", 0), ("bias", 2)] {
        let token = app.annotator(c, name).await;
        for _ in 0..clips.len() {
            let clip = app.next(&token).await.unwrap();
            // Clips 0 and 1 look safe (−1) to fair raters, 2 and 3 risky (+1).
            let fair = if clip.ends_with('0') || clip.ends_with('1') {
                -1
            } else {
                1
            };
            assert_eq!(
                app.rate(&token, &clip, (fair + shift).min(2)).await.0,
                StatusCode::CREATED
            );
        }
    }
    (app, c)
}

#[tokio::test]
async fn the_annotators_report_estimates_each_annotators_bias() {
    let (app, c) = biased_campaign("gt0").await;
    let (_, people) = app.get(&format!("/api/v1/campaigns/{c}/annotators"), ADMIN).await;
    let bias = |name: &str| {
        people.as_array().unwrap().iter().find(|p| p["name"] == name).unwrap()["bias"]
            .as_f64()
            .unwrap()
    };
    assert!(
        bias("bias") > 0.5 && bias("fair-1") < 0.0 && bias("fair-2") < 0.0,
        "{people}"
    );
}

#[tokio::test]
async fn gt0_debiased_labels_by_the_debiased_score_and_gt0_by_the_mean() {
    for (rule, score) in [("gt0", "mean"), ("gt0-debiased", "debiased_score")] {
        let (app, c) = biased_campaign(rule).await;
        for row in aggregates(&app, c).await {
            let label = u64::from(row[score].as_f64().unwrap() > 0.0);
            assert_eq!(row["label"].as_u64(), Some(label), "{rule}: {row}");
            assert!(row["debiased_score"].is_f64(), "{row}");
        }
    }
}

#[tokio::test]
async fn patch_sets_the_model_file_the_next_annotators_load() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let body = json!({"model_file": "/models/campaign-1.srm"}).to_string();
    let (status, campaign) = app
        .send(
            "PATCH",
            &format!("/api/v1/campaigns/{c}"),
            Some(ADMIN),
            Some(body.into()),
            "application/json",
        )
        .await;
    assert_eq!(status, StatusCode::OK, "{campaign}");
    let (_, stored) = app.get(&format!("/api/v1/campaigns/{c}"), ADMIN).await;
    assert_eq!(stored["model_file"], "/models/campaign-1.srm");
}

#[tokio::test]
async fn patch_refuses_a_model_file_that_is_no_url() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({})).await;
    let body = json!({"model_file": "models\\x.srm"}).to_string();
    let (status, answer) = app
        .send(
            "PATCH",
            &format!("/api/v1/campaigns/{c}"),
            Some(ADMIN),
            Some(body.into()),
            "application/json",
        )
        .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{answer}");
}
