//! Inference batches that share the graph of repeated frames give the outputs of batches that
//! encode every frame, for every pooling, readout and temporal model.
#![cfg(feature = "model")]

#[path = "common/synthetic_clips.rs"]
mod synthetic;

use burn::prelude::*;
use scenerisk_core::model::{Ensemble, GraphBatch, ModelConfig, Pooling, Readout, RiskOutput, Temporal, device};
use scenerisk_core::{GraphConfig, GraphTensors, SceneGraph};

/// The frame graphs of a synthetic clip.
fn graphs(risky: bool, frames: usize, others: usize, seed: u64) -> Vec<GraphTensors> {
    let clip = synthetic::clip("c", risky, frames, others, seed);
    let graphs = SceneGraph::of_clip(&clip, &GraphConfig::paper()).unwrap();
    graphs.iter().map(SceneGraph::tensors).collect()
}

/// Two distinct frame graphs `a` and `b` (different node counts).
fn two_frames() -> (GraphTensors, GraphTensors) {
    let (a, b) = (graphs(false, 1, 2, 1).remove(0), graphs(true, 1, 4, 2).remove(0));
    assert_ne!(a.node_types.len(), b.node_types.len());
    (a, b)
}

fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
}

fn assert_close(what: &str, got: Vec<f32>, want: Vec<f32>) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert!((g - w).abs() < 1e-5, "{what}[{i}]: {g} vs {w}");
    }
}

#[test]
fn repeated_frames_and_padding_share_graphs() {
    let (a, b) = two_frames();
    let first = [a.clone(), a.clone(), b.clone(), a.clone(), a.clone()];
    let second = [b.clone(), b.clone()];
    let device = device::inference_device();
    let batch = GraphBatch::sharing_repeats(&[&first, &second], false, &device);
    let layout = &batch.layout;
    // Only consecutive repeats share: the second run of `a` gets a graph of its own.
    assert_eq!(layout.frame_graph, [0, 0, 1, 2, 2, 3, 3, 4, 4, 4]);
    let (na, nb) = (a.node_types.len(), b.node_types.len());
    assert_eq!(layout.node_counts, [na, nb, na, nb, 0]);
    assert_eq!(batch.num_nodes(), 2 * na + 2 * nb);
    let ends: Vec<usize> = layout.frame_nodes().iter().map(|r| r.end).collect();
    let sizes = [na, na, nb, na, na, nb, nb, 0, 0, 0];
    let want: Vec<usize> = sizes
        .iter()
        .scan(0, |end, n| {
            *end += n;
            Some(*end)
        })
        .collect();
    assert_eq!(ends, want);

    let every = GraphBatch::new(&[&first, &second], &device);
    assert_eq!(every.layout.frame_graph, (0..10).collect::<Vec<_>>());
    assert_eq!(every.num_graphs(), 10);
    assert!(every.frame_graph.is_none() && every.output_node.is_none());
    assert_eq!(every.layout.frame_nodes(), layout.frame_nodes());
}

#[test]
fn kinematics_keep_frames_apart_only_where_the_model_reads_them() {
    let (a, _) = two_frames();
    let mut moved = a.clone();
    moved.kinematics[1][0] += 0.25;
    let frames = [a, moved];
    let device = device::inference_device();
    assert_eq!(GraphBatch::sharing_repeats(&[&frames], false, &device).num_graphs(), 1);
    assert_eq!(GraphBatch::sharing_repeats(&[&frames], true, &device).num_graphs(), 2);
    for kinematic in [false, true] {
        let model = Ensemble::new(vec![
            ModelConfig::new()
                .with_kinematic(kinematic)
                .init(&device::seeded(device.clone(), 3)),
        ]);
        let risk = |batch: GraphBatch| -> f32 { model.forward(&batch).risk.into_scalar() };
        let shared = risk(model.batch(&[&frames], &device));
        let every = risk(GraphBatch::new(&[&frames], &device));
        assert!(
            (shared - every).abs() < 1e-6,
            "kinematic {kinematic}: {shared} vs {every}"
        );
    }
}

#[test]
fn shared_batches_give_the_outputs_of_batches_that_encode_every_frame() {
    let (a, b) = two_frames();
    let mut repeats = graphs(true, 12, 3, 5);
    repeats.splice(4..4, [a.clone(), a, b.clone(), b]);
    let clips = [graphs(false, 9, 2, 4), repeats, graphs(true, 6, 5, 6)];
    let refs: Vec<&[GraphTensors]> = clips.iter().map(Vec::as_slice).collect();
    let device = device::inference_device();
    let shared = GraphBatch::sharing_repeats(&refs, false, &device);
    let every = GraphBatch::new(&refs, &device);
    assert!(
        shared.num_graphs() < every.num_graphs() - 8,
        "{} graphs shared of {}",
        shared.num_graphs(),
        every.num_graphs()
    );
    for config in [
        ModelConfig::new(),
        ModelConfig::new()
            .with_readout(Readout::Max)
            .with_pooling(Pooling::TopK),
        ModelConfig::new()
            .with_readout(Readout::Mean)
            .with_temporal(Temporal::LstmLast),
        ModelConfig::new()
            .with_layers(0)
            .with_pooling(Pooling::None)
            .with_temporal(Temporal::Mean),
    ] {
        let model = config.init(&device::seeded(device.clone(), 7));
        let (got, want): (RiskOutput, RiskOutput) = (model.forward(&shared), model.forward(&every));
        let what = format!("{config:?}");
        assert_close(&format!("risk of {what}"), floats(got.risk), floats(want.risk));
        assert_close(
            &format!("beta of {what}"),
            floats(got.frame_weights),
            floats(want.frame_weights),
        );
        assert_close(&format!("kept of {what}"), floats(got.kept), floats(want.kept));
        match (got.node_scores, want.node_scores) {
            (Some(g), Some(w)) => assert_close(&format!("alpha of {what}"), floats(g), floats(w)),
            (None, None) => {}
            _ => panic!("{what}: node scores on one side only"),
        }
    }
}
