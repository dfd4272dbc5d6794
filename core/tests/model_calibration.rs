//! The calibration of the risk margin: applied in the forward pass every prediction goes through,
//! kept by the model file, absent (the identity) in files written before it existed.
#![cfg(feature = "model")]

#[path = "common/synthetic_clips.rs"]
mod synthetic;

use burn::module::Module;
use scenerisk_core::model::calibration::Calibration;
use scenerisk_core::model::file::{self, ModelHeader};
use scenerisk_core::model::predict::Predictor;
use scenerisk_core::model::{Ensemble, ModelConfig, device};
use scenerisk_core::{Clip, GraphConfig, GraphTensors, SceneGraph};

/// Six synthetic clips, alternating safe and risky, with their frame tensors.
fn clips() -> (Vec<Clip>, Vec<Vec<GraphTensors>>) {
    let config = GraphConfig::paper();
    let clips: Vec<Clip> = (0..6)
        .map(|i| synthetic::clip(&format!("c{i}"), i % 2 == 1, 8 + i % 3, 2 + i % 3, 40 + i as u64))
        .collect();
    let tensors = clips
        .iter()
        .map(|c| {
            let graphs = SceneGraph::of_clip(c, &config).unwrap();
            graphs.iter().map(SceneGraph::tensors).collect()
        })
        .collect();
    (clips, tensors)
}

#[test]
fn a_calibrated_model_maps_the_margin_and_its_file_keeps_the_map() {
    let device = device::seeded(device::inference_device(), 3);
    let config = ModelConfig::new().with_layers(1);
    let model = Ensemble::new(vec![config.init(&device).valid()]);
    let (clips, tensors) = clips();
    let refs: Vec<&[GraphTensors]> = tensors.iter().map(Vec::as_slice).collect();
    let margins = model.margins(&refs, 4, &device);
    let map = Calibration {
        scale: 1.75,
        shift: -0.6,
    };
    let calibrated = model.clone().with_calibration(map);
    let risks = calibrated.risks(&refs, 4, &device);
    for (&m, &r) in margins.iter().zip(&risks) {
        assert!(
            (f64::from(r) - map.risk(f64::from(m))).abs() < 1e-5,
            "{r} vs σ(map({m}))"
        );
    }
    // A rising map keeps the order of the risks, so the ROC AUC.
    let mut by_margin: Vec<usize> = (0..margins.len()).collect();
    by_margin.sort_by(|&a, &b| margins[a].total_cmp(&margins[b]));
    assert!(by_margin.windows(2).all(|w| risks[w[0]] <= risks[w[1]]));
    // The file keeps the map, and the one prediction path applies it.
    let header = ModelHeader::new(calibrated.config(), GraphConfig::paper(), serde_json::json!({}));
    let bytes = file::to_bytes(&calibrated, &header).unwrap();
    let predictor = Predictor::from_bytes(&bytes, device.clone()).unwrap();
    assert_eq!(predictor.model().calibration, map);
    for (clip, &want) in clips.iter().zip(&risks) {
        let got = predictor.predict(clip).unwrap().risk;
        assert!((got - f64::from(want)).abs() < 1e-6, "{got} vs {want}");
    }
    // The identity changes no bit.
    let same = model.clone().with_calibration(Calibration::IDENTITY);
    assert_eq!(same.risks(&refs, 4, &device), model.risks(&refs, 4, &device));
}

#[test]
fn a_file_from_before_the_calibration_loads_with_the_identity() {
    let (_, header) = file::from_bytes(
        include_bytes!("fixtures/model-kinematic-one-member.srm"),
        &device::inference_device(),
    )
    .unwrap();
    assert_eq!(header.model.calibration, Calibration::IDENTITY);
}
