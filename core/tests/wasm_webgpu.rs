//! The default model on burn's WebGPU backend in headless Chromium (SwiftShader, a software GPU,
//! offered only with `--enable-unsafe-webgpu`: see core/webdriver.json) gives every sample clip the
//! CPU backend's risk within 1e-3, and the same node and frame attention.
//!
//! Run with `wasm-pack test --headless --chrome --release core` (as `tests/run.sh` does; the
//! core crate's wasm32 dev-dependency on itself turns on the features these tests need).

#![cfg(all(target_arch = "wasm32", feature = "wgpu"))]

mod common;

use scenerisk_core::model::{GraphBatch, device, file};
use wasm_bindgen_test::{console_log, wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

#[wasm_bindgen_test]
async fn webgpu_and_cpu_risks_agree_for_the_default_model() {
    let gpu = device::webgpu_device()
        .await
        .expect("a WebGPU adapter (Chromium needs --enable-unsafe-webgpu, see core/webdriver.json)");
    let (model, header) = file::from_bytes(common::DEFAULT_MODEL, &gpu).expect("default model loads on WebGPU");
    let graphs = common::sample_graphs(&header.graph);
    let refs: Vec<&[scenerisk_core::GraphTensors]> = graphs.iter().map(Vec::as_slice).collect();
    let risk = model
        .forward(&GraphBatch::new(&refs, &gpu))
        .risk
        .into_data_async()
        .await
        .expect("risk reads back from WebGPU")
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("risk is a float tensor");
    let cpu = common::sample_risks();
    console_log!("risk on WebGPU {risk:?}, on CPU {cpu:?}");
    assert_eq!(risk.len(), cpu.len(), "one risk per sample clip");
    for (clip, (g, c)) in risk.iter().zip(&cpu).enumerate() {
        assert!((g - c).abs() < 1e-3, "clip {clip}: WebGPU {g} vs CPU {c}");
    }
}

#[wasm_bindgen_test]
async fn webgpu_attention_matches_the_cpu_attention() {
    let gpu = device::webgpu_device().await.expect("a WebGPU adapter");
    let cpu = device::inference_device();
    let (on_gpu, header) = file::from_bytes(common::DEFAULT_MODEL, &gpu).expect("default model loads on WebGPU");
    let (on_cpu, _) = file::from_bytes(common::DEFAULT_MODEL, &cpu).expect("default model loads on CPU");
    let graphs = common::sample_graphs(&header.graph);
    let refs: Vec<&[scenerisk_core::GraphTensors]> = graphs.iter().map(Vec::as_slice).collect();
    let gpu_explained = on_gpu
        .explanations_async(&refs, &gpu)
        .await
        .expect("reads back from WebGPU");
    let cpu_explained = on_cpu.explanations(&refs, &cpu);
    assert_eq!(gpu_explained.len(), cpu_explained.len());
    for (clip, (g, c)) in gpu_explained.iter().zip(&cpu_explained).enumerate() {
        assert!(
            (g.risk - c.risk).abs() < 1e-3,
            "clip {clip}: risk {} vs {}",
            g.risk,
            c.risk
        );
        assert_eq!(g.kept, c.kept, "clip {clip}: pooling keeps the same nodes");
        for (t, (ga, ca)) in g.node_scores.iter().zip(&c.node_scores).enumerate() {
            for (n, (x, y)) in ga.iter().zip(ca).enumerate() {
                assert!((x - y).abs() < 1e-3, "clip {clip} frame {t} node {n}: α {x} vs {y}");
            }
        }
        for (t, (x, y)) in g.frame_weights.iter().zip(&c.frame_weights).enumerate() {
            assert!((x - y).abs() < 1e-4, "clip {clip} frame {t}: β {x} vs {y}");
        }
    }
    console_log!("attention on WebGPU matches the CPU for {} clips", cpu_explained.len());
}
