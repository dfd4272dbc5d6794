//! The `scenerisk` binary end to end: exit codes, messages and outputs.

use std::path::PathBuf;
use std::process::{Command, Output};

const SAMPLE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../core/samples/lane-change.jsonl");

fn scenerisk(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_scenerisk"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// A scratch file under the target dir holding `text`.
fn scratch(name: &str, text: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn validate_accepts_the_sample() {
    let out = scenerisk(&["validate", SAMPLE]);
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        "1 clips checked: 1 valid, 0 invalid\n"
    );
}

#[test]
fn validate_reports_every_bad_clip_and_duplicates() {
    let good = std::fs::read_to_string(SAMPLE).unwrap();
    let good = good.trim();
    let bad_fps = good.replace("\"fps\":10", "\"fps\":0");
    let other = good
        .replace("sample-0001", "sample-0002")
        .replace("\"t\":0.3,", "\"t\":0.1,");
    let path = scratch("mixed.jsonl", &format!("{bad_fps}\n{good}\n{other}\n{good}\n"));
    let out = scenerisk(&["validate", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let file = path.display();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let expected = format!(
        "{file}:1 (clip sample-0001): fps: must be > 0, got 0\n\
         {file}:3 (clip sample-0002): frames[3].t: must be greater than the previous frame's t (0.2), got 0.1\n\
         {file}:4 (clip sample-0001): clip_id: duplicate of the clip on line 2\n"
    );
    assert_eq!(stderr, expected);
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        "4 clips checked: 1 valid, 3 invalid\n"
    );
}

#[test]
fn validate_names_a_missing_file() {
    let out = scenerisk(&["validate", "/nonexistent/clips.jsonl"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).starts_with("error: /nonexistent/clips.jsonl: cannot open:"));
}

#[test]
fn graph_prints_one_json_line_per_frame() {
    let out = scenerisk(&["graph", SAMPLE, "--clip", "sample-0001"]);
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(stdout.lines().count(), 12);
    let frame6: serde_json::Value = serde_json::from_str(stdout.lines().nth(6).unwrap()).unwrap();
    assert_eq!(frame6["frame"], 6);
    assert_eq!(frame6["nodes"][0]["type"], "ego");
    let ego_lanes: Vec<_> = frame6["edges"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["src"] == 0 && e["relation"] == "is_in")
        .map(|e| {
            frame6["nodes"][e["dst"].as_u64().unwrap() as usize]["id"]
                .as_str()
                .unwrap()
                .to_owned()
        })
        .collect();
    assert_eq!(
        ego_lanes,
        ["Middle Lane", "Right Lane"],
        "halfway through the change the ego straddles"
    );
}

/// A reader that has gone (`scenerisk graph … | head`) ends the command quietly, not with a panic.
#[test]
fn output_to_a_closed_pipe_ends_quietly() {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_scenerisk"))
        .args(["graph", SAMPLE, "--clip", "sample-0001"])
        .stdout(writer)
        .output()
        .expect("the binary runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{:?}: {stderr}", out.status);
    assert_eq!(stderr, "");
}

/// Out-of-range training and evaluation options are refused before any work, naming the option.
#[test]
fn out_of_range_training_options_are_refused() {
    let out = scratch("refused.srm", "");
    let out = out.to_str().unwrap();
    let train = ["train", "--data", SAMPLE, "--out", out];
    let eval = ["eval", "--data", SAMPLE];
    for (command, option, value, expected) in [
        (&train[..], "--epochs", "0", "at least 1"),
        (&train, "--batch-size", "0", "at least 1"),
        (&train, "--lr", "-1e-4", "above 0"),
        (&train, "--weight-decay", "NaN", "at least 0"),
        (&train, "--val-frac", "1", "[0, 1)"),
        (&eval, "--splits", "0", "at least 1"),
        (&eval, "--test-frac", "1.5", "between 0 and 1"),
    ] {
        let setting = format!("{option}={value}");
        let args = [command, &[setting.as_str()]].concat();
        let run = scenerisk(&args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(
            stderr.contains(option) && stderr.contains(expected),
            "{args:?}: {stderr}"
        );
    }
    assert_eq!(std::fs::read_to_string(out).unwrap(), "", "nothing written");
}

#[test]
fn graph_dot_and_errors() {
    let out = scenerisk(&[
        "graph",
        SAMPLE,
        "--clip",
        "sample-0001",
        "--frame",
        "0",
        "--format",
        "dot",
    ]);
    assert!(out.status.success());
    let dot = String::from_utf8_lossy(&out.stdout);
    assert!(dot.starts_with("digraph \"sample-0001 frame 0\" {\n"));
    assert!(dot.contains("  n2 -> n0 [label=rear_left];\n"), "{dot}");
    let out = scenerisk(&["graph", SAMPLE, "--clip", "nope"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no clip with id \"nope\""));
    let out = scenerisk(&["graph", SAMPLE, "--clip", "sample-0001", "--frame", "40"]);
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        "error: clip sample-0001: no frame 40 (it has 12)\n"
    );
    let out = scenerisk(&["graph", SAMPLE, "--clip", "sample-0001", "--preset", "inches"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown graph preset \"inches\""));
}

#[test]
fn graph_reads_a_toml_config() {
    let config = scratch(
        "graph.toml",
        "pairs = \"all\"\n[thresholds]\nnear_collision = 1\nsuper_near = 2\nvery_near = 3\nnear = 4\nvisible = 5\n",
    );
    let out = scenerisk(&[
        "graph",
        SAMPLE,
        "--clip",
        "sample-0001",
        "--frame",
        "0",
        "--config",
        config.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let graph: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Within 5 m of the ego at frame 0 there is only the truck (2.0, -3.5): 4.03 m away.
    let ids: Vec<_> = graph["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["id"].as_str().unwrap())
        .collect();
    assert_eq!(
        ids,
        ["ego", "truck-3", "Left Lane", "Middle Lane", "Right Lane", "Road"]
    );
}
