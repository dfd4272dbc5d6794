//! The model beyond the paper: edge-conditioned layers, attention pooling and the `kinematic`
//! graphs' attributes are trained, read, batched, saved and explained.
#![cfg(feature = "train")]

#[path = "common/synthetic_clips.rs"]
mod synthetic;

use burn::module::{Module, ModuleVisitor, Param};
use burn::prelude::*;
use scenerisk_core::baseline::boosted::kinematic_trees;
use scenerisk_core::model::file::{self, ModelHeader};
use scenerisk_core::model::train::{Dataset, TrainConfig, Trainer, class_weights};
use scenerisk_core::model::{Conv, Ensemble, EnsembleConfig, GraphBatch, ModelConfig, Pooling, RiskModel, device};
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
    let model = Ensemble::new(vec![ModelConfig::kinematic().init(&device).valid()]);
    let clip = graphs(&clips(1, 4)[0]);
    let explained = model.explanations(&[clip.as_slice()], &device).remove(0);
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
    let model = Ensemble::new(vec![ModelConfig::kinematic().init(&device).valid()]);
    let data: Vec<Vec<GraphTensors>> = clips(4, 9).iter().map(graphs).collect();
    let refs: Vec<&[GraphTensors]> = data.iter().map(Vec::as_slice).collect();
    let every = floats(model.forward(&GraphBatch::new(&refs, &device)).risk);
    let shared = model.risks(&refs, 4, &device);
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
    let model = Ensemble::new(vec![config.init(&device).valid()]);
    let header = ModelHeader::new(model.config(), GraphConfig::kinematic(), serde_json::json!({}));
    let bytes = file::to_bytes(&model, &header).unwrap();
    let (loaded, back) = file::from_bytes(&bytes, &device).unwrap();
    assert_eq!(
        back.graph,
        GraphConfig::kinematic(),
        "the attribute scales travel with the model"
    );
    assert_eq!(back.model, header.model);
    let clip = graphs(&clips(1, 8)[0]);
    let a = model.risks(&[clip.as_slice()], 1, &device);
    let b = loaded.risks(&[clip.as_slice()], 1, &device);
    assert_eq!(a, b);
}

#[test]
fn removal_drops_are_the_risk_changes_of_the_clips_without_those_vehicles() {
    let device = device::seeded(device::inference_device(), 7);
    let model = Ensemble::new(vec![ModelConfig::kinematic().init(&device).valid()]);
    let clip = synthetic::clip("c", true, 8, 4, 21);
    let graph = GraphConfig::kinematic();
    let drop = model
        .removal_drop(&clip, &graph, 1, &device)
        .unwrap()
        .expect("vehicles to remove");
    assert_ne!(drop.top, drop.random);
    assert!(drop.top != clip.ego_id && drop.random != clip.ego_id);
    let risk = |c: &Clip| model.risks(&[graphs(c).as_slice()], 1, &device)[0];
    let base = risk(&clip);
    assert!((drop.top_drop - (base - risk(&clip.without_object(&drop.top)))).abs() < 1e-5);
    assert!((drop.random_drop - (base - risk(&clip.without_object(&drop.random)))).abs() < 1e-5);
    let again = model.removal_drop(&clip, &graph, 1, &device).unwrap().unwrap();
    assert_eq!(again, drop, "seeded");
}

#[test]
fn the_hybrid_readout_reads_the_kinematic_statistics_and_only_with_the_option() {
    let clip = graphs(&clips(1, 12)[0]);
    assert!(
        clip.iter().all(|g| g.frame.is_some()),
        "kinematic graphs carry the frame's kinematics"
    );
    let frames: Vec<_> = clip.iter().map(|g| g.frame.unwrap()).collect();
    let device = device::seeded(device::inference_device(), 11);
    let batch = GraphBatch::new(&[clip.as_slice()], &device);
    let expected = scenerisk_core::kinematics::scaled_statistics(&frames);
    assert_eq!(floats(batch.kinematic_statistics.clone()), expected);
    assert!(expected.iter().any(|v| v.abs() > 1e-3), "statistics that are not zero");
    let mut blind = clip.clone();
    blind.iter_mut().for_each(|g| g.frame = None);
    for clip_summary in [false, true] {
        let config = ModelConfig {
            clip_summary,
            ..ModelConfig::kinematic()
        };
        let model = Ensemble::new(vec![config.init(&device).valid()]);
        let risk = |c: &[GraphTensors]| -> f32 { model.forward(&GraphBatch::new(&[c], &device)).risk.into_scalar() };
        let (seen, unseen) = (risk(&clip), risk(&blind));
        assert_eq!(
            (seen - unseen).abs() > 1e-7,
            clip_summary,
            "{clip_summary}: {seen} vs {unseen}"
        );
        let header = ModelHeader::new(model.config(), GraphConfig::kinematic(), serde_json::json!({}));
        let (loaded, back) = file::from_bytes(&file::to_bytes(&model, &header).unwrap(), &device).unwrap();
        assert_eq!(back.model, EnsembleConfig::single(config));
        assert_eq!(
            loaded.risks(&[clip.as_slice()], 1, &device),
            model.risks(&[clip.as_slice()], 1, &device)
        );
    }
}

#[test]
fn an_ensemble_averages_its_members_and_travels_in_one_file() {
    let data: Vec<Vec<GraphTensors>> = clips(4, 21).iter().map(graphs).collect();
    let refs: Vec<&[GraphTensors]> = data.iter().map(Vec::as_slice).collect();
    let config = ModelConfig {
        hidden: 16,
        lstm_hidden: 16,
        ..ModelConfig::kinematic()
    };
    let device = device::inference_device();
    let members: Vec<RiskModel> = (13..15)
        .map(|seed| config.init(&device::seeded(device.clone(), seed)).valid())
        .collect();
    let batch = GraphBatch::new(&refs, &device);
    let (own, other) = (members[0].forward(&batch), members[1].forward(&batch));
    let mean = floats((own.logits + other.logits) / 2.0);
    let model = Ensemble::new(members);
    let logits = floats(model.forward(&batch).logits);
    for (a, b) in mean.iter().zip(&logits) {
        assert!((a - b).abs() < 1e-6, "logits {b} vs the members' mean {a}");
    }
    let explained = model.explanations(&[refs[0]], &device).remove(0);
    for scores in &explained.node_scores {
        assert!(
            (scores.iter().sum::<f32>() - 1.0).abs() < 1e-5,
            "the averaged α sums to 1"
        );
    }
    let header = ModelHeader::new(model.config(), GraphConfig::kinematic(), serde_json::json!({}));
    let (loaded, back) = file::from_bytes(&file::to_bytes(&model, &header).unwrap(), &device).unwrap();
    assert_eq!(back.model.members, 2);
    assert_eq!(loaded.risks(&refs, 4, &device), model.risks(&refs, 4, &device));
}

#[test]
fn summary_dropout_hides_whole_statistics_in_training_only() {
    let clip = graphs(&clips(1, 14)[0]);
    let config = |summary_dropout| ModelConfig {
        clip_summary: true,
        summary_dropout,
        dropout: 0.0,
        ..ModelConfig::kinematic()
    };
    let device = device::seeded(device::inference_device(), 15);
    let model = config(0.5).init(&device).valid();
    let same = RiskModel {
        config: config(0.0),
        ..model.clone()
    };
    let batch = GraphBatch::new(&[clip.as_slice()], &device);
    assert_eq!(
        floats(model.forward(&batch).risk),
        floats(same.forward(&batch).risk),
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
fn kinematic_trees_average_their_margin_with_the_network_and_travel_in_the_file() {
    let data: Vec<Vec<GraphTensors>> = clips(12, 31).iter().map(graphs).collect();
    let labels: Vec<u8> = (0..12).map(|i| (i % 2) as u8).collect();
    let dataset = Dataset {
        clips: data.clone(),
        labels,
        ..Dataset::default()
    };
    let device = device::seeded(device::inference_device(), 17);
    let network = ModelConfig::kinematic().init(&device).valid();
    let trees = kinematic_trees(&dataset, 10, &device);
    let model = Ensemble::new(vec![network.clone()]).with_trees(trees);
    assert_eq!(model.config().trees, 10);
    let refs: Vec<&[GraphTensors]> = data.iter().map(Vec::as_slice).collect();
    let batch = GraphBatch::new(&refs, &device);
    let margin = |logits: Tensor<2>| -> Vec<f32> { floats(logits).chunks(2).map(|l| l[1] - l[0]).collect() };
    let from_network = margin(network.forward(&batch).logits);
    let from_trees = floats(
        model
            .trees
            .as_ref()
            .unwrap()
            .forward(batch.kinematic_statistics.clone()),
    );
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
    let header = ModelHeader::new(model.config(), GraphConfig::kinematic(), serde_json::json!({}));
    let (loaded, back) = file::from_bytes(&file::to_bytes(&model, &header).unwrap(), &device).unwrap();
    assert_eq!(back.model.trees, 10);
    assert_eq!(loaded.risks(&refs, 4, &device), model.risks(&refs, 4, &device));
}
