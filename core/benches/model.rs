//! Risk-model speed on the CPU backend: forward of one 36-frame clip with 10 nodes per frame
//! (batch 1, inference device; as inference batches it, repeated frames sharing their graph, and
//! with every frame encoded), and one training step at batch 16 (reported per clip; also
//! with the batch in two shards on two threads), with
//! the `scenerisk` binary's allocator (mimalloc, with its training commands' purge delay). The
//! `kinematic` group times the same for the `kinematic` preset's model and graphs. The `stages`
//! group times the parts of the paper model's forward pass and a few single Flex ops, to show
//! where the time goes. The `pixel` group times the pixel baseline (`baseline::pixel`, default
//! settings: 8 rasters of 64 × 64 per clip): the rasters of one clip, the forward pass of one
//! clip at batch 1 from its rasters (and with them drawn inside the loop), and a training step
//! at batch 16, reported per clip.

#[path = "../tests/common/synthetic_clips.rs"]
mod synthetic;

use std::hint::black_box;

/// The allocator of the `scenerisk` binary, so the figures are the ones the CLI gets.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

unsafe extern "C" {
    /// mimalloc's `mi_option_set` (in the library the `mimalloc` crate links).
    fn mi_option_set(option: std::ffi::c_int, value: std::ffi::c_long);
}

/// Sets mimalloc's purge delay (option 15 of mimalloc 3) to -1, as `scenerisk train` and `eval` do.
fn keep_freed_memory() {
    // SAFETY: mimalloc's options are atomics that may be set at any time, to any value.
    unsafe { mi_option_set(15, -1) }
}

use burn::module::Module;
use burn::prelude::*;
use burn::tensor::activation::sigmoid;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use scenerisk_core::baseline::pixel::{PixelConfig, PixelData, PixelTrainer};
use scenerisk_core::model::calibration::Calibration;
use scenerisk_core::model::ensemble::KINEMATIC_TREES;
use scenerisk_core::model::train::{TrainConfig, Trainer};
use scenerisk_core::model::{Ensemble, EnsembleConfig, GraphBatch, ModelConfig, device, pool};
use scenerisk_core::raster::clip_codes;
use scenerisk_core::{GraphConfig, GraphTensors, SceneGraph};

/// The frame graphs of a 36-frame synthetic clip with 5 other cars (10 nodes per frame).
fn clip_graphs(seed: u64, risky: bool) -> Vec<GraphTensors> {
    graphs_with(seed, risky, &GraphConfig::paper())
}

/// The same clip's frame graphs built with `config`.
fn graphs_with(seed: u64, risky: bool, config: &GraphConfig) -> Vec<GraphTensors> {
    let clip = synthetic::clip("bench", risky, 36, 5, seed);
    let graphs = SceneGraph::of_clip(&clip, config).expect("synthetic clip");
    graphs.iter().map(SceneGraph::tensors).collect()
}

/// The `kinematic` preset's model on its graphs: forward of the 36-frame clip at batch 1 (as
/// inference batches it), as shipped (the average of its independently trained members) and of
/// one member, and one training step of one member at batch 16, reported per clip.
fn kinematic(c: &mut Criterion) {
    keep_freed_memory();
    let device = device::inference_device();
    let config = ModelConfig::kinematic();
    let graph = GraphConfig::kinematic();
    let graphs = graphs_with(1, true, &graph);
    // As shipped: the average of the preset's independently trained members, with its trees.
    let shape = |members| EnsembleConfig {
        network: config.clone(),
        members,
        trees: KINEMATIC_TREES,
        calibration: Calibration::IDENTITY,
    };
    let shipped = shape(TrainConfig::kinematic().independent_members).init(&device::seeded(device.clone(), 0));
    let model = shape(1).init(&device::seeded(device.clone(), 0));
    let mut group = c.benchmark_group("kinematic");
    group.throughput(Throughput::Elements(1));
    for (name, model) in [
        ("forward_1_clip_36_frames", &shipped),
        ("forward_1_clip_36_frames_1_member", &model),
    ] {
        group.bench_function(name, |b| {
            b.iter(|| {
                let batch = model.batch(&[graphs.as_slice()], &device);
                black_box(model.forward(black_box(&batch)).risk.into_scalar::<f32>())
            })
        });
    }
    let data: Vec<Vec<GraphTensors>> = (0..16).map(|i| graphs_with(i, i % 2 == 0, &graph)).collect();
    let clips: Vec<&[GraphTensors]> = data.iter().map(Vec::as_slice).collect();
    let labels: Vec<u8> = (0..16).map(|i| u8::from(i % 2 == 0)).collect();
    let mut trainer = Trainer::new(&config, &TrainConfig::kinematic(), [1.0, 1.0]);
    group.throughput(Throughput::Elements(16));
    group.sample_size(20);
    group.bench_function("train_step_batch_16", |b| {
        b.iter(|| black_box(trainer.step(&clips, &labels)))
    });
    group.finish();
}

fn forward(c: &mut Criterion) {
    keep_freed_memory();
    let device = device::inference_device();
    let model = Ensemble::new(vec![
        ModelConfig::new().init(&device::seeded(device.clone(), 0)).valid(),
    ]);
    let graphs = clip_graphs(1, true);
    let nodes: usize = graphs.iter().map(|g| g.node_types.len()).sum();
    assert_eq!(nodes, 36 * 10, "10 nodes per frame");
    let shared = model.batch(&[graphs.as_slice()], &device).num_graphs();
    eprintln!("the benchmark clip: 36 frames, {shared} graphs once repeats are shared");
    // The timed work: the forward pass over a batch built inside the loop, read back.
    let risk_of = |batch: GraphBatch| -> f32 { black_box(model.forward(black_box(&batch)).risk.into_scalar()) };
    let mut group = c.benchmark_group("model");
    group.throughput(Throughput::Elements(1));
    group.bench_function("forward_1_clip_36_frames", |b| {
        b.iter(|| risk_of(model.batch(&[graphs.as_slice()], &device)))
    });
    // A simulated clip as the app serves it: 36 frames, 9.7 nodes and 10 distinct graphs.
    let text = include_str!("../../public/clips/samples.jsonl");
    let sample = scenerisk_core::parse_clips("samples.jsonl", text)
        .expect("the bundled samples parse")
        .into_iter()
        .find(|clip| clip.clip_id == "sim7-00030")
        .expect("sample sim7-00030");
    let sample_graphs: Vec<GraphTensors> = SceneGraph::of_clip(&sample, &GraphConfig::paper())
        .expect("sample graphs")
        .iter()
        .map(SceneGraph::tensors)
        .collect();
    let sample_shared = model.batch(&[sample_graphs.as_slice()], &device).num_graphs();
    eprintln!(
        "sample sim7-00030: {} frames, {sample_shared} graphs",
        sample_graphs.len()
    );
    group.bench_function("forward_1_sample_clip", |b| {
        b.iter(|| risk_of(model.batch(&[sample_graphs.as_slice()], &device)))
    });
    // The worst case of a clip whose 36 frames all differ: every frame encoded.
    group.bench_function("forward_1_clip_36_frames_every_frame", |b| {
        b.iter(|| risk_of(GraphBatch::new(&[graphs.as_slice()], &device)))
    });
    let data: Vec<Vec<GraphTensors>> = (0..16).map(|i| clip_graphs(i, i % 2 == 0)).collect();
    let clips: Vec<&[GraphTensors]> = data.iter().map(Vec::as_slice).collect();
    let labels: Vec<u8> = (0..16).map(|i| u8::from(i % 2 == 0)).collect();
    let mut trainer = Trainer::new(&ModelConfig::new(), &TrainConfig::new(), [1.0, 1.0]);
    group.throughput(Throughput::Elements(16));
    group.sample_size(20);
    group.bench_function("train_step_batch_16", |b| {
        b.iter(|| black_box(trainer.step(&clips, &labels)))
    });
    let mut sharded = Trainer::new(&ModelConfig::new(), &TrainConfig::new().with_shards(2), [1.0, 1.0]);
    group.bench_function("train_step_batch_16_2_shards", |b| {
        b.iter(|| black_box(sharded.step(&clips, &labels)))
    });
    group.finish();
}

/// The pixel baseline on 36-frame synthetic clips with 5 other cars (see the module comment).
fn pixel(c: &mut Criterion) {
    keep_freed_memory();
    let config = PixelConfig::new();
    let clips: Vec<scenerisk_core::Clip> = (0..16)
        .map(|i| synthetic::clip("bench", i % 2 == 0, 36, 5, i))
        .collect();
    let refs: Vec<&scenerisk_core::Clip> = clips.iter().collect();
    let labels: Vec<u8> = (0..16).map(|i| u8::from(i % 2 == 0)).collect();
    let data = PixelData::of(&refs, &labels, &config);
    let one = data.subset(&[0]);
    let device = device::inference_device();
    let model = config.init(&device::seeded(device.clone(), 0)).valid();
    eprintln!("the pixel network: {} parameters", model.num_params());
    let mut group = c.benchmark_group("pixel");
    group.throughput(Throughput::Elements(1));
    group.bench_function("rasters_1_clip_8_frames", |b| {
        b.iter(|| black_box(clip_codes(black_box(&clips[0]), config.frames, &config.raster)))
    });
    group.bench_function("forward_1_clip_8_frames", |b| {
        b.iter(|| black_box(model.risks(black_box(&one), 1, &device)))
    });
    group.bench_function("forward_1_clip_8_frames_with_rasters", |b| {
        b.iter(|| {
            let drawn = PixelData::of(&refs[..1], &labels[..1], &config);
            black_box(model.risks(&drawn, 1, &device))
        })
    });
    let mut trainer = PixelTrainer::new(&config, [1.0, 1.0]);
    let all: Vec<usize> = (0..16).collect();
    group.throughput(Throughput::Elements(16));
    group.sample_size(20);
    group.bench_function("train_step_batch_16", |b| {
        b.iter(|| black_box(trainer.step(&data, &all)))
    });
    group.finish();
}

/// The forward pass of [`forward`] stage by stage (every frame encoded), and single ops at the
/// LSTM step's sizes.
fn stages(c: &mut Criterion) {
    let device = device::inference_device();
    let model = ModelConfig::new().init(&device::seeded(device.clone(), 0)).valid();
    let graphs = clip_graphs(1, true);
    let batch = GraphBatch::new(&[graphs.as_slice()], &device);
    let embedded = model.embed(&batch);
    let pooled = model.pool.forward(embedded.clone(), &batch);
    let frames = pool::readout(model.config.readout, &pooled, &batch);
    let lstm = model.temporal.lstm.as_ref().expect("lstm_attn has an LSTM");
    let gates = lstm.input.forward(frames.clone()).slice(s![0..1, ..]);
    let state = Tensor::<2>::zeros([1, model.config.lstm_hidden], &device);
    let wide = Tensor::<2>::ones([1, 4 * model.config.lstm_hidden], &device);
    // Reading one value back makes every timed call finish its work.
    let first = |t: Tensor<2>| -> f32 { t.slice(s![0..1, 0..1]).into_scalar() };
    let mut group = c.benchmark_group("stages");
    group.bench_function("embed (2 MR-GCN layers)", |b| b.iter(|| first(model.embed(&batch))));
    group.bench_function("mrgcn layer 2", |b| {
        let h = model.layers[0].forward(batch.features.clone(), &batch);
        b.iter(|| first(model.layers[1].forward(h.clone(), &batch)))
    });
    group.bench_function("sagpool", |b| {
        b.iter(|| first(model.pool.forward(embedded.clone(), &batch).x))
    });
    group.bench_function("temporal (lstm_attn)", |b| {
        b.iter(|| first(model.temporal.forward(frames.clone(), &batch).0))
    });
    let shared = GraphBatch::sharing_repeats(&[graphs.as_slice()], false, &device);
    let shared_pooled = model.pool.forward(model.embed(&shared), &shared);
    let shared_frames = pool::readout(model.config.readout, &shared_pooled, &shared);
    group.bench_function("temporal (lstm_attn), repeats shared", |b| {
        b.iter(|| first(model.temporal.forward(shared_frames.clone(), &shared).0))
    });
    group.bench_function("input projection of 36 frames", |b| {
        b.iter(|| first(lstm.input.forward(frames.clone())))
    });
    group.bench_function("lstm step", |b| {
        b.iter(|| first(lstm.step(gates.clone(), state.clone(), state.clone()).0))
    });
    group.bench_function("op: matmul 1x100x400", |b| {
        b.iter(|| first(state.clone().matmul(lstm.hidden.weight.val())))
    });
    group.bench_function("op: add 400", |b| b.iter(|| first(wide.clone() + wide.clone())));
    group.bench_function("op: sigmoid 400", |b| b.iter(|| first(sigmoid(wide.clone()))));
    group.bench_function("op: tanh 400", |b| b.iter(|| first(wide.clone().tanh())));
    group.finish();
}

criterion_group!(benches, forward, kinematic, stages, pixel);
criterion_main!(benches);
