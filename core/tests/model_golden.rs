//! The shipped default model loads and gives the sample clip the golden risk (the value the
//! browser test in `wasm_model.rs` must reproduce), and a model file of an older build still loads.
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

/// The default model of commit `2b97ec1`, written when there were 14 relations.
const MODEL_14_RELATIONS: &[u8] = include_bytes!("fixtures/model-14-relations.srm");

/// The risk that build gave the sample clip with that file (its `sample.risk.json` then).
const MODEL_14_RELATIONS_SAMPLE_RISK: f32 = 0.832_399_55;

/// A file from before `same_lane` loads with a matrix for every relation of this build, the
/// appended ones zero, and still gives the sample clip the risk it gave when it was written.
#[test]
fn a_model_from_before_same_lane_loads_with_zero_matrices_for_it_and_keeps_its_risk() {
    use scenerisk_core::Relation;
    use scenerisk_core::model::{device, file};
    let (model, header) = file::from_bytes(MODEL_14_RELATIONS, &device::inference_device()).unwrap();
    assert_eq!(header.relations.len(), 14);
    assert_eq!(header.model.network.relations, 14);
    let [network] = model.members.as_slice() else {
        panic!("one member")
    };
    assert_eq!(network.config.relations, Relation::COUNT);
    for layer in network.layers.iter().chain(&network.pool.sag) {
        let weights = layer.relations.val();
        assert_eq!(weights.dims()[0], Relation::COUNT);
        let appended = weights.slice(burn::prelude::s![14.., .., ..]);
        let values = appended.into_data().try_to_vec::<f32>().unwrap();
        assert!(values.iter().all(|v| *v == 0.0), "the appended relations hear nothing");
    }
    let risk = common::sample_risks_of(MODEL_14_RELATIONS);
    assert_eq!(risk.len(), 1, "the sample holds one clip");
    assert!(
        (risk[0] - MODEL_14_RELATIONS_SAMPLE_RISK).abs() < 1e-5,
        "risk {} vs {MODEL_14_RELATIONS_SAMPLE_RISK} when the file was written",
        risk[0]
    );
}

/// The `kinematic` default model of commit `fd9f70e` (one member, no clip summary), written
/// before `clip_summary` and `members` existed.
const MODEL_KINEMATIC_ONE_MEMBER: &[u8] = include_bytes!("fixtures/model-kinematic-one-member.srm");

/// A `kinematic` file from before the hybrid readout and ensembles loads as one member without
/// the kinematic statistics and gives the sample clip the risk it gave when it was shipped.
#[test]
fn a_kinematic_model_from_before_the_clip_summary_loads_and_keeps_its_risk() {
    use scenerisk_core::model::{device, file};
    let (model, header) = file::from_bytes(MODEL_KINEMATIC_ONE_MEMBER, &device::inference_device()).unwrap();
    assert!(!header.model.network.clip_summary && header.model.members == 1);
    assert_eq!(model.members.len(), 1);
    let risk = common::sample_risks_of(MODEL_KINEMATIC_ONE_MEMBER);
    assert_eq!(risk.len(), 1, "the sample holds one clip");
    assert!(
        (risk[0] - 0.576_904).abs() < 1e-5,
        "risk {} vs 0.576904 when it was shipped",
        risk[0]
    );
}
