//! Per-clip predictions with the attention that explains them, split out of a batch's tensors.

use burn::prelude::*;
use serde::Serialize;

use super::{GraphBatch, RiskModel};
use crate::graph::GraphTensors;

/// One clip's prediction and attention.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Explanation {
    /// Probability that the clip is risky.
    pub risk: f32,
    /// Pooling score α of every node of every frame (empty without pooling).
    pub node_scores: Vec<Vec<f32>>,
    /// Whether pooling kept every node of every frame.
    pub kept: Vec<Vec<bool>>,
    /// Temporal weight β of every frame.
    pub frame_weights: Vec<f32>,
}

/// Reads a float tensor back to the host.
fn host<const D: usize>(tensor: Tensor<D>) -> Vec<f32> {
    tensor
        .into_data()
        .convert::<f32>()
        .try_to_vec::<f32>()
        .expect("float tensor")
}

impl RiskModel {
    /// The risk of every clip, in batches of `batch_size`, on `device`.
    pub fn predict(&self, clips: &[&[GraphTensors]], batch_size: usize, device: &Device) -> Vec<f32> {
        clips
            .chunks(batch_size.max(1))
            .flat_map(|chunk| host(self.forward(&GraphBatch::new(chunk, device)).risk))
            .collect()
    }

    /// The prediction and attention of every clip of one batch, on `device`.
    pub fn explain(&self, clips: &[&[GraphTensors]], device: &Device) -> Vec<Explanation> {
        let batch = GraphBatch::new(clips, device);
        let out = self.forward(&batch);
        let risk = host(out.risk);
        let scores = out.node_scores.map(host);
        let kept = host(out.kept);
        let beta = host(out.frame_weights);
        let layout = &batch.layout;
        (0..layout.clips)
            .map(|b| {
                let frames = (0..layout.lengths[b]).map(|t| {
                    let g = b * layout.t_max + t;
                    layout.node_offsets[g]..layout.node_offsets[g] + layout.node_counts[g]
                });
                let frames: Vec<_> = frames.collect();
                Explanation {
                    risk: risk[b],
                    node_scores: match &scores {
                        Some(s) => frames.iter().map(|r| s[r.clone()].to_vec()).collect(),
                        None => Vec::new(),
                    },
                    kept: frames
                        .iter()
                        .map(|r| kept[r.clone()].iter().map(|&k| k > 0.5).collect())
                        .collect(),
                    frame_weights: beta[b * layout.t_max..b * layout.t_max + layout.lengths[b]].to_vec(),
                }
            })
            .collect()
    }
}
