//! The same scene-graph extraction, compiled to WebAssembly and run in headless Chromium.
//!
//! Run with `wasm-pack test --headless --chrome --release core` (as `tests/run.sh` does; the
//! core crate's wasm32 dev-dependency on itself turns on the features these tests need).

#![cfg(target_arch = "wasm32")]

mod common;

use wasm_bindgen_test::{wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

#[wasm_bindgen_test]
fn sample_graphs_in_the_browser_match_the_native_golden_file() {
    let in_browser = common::sample_graph_lines();
    assert_eq!(in_browser.lines().count(), 12);
    for (frame, (got, want)) in in_browser.lines().zip(common::SAMPLE_GRAPHS.lines()).enumerate() {
        assert_eq!(got, want, "frame {frame}");
    }
}

#[wasm_bindgen_test]
fn malformed_input_is_reported_in_the_browser_too() {
    let line = common::SAMPLE.trim().replace("\"fps\":10", "\"fps\":NaN");
    let err = scenerisk_core::parse_clip_line("clips.jsonl", 1, &line).unwrap_err();
    assert_eq!(
        err.to_string(),
        "clips.jsonl:1 (clip sample-0001): fps: not a finite number"
    );
}
