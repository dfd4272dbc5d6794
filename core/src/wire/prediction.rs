//! A clip's prediction with the attention that explains it, keyed by node id: what
//! `scenerisk predict` writes, `POST /campaigns/{id}/predictions` stores and the web app draws.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::clip::Clip;

/// One frame's attention keyed by node id (object id, lane or road name).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct FrameAttention {
    /// The frame's index in the clip.
    #[serde(default)]
    pub frame: usize,
    /// Temporal weight β.
    #[serde(default)]
    pub beta: f32,
    /// Pooling score α by node id (empty without pooling).
    #[serde(default)]
    pub alpha: BTreeMap<String, f32>,
    /// Ids of the nodes pooling kept.
    #[serde(default)]
    pub kept: Vec<String>,
}

/// A clip's prediction: the risk and, when the model computed it, the attention per frame.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Prediction {
    /// The predicted clip (a stored prediction must name it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip_id: Option<String>,
    /// Probability that the manoeuvre is risky: the model's `f32`, held as `f64` so that a
    /// stored prediction's number reads back exactly as written.
    pub risk: f64,
    /// The clip's own label, if it has one.
    #[serde(default)]
    pub label: Option<u8>,
    /// Per-frame attention (empty in a risk-only prediction).
    #[serde(default)]
    pub frames: Vec<FrameAttention>,
}

impl Prediction {
    /// One JSON line as `scenerisk predict` writes it: through a `serde_json::Value`, so keys
    /// are sorted and every `f32` is written as its `f64` widening (the bytes `predict` always gave).
    pub fn to_json_line(&self) -> String {
        serde_json::to_value(self).expect("a prediction is JSON").to_string()
    }

    /// The risk as `f32`: exactly the model's output, and for a stored prediction its number read
    /// as `f32` (what the web app shows and compares).
    pub fn risk_f32(&self) -> f32 {
        self.risk as f32
    }

    /// Whether the prediction carries attention (a stored prediction may hold only the risk).
    pub fn has_attention(&self) -> bool {
        self.frames.iter().any(|f| !f.alpha.is_empty())
    }

    /// A vehicle's weight in frame `frame`: its α times the frame's β, `None` when pooled out.
    /// This is what [`Prediction::top_vehicle`] sums over the frames.
    pub fn weight(&self, frame: usize, id: &str) -> Option<f32> {
        let att = self.frames.get(frame)?;
        let alpha = att.alpha.get(id).filter(|_| att.kept.iter().any(|k| k == id))?;
        Some(alpha * att.beta)
    }

    /// The largest [`Prediction::weight`] of a vehicle other than the ego over the clip: the
    /// colour scale's top, so the ego (whose α often dominates) does not wash the vehicles out.
    pub fn weight_max(&self, clip: &Clip) -> f32 {
        let mut max = 0.0_f32;
        for (i, frame) in clip.frames.iter().enumerate() {
            for o in frame.objects.iter().filter(|o| o.id != clip.ego_id) {
                max = max.max(self.weight(i, &o.id).unwrap_or(0.0));
            }
        }
        if max > 0.0 { max } else { 1.0 }
    }

    /// The "highlighted vehicle": [`top_vehicle`] of this prediction's frames.
    pub fn top_vehicle(&self, clip: &Clip) -> Option<String> {
        top_vehicle(clip, &self.frames)
    }

    /// Each vehicle's (the ego left out) [`clip_weights`] over this prediction's frames.
    pub fn clip_weights(&self, clip: &Clip) -> BTreeMap<String, f32> {
        clip_weights(clip, &self.frames)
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

/// The vehicle the model attends to most in `clip`, given its per-frame `attention`: the object
/// other than the ego with the largest `Σ_t β_t α_t` over the frames where pooling kept it (the
/// reveal's "highlighted vehicle"); `None` when no such object was kept.
pub fn top_vehicle(clip: &Clip, attention: &[FrameAttention]) -> Option<String> {
    clip_weights(clip, attention)
        .into_iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(id, _)| id)
}

/// `Σ_t β_t α_t` of every object other than the ego over the frames where pooling kept it (an
/// object never kept is absent): how much the model looked at each vehicle over the clip.
pub fn clip_weights(clip: &Clip, attention: &[FrameAttention]) -> BTreeMap<String, f32> {
    let mut sum: BTreeMap<String, f32> = BTreeMap::new();
    for (frame, att) in clip.frames.iter().zip(attention) {
        for o in frame.objects.iter().filter(|o| o.id != clip.ego_id) {
            if let Some(a) = att.alpha.get(&o.id).filter(|_| att.kept.contains(&o.id)) {
                *sum.entry(o.id.clone()).or_default() += a * att.beta;
            }
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_predict_line_keeps_its_bytes_through_a_prediction() {
        let line = r#"{"clip_id":"c1","frames":[{"alpha":{"Road":0.25,"ego":0.10000000149011612},"beta":0.30000001192092896,"frame":0,"kept":["ego"]}],"label":1,"risk":0.800000011920929}"#;
        let p: Prediction = serde_json::from_str(line).unwrap();
        assert_eq!(p.to_json_line(), line);
        assert_eq!(p.frames[0].beta, 0.3_f32);
        assert_eq!(p.risk, f64::from(0.8_f32));
    }

    #[test]
    fn a_risk_only_prediction_decodes_with_no_attention() {
        let p: Prediction = serde_json::from_str(r#"{"risk": 0.42, "frame_attention": [0.5]}"#).unwrap();
        assert_eq!((p.clip_id.as_deref(), p.risk, p.label), (None, 0.42, None));
        assert!(!p.has_attention());
    }
}
