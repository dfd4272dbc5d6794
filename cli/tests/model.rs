//! `scenerisk train`, `predict` and `explain` end to end on the bundled sample clips, for the
//! paper's configuration and the `kinematic` preset (recorded in the model file, followed by
//! `predict` and `explain`, and tested by `eval` on several sets with the faithfulness check).

use std::path::PathBuf;
use std::process::{Command, Output};

const SAMPLES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../public/clips/samples.jsonl");

/// Runs the binary with `args`, whatever its exit status.
fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_scenerisk"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Runs the binary with `args`, which must succeed.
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

/// A small model, with a third of the six sample clips held out for selection.
const SMALL: [&str; 6] = ["--hidden", "8", "--lstm-hidden", "8", "--val-frac", "0.34"];

/// Trains a small model for two epochs into `out`, with the options `extra`.
fn train(out: &str, extra: &[&str]) {
    let run = [
        "train",
        "--data",
        SAMPLES,
        "--out",
        out,
        "--epochs",
        "2",
        "--batch-size",
        "4",
    ];
    scenerisk(&[&run[..], &SMALL[..], extra].concat());
}

#[test]
fn mirror_training_is_recorded_and_trains_another_model() {
    let (plain, mirror) = (scratch("plain.srm"), scratch("mirror.srm"));
    train(&plain, &[]);
    train(&mirror, &["--mirror"]);
    assert_ne!(std::fs::read(&plain).unwrap(), std::fs::read(&mirror).unwrap());
    let summary = |path: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(format!("{path}.json")).unwrap()).unwrap()
    };
    assert_eq!(summary(&plain)["train"]["mirror"], false);
    assert_eq!(summary(&mirror)["train"]["mirror"], true);
}

#[test]
fn sharded_training_is_recorded_and_repeats_itself() {
    let (first, second) = (scratch("sharded-1.srm"), scratch("sharded-2.srm"));
    train(&first, &["--shards", "2"]);
    train(&second, &["--shards", "2"]);
    assert_eq!(std::fs::read(&first).unwrap(), std::fs::read(&second).unwrap());
    let summary: serde_json::Value = serde_json::from_slice(&std::fs::read(format!("{first}.json")).unwrap()).unwrap();
    assert_eq!(summary["train"]["shards"], 2);
    let refused = run(&[
        "train",
        "--data",
        SAMPLES,
        "--out",
        &scratch("none.srm"),
        "--shards",
        "0",
    ]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--shards"));
}

#[test]
fn training_is_deterministic_and_predict_and_explain_agree() {
    let (first, second) = (scratch("model-a.srm"), scratch("model-b.srm"));
    train(&first, &[]);
    train(&second, &[]);
    let same = std::fs::read(&first).unwrap() == std::fs::read(&second).unwrap();
    assert!(same, "the same command writes the same model file, byte for byte");

    let out = scenerisk(&["predict", "--model", &first, SAMPLES]);
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 6, "one line per sample clip");
    let first_clip = &lines[0];
    let risk = first_clip["risk"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&risk), "{first_clip}");
    let frames = first_clip["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 36);
    let beta: f64 = frames.iter().map(|f| f["beta"].as_f64().unwrap()).sum();
    assert!((beta - 1.0).abs() < 1e-4, "β sums to 1 over the frames, got {beta}");

    let clip_id = first_clip["clip_id"].as_str().unwrap();
    let svg_path = scratch("explain.svg");
    scenerisk(&[
        "explain", "--model", &first, SAMPLES, "--clip", clip_id, "--out", &svg_path,
    ]);
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert!(
        svg.contains(&format!("{clip_id} risk {risk:.3}")),
        "the figure shows predict's risk"
    );
    assert_eq!(svg.matches("\">t=").count(), 36, "one panel per frame");
    assert_eq!(svg.matches("β=").count(), 36, "one bar per frame");
    for key in [
        "node attention α",
        "pooled out",
        "ego",
        "lane boundaries",
        "stroke-dasharray",
    ] {
        assert!(svg.contains(key), "the legend or lanes lack {key:?}");
    }
}

/// `scenerisk eval` of the small model on the sample clips (2 splits, a third held out for
/// testing) with `extra` arguments, its summary written to `summary`; the caller checks the status.
fn eval_samples(summary: &str, extra: &[&str]) -> Output {
    eval_samples_command(summary, extra).output().expect("the binary runs")
}

/// The command [`eval_samples`] runs, to adjust before running it.
fn eval_samples_command(summary: &str, extra: &[&str]) -> Command {
    eval_command(SAMPLES, summary, extra)
}

/// `eval` of the clips of `data` over 2 splits, with a small model and the options `extra`.
fn eval_command(data: &str, summary: &str, extra: &[&str]) -> Command {
    let args = [
        "eval",
        "--data",
        data,
        "--splits",
        "2",
        "--test-frac",
        "0.34",
        "--summary",
        summary,
    ];
    let mut command = Command::new(env!("CARGO_BIN_EXE_scenerisk"));
    command.args(args.iter().chain(extra).chain(&SMALL));
    command
}

#[test]
fn eval_reports_the_baselines_next_to_the_model() {
    let summary_path = scratch("eval-summary.json");
    let summary = summary_path.clone();
    let out = eval_samples(&summary, &["--epochs", "3", "--patience", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(
        table.contains("| baseline: min corridor gap (no learning) |"),
        "{table}"
    );
    assert!(table.contains("from the graphs (no learning) |"), "{table}");
    assert!(table.contains("summaries of the graphs (learned) |"), "{table}");
    assert!(
        table.contains("kinematic summaries of the frames (learned) |"),
        "{table}"
    );
    assert!(table.contains("| model |"), "{table}");
    assert!(
        table.contains("| baseline: pixel CNN+LSTM (DeepTL-style) on bird's-eye rasters of the frames (learned) | "),
        "{table}"
    );
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let rows = summary["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 7);
    for baseline in &rows[..2] {
        assert_eq!(
            baseline["gap_thresholds_m"].as_array().unwrap().len(),
            2,
            "one threshold per split"
        );
        assert!(baseline["model"].is_null());
    }
    // The graph baseline's values are the distance bounds (4, 7, 10, 16, 25 m): its thresholds lie
    // halfway between two of them.
    let bounds = [4.0, 7.0, 10.0, 16.0, 25.0];
    let midpoints: Vec<f64> = bounds
        .iter()
        .flat_map(|a| bounds.iter().filter(move |b| *b > a).map(move |b| (a + b) / 2.0))
        .collect();
    for t in rows[1]["gap_thresholds_m"].as_array().unwrap() {
        let t = t.as_f64().unwrap();
        assert!(midpoints.contains(&t), "graph threshold {t}");
    }
    for learned in &rows[2..4] {
        assert!(learned["model"].is_null() && learned.get("gap_thresholds_m").is_none());
        assert!(learned["l2"].as_f64().is_some_and(|l2| l2 > 0.0), "{learned}");
        for split in learned["splits"].as_array().unwrap() {
            let auc = split["auc"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&auc), "{split}");
        }
        assert_eq!(learned["splits"].as_array().unwrap().len(), 2);
    }
    let boosted = &rows[4];
    assert!(
        boosted["name"].as_str().unwrap().contains("gradient-boosted trees"),
        "{boosted}"
    );
    assert!(boosted["model"].is_null());
    let aucs: Vec<f64> = boosted["splits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["auc"].as_f64().unwrap())
        .collect();
    assert!(
        aucs.len() == 2 && aucs.iter().all(|a| (0.0..=1.0).contains(a)),
        "{boosted}"
    );
    // The pixel baseline: trained per split, at most `--epochs`, its settings recorded.
    let pixel = &rows[5];
    assert!(pixel["name"].as_str().unwrap().contains("DeepTL-style"), "{pixel}");
    assert!(pixel["model"].is_null());
    assert_eq!(pixel["pixel"]["epochs"], 3, "{pixel}");
    assert_eq!(pixel["pixel"]["patience"], 1, "{pixel}");
    for split in pixel["splits"].as_array().unwrap() {
        let auc = split["auc"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&auc), "{split}");
    }
    for row in [pixel, &rows[6]] {
        let epochs = row["best_epochs"].as_array().unwrap();
        assert_eq!(epochs.len(), 2);
        for epoch in epochs {
            assert!((1..=3).contains(&epoch.as_u64().unwrap()), "{epoch}");
        }
    }
    // Left out on request.
    let out = eval_samples(&summary_path, &["--epochs", "1", "--no-pixel"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!String::from_utf8(out.stdout).unwrap().contains("pixel CNN+LSTM"));
    assert_eq!(summary["train"]["patience"], 1);
}

#[test]
fn rule_labels_relabel_the_clips_by_the_graph_rule() {
    // Every sample clip twice, so that the rule of 7 m gives two risky clips, one for each side
    // of a stratified split.
    let twice = scratch("samples-twice.jsonl");
    let samples = std::fs::read_to_string(SAMPLES).unwrap();
    std::fs::write(&twice, format!("{samples}{samples}")).unwrap();
    let summary = scratch("rule-summary.json");
    let eval = |data: &str, rule: &[&str]| {
        let extra = [&["--epochs", "1", "--no-pixel"], rule].concat();
        eval_command(data, &summary, &extra).output().expect("the binary runs")
    };
    let out = eval(&twice, &["--rule-labels", "7"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("rule labels: 2 of 12 clips risky"));
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(summary["rule_labels_m"], 7.0);
    for split in summary["rows"][1]["splits"].as_array().unwrap() {
        assert_eq!(split["accuracy"], 1.0, "the graph baseline follows its own rule");
        assert_eq!(split["auc"], 1.0, "both classes are in every test split");
    }
    // No sample clip has a vehicle in its lane within 4 m: one class only is refused.
    let out = eval(&twice, &["--rule-labels", "4"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains(
        "with the labels of --rule-labels 4, needs at least 2 risky and 2 safe labelled clips; it has 0 risky and 12 safe"
    ));
    // The six clips once give one risky clip, which cannot be on both sides of a split.
    let out = eval(SAMPLES, &["--rule-labels", "7"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("with the labels of --rule-labels 7, needs at least 2 risky and 2 safe labelled clips; it has 1 risky and 5 safe")
    );
    // Counting every vehicle, not only those in the ego's lanes, one more clip is risky.
    let out = eval(&twice, &["--rule-labels", "7", "--rule-any-lane"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("rule labels: 4 of 12 clips risky"));
}

/// Training on one class, testing on one class (no ROC AUC), and predicting in batches of no
/// clips are refused, the first two with the counts.
#[test]
fn one_class_and_empty_batches_are_refused() {
    let safe = scratch("safe-only.jsonl");
    let samples = std::fs::read_to_string(SAMPLES).unwrap();
    let safe_lines: Vec<&str> = samples
        .lines()
        .filter(|line| serde_json::from_str::<serde_json::Value>(line).unwrap()["label"] == 0)
        .collect();
    std::fs::write(&safe, safe_lines.join("\n") + "\n").unwrap();
    let out = run(&[
        "train",
        "--data",
        &safe,
        "--out",
        &scratch("one-class.srm"),
        "--epochs",
        "1",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains(
        "safe-only.jsonl: training needs at least 1 risky and 1 safe labelled clips; it has 0 risky and 3 safe"
    ));
    let out = run(&["eval", "--train-on", SAMPLES, "--test-on", &safe, "--epochs", "1"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("safe-only.jsonl: a test set (for its ROC AUC) needs at least 1 risky and 1 safe labelled clips")
    );
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../public/models/default.srm");
    let out = run(&["predict", "--model", model, SAMPLES, "--batch-size", "0"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("invalid value '0' for '--batch-size"));
}

/// Training runs in worker processes give the same output and summary as in one process, for
/// the ablation's nine rows and the pixel baseline too (20 runs over 3 workers).
#[test]
fn eval_in_worker_processes_matches_one_process() {
    let run = |jobs: &str| {
        let summary = scratch(&format!("jobs-{jobs}-summary.json"));
        let out = eval_samples(&summary, &["--epochs", "2", "--ablation", "--jobs", jobs]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let summary = std::fs::read_to_string(&summary).unwrap();
        let stderr = String::from_utf8(out.stderr).unwrap();
        ((String::from_utf8(out.stdout).unwrap(), summary), stderr)
    };
    let ((alone, _), (workers, stderr)) = (run("1"), run("3"));
    assert!(
        stderr.contains("eval: 20 training runs in 3 worker processes"),
        "{stderr}"
    );
    // The 18 model runs and the pixel baseline's 2.
    assert_eq!(stderr.matches(": done, epoch ").count(), 20, "a line per run: {stderr}");
    assert!(stderr.contains("pixel baseline split 2/2: done, epoch "), "{stderr}");
    assert!(stderr.contains("best config split 2/2: done, epoch "), "{stderr}");
    // A worker's line carries the run's test scores: those of its line on stdout.
    let line = alone
        .0
        .lines()
        .find(|l| l.starts_with("best config | split  2:"))
        .unwrap();
    let after = |key: &str| line.split(key).nth(1).unwrap().split([' ', ')', ',']).next().unwrap();
    let report = format!(
        "best config split 2/2: done, epoch {} selected, test acc {} auc {}\n",
        after("(epoch "),
        after(" acc "),
        after(" auc ")
    );
    assert!(stderr.contains(&report), "{report:?} in {stderr}");
    assert!(alone.0.contains("| best config |"), "{}", alone.0);
    assert_eq!(alone, workers);
}

/// A worker that cannot write its results fails the evaluation with a message naming it.
#[test]
fn a_failing_worker_fails_the_evaluation() {
    let summary = scratch("failing-worker-summary.json");
    let out = eval_samples_command(&summary, &["--epochs", "1", "--jobs", "2"])
        .env("TMPDIR", scratch("no-such-dir/inside"))
        .output()
        .expect("the binary runs");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("eval worker") && stderr.contains("failed"), "{stderr}");
    assert!(
        !std::path::Path::new(&summary).exists(),
        "no summary from a failed evaluation"
    );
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
    assert_eq!(header["model"]["clip_summary"], true, "the hybrid readout");
    assert_eq!(header["model"]["summary_dropout"], 0.5);
    assert_eq!(
        header["metadata"]["train"]["independent_members"], 3,
        "three models trained one after the other"
    );
    assert_eq!(header["model"]["members"], 3, "averaged in one file");
    assert_eq!(
        header["model"]["summary_trees"], 100,
        "the trees on the clip summary travel in the file"
    );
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
fn summary_trees_need_the_clip_summary() {
    let model = scratch("no-summary-trees.srm");
    let args = [
        "train",
        "--data",
        SAMPLES,
        "--out",
        &model,
        "--preset",
        "kinematic",
        "--clip-summary",
        "false",
    ];
    let out = run(&args);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("summary_trees") && err.contains("clip_summary"), "{err}");
    assert!(!std::path::Path::new(&model).exists(), "nothing written");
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
    assert_eq!(text.matches("| baseline: pixel CNN+LSTM").count(), 2, "{text}");
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let sets = summary["test_sets"].as_array().unwrap();
    assert_eq!(sets.len(), 2);
    let once = &sets[0]["rows"][6];
    let doubled = &sets[1]["rows"][6];
    assert_eq!(once["name"], "model");
    // One pixel network per training seed, scored on each set: the same AUC on the doubled set.
    let (pixel_once, pixel_doubled) = (&sets[0]["rows"][5], &sets[1]["rows"][5]);
    assert_eq!(pixel_once["splits"][0]["auc"], pixel_doubled["splits"][0]["auc"]);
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
