//! The inference facade: the risk model (burn, CPU Flex backend) running in the browser, and the
//! reveal data: core's [`Prediction`] (risk, node and frame attention), the shape
//! `scenerisk predict` writes.

use std::collections::BTreeMap;
use std::rc::Rc;

use scenerisk_core::Clip;
use scenerisk_core::model::device;
use scenerisk_core::model::file::ModelHeader;
use scenerisk_core::model::predict::Predictor;

/// Where the app's default model lives.
pub const DEFAULT_MODEL_URL: &str = "/models/default.srm";
/// The backend name shown to users.
pub const BACKEND: &str = "CPU (burn Flex, WebAssembly)";

pub use scenerisk_core::wire::Prediction;

/// The reveal's question about the ringed vehicle ([`Prediction::top_vehicle`]), or about there
/// being none (pooling may keep only the ego and lane nodes of a calm clip); `None` without
/// attention to ask about.
pub fn explains_question(prediction: &Prediction, clip: &Clip) -> Option<String> {
    if !prediction.has_attention() {
        return None;
    }
    Some(match prediction.top_vehicle(clip) {
        Some(id) => format!("Does the ringed vehicle ({id}) explain the risk? "),
        None => "The model's pooling kept no other vehicle in any frame. Does that fit the risk? ".to_owned(),
    })
}

/// What the model looked at, in plain words: "It looked mostly at the ringed car (v8)."
pub fn looked_at(prediction: &Prediction, clip: &Clip) -> String {
    match prediction.top_vehicle(clip) {
        Some(id) => {
            let kind = clip
                .frames
                .iter()
                .find_map(|f| f.object(&id))
                .map_or("vehicle", |o| match o.class {
                    scenerisk_core::ObjectClass::Truck => "truck",
                    scenerisk_core::ObjectClass::Motorcycle => "motorcycle",
                    _ => "car",
                });
            format!("It looked mostly at the ringed {kind} ({id}).")
        }
        None => "It looked at the road and the car changing lanes; no other vehicle stood out.".into(),
    }
}

/// A model file loaded on the CPU device: core's [`Predictor`] with the app's error text.
pub struct Engine(Predictor);

impl Engine {
    /// Loads a model file's bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        Predictor::from_bytes(bytes, device::inference_device())
            .map(Self)
            .map_err(|e| e.to_string())
    }

    /// The model's header (config, graph settings, metadata).
    pub fn header(&self) -> &ModelHeader {
        self.0.header()
    }

    /// The prediction (risk and attention) of one clip.
    pub fn predict(&self, clip: &Clip) -> Result<Prediction, String> {
        self.0.predict(clip).map_err(|e| e.to_string())
    }
}

thread_local! {
    static ENGINES: std::cell::RefCell<BTreeMap<String, Rc<Engine>>> = const { std::cell::RefCell::new(BTreeMap::new()) };
}

/// The default model, fetched and loaded once per page.
pub async fn engine() -> Result<Rc<Engine>, String> {
    engine_at(DEFAULT_MODEL_URL).await
}

/// The model file at `url` (a campaign's `model_file`), fetched and loaded once per page.
pub async fn engine_at(url: &str) -> Result<Rc<Engine>, String> {
    if let Some(e) = ENGINES.with(|e| e.borrow().get(url).cloned()) {
        return Ok(e);
    }
    let bytes = crate::api::bytes(url).await.map_err(|e| e.to_string())?;
    let engine = Rc::new(Engine::from_bytes(&bytes).map_err(|e| format!("model {url}: {e}"))?);
    ENGINES.with(|e| e.borrow_mut().insert(url.to_owned(), engine.clone()));
    Ok(engine)
}

/// Milliseconds since page load (`performance.now()`).
pub fn now_ms() -> f64 {
    web_sys::window().and_then(|w| w.performance()).map_or(0.0, |p| p.now())
}
