//! What the web app calls: load the model on the WebGPU device once, then score and explain clips
//! there.

use std::cell::RefCell;

use scenerisk_core::model::file::from_bytes;
use scenerisk_core::model::{RiskModel, device};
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

/// The risk and attention of one clip (one line of the clip format) on WebGPU, after
/// [`load_model`], as JSON: `{"risk": r, "frames": [{"beta", "alpha", "kept"}, …]}` (the shape
/// `scenerisk predict` writes, node ids as keys).
#[wasm_bindgen]
pub async fn explain(clip_json: String) -> Result<String, JsError> {
    let (model, config) = MODEL
        .with(|m| m.borrow().clone())
        .ok_or_else(|| JsError::new("no model loaded on WebGPU"))?;
    let clips = parse_clips("clip", &clip_json).map_err(|e| JsError::new(&e.to_string()))?;
    let clip = clips.first().ok_or_else(|| JsError::new("no clip given"))?;
    let graphs = SceneGraph::of_clip(clip, &config).map_err(|e| JsError::new(&e.to_string()))?;
    let tensors: Vec<GraphTensors> = graphs.iter().map(SceneGraph::tensors).collect();
    let gpu = device::webgpu_device().await.map_err(|e| JsError::new(&e))?;
    let explained = model
        .explain_async(&[tensors.as_slice()], &gpu)
        .await
        .map_err(|e| JsError::new(&format!("WebGPU: {e}")))?;
    let e = explained
        .first()
        .ok_or_else(|| JsError::new("the model returned nothing"))?;
    let json = serde_json::json!({ "risk": e.risk, "frames": e.by_node_id(&graphs) });
    Ok(json.to_string())
}
