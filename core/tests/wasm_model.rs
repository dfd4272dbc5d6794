//! The default model compiled to WebAssembly and run in headless Chromium gives the sample clip
//! the native risk (golden file written by `model_golden.rs`).
//!
//! Run with `wasm-pack test --headless --chrome --release core` (as `tests/run.sh` does; the
//! core crate's wasm32 dev-dependency on itself turns on the features these tests need).

#![cfg(all(target_arch = "wasm32", feature = "model"))]

mod common;

use wasm_bindgen_test::{wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

#[wasm_bindgen_test]
fn default_model_in_the_browser_matches_the_native_risk() {
    let in_browser = common::sample_risks();
    let golden = common::golden_risks();
    assert_eq!(in_browser.len(), golden.len(), "clip count");
    for (clip, (got, want)) in in_browser.iter().zip(&golden).enumerate() {
        assert!((got - want).abs() < 1e-4, "clip {clip}: browser {got} vs native {want}");
    }
}
