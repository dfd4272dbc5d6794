//! Training checks on synthetic clips: every parameter is trained, the model overfits a handful
//! of clips, batching of ragged clips matches one-by-one inference, model files round-trip.
#![cfg(feature = "train")]

#[path = "common/synthetic_clips.rs"]
mod synthetic;

use burn::module::{Module, ModuleVisitor, Param, ParamId};
use burn::optim::GradientsParams;
use burn::prelude::*;
use scenerisk_core::model::file::{self, ModelFileError, ModelHeader};
use scenerisk_core::model::train::{Dataset, TrainConfig, Trainer, class_weights, train};
use scenerisk_core::model::{
    Aggregation, Ensemble, GraphBatch, ModelConfig, Pooling, Readout, RiskModel, Temporal, device,
};
use scenerisk_core::{Clip, GraphConfig, GraphTensors, SceneGraph};

/// `count` clips, alternating safe and risky, of 8..=11 frames and 2..=5 other cars, with their
/// mirror images.
fn dataset(count: usize, seed: u64) -> Dataset {
    let config = GraphConfig::paper();
    let tensors = |clip: &Clip| -> Vec<GraphTensors> {
        let graphs = SceneGraph::of_clip(clip, &config).unwrap();
        graphs.iter().map(SceneGraph::tensors).collect()
    };
    let mut data = Dataset::default();
    for i in 0..count {
        let risky = i % 2 == 1;
        let clip = synthetic::clip(&format!("c{i}"), risky, 8 + i % 4, 2 + i % 4, seed + i as u64);
        data.clips.push(tensors(&clip));
        data.mirrored.push(tensors(&clip.mirrored()));
        data.labels.push(u8::from(risky));
    }
    data
}

/// Every float parameter's id and values.
struct Snapshot(Vec<(ParamId, Vec<f32>)>);

impl ModuleVisitor for Snapshot {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0
            .push((param.id, param.val().to_data().try_to_vec::<f32>().unwrap()));
    }
}

fn snapshot(model: &impl Module) -> Vec<(ParamId, Vec<f32>)> {
    let mut s = Snapshot(Vec::new());
    model.visit(&mut s);
    s.0
}

fn refs(data: &Dataset) -> Vec<&[GraphTensors]> {
    data.clips.iter().map(Vec::as_slice).collect()
}

#[test]
fn every_parameter_changes_after_one_step() {
    let data = dataset(6, 1);
    for config in [
        ModelConfig::new(),
        ModelConfig::new().with_layers(0).with_temporal(Temporal::LstmLast),
        ModelConfig::new()
            .with_layers(1)
            .with_pooling(Pooling::TopK)
            .with_temporal(Temporal::Mean),
        ModelConfig::new().with_kinematic(true),
    ] {
        let mut trainer = Trainer::new(&config, &TrainConfig::new().with_lr(1e-3), class_weights(&data.labels));
        let before = snapshot(&trainer.model);
        trainer.step(&refs(&data), &data.labels);
        let after = snapshot(&trainer.model);
        assert_eq!(before.len(), after.len());
        assert!(before.len() >= 8, "too few parameters: {}", before.len());
        for ((id, a), (id2, b)) in before.iter().zip(&after) {
            assert_eq!(id, id2);
            assert_ne!(a, b, "parameter {id} did not change ({config:?})");
        }
    }
}

#[test]
fn overfits_a_handful_of_clips() {
    let data = dataset(8, 3);
    for readout in [Readout::Sum, Readout::Max] {
        let config = ModelConfig::new().with_readout(readout);
        let train_config = TrainConfig::new().with_lr(5e-3).with_epochs(30).with_batch_size(4);
        let mut losses = Vec::new();
        let trained = train(&config, &train_config, &data, None, &mut |s| losses.push(s.train_loss));
        let first = losses[0];
        let last = *losses.last().unwrap();
        assert!(last < 0.5 * first, "{readout:?}: loss {first} -> {last}");
        let out = trained
            .model
            .forward(&GraphBatch::new(&refs(&data), &device::inference_device()));
        let risk = out.risk.to_data().try_to_vec::<f32>().unwrap();
        for (r, y) in risk.iter().zip(&data.labels) {
            assert_eq!(u8::from(*r >= 0.5), *y, "{readout:?}: risk {risk:?}");
        }
    }
}

/// The trained weights of a short run (3 epochs, batches of 2).
fn trained_weights(data: &Dataset, config: TrainConfig) -> Vec<Vec<f32>> {
    let config = config.with_lr(1e-3).with_epochs(3).with_batch_size(2);
    let trained = train(&ModelConfig::new(), &config, data, None, &mut |_| {});
    snapshot(&trained.model).into_iter().map(|(_, values)| values).collect()
}

#[test]
fn soft_labels_train_towards_the_mean_ratings() {
    let data = dataset(4, 7);
    let plain = trained_weights(&data, TrainConfig::new());
    let soft = TrainConfig::new().with_soft_labels(true);
    assert_eq!(
        trained_weights(&data, soft.clone()),
        plain,
        "without ratings the labels are the targets"
    );
    let rated = Dataset {
        // Safe clips rated -1 (target 0.25), risky ones +1 (0.75).
        mean_ratings: data
            .labels
            .iter()
            .map(|&y| Some(if y == 1 { 1.0 } else { -1.0 }))
            .collect(),
        ..data.clone()
    };
    assert_eq!(
        trained_weights(&rated, TrainConfig::new()),
        plain,
        "ratings unused by default"
    );
    assert_ne!(trained_weights(&rated, soft), plain);
}

#[test]
fn unbalanced_training_weighs_every_clip_the_same() {
    // Three safe clips and two risky ones.
    let data = dataset(5, 3);
    let config = TrainConfig::new().with_epochs(1).with_batch_size(2);
    let run = |config: &TrainConfig| train(&ModelConfig::new(), config, &data, None, &mut |_| {});
    let balanced = run(&config);
    assert_eq!(balanced.class_weights, class_weights(&data.labels));
    assert!(
        balanced.class_weights[1] > balanced.class_weights[0],
        "the rarer class weighs more"
    );
    let unbalanced = run(&config.clone().with_balance_classes(false));
    assert_eq!(unbalanced.class_weights, [1.0, 1.0]);
    assert_ne!(snapshot(&unbalanced.model)[0].1, snapshot(&balanced.model)[0].1);
}

#[test]
fn mirror_training_draws_from_the_mirror_images() {
    let data = dataset(4, 7);
    assert_ne!(data.mirrored, data.clips, "the mirror images differ from the clips");
    let plain = trained_weights(&data, TrainConfig::new());
    let mirror = TrainConfig::new().with_mirror(true);
    let unmirrored = Dataset {
        mirrored: data.clips.clone(),
        ..data.clone()
    };
    assert_eq!(
        trained_weights(&unmirrored, mirror.clone()),
        plain,
        "the same batches when the mirror images are the clips"
    );
    assert_ne!(trained_weights(&data, mirror), plain);
}

#[test]
fn trainings_on_two_threads_match_trainings_one_after_the_other() {
    let data = dataset(4, 7);
    let run = |seed| trained_weights(&data, TrainConfig::new().with_seed(seed));
    let alone = [run(1), run(2)];
    let together = std::thread::scope(|s| {
        let threads = [s.spawn(|| run(1)), s.spawn(|| run(2))];
        threads.map(|t| t.join().expect("training thread"))
    });
    assert_eq!(alone, together);
}

/// Every float parameter's gradient in `grads`, in visiting order.
struct GradientValues<'a>(&'a GradientsParams, Vec<Vec<f32>>);

impl ModuleVisitor for GradientValues<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let grad = self.0.get::<D>(param.id).expect("every parameter has a gradient");
        self.1.push(grad.into_data().try_to_vec::<f32>().unwrap());
    }
}

#[test]
fn sharded_gradients_are_the_whole_batch_gradients() {
    let data = dataset(7, 5);
    let config = ModelConfig::new().with_dropout(0.0);
    let weights = class_weights(&data.labels);
    let trainer = Trainer::new(&config, &TrainConfig::new().with_shards(2), weights);
    let gradients = |shards| {
        let (loss, grads) = trainer.gradients(&refs(&data), &data.labels, shards);
        let mut values = GradientValues(&grads, Vec::new());
        trainer.model.visit(&mut values);
        (loss, values.1)
    };
    let (whole_loss, whole) = gradients(1);
    assert!(whole.len() >= 8, "too few parameters: {}", whole.len());
    // 7 clips in 2 shards (4 + 3) and in 3 (3 + 3 + 1).
    for shards in [2, 3] {
        let (loss, sharded) = gradients(shards);
        assert!(
            (loss - whole_loss).abs() <= 1e-6,
            "{shards} shards: loss {loss} against {whole_loss}"
        );
        for (k, (got, want)) in sharded.iter().zip(&whole).enumerate() {
            let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            assert!(scale > 0.0, "parameter {k} has a zero gradient");
            for (g, w) in got.iter().zip(want) {
                assert!(
                    (g - w).abs() <= 1e-4 * scale,
                    "{shards} shards, parameter {k}: {g} against {w}"
                );
            }
        }
    }
}

#[test]
fn sharded_training_is_deterministic_and_draws_its_own_dropout() {
    let data = dataset(6, 9);
    let sharded = || trained_weights(&data, TrainConfig::new().with_shards(2));
    let first = sharded();
    assert_eq!(first, sharded());
    assert_ne!(first, trained_weights(&data, TrainConfig::new()));
}

#[test]
fn an_ensemble_averages_the_logits_of_its_members() {
    let data = dataset(4, 8);
    let device = device::inference_device();
    let models: Vec<RiskModel> = (0..3)
        .map(|seed| ModelConfig::new().init(&device::seeded(device.clone(), seed)).valid())
        .collect();
    let batch = GraphBatch::new(&refs(&data), &device);
    let logits = |m: &RiskModel| {
        let l = m.forward(&batch).logits.into_data().convert::<f32>();
        l.try_to_vec::<f32>().unwrap()
    };
    let each: Vec<Vec<f32>> = models.iter().map(logits).collect();
    let ensemble = Ensemble::new(models);
    assert_eq!(ensemble.config().members, 3);
    let averaged = ensemble.forward(&batch).logits.into_data().convert::<f32>();
    for (k, mean) in averaged.try_to_vec::<f32>().unwrap().iter().enumerate() {
        let expected = each.iter().map(|l| l[k]).sum::<f32>() / 3.0;
        assert!((mean - expected).abs() < 1e-5, "logit {k}: {mean} against {expected}");
    }
}

#[test]
fn training_stops_after_patience_epochs_without_a_better_selection_loss() {
    let data = dataset(8, 3);
    // Selecting on the opposite labels: the better the fit, the worse the selection loss.
    let flipped = Dataset {
        clips: data.clips.clone(),
        labels: data.labels.iter().map(|y| 1 - y).collect(),
        ..Dataset::default()
    };
    let config = TrainConfig::new()
        .with_lr(5e-3)
        .with_epochs(40)
        .with_batch_size(4)
        .with_patience(Some(3));
    let trained = train(&ModelConfig::new(), &config, &data, Some(&flipped), &mut |_| {});
    let ran = trained.history.len();
    assert!(ran < 40, "ran all {ran} epochs");
    assert_eq!(ran, trained.best_epoch + 3, "stops 3 epochs after the selected one");
    assert!(trained.history[trained.best_epoch..].iter().all(|s| !s.selected));
}

#[test]
fn batched_forward_matches_one_clip_at_a_time() {
    let data = dataset(5, 9);
    let device = device::seeded(device::inference_device(), 4);
    let model = ModelConfig::new().init(&device).valid();
    let all = model.forward(&GraphBatch::new(&refs(&data), &device));
    let risk = all.risk.to_data().try_to_vec::<f32>().unwrap();
    let beta = all.frame_weights.to_data().try_to_vec::<f32>().unwrap();
    let t_max = data.clips.iter().map(Vec::len).max().unwrap();
    for (i, clip) in data.clips.iter().enumerate() {
        let one = model.forward(&GraphBatch::new(&[clip.as_slice()], &device));
        let r: f32 = one.risk.into_scalar();
        assert!((r - risk[i]).abs() < 1e-5, "clip {i}: {r} vs {}", risk[i]);
        let b = one.frame_weights.to_data().try_to_vec::<f32>().unwrap();
        for (t, w) in b.iter().enumerate() {
            assert!((w - beta[i * t_max + t]).abs() < 1e-5);
        }
        let padded: f32 = beta[i * t_max + clip.len()..(i + 1) * t_max].iter().sum();
        assert_eq!(padded, 0.0, "padded frames get no attention");
        let kept = one.kept.to_data().try_to_vec::<f32>().unwrap();
        let first = clip[0].node_types.len();
        let kept_first: f32 = kept[..first].iter().sum();
        assert_eq!(kept_first as usize, first.div_ceil(2), "SAGPool keeps ceil(n/2)");
    }
}

#[test]
fn model_files_round_trip_and_reject_mismatches() {
    let data = dataset(3, 5);
    let device = device::seeded(device::inference_device(), 1);
    let config = ModelConfig::new().with_layers(1);
    let model = Ensemble::new(vec![config.init(&device).valid()]);
    let header = ModelHeader::new(model.config(), GraphConfig::paper(), serde_json::json!({"seed": 1}));
    let bytes = file::to_bytes(&model, &header).unwrap();
    let (loaded, back) = file::from_bytes(&bytes, &device).unwrap();
    assert_eq!(back.model, header.model);
    let batch = GraphBatch::new(&refs(&data), &device);
    let a = model.forward(&batch).risk.to_data().try_to_vec::<f32>().unwrap();
    let b = loaded.forward(&batch).risk.to_data().try_to_vec::<f32>().unwrap();
    assert_eq!(a, b);

    assert!(matches!(
        file::from_bytes(b"nonsense", &device),
        Err(ModelFileError::Magic)
    ));
    let mut other = header.clone();
    other.relations.swap(0, 1);
    let bytes2 = file::to_bytes(&model, &other).unwrap();
    let err = file::from_bytes(&bytes2, &device).unwrap_err();
    assert!(matches!(err, ModelFileError::Vocabulary { .. }), "{err}");
    let mut wrong = header.clone();
    wrong.model.network.hidden = 7;
    let err = file::from_bytes(&file::to_bytes(&model, &wrong).unwrap(), &device).unwrap_err();
    assert!(matches!(err, ModelFileError::Corrupt(_)), "{err}");
    let mut newer = header;
    newer.format_version = 99;
    let err = file::from_bytes(&file::to_bytes(&model, &newer).unwrap(), &device).unwrap_err();
    assert!(matches!(err, ModelFileError::Version { found: 99 }), "{err}");
}

#[test]
fn mrgcn_layer_matches_the_per_edge_formula() {
    use scenerisk_core::model::mrgcn::MrGcnLayer;
    let data = dataset(3, 11);
    let device = device::seeded(device::inference_device(), 2);
    let (d_in, d_out) = (scenerisk_core::vocab::NodeType::COUNT, 3);
    let layer = MrGcnLayer::new(d_in, d_out, scenerisk_core::Relation::COUNT, Aggregation::Mean, &device);
    let batch = GraphBatch::new(&refs(&data), &device);
    let got = layer
        .forward(batch.features.clone(), &batch)
        .to_data()
        .try_to_vec::<f32>()
        .unwrap();
    let x = batch.features.to_data().try_to_vec::<f32>().unwrap();
    let root_w = layer.root.weight.val().to_data().try_to_vec::<f32>().unwrap();
    let root_b = layer
        .root
        .bias
        .as_ref()
        .unwrap()
        .val()
        .to_data()
        .try_to_vec::<f32>()
        .unwrap();
    let rel = layer.relations.val().to_data().try_to_vec::<f32>().unwrap();
    let n = x.len() / d_in;
    let mut want: Vec<f32> = (0..n * d_out)
        .map(|i| {
            root_b[i % d_out]
                + (0..d_in)
                    .map(|k| x[i / d_out * d_in + k] * root_w[k * d_out + i % d_out])
                    .sum::<f32>()
        })
        .collect();
    let mut base = 0;
    for clip in &data.clips {
        for frame in clip {
            for (r, edges) in frame.edges.iter().enumerate() {
                for &(s, d) in edges {
                    let degree = edges.iter().filter(|e| e.1 == d).count() as f32;
                    for o in 0..d_out {
                        let m: f32 = (0..d_in)
                            .map(|k| x[(base + s as usize) * d_in + k] * rel[(r * d_in + k) * d_out + o])
                            .sum();
                        want[(base + d as usize) * d_out + o] += m / degree;
                    }
                }
            }
            base += frame.node_types.len();
        }
    }
    for (i, (g, w)) in got.iter().zip(&want).enumerate() {
        assert!((g - w).abs() < 1e-4, "output {i}: {g} vs {w}");
    }
}

#[test]
fn block_size_trades_padding_against_blocks() {
    use scenerisk_core::model::batch::block_size;
    assert_eq!(block_size(&[]), 1);
    assert_eq!(block_size(&[0, 0]), 1);
    assert_eq!(block_size(&[64, 64, 64]), 64);
    let c = block_size(&[331, 210, 134, 45, 45, 27, 27, 10]);
    assert!((16..=64).contains(&c), "{c}");
}

/// Every block's fill counts the slots that edges land in: the slots past it are padding that
/// no edge reaches, and the fills add up to the batch's (destination, relation) pairs.
#[test]
fn block_fills_mark_the_slots_that_edges_reach() {
    let data = dataset(3, 9);
    let clips: Vec<&[GraphTensors]> = data.clips.iter().map(Vec::as_slice).collect();
    let batch = GraphBatch::new(&clips, &device::inference_device());
    let ints = |t: &Tensor<1, Int>| {
        t.clone()
            .into_data()
            .convert::<i64>()
            .try_into_vec::<i64>()
            .expect("ints")
    };
    let (fill, slots, c) = (ints(&batch.block_fill), ints(&batch.edge_slot), batch.block_size as i64);
    assert_eq!(fill.len(), batch.edge_blocks);
    assert!(fill.iter().all(|&f| (1..=c).contains(&f)), "{fill:?}");
    let reached: std::collections::BTreeSet<i64> = slots.into_iter().collect();
    let filled = fill
        .iter()
        .enumerate()
        .flat_map(|(b, &f)| (0..f).map(move |k| b as i64 * c + k));
    assert_eq!(reached, filled.collect(), "edges reach exactly the filled slots");
    assert!(
        batch.edge_blocks > 1 && fill.iter().any(|&f| f < c),
        "several blocks, some padded"
    );
}

#[test]
fn kinematic_features_reach_the_model_only_when_enabled() {
    let data = dataset(1, 5);
    let mut moved = data.clips[0].clone();
    for frame in &mut moved {
        for row in frame.kinematics.iter_mut().skip(1) {
            row[0] += 0.3;
        }
    }
    for (kinematic, should_change) in [(false, false), (true, true)] {
        let device = device::seeded(device::inference_device(), 2);
        let model = ModelConfig::new().with_kinematic(kinematic).init(&device).valid();
        let risk =
            |clip: &[GraphTensors]| -> f32 { model.forward(&GraphBatch::new(&[clip], &device)).risk.into_scalar() };
        let (before, after) = (risk(&data.clips[0]), risk(&moved));
        assert_eq!(
            (before - after).abs() > 1e-7,
            should_change,
            "kinematic {kinematic}: {before} vs {after}"
        );
    }
}
