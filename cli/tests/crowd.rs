//! Crowd labels end to end over a real `scenerisk serve`: `crowd-sim` drives campaigns with
//! simulated annotators and repeats itself byte for byte; a campaign's export trains the model
//! the next annotators load (`campaign export`, `train`, `campaign set-model`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::{Value, json};

mod common;

const MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../public/models/default.srm");
const ADMIN: &str = "crowd-test-admin";

fn scenerisk(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_scenerisk"))
        .args(args)
        .env("SCENERISK_ADMIN_TOKEN", ADMIN)
        .output()
        .expect("the binary runs")
}

fn crowd_sim(out: &Path) -> Value {
    let run = scenerisk(&[
        "crowd-sim",
        "--clips",
        "40",
        "--annotators",
        "8",
        "--seeds",
        "5",
        "--policies",
        "fixed,dynamic",
        "--model",
        MODEL,
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    serde_json::from_str(&std::fs::read_to_string(out.join("crowd-sim.json")).unwrap()).unwrap()
}

#[test]
fn crowd_sim_spends_fewer_ratings_under_dynamic_overlap_and_repeats_itself() {
    let dir = tempfile::tempdir().unwrap();
    let (first, second) = (dir.path().join("a"), dir.path().join("b"));
    let outcomes = crowd_sim(&first);
    crowd_sim(&second);
    for name in [
        "crowd-sim.md",
        "crowd-sim.json",
        "crowd-sim.svg",
        "seed5-fixed.jsonl",
        "seed5-dynamic.jsonl",
    ] {
        let (a, b) = (
            std::fs::read(first.join(name)).unwrap(),
            std::fs::read(second.join(name)).unwrap(),
        );
        assert!(a == b, "{name} differs between two runs");
    }
    let (fixed, dynamic) = (&outcomes[0], &outcomes[1]);
    assert_eq!(
        (fixed["policy"].as_str(), fixed["ratings"].as_u64()),
        (Some("fixed"), Some(200))
    );
    let spent = dynamic["ratings"].as_u64().unwrap();
    assert!(
        (120..200).contains(&spent),
        "dynamic 3..9 spent {spent} of fixed 5's 200"
    );
    for o in [fixed, dynamic] {
        let accuracy = o["accuracy"].as_f64().unwrap();
        assert!(accuracy > 0.8, "{o}");
    }
    let exported = std::fs::read_to_string(first.join("seed5-dynamic.jsonl")).unwrap();
    assert_eq!(exported.lines().count(), 40, "every clip labelled");
    let table = std::fs::read_to_string(first.join("crowd-sim.md")).unwrap();
    assert!(table.contains("| dynamic | "), "{table}");
}

/// Rates every clip of the campaign: annotator `i` rates clip `c` +2 when `c` is even, −2 when odd.
async fn rate_all(api: &str, campaign: i64, annotators: usize) {
    let client = reqwest::Client::new();
    let invite: Value = client
        .post(format!("{api}/campaigns/{campaign}/invites"))
        .bearer_auth(ADMIN)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    for i in 0..annotators {
        let body = json!({"invite_token": invite["invite_token"], "name": format!("r{i}")});
        let joined: Value = client
            .post(format!("{api}/join"))
            .json(&body)
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let token = joined["token"].as_str().unwrap().to_owned();
        loop {
            let next: Value = client
                .get(format!("{api}/next"))
                .bearer_auth(&token)
                .send()
                .await
                .unwrap()
                .json()
                .await
                .unwrap();
            let Some(clip) = next["clip_id"].as_str() else { break };
            let even = clip
                .trim_end_matches(|c: char| !c.is_ascii_digit())
                .ends_with(['0', '2', '4', '6', '8']);
            let rating = json!({"submission_id": uuid::Uuid::new_v4(), "clip_id": clip, "phase": "blind",
                                "value": if even { 2 } else { -2 }});
            let status = client
                .post(format!("{api}/ratings"))
                .bearer_auth(&token)
                .json(&rating)
                .send()
                .await
                .unwrap()
                .status();
            assert_eq!(status.as_u16(), 201);
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_campaigns_export_trains_the_model_its_next_annotators_load() {
    let dir = tempfile::tempdir().unwrap();
    let common::Served {
        child: mut server,
        _stdout,
        base,
    } = common::start_server(&dir.path().join("db"), ADMIN);
    let api = format!("{base}/api/v1");
    let clips = dir.path().join("clips.jsonl");
    let simulated = scenerisk(&[
        "simulate",
        "--clips",
        "16",
        "--seed",
        "3",
        "--quiet",
        "--out",
        clips.to_str().unwrap(),
    ]);
    assert!(
        simulated.status.success(),
        "{}",
        String::from_utf8_lossy(&simulated.stderr)
    );
    let server_arg = ["--server", base.as_str()];
    let created = scenerisk(
        &[
            &[
                "campaign",
                "create",
                "--name",
                "loop",
                "--overlap",
                "5",
                "--dynamic-min",
                "3",
                "--label-rule",
                "gt0-debiased",
            ][..],
            &server_arg,
        ]
        .concat(),
    );
    assert!(created.status.success(), "{}", String::from_utf8_lossy(&created.stdout));
    let campaign: Value = serde_json::from_slice(&created.stdout).unwrap();
    assert_eq!(campaign["dynamic_overlap"]["min"], 3, "{campaign}");
    let id = campaign["id"].as_i64().unwrap().to_string();
    let imported = scenerisk(
        &[
            &["campaign", "import", "--campaign", &id, clips.to_str().unwrap()][..],
            &server_arg,
        ]
        .concat(),
    );
    assert!(
        imported.status.success(),
        "{}",
        String::from_utf8_lossy(&imported.stdout)
    );
    rate_all(&api, campaign["id"].as_i64().unwrap(), 4).await;

    // 1. Export the crowd labels; 2. train on them as they are; 3. point the campaign at the model.
    let export: PathBuf = dir.path().join("labelled.jsonl");
    let exported = scenerisk(
        &[
            &[
                "campaign",
                "export",
                "--campaign",
                &id,
                "--out",
                export.to_str().unwrap(),
            ][..],
            &server_arg,
        ]
        .concat(),
    );
    assert!(
        exported.status.success(),
        "{}",
        String::from_utf8_lossy(&exported.stderr)
    );
    let lines = std::fs::read_to_string(&export).unwrap();
    let first: Value = serde_json::from_str(lines.lines().next().unwrap()).unwrap();
    assert_eq!(first["metrics"]["crowd_label_rule"], "gt0-debiased", "{first}");
    assert_eq!(
        first["ratings"].as_array().unwrap().len(),
        3,
        "settled after three agreeing ratings: {first}"
    );
    let model = dir.path().join("campaign.srm");
    let trained = scenerisk(&[
        "train",
        "--data",
        export.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
        "--epochs",
        "2",
    ]);
    assert!(trained.status.success(), "{}", String::from_utf8_lossy(&trained.stderr));
    let set = scenerisk(
        &[
            &["campaign", "set-model", "--campaign", &id, "/models/campaign.srm"][..],
            &server_arg,
        ]
        .concat(),
    );
    assert!(set.status.success(), "{}", String::from_utf8_lossy(&set.stdout));
    let stored: Value = reqwest::Client::new()
        .get(format!("{api}/campaigns/{id}"))
        .bearer_auth(ADMIN)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(stored["model_file"], "/models/campaign.srm");
    let predicted = scenerisk(&["predict", "--model", model.to_str().unwrap(), clips.to_str().unwrap()]);
    assert!(predicted.status.success());
    assert_eq!(String::from_utf8_lossy(&predicted.stdout).lines().count(), 16);
    server.kill().unwrap();
    let _ = server.wait();
}
