//! The model beyond the paper: edge-conditioned layers, attention pooling and the `kinematic`
//! graphs' attributes are trained, read, batched, saved and explained.
#![cfg(feature = "train")]

#[path = "common/synthetic_clips.rs"]
mod synthetic;

use burn::module::{Module, ModuleVisitor, Param};
use burn::prelude::*;
use scenerisk_core::model::file::{self, ModelHeader};
use scenerisk_core::model::train::{Dataset, TrainConfig, Trainer, class_weights};
use scenerisk_core::model::trees::SummaryTrees;
use scenerisk_core::model::{Conv, GraphBatch, ModelConfig, Pooling, device};
use scenerisk_core::{Clip, GraphConfig, GraphTensors, SceneGraph};

/// Synthetic clips, alternating safe and risky.
fn clips(count: usize, seed: u64) -> Vec<Clip> {
    (0..count)
        .map(|i| synthetic::clip(&format!("c{i}"), i % 2 == 1, 6 + i % 3, 2 + i % 3, seed + i as u64))
        .collect()
}

/// The `kinematic` graphs of `clip`.
fn graphs(clip: &Clip) -> Vec<GraphTensors> {
    let graphs = SceneGraph::of_clip(clip, &GraphConfig::kinematic()).unwrap();
    graphs.iter().map(SceneGraph::tensors).collect()
}

/// Every float parameter's values.
struct Values(Vec<Vec<f32>>);

impl ModuleVisitor for Values {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0.push(param.val().to_data().try_to_vec::<f32>().unwrap());
    }
}

fn values(model: &impl Module) -> Vec<Vec<f32>> {
    let mut v = Values(Vec::new());
    model.visit(&mut v);
    v.0
}

fn floats<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
}

#[test]
fn every_parameter_of_the_kinematic_model_changes_after_one_step() {
    let data: Vec<Vec<GraphTensors>> = clips(6, 1).iter().map(graphs).collect();
    let labels: Vec<u8> = (0..6).map(|i| (i % 2) as u8).collect();
    let refs: Vec<&[GraphTensors]> = data.iter().map(Vec::as_slice).collect();
    let config = ModelConfig::kinematic();
    let mut trainer = Trainer::new(&config, &TrainConfig::new().with_lr(1e-3), class_weights(&labels));
    let before = values(&trainer.model);
    trainer.step(&refs, &labels);
    let after = values(&trainer.model);
    assert!(before.len() >= 12, "too few parameters: {}", before.len());
    for (k, (a, b)) in before.iter().zip(&after).enumerate() {
        assert_ne!(a, b, "parameter {k} did not change");
    }
}

#[test]
fn attention_keeps_every_node_and_sums_to_one_in_every_frame() {
    let device = device::seeded(device::inference_device(), 3);
    let model = ModelConfig::kinematic().init(&device).valid();
    let clip = graphs(&clips(1, 4)[0]);
    let explained = model.explain(&[clip.as_slice()], &device).remove(0);
    assert_eq!(explained.node_scores.len(), clip.len());
    for (t, (scores, kept)) in explained.node_scores.iter().zip(&explained.kept).enumerate() {
        let sum: f32 = scores.iter().sum();
        assert!((sum - 1.0).abs() < 1e-5, "frame {t}: α sums to {sum}");
        assert!(kept.iter().all(|k| *k), "frame {t}: attention keeps every node");
    }
}

#[test]
fn batching_and_shared_repeats_give_one_clip_at_a_time_outputs() {
    let device = device::seeded(device::inference_device(), 4);
    let model = ModelConfig::kinematic().init(&device).valid();
    let data: Vec<Vec<GraphTensors>> = clips(4, 9).iter().map(graphs).collect();
    let refs: Vec<&[GraphTensors]> = data.iter().map(Vec::as_slice).collect();
    let every = floats(model.forward(&GraphBatch::new(&refs, &device)).risk);
    let shared = model.predict(&refs, 4, &device);
    for (i, clip) in refs.iter().enumerate() {
        let one: f32 = model.forward(&GraphBatch::new(&[clip], &device)).risk.into_scalar();
        assert!((one - every[i]).abs() < 1e-5, "clip {i}: {one} vs {}", every[i]);
        assert!(
            (one - shared[i]).abs() < 1e-5,
            "clip {i}: {one} vs shared {}",
            shared[i]
        );
    }
}

#[test]
fn edge_attributes_reach_edge_layers_and_not_mr_gcn() {
    let clip = graphs(&clips(1, 5)[0]);
    let mut moved = clip.clone();
    for frame in &mut moved {
        for rows in frame.edge_attributes.iter_mut() {
            for row in rows.iter_mut() {
                row[1] += 0.5;
                row[4] += 0.5;
            }
        }
    }
    for (conv, should_change) in [(Conv::MrGcn, false), (Conv::Edge, true)] {
        let device = device::seeded(device::inference_device(), 2);
        let config = ModelConfig {
            conv,
            ..ModelConfig::kinematic()
        };
        let model = config.init(&device).valid();
        let risk = |c: &[GraphTensors]| -> f32 { model.forward(&GraphBatch::new(&[c], &device)).risk.into_scalar() };
        let (before, after) = (risk(&clip), risk(&moved));
        assert_eq!(
            (before - after).abs() > 1e-7,
            should_change,
            "{conv:?}: {before} vs {after}"
        );
    }
}

#[test]
fn a_kinematic_model_file_round_trips_with_its_graph_settings() {
    let device = device::seeded(device::inference_device(), 6);
    let config = ModelConfig::kinematic().with_pooling(Pooling::Attention);
    let model = config.init(&device).valid();
    let header = ModelHeader::new(config, GraphConfig::kinematic(), serde_json::json!({}));
    let bytes = file::to_bytes(&model, &header).unwrap();
    let (loaded, back) = file::from_bytes(&bytes, &device).unwrap();
    assert_eq!(
        back.graph,
        GraphConfig::kinematic(),
        "the attribute scales travel with the model"
    );
    assert_eq!(back.model, header.model);
    let clip = graphs(&clips(1, 8)[0]);
    let a = model.predict(&[clip.as_slice()], 1, &device);
    let b = loaded.predict(&[clip.as_slice()], 1, &device);
    assert_eq!(a, b);
}

#[test]
fn removal_drops_are_the_risk_changes_of_the_clips_without_those_vehicles() {
    let device = device::seeded(device::inference_device(), 7);
    let model = ModelConfig::kinematic().init(&device).valid();
    let clip = synthetic::clip("c", true, 8, 4, 21);
    let graph = GraphConfig::kinematic();
    let drop = model
        .removal_drop(&clip, &graph, 1, &device)
        .unwrap()
        .expect("vehicles to remove");
    assert_ne!(drop.top, drop.random);
    assert!(drop.top != clip.ego_id && drop.random != clip.ego_id);
    let risk = |c: &Clip| model.predict(&[graphs(c).as_slice()], 1, &device)[0];
    let base = risk(&clip);
    assert!((drop.top_drop - (base - risk(&clip.without_object(&drop.top)))).abs() < 1e-5);
    assert!((drop.random_drop - (base - risk(&clip.without_object(&drop.random)))).abs() < 1e-5);
    let again = model.removal_drop(&clip, &graph, 1, &device).unwrap().unwrap();
    assert_eq!(again, drop, "seeded");
}

#[test]
fn the_hybrid_readout_reads_the_clip_summary_and_only_with_the_option() {
    let clip = graphs(&clips(1, 12)[0]);
    assert!(
        clip.iter().all(|g| g.frame.is_some()),
        "kinematic graphs carry the frame's kinematics"
    );
    let frames: Vec<_> = clip.iter().map(|g| g.frame.unwrap()).collect();
    let device = device::seeded(device::inference_device(), 11);
    let batch = GraphBatch::new(&[clip.as_slice()], &device);
    let expected = scenerisk_core::baseline::kinematic::scaled_summary(&frames);
    assert_eq!(floats(batch.clip_summary.clone()), expected);
    assert!(expected.iter().any(|v| v.abs() > 1e-3), "a summary that is not zero");
    let mut blind = clip.clone();
    blind.iter_mut().for_each(|g| g.frame = None);
    for clip_summary in [false, true] {
        let config = ModelConfig {
            clip_summary,
            summary_trees: 0,
            ..ModelConfig::kinematic()
        };
        let model = config.init(&device).valid();
        let risk = |c: &[GraphTensors]| -> f32 { model.forward(&GraphBatch::new(&[c], &device)).risk.into_scalar() };
        let (seen, unseen) = (risk(&clip), risk(&blind));
        assert_eq!(
            (seen - unseen).abs() > 1e-7,
            clip_summary,
            "{clip_summary}: {seen} vs {unseen}"
        );
        let header = ModelHeader::new(config.clone(), GraphConfig::kinematic(), serde_json::json!({}));
        let (loaded, back) = file::from_bytes(&file::to_bytes(&model, &header).unwrap(), &device).unwrap();
        assert_eq!(back.model, config);
        assert_eq!(
            loaded.predict(&[clip.as_slice()], 1, &device),
            model.predict(&[clip.as_slice()], 1, &device)
        );
    }
}

#[test]
fn an_ensemble_averages_its_members_and_trains_each_one() {
    let data: Vec<Vec<GraphTensors>> = clips(4, 21).iter().map(graphs).collect();
    let refs: Vec<&[GraphTensors]> = data.iter().map(Vec::as_slice).collect();
    let config = ModelConfig {
        members: 2,
        hidden: 16,
        lstm_hidden: 16,
        summary_trees: 0,
        ..ModelConfig::kinematic()
    };
    let device = device::seeded(device::inference_device(), 13);
    let model = config.init(&device).valid();
    assert_eq!(model.members.len(), 1);
    assert_eq!(model.members[0].config.members, 1);
    let batch = GraphBatch::new(&refs, &device);
    let out = model.forward(&batch);
    let (own, other) = (first_alone(&model).forward(&batch), model.members[0].forward(&batch));
    let mean = floats((own.logits + other.logits) / 2.0);
    let logits = floats(out.logits.clone());
    for (a, b) in mean.iter().zip(&logits) {
        assert!((a - b).abs() < 1e-6, "logits {b} vs the members' mean {a}");
    }
    assert_eq!(out.member_logits.len(), 2);
    let explained = model.explain(&[refs[0]], &device).remove(0);
    for scores in &explained.node_scores {
        assert!(
            (scores.iter().sum::<f32>() - 1.0).abs() < 1e-5,
            "the averaged α sums to 1"
        );
    }
    let header = ModelHeader::new(config.clone(), GraphConfig::kinematic(), serde_json::json!({}));
    let (loaded, back) = file::from_bytes(&file::to_bytes(&model, &header).unwrap(), &device).unwrap();
    assert_eq!(back.model.members, 2);
    assert_eq!(loaded.predict(&refs, 4, &device), model.predict(&refs, 4, &device));
    let labels: Vec<u8> = (0..4).map(|i| (i % 2) as u8).collect();
    let mut trainer = Trainer::new(&config, &TrainConfig::new().with_lr(1e-3), class_weights(&labels));
    let before = values(&trainer.model);
    trainer.step(&refs, &labels);
    for (k, (a, b)) in before.iter().zip(&values(&trainer.model)).enumerate() {
        assert_ne!(a, b, "parameter {k} of the ensemble did not change");
    }
}

/// The first member of `model` alone: the ensemble without its other members.
fn first_alone(model: &scenerisk_core::model::RiskModel) -> scenerisk_core::model::RiskModel {
    scenerisk_core::model::RiskModel {
        members: Vec::new(),
        ..model.clone()
    }
}

#[test]
fn summary_dropout_hides_whole_summaries_in_training_only() {
    let clip = graphs(&clips(1, 14)[0]);
    let config = |summary_dropout| ModelConfig {
        clip_summary: true,
        summary_dropout,
        dropout: 0.0,
        ..ModelConfig::kinematic()
    };
    let device = device::seeded(device::inference_device(), 15);
    let model = config(0.5).init(&device).valid();
    let same = scenerisk_core::model::RiskModel {
        config: config(0.0),
        ..model.clone()
    };
    let refs = [clip.as_slice()];
    assert_eq!(
        model.predict(&refs, 1, &device),
        same.predict(&refs, 1, &device),
        "no summary dropout in inference"
    );
    // In training (no other dropout), 32 copies of one clip differ only where a summary was
    // hidden: two distinct outputs with summary dropout, one without.
    let many: Vec<&[GraphTensors]> = std::iter::repeat_n(clip.as_slice(), 32).collect();
    let distinct = |p: f64| {
        let train = device::seeded(device::training_device(), 16);
        let model = config(p).init(&train);
        let risks = floats(model.forward(&GraphBatch::new(&many, &train)).risk);
        let rounded: std::collections::BTreeSet<i64> = risks.iter().map(|m| (m * 1e5).round() as i64).collect();
        rounded.len()
    };
    assert_eq!(distinct(0.0), 1);
    assert_eq!(distinct(0.5), 2);
}

#[test]
fn without_rescaling_a_shown_summary_trains_at_the_scale_inference_shows() {
    let clip = graphs(&clips(1, 14)[0]);
    let many: Vec<&[GraphTensors]> = std::iter::repeat_n(clip.as_slice(), 32).collect();
    let risks = |summary_dropout, rescale_shown_summary| {
        let config = ModelConfig {
            summary_dropout,
            rescale_shown_summary,
            dropout: 0.0,
            ..ModelConfig::kinematic()
        };
        let train = device::seeded(device::training_device(), 16);
        let model = config.init(&train);
        // Parameters initialise lazily: all of them before the mask draws from the device's RNG.
        values(&model);
        let risks = floats(model.forward(&GraphBatch::new(&many, &train)).risk);
        risks
            .iter()
            .map(|m| (m * 1e5).round() as i64)
            .collect::<std::collections::BTreeSet<i64>>()
    };
    let shown = risks(0.0, true);
    assert_eq!(shown.len(), 1);
    let unscaled = risks(0.5, false);
    assert_eq!(unscaled.len(), 2);
    assert!(unscaled.is_superset(&shown), "{unscaled:?} holds {shown:?}");
    assert!(
        !risks(0.5, true).is_superset(&shown),
        "inverted dropout doubles a shown summary"
    );
}

#[test]
fn summary_trees_average_their_margin_with_the_network_and_travel_in_the_file() {
    let data: Vec<Vec<GraphTensors>> = clips(12, 31).iter().map(graphs).collect();
    let labels: Vec<u8> = (0..12).map(|i| (i % 2) as u8).collect();
    let dataset = Dataset {
        clips: data.clone(),
        labels,
        ..Dataset::default()
    };
    let device = device::seeded(device::inference_device(), 17);
    let network = ModelConfig {
        summary_trees: 0,
        ..ModelConfig::kinematic()
    }
    .init(&device)
    .valid();
    assert!(network.trees.is_none());
    let trees = SummaryTrees::fit(&dataset, 10, &device);
    let model = network.clone().with_summary_trees(trees);
    assert_eq!(model.config.summary_trees, 10);
    let refs: Vec<&[GraphTensors]> = data.iter().map(Vec::as_slice).collect();
    let batch = GraphBatch::new(&refs, &device);
    let margin = |logits: Tensor<2>| -> Vec<f32> { floats(logits).chunks(2).map(|l| l[1] - l[0]).collect() };
    let from_network = margin(network.forward(&batch).logits);
    let from_trees = floats(model.trees.as_ref().unwrap().forward(batch.clip_summary.clone()));
    assert!(
        from_trees.iter().any(|&m| (m - from_trees[0]).abs() > 1e-3),
        "the trees tell clips apart"
    );
    let out = model.forward(&batch);
    for ((risk, net), tree) in floats(out.risk.clone()).iter().zip(&from_network).zip(&from_trees) {
        let expected = 1.0 / (1.0 + (-(net + tree) / 2.0).exp());
        assert!((risk - expected).abs() < 1e-5, "risk {risk} against {expected}");
    }
    assert_eq!(
        floats(out.node_scores.unwrap()),
        floats(network.forward(&batch).node_scores.unwrap()),
        "α is the network's"
    );
    let header = ModelHeader::new(model.config.clone(), GraphConfig::kinematic(), serde_json::json!({}));
    let (loaded, back) = file::from_bytes(&file::to_bytes(&model, &header).unwrap(), &device).unwrap();
    assert_eq!(back.model.summary_trees, 10);
    assert_eq!(loaded.predict(&refs, 4, &device), model.predict(&refs, 4, &device));
}
