//! Helpers shared by the integration tests: small hand-built clips and the bundled fixture.

#![allow(dead_code)]

use scenerisk_core::{Clip, Frame, Lane, Object, ObjectClass};

/// The bundled sample clip file (one clip, 12 frames).
pub const SAMPLE: &str = include_str!("../../samples/lane-change.jsonl");

/// Scene graphs of the sample clip as produced natively (regenerate with `UPDATE_GOLDEN=1`).
pub const SAMPLE_GRAPHS: &str = include_str!("../fixtures/sample.graphs.jsonl");

/// A car at (`x`, `y`) with heading 0, 4.5 m × 1.8 m.
pub fn car(id: &str, x: f64, y: f64) -> Object {
    Object {
        id: id.into(),
        class: ObjectClass::Car,
        x,
        y,
        heading: 0.0,
        speed: 20.0,
        length: 4.5,
        width: 1.8,
        lane_id: None,
    }
}

/// A one-frame clip on lanes of width 3.5 m centred at `lane_ys`, ego first in `objects`.
pub fn one_frame(lane_ys: &[f64], objects: Vec<Object>) -> Clip {
    let lanes = lane_ys
        .iter()
        .enumerate()
        .map(|(i, &y)| Lane {
            id: i as i64,
            y_center_m: y,
        })
        .collect();
    Clip {
        clip_id: "test".into(),
        source: "unit test".into(),
        fps: 10.0,
        lane_width_m: 3.5,
        lanes,
        ego_id: objects[0].id.clone(),
        frames: vec![Frame {
            t: 0.0,
            objects,
            image: None,
        }],
        label: None,
        risk_score: None,
        ratings: None,
        metrics: None,
    }
}

/// The native scene graphs of the sample clip in the golden-file format (one JSON line per frame).
pub fn sample_graph_lines() -> String {
    let clip = scenerisk_core::parse_clips("sample.jsonl", SAMPLE)
        .expect("sample is valid")
        .remove(0);
    let config = scenerisk_core::GraphConfig::paper();
    let graphs = scenerisk_core::SceneGraph::of_clip(&clip, &config).expect("sample has graphs");
    graphs
        .iter()
        .enumerate()
        .map(|(f, g)| serde_json::to_string(&g.view(&clip.clip_id, f)).expect("serialisable") + "\n")
        .collect()
}

/// The shipped default model file (see docs/models.md).
#[cfg(feature = "model")]
pub const DEFAULT_MODEL: &[u8] = include_bytes!("../../../public/models/default.srm");

/// The default model's risk of every sample clip, as produced natively (`UPDATE_GOLDEN=1`).
#[cfg(feature = "model")]
pub const SAMPLE_RISK: &str = include_str!("../fixtures/sample.risk.json");

/// The risk the default model gives every clip of the sample, on the inference device.
#[cfg(feature = "model")]
pub fn sample_risks() -> Vec<f32> {
    sample_risks_of(DEFAULT_MODEL)
}

/// The risk the model file `bytes` gives every clip of the sample, on the inference device.
#[cfg(feature = "model")]
pub fn sample_risks_of(bytes: &[u8]) -> Vec<f32> {
    use scenerisk_core::model::{device, file};
    let device = device::inference_device();
    let (model, header) = file::from_bytes(bytes, &device).expect("model loads");
    let graphs = sample_graphs(&header.graph);
    let refs: Vec<&[scenerisk_core::GraphTensors]> = graphs.iter().map(Vec::as_slice).collect();
    model.risks(&refs, 16, &device)
}

/// The graph tensors of every frame of every sample clip, built with `config`.
#[cfg(feature = "model")]
pub fn sample_graphs(config: &scenerisk_core::GraphConfig) -> Vec<Vec<scenerisk_core::GraphTensors>> {
    let clips = scenerisk_core::parse_clips("sample.jsonl", SAMPLE).expect("sample is valid");
    clips
        .iter()
        .map(|clip| {
            let graphs = scenerisk_core::SceneGraph::of_clip(clip, config).expect("sample has graphs");
            graphs.iter().map(scenerisk_core::SceneGraph::tensors).collect()
        })
        .collect()
}

/// The golden risks of [`SAMPLE_RISK`].
#[cfg(feature = "model")]
pub fn golden_risks() -> Vec<f32> {
    serde_json::from_str(SAMPLE_RISK).expect("golden risk file is a JSON array")
}
