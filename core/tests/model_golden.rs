//! The shipped default model loads and gives the sample clip the golden risk (the value the
//! browser test in `wasm_model.rs` must reproduce).
#![cfg(feature = "model")]

mod common;

#[test]
fn default_model_risk_of_the_sample_matches_the_golden_file() {
    let native = common::sample_risks();
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        let text = serde_json::to_string(&native).unwrap() + "\n";
        std::fs::write(
            concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/sample.risk.json"),
            text,
        )
        .unwrap();
    }
    let golden = common::golden_risks();
    assert_eq!(native.len(), golden.len(), "clip count");
    for (clip, (got, want)) in native.iter().zip(&golden).enumerate() {
        assert!(
            (got - want).abs() < 1e-5,
            "clip {clip}: risk {got} vs golden {want}; rerun with UPDATE_GOLDEN=1 if intended"
        );
    }
}
