//! Aggregates, raw ratings, exports and agreement follow the campaign's label rule.

use axum::http::StatusCode;
use serde_json::{Value, json};

use crate::common::{ADMIN, TestApp};

/// Three clips rated once each (overlap 1), with stored predictions for the first and the last.
async fn rated_with_predictions() -> (TestApp, i64) {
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
    (app, c)
}

#[tokio::test]
async fn aggregates_put_the_stored_model_risk_next_to_the_crowd_label() {
    let (app, c) = rated_with_predictions().await;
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
}

#[tokio::test]
async fn the_aggregates_csv_has_the_model_risk_after_the_open_leases_or_nothing() {
    let (app, c) = rated_with_predictions().await;
    let (_, csv) = app
        .get(&format!("/api/v1/campaigns/{c}/aggregates?format=csv"), ADMIN)
        .await;
    let csv = csv.as_str().unwrap();
    assert!(csv.lines().nth(1).unwrap().contains(",gt0,0,0.25,"), "{csv}");
    assert!(csv.lines().nth(2).unwrap().contains(",gt0,0,,"), "{csv}");
}

/// Two clips rated by three annotators under the `ge0` rule: means 1/3 (risky) and −4/3 (safe).
async fn rated_under_ge0() -> (TestApp, i64) {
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
    (app, c)
}

#[tokio::test]
async fn aggregates_label_each_clip_by_the_campaign_rule() {
    let (app, c) = rated_under_ge0().await;
    let (_, aggregates) = app.get(&format!("/api/v1/campaigns/{c}/aggregates"), ADMIN).await;
    let first = &aggregates[0];
    assert_eq!(
        (first["n"].clone(), first["median"].clone(), first["label"].clone()),
        (json!(3), json!(0.0), json!(1))
    );
    assert_eq!(first["label_rule"], "ge0");
    assert_eq!(aggregates[1]["label"], 0);
}

#[tokio::test]
async fn the_aggregates_csv_has_a_header_and_one_row_per_clip() {
    let (app, c) = rated_under_ge0().await;
    let (status, csv) = app
        .get(&format!("/api/v1/campaigns/{c}/aggregates?format=csv"), ADMIN)
        .await;
    assert_eq!(status, StatusCode::OK);
    let csv = csv.as_str().unwrap();
    assert!(
        csv.starts_with("clip_id,gold,n,mean,median,sd,label,label_rule,open_leases,model_risk,debiased_score,settled,expected_more\nclip-000,false,3,"),
        "{csv}"
    );
    assert_eq!(csv.lines().count(), 3, "{csv}");
}

#[tokio::test]
async fn the_raw_ratings_list_every_rating() {
    let (app, c) = rated_under_ge0().await;
    let (_, raw) = app.get(&format!("/api/v1/campaigns/{c}/ratings"), ADMIN).await;
    assert_eq!(raw.as_array().unwrap().len(), 6);
}

#[tokio::test]
async fn the_clip_export_is_valid_clip_jsonl_with_the_crowd_labels() {
    let (app, c) = rated_under_ge0().await;
    let (_, jsonl) = app
        .get(&format!("/api/v1/campaigns/{c}/export/clips.jsonl"), ADMIN)
        .await;
    let clips = scenerisk_core::parse_clips("export", jsonl.as_str().unwrap()).expect("the export is valid clip JSONL");
    assert_eq!(clips.len(), 2);
    assert_eq!(clips[0].ratings.as_deref(), Some(&[1, 0, 0][..]));
    assert_eq!(clips[0].label, Some(1));
    assert_eq!(clips[0].metrics.as_ref().unwrap()["crowd_label_rule"], "ge0");
}

#[tokio::test]
async fn labels_txt_gives_the_mean_the_count_and_the_label() {
    let (app, c) = rated_under_ge0().await;
    let (_, labels) = app
        .get(&format!("/api/v1/campaigns/{c}/export/labels.txt"), ADMIN)
        .await;
    assert_eq!(
        labels.as_str().unwrap(),
        "# label rule: ge0 (risky if mean rating >= 0)\n# clip_id: mean rating (3 decimals), ratings, label (1 = risky under the rule)\n\
         clip-000: 0.333, 3, 1\nclip-001: -1.333, 3, 0\n"
    );
}

#[tokio::test]
async fn agreement_gives_the_campaign_alpha_and_one_per_annotator() {
    let (app, c) = rated_under_ge0().await;
    let (_, agreement) = app.get(&format!("/api/v1/campaigns/{c}/agreement"), ADMIN).await;
    assert!(agreement["alpha_interval"].as_f64().unwrap() > 0.5, "{agreement}");
    assert_eq!(agreement["annotators"].as_array().unwrap().len(), 3);
}

#[tokio::test]
async fn a_kept_report_follows_every_new_rating() {
    let app = TestApp::new().await;
    let c = app.campaign(json!({"overlap": 3, "gold_rate": 0.0})).await;
    app.import_clips(c, 1).await;
    let path = format!("/api/v1/campaigns/{c}/agreement");
    let mut seen = Vec::new();
    for (name, value) in [("a", 2), ("b", 2), ("c", -2)] {
        let token = app.annotator(c, name).await;
        let clip = app.next(&token).await.unwrap();
        assert_eq!(app.rate(&token, &clip, value).await.0, StatusCode::CREATED);
        let (_, first) = app.get(&path, ADMIN).await;
        let (_, again) = app.get(&path, ADMIN).await;
        assert_eq!(first, again, "nothing changed between the two calls");
        seen.push(first["annotators"].as_array().unwrap().len());
    }
    assert_eq!(seen, [1, 2, 3], "each rating is in the next report");
}

#[tokio::test]
async fn kept_aggregates_stop_counting_a_lease_once_it_expires() {
    let app = TestApp::new().await;
    let c = app
        .campaign(json!({"overlap": 1, "gold_rate": 0.0, "lease_seconds": 1}))
        .await;
    app.import_clips(c, 1).await;
    let token = app.annotator(c, "away").await;
    app.next(&token).await.unwrap();
    let path = format!("/api/v1/campaigns/{c}/aggregates");
    assert_eq!(app.get(&path, ADMIN).await.1[0]["open_leases"], 1);
    tokio::time::sleep(std::time::Duration::from_millis(1100)).await;
    assert_eq!(
        app.get(&path, ADMIN).await.1[0]["open_leases"],
        0,
        "no write in between"
    );
}
