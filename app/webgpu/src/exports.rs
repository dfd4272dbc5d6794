//! What the web app calls: load the model on the WebGPU device once, then predict clips there.

use std::cell::RefCell;
use std::rc::Rc;

use scenerisk_core::model::device;
use scenerisk_core::model::predict::{PredictError, Predictor};
use scenerisk_core::parse_clips;
use wasm_bindgen::prelude::*;

thread_local! {
    /// The model loaded on WebGPU.
    static PREDICTOR: RefCell<Option<Rc<Predictor>>> = const { RefCell::new(None) };
}

/// Initialises the WebGPU device and loads a model file on it; an error without an adapter.
#[wasm_bindgen]
pub async fn load_model(bytes: Vec<u8>) -> Result<(), JsError> {
    let gpu = device::webgpu_device().await.map_err(|e| JsError::new(&e))?;
    let predictor = Predictor::from_bytes(&bytes, gpu).map_err(|e| JsError::new(&e.to_string()))?;
    PREDICTOR.with(|p| *p.borrow_mut() = Some(Rc::new(predictor)));
    Ok(())
}

/// The prediction (risk and attention) of one clip (one line of the clip format) on WebGPU,
/// after [`load_model`], as the JSON line `scenerisk predict` writes (core's `Prediction`).
#[wasm_bindgen]
pub async fn predict(clip_json: String) -> Result<String, JsError> {
    let predictor = PREDICTOR
        .with(|p| p.borrow().clone())
        .ok_or_else(|| JsError::new("no model loaded on WebGPU"))?;
    let clips = parse_clips("clip", &clip_json).map_err(|e| JsError::new(&e.to_string()))?;
    let clip = clips.first().ok_or_else(|| JsError::new("no clip given"))?;
    let prediction = predictor.predict_async(clip).await.map_err(|e| match e {
        PredictError::Graph(e) => JsError::new(&e.to_string()),
        PredictError::ReadBack(e) => JsError::new(&format!("WebGPU: {e}")),
    })?;
    Ok(prediction.to_json_line())
}
