//! The inference facade: the risk model (burn, CPU Flex backend) running in the browser, and the
//! reveal data (risk, node and frame attention) in the shape `scenerisk predict` writes.

use std::collections::BTreeMap;
use std::rc::Rc;

use scenerisk_core::model::file::{ModelHeader, from_bytes};
use scenerisk_core::model::{RiskModel, device};
use scenerisk_core::{Clip, GraphTensors, SceneGraph};
use serde::{Deserialize, Serialize};

/// Where the app's default model lives.
pub const DEFAULT_MODEL_URL: &str = "/models/default.srm";
/// The backend name shown to users.
pub const BACKEND: &str = "CPU (burn Flex, WebAssembly)";

pub use scenerisk_core::model::explain::FrameAttention;

/// A clip's prediction with its attention.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Reveal {
    /// Probability that the manoeuvre is risky.
    pub risk: f32,
    /// Per-frame attention.
    #[serde(default)]
    pub frames: Vec<FrameAttention>,
}

impl Reveal {
    /// Whether the prediction carries attention (a stored prediction may hold only the risk).
    pub fn has_attention(&self) -> bool {
        self.frames.iter().any(|f| !f.alpha.is_empty())
    }

    /// A vehicle's weight in frame `frame`: its α times the frame's β, `None` when pooled out.
    /// This is what [`Reveal::top_vehicle`] sums over the frames.
    pub fn weight(&self, frame: usize, id: &str) -> Option<f32> {
        let att = self.frames.get(frame)?;
        let alpha = att.alpha.get(id).filter(|_| att.kept.iter().any(|k| k == id))?;
        Some(alpha * att.beta)
    }

    /// The largest [`Reveal::weight`] of a vehicle other than the ego over the clip: the colour
    /// scale's top, so the ego (whose α often dominates) does not wash the vehicles out.
    pub fn weight_max(&self, clip: &Clip) -> f32 {
        let mut max = 0.0_f32;
        for (i, frame) in clip.frames.iter().enumerate() {
            for o in frame.objects.iter().filter(|o| o.id != clip.ego_id) {
                max = max.max(self.weight(i, &o.id).unwrap_or(0.0));
            }
        }
        if max > 0.0 { max } else { 1.0 }
    }

    /// The "highlighted vehicle": [`scenerisk_core::model::explain::top_vehicle`].
    pub fn top_vehicle(&self, clip: &Clip) -> Option<String> {
        scenerisk_core::model::explain::top_vehicle(clip, &self.frames)
    }

    /// The reveal's question about the ringed vehicle, or about there being none (pooling may
    /// keep only the ego and lane nodes of a calm clip); `None` without attention to ask about.
    pub fn explains_question(&self, clip: &Clip) -> Option<String> {
        if !self.has_attention() {
            return None;
        }
        Some(match self.top_vehicle(clip) {
            Some(id) => format!("Does the ringed vehicle ({id}) explain the risk? "),
            None => "The model's pooling kept no other vehicle in any frame. Does that fit the risk? ".to_owned(),
        })
    }

    /// Frame `frame`'s vehicles other than the ego by weight, largest first: (id, α, α·β),
    /// pooled-out vehicles left out.
    pub fn ranked(&self, clip: &Clip, frame: usize) -> Vec<(String, f32, f32)> {
        let Some((objects, att)) = clip.frames.get(frame).zip(self.frames.get(frame)) else {
            return Vec::new();
        };
        let mut rows: Vec<(String, f32, f32)> = objects
            .objects
            .iter()
            .filter(|o| o.id != clip.ego_id)
            .filter_map(|o| Some((o.id.clone(), *att.alpha.get(&o.id)?, self.weight(frame, &o.id)?)))
            .collect();
        rows.sort_by(|a, b| b.2.total_cmp(&a.2).then_with(|| a.0.cmp(&b.0)));
        rows
    }
}

/// A loaded model and the graph settings it was trained with.
pub struct Engine {
    model: RiskModel,
    header: ModelHeader,
}

impl Engine {
    /// Loads a model file's bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let (model, header) = from_bytes(bytes, &device::inference_device()).map_err(|e| e.to_string())?;
        Ok(Self { model, header })
    }

    /// The model's header (config, graph settings, metadata).
    pub fn header(&self) -> &ModelHeader {
        &self.header
    }

    /// Risk and attention of one clip.
    pub fn explain(&self, clip: &Clip) -> Result<Reveal, String> {
        let graphs = SceneGraph::of_clip(clip, &self.header.graph).map_err(|e| e.to_string())?;
        let tensors: Vec<GraphTensors> = graphs.iter().map(SceneGraph::tensors).collect();
        let e = self
            .model
            .explain(&[tensors.as_slice()], &device::inference_device())
            .pop()
            .ok_or("the model returned nothing")?;
        let frames = e.by_node_id(&graphs);
        Ok(Reveal { risk: e.risk, frames })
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
