//! What the web app calls: load the model on the WebGPU device once, then score clips there.

use std::cell::RefCell;

use scenerisk_core::model::file::from_bytes;
use scenerisk_core::model::{GraphBatch, RiskModel, device};
use scenerisk_core::{GraphConfig, GraphTensors, SceneGraph, parse_clips};
use wasm_bindgen::prelude::*;

thread_local! {
    /// The model loaded on WebGPU with its graph settings.
    static MODEL: RefCell<Option<(RiskModel, GraphConfig)>> = const { RefCell::new(None) };
}

/// Initialises the WebGPU device and loads a model file on it; an error without an adapter.
#[wasm_bindgen]
pub async fn load_model(bytes: Vec<u8>) -> Result<(), JsError> {
    let gpu = device::webgpu_device().await.map_err(|e| JsError::new(&e))?;
    let (model, header) = from_bytes(&bytes, &gpu).map_err(|e| JsError::new(&e.to_string()))?;
    MODEL.with(|m| *m.borrow_mut() = Some((model, header.graph)));
    Ok(())
}

/// The risk of one clip (one line of the clip format) on WebGPU, after [`load_model`].
#[wasm_bindgen]
pub async fn risk(clip_json: String) -> Result<f32, JsError> {
    let (model, config) = MODEL
        .with(|m| m.borrow().clone())
        .ok_or_else(|| JsError::new("no model loaded on WebGPU"))?;
    let clips = parse_clips("clip", &clip_json).map_err(|e| JsError::new(&e.to_string()))?;
    let clip = clips.first().ok_or_else(|| JsError::new("no clip given"))?;
    let graphs = SceneGraph::of_clip(clip, &config).map_err(|e| JsError::new(&e.to_string()))?;
    let tensors: Vec<GraphTensors> = graphs.iter().map(SceneGraph::tensors).collect();
    let gpu = device::webgpu_device().await.map_err(|e| JsError::new(&e))?;
    let risk = model
        .forward(&GraphBatch::new(&[tensors.as_slice()], &gpu))
        .risk
        .into_data_async()
        .await
        .map_err(|e| JsError::new(&format!("cannot read the risk back from WebGPU: {e:?}")))?
        .convert::<f32>()
        .try_to_vec::<f32>()
        .map_err(|e| JsError::new(&format!("risk is not a float tensor: {e:?}")))?;
    risk.first()
        .copied()
        .ok_or_else(|| JsError::new("the model returned no risk"))
}
