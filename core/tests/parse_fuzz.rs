//! Fuzzing the clip parser (seeded, a bounded number of cases): damaged and arbitrary lines get a
//! `ClipError`, never a panic, and every line it accepts round-trips and builds its scene graphs.
#![cfg(not(target_arch = "wasm32"))]

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use scenerisk_core::{GraphConfig, SceneGraph, parse_clip_line};

const SAMPLE: &str = include_str!("../samples/lane-change.jsonl");

/// Fixed seed and case count: the same cases on every run.
fn config() -> Config {
    Config {
        cases: 512,
        rng_seed: RngSeed::Fixed(24),
        failure_persistence: None,
        ..Config::default()
    }
}

/// The sample line with bytes replaced, deleted or inserted at random places.
fn damaged_sample() -> impl Strategy<Value = String> {
    let line = SAMPLE.trim().as_bytes().to_vec();
    let edit = (0..line.len(), 0u8..3, any::<u8>());
    proptest::collection::vec(edit, 1..8).prop_map(move |edits| {
        let mut bytes = line.clone();
        for (at, kind, byte) in edits {
            let at = at.min(bytes.len().saturating_sub(1));
            match kind {
                0 => bytes[at] = byte,
                1 => {
                    bytes.remove(at);
                }
                _ => bytes.insert(at, byte),
            }
        }
        String::from_utf8_lossy(&bytes).into_owned()
    })
}

/// A parsed line must survive its own serialisation and graph extraction.
fn check_accepted(line: &str) -> Result<(), TestCaseError> {
    if let Ok(clip) = parse_clip_line("fuzz", 1, line) {
        let again = parse_clip_line("fuzz", 1, &clip.to_json_line());
        prop_assert!(again.is_ok(), "the parser refuses its own output: {:?}", again.err());
        prop_assert_eq!(again.unwrap(), clip.clone());
        for config in [GraphConfig::default(), GraphConfig::kinematic()] {
            // Errors are fine (e.g. an ego outside every lane); panics are not.
            let _ = SceneGraph::of_clip(&clip, &config);
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn damaged_sample_lines_never_panic(line in damaged_sample()) {
        check_accepted(&line)?;
    }

    #[test]
    fn arbitrary_text_never_panics(line in "\\PC{0,200}") {
        check_accepted(&line)?;
    }

    #[test]
    fn numbers_anywhere_never_panic(value in prop_oneof![
        Just("1e308".to_owned()), Just("-1e308".to_owned()), Just("0".to_owned()), Just("-0.0".to_owned()),
        Just("1e-320".to_owned()), Just("9223372036854775807".to_owned()), Just("-1".to_owned()),
        any::<f64>().prop_map(|f| format!("{f:e}")),
    ], which in 0usize..64) {
        // Replace the `which`-th number of the sample with an extreme one.
        let line = SAMPLE.trim();
        let numbers: Vec<(usize, usize)> = number_spans(line);
        let (start, end) = numbers[which % numbers.len()];
        let edited = format!("{}{value}{}", &line[..start], &line[end..]);
        check_accepted(&edited)?;
    }
}

/// Byte ranges of the JSON numbers in `line`.
fn number_spans(line: &str) -> Vec<(usize, usize)> {
    let bytes = line.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    let mut in_string = false;
    while i < bytes.len() {
        let b = bytes[i];
        if b == b'"' {
            in_string = !in_string;
        } else if !in_string && (b == b'-' || b.is_ascii_digit()) {
            let start = i;
            while i < bytes.len() && matches!(bytes[i], b'-' | b'+' | b'.' | b'e' | b'E' | b'0'..=b'9') {
                i += 1;
            }
            spans.push((start, i));
            continue;
        }
        i += 1;
    }
    spans
}
