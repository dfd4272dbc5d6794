//! Are the explanations faithful? Remove the vehicle the model attends to most from every frame
//! of a clip and score the clip again, against removing a random other vehicle that the model
//! kept: a faithful α names a vehicle whose removal lowers the risk more.

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use super::Ensemble;
use crate::clip::Clip;
use crate::config::GraphConfig;
use crate::graph::{GraphError, GraphTensors, SceneGraph};
use crate::split::Rng;

/// What removing one clip's top-α vehicle and a random kept one did to its risk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RemovalDrop {
    /// The clip.
    pub clip_id: String,
    /// The vehicle with the largest β-weighted α ([`crate::wire::Prediction::top_vehicle`]).
    pub top: String,
    /// A vehicle drawn at random from the other vehicles pooling kept in some frame.
    pub random: String,
    /// Risk of the clip as it is minus its risk without `top`.
    pub top_drop: f32,
    /// Risk of the clip as it is minus its risk without `random`.
    pub random_drop: f32,
}

/// The frame graphs of `clip` as the model reads them.
fn tensors(clip: &Clip, graph: &GraphConfig) -> Result<Vec<GraphTensors>, GraphError> {
    Ok(SceneGraph::of_clip(clip, graph)?
        .iter()
        .map(SceneGraph::tensors)
        .collect())
}

impl Ensemble {
    /// The risk drops of removing `clip`'s top-α vehicle and a random kept one (drawn with
    /// `seed`), on graphs built with `graph`; `None` when the model attends to no vehicle or kept
    /// no second one to compare with.
    pub fn removal_drop(
        &self,
        clip: &Clip,
        graph: &GraphConfig,
        seed: u64,
        device: &Device,
    ) -> Result<Option<RemovalDrop>, GraphError> {
        let graphs = SceneGraph::of_clip(clip, graph)?;
        let frames: Vec<GraphTensors> = graphs.iter().map(SceneGraph::tensors).collect();
        let Some(explanation) = self.explanations(&[frames.as_slice()], device).pop() else {
            return Ok(None);
        };
        let prediction = explanation.prediction(clip, &graphs);
        let Some(top) = prediction.top_vehicle(clip) else {
            return Ok(None);
        };
        let mut others: Vec<&String> = prediction
            .frames
            .iter()
            .flat_map(|a| &a.kept)
            .filter(|id| **id != top && **id != clip.ego_id && is_object(clip, id))
            .collect();
        others.sort();
        others.dedup();
        if others.is_empty() {
            return Ok(None);
        }
        let random = others[Rng::new(seed).below(others.len())].clone();
        let without = |id: &str| -> Result<Vec<GraphTensors>, GraphError> { tensors(&clip.without_object(id), graph) };
        let (no_top, no_random) = (without(&top)?, without(&random)?);
        let risks = self.risks(&[no_top.as_slice(), no_random.as_slice()], 2, device);
        Ok(Some(RemovalDrop {
            clip_id: clip.clip_id.clone(),
            top,
            random,
            top_drop: explanation.risk - risks[0],
            random_drop: explanation.risk - risks[1],
        }))
    }
}

/// Whether `id` names an object of `clip` (not a lane or the road).
fn is_object(clip: &Clip, id: &str) -> bool {
    clip.frames.iter().any(|f| f.object(id).is_some())
}

/// The faithfulness of a set of [`RemovalDrop`]s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Faithfulness {
    /// Clips scored.
    pub clips: usize,
    /// Fraction of them where removing the top-α vehicle lowered the risk more than removing the
    /// random one.
    pub top_lowers_more: f64,
    /// Mean risk drop from removing the top-α vehicle.
    pub mean_top_drop: f64,
    /// Mean risk drop from removing the random kept vehicle.
    pub mean_random_drop: f64,
}

impl Faithfulness {
    /// Summarises `drops` (zeros when empty).
    pub fn of(drops: &[RemovalDrop]) -> Self {
        let n = drops.len().max(1) as f64;
        let mean = |f: fn(&RemovalDrop) -> f32| drops.iter().map(|d| f64::from(f(d))).sum::<f64>() / n;
        Self {
            clips: drops.len(),
            top_lowers_more: drops.iter().filter(|d| d.top_drop > d.random_drop).count() as f64 / n,
            mean_top_drop: mean(|d| d.top_drop),
            mean_random_drop: mean(|d| d.random_drop),
        }
    }
}
