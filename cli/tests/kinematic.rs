//! The `kinematic` preset end to end: `train` records it in the model file, `predict` and
//! `explain` follow it, and `eval` tests one model on several sets with the faithfulness check.

use std::path::PathBuf;
use std::process::{Command, Output};

const SAMPLES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../public/clips/samples.jsonl");

/// A small model, with a third of the six sample clips held out for selection.
const SMALL: [&str; 6] = ["--hidden", "8", "--lstm-hidden", "8", "--val-frac", "0.34"];

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_scenerisk"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn scenerisk(args: &[&str]) -> Output {
    let out = run(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn scratch(name: &str) -> String {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(name)
        .to_string_lossy()
        .into_owned()
}

/// The JSON header of the model file at `path`.
fn header(path: &str) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap();
    let rest = &bytes[b"SCENERISK-MODEL\n".len()..];
    let len = u64::from_le_bytes(rest[..8].try_into().unwrap()) as usize;
    serde_json::from_slice(&rest[8..8 + len]).unwrap()
}

#[test]
fn the_kinematic_preset_is_recorded_and_predict_follows_it() {
    let model = scratch("kinematic.srm");
    let args = [
        "train",
        "--data",
        SAMPLES,
        "--out",
        &model,
        "--preset",
        "kinematic",
        "--epochs",
        "2",
    ];
    scenerisk(&[&args[..], &SMALL[..]].concat());
    let header = header(&model);
    assert_eq!(header["model"]["conv"], "Edge", "{}", header["model"]);
    assert_eq!(header["model"]["pooling"], "Attention");
    assert_eq!(header["model"]["attributes"], true);
    assert_eq!(header["graph"]["lanes"], "adjacent");
    assert_eq!(
        header["graph"]["attributes"]["ttc_cap_s"], 10.0,
        "the scales travel with the model"
    );
    assert_eq!(
        header["metadata"]["train"]["lr"], 1e-3,
        "the preset's training defaults"
    );
    let out = scenerisk(&["predict", "--model", &model, SAMPLES]);
    let first: serde_json::Value =
        serde_json::from_str(String::from_utf8(out.stdout).unwrap().lines().next().unwrap()).unwrap();
    let frame = &first["frames"][0];
    let alpha: f64 = frame["alpha"]
        .as_object()
        .unwrap()
        .values()
        .map(|a| a.as_f64().unwrap())
        .sum();
    assert!(
        (alpha - 1.0).abs() < 1e-4,
        "attention α sums to 1 over a frame's nodes: {alpha}"
    );
    let svg = scratch("kinematic.svg");
    let clip = first["clip_id"].as_str().unwrap();
    scenerisk(&["explain", "--model", &model, SAMPLES, "--clip", clip, "--out", &svg]);
    assert!(std::fs::read_to_string(&svg).unwrap().contains("node attention α"));
}

#[test]
fn paper_graphs_cannot_feed_a_model_that_reads_attributes() {
    let out = run(&[
        "train",
        "--data",
        SAMPLES,
        "--out",
        &scratch("never.srm"),
        "--attributes",
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--attributes needs graphs with attributes"), "{err}");
}

#[test]
fn one_trained_model_is_tested_on_every_test_set_with_its_faithfulness() {
    let twice = scratch("kinematic-samples-twice.jsonl");
    let samples = std::fs::read_to_string(SAMPLES).unwrap();
    std::fs::write(&twice, format!("{samples}{samples}")).unwrap();
    let summary = scratch("kinematic-eval.json");
    let args = [
        "eval",
        "--train-on",
        SAMPLES,
        "--test-on",
        SAMPLES,
        "--test-on",
        &twice,
        "--splits",
        "1",
        "--preset",
        "kinematic",
        "--epochs",
        "2",
        "--faithfulness",
        "--summary",
        &summary,
    ];
    let out = scenerisk(&[&args[..], &SMALL[..]].concat());
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text.matches("## tested on ").count(), 2, "{text}");
    assert_eq!(text.matches("| model |").count(), 2, "{text}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let sets = summary["test_sets"].as_array().unwrap();
    assert_eq!(sets.len(), 2);
    let once = &sets[0]["rows"][4];
    let doubled = &sets[1]["rows"][4];
    assert_eq!(once["name"], "model");
    // The same model on the same clips twice: the same AUC, twice the risky clips checked.
    assert_eq!(once["splits"][0]["auc"], doubled["splits"][0]["auc"]);
    let (a, b) = (&once["faithfulness"], &doubled["faithfulness"]);
    assert_eq!(
        b["clips"].as_u64().unwrap(),
        2 * a["clips"].as_u64().unwrap(),
        "{a} {b}"
    );
    // Removing the top-α vehicle is the same removal on each copy (the random one is drawn anew).
    let (top_a, top_b) = (
        a["mean_top_drop"].as_f64().unwrap(),
        b["mean_top_drop"].as_f64().unwrap(),
    );
    assert!((top_a - top_b).abs() < 1e-6, "{a} {b}");
}
