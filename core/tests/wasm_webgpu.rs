//! The default model on burn's WebGPU backend in headless Chromium (SwiftShader, a software GPU,
//! offered only with `--enable-unsafe-webgpu`: see core/webdriver.json) gives every sample clip the
//! CPU backend's risk within 1e-3.
//!
//! Run with `tests/run.sh` (or `cargo test --release -p scenerisk-core --features wgpu --target
//! wasm32-unknown-unknown --test wasm_webgpu` with `wasm-bindgen-test-runner` as the runner).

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
