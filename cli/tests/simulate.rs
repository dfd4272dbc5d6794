//! `scenerisk simulate`, `stats` and `render` end to end.

use std::process::{Command, Output};

fn scenerisk(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_scenerisk"))
        .args(args)
        .output()
        .expect("the binary runs")
}

#[test]
fn simulate_is_byte_identical_valid_and_summarised() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a/96.jsonl"), dir.path().join("b/96.jsonl"));
    for out in [&a, &b] {
        let run = scenerisk(&[
            "simulate",
            "--preset",
            "96-syn",
            "--seed",
            "3",
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    }
    let (bytes_a, bytes_b) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(bytes_a, bytes_b, "same seed and preset, same bytes");
    assert_eq!(bytes_a.iter().filter(|&&c| c == b'\n').count(), 96);
    let validate = scenerisk(&["validate", a.to_str().unwrap()]);
    assert_eq!(
        String::from_utf8_lossy(&validate.stdout),
        "96 clips checked: 96 valid, 0 invalid\n"
    );
    let stats = String::from_utf8_lossy(&scenerisk(&["stats", a.to_str().unwrap()]).stdout).into_owned();
    assert!(stats.starts_with("clips: 96\nlabels: safe 48, risky 48"), "{stats}");
    let first: serde_json::Value = serde_json::from_slice(bytes_a.split(|&c| c == b'\n').next().unwrap()).unwrap();
    let svg = dir.path().join("clip.svg");
    let clip = first["clip_id"].as_str().unwrap();
    let render = scenerisk(&[
        "render",
        a.to_str().unwrap(),
        "--clip",
        clip,
        "--out",
        svg.to_str().unwrap(),
    ]);
    assert!(render.status.success(), "{}", String::from_utf8_lossy(&render.stderr));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.starts_with("<svg") && text.trim_end().ends_with("</svg>"),
        "{}",
        &text[..80.min(text.len())]
    );
}

#[test]
fn simulate_rejects_bad_settings() {
    let out = scenerisk(&["simulate", "--preset", "42-syn", "--out", "/tmp/never.jsonl"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("42-syn"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = scenerisk(&[
        "simulate",
        "--clips",
        "5",
        "--label-rule",
        "median",
        "--out",
        "/tmp/never.jsonl",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown label rule"));
}
