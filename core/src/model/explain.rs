//! Per-clip risks with the attention that explains them, read back from a batch's tensors.

use std::collections::BTreeMap;

use burn::prelude::*;
use serde::Serialize;

use super::Ensemble;
use super::batch::BatchLayout;
use crate::clip::Clip;
use crate::graph::{GraphTensors, SceneGraph};
use crate::wire::{FrameAttention, Prediction};

/// One clip's risk and attention, by node index.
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

impl Explanation {
    /// Every frame's attention keyed by the node ids of the clip's `graphs`.
    pub fn by_node_id(&self, graphs: &[SceneGraph]) -> Vec<FrameAttention> {
        graphs
            .iter()
            .zip(&self.frame_weights)
            .enumerate()
            .map(|(t, (g, &beta))| {
                let ids: Vec<&String> = g.graph.node_weights().map(|n| &n.id).collect();
                let alpha = match self.node_scores.get(t) {
                    Some(s) => ids.iter().map(|id| (*id).clone()).zip(s.iter().copied()).collect(),
                    None => BTreeMap::new(),
                };
                let kept = ids
                    .iter()
                    .zip(self.kept.get(t).into_iter().flatten())
                    .filter(|(_, k)| **k)
                    .map(|(id, _)| (*id).clone())
                    .collect();
                FrameAttention {
                    frame: t,
                    beta,
                    alpha,
                    kept,
                }
            })
            .collect()
    }

    /// The prediction of `clip`, whose scene graphs are `graphs`: what every caller of the
    /// model hands on, from [`Ensemble::explanations`] and [`Ensemble::explanations_async`]
    /// alike.
    pub fn prediction(&self, clip: &Clip, graphs: &[SceneGraph]) -> Prediction {
        Prediction {
            clip_id: Some(clip.clip_id.clone()),
            risk: f64::from(self.risk),
            label: clip.label,
            frames: self.by_node_id(graphs),
        }
    }
}

/// Reads a float tensor back to the host.
fn host<const D: usize>(tensor: Tensor<D>) -> Vec<f32> {
    floats(tensor.into_data())
}

/// Reads a float tensor back to the host without blocking (WebGPU in a browser).
async fn host_async<const D: usize>(tensor: Tensor<D>) -> Result<Vec<f32>, String> {
    let data = tensor
        .into_data_async()
        .await
        .map_err(|e| format!("cannot read a tensor back: {e:?}"))?;
    Ok(floats(data))
}

fn floats(data: TensorData) -> Vec<f32> {
    data.convert::<f32>().try_to_vec::<f32>().expect("float tensor")
}

/// A forward pass read back to the host: risk, node scores, kept flags, frame weights.
struct HostOutput {
    risk: Vec<f32>,
    scores: Option<Vec<f32>>,
    kept: Vec<f32>,
    beta: Vec<f32>,
}

impl HostOutput {
    /// Splits the batch's outputs into one explanation per clip.
    fn split(self, layout: &BatchLayout) -> Vec<Explanation> {
        let nodes = layout.frame_nodes();
        (0..layout.clips)
            .map(|b| {
                let frames = &nodes[b * layout.t_max..b * layout.t_max + layout.lengths[b]];
                Explanation {
                    risk: self.risk[b],
                    node_scores: match &self.scores {
                        Some(s) => frames.iter().map(|r| s[r.clone()].to_vec()).collect(),
                        None => Vec::new(),
                    },
                    kept: frames
                        .iter()
                        .map(|r| self.kept[r.clone()].iter().map(|&k| k > 0.5).collect())
                        .collect(),
                    frame_weights: self.beta[b * layout.t_max..b * layout.t_max + layout.lengths[b]].to_vec(),
                }
            })
            .collect()
    }
}

impl Ensemble {
    /// The risk of every clip, in batches of `batch_size`, on `device`.
    pub fn risks(&self, clips: &[&[GraphTensors]], batch_size: usize, device: &Device) -> Vec<f32> {
        clips
            .chunks(batch_size.max(1))
            .flat_map(|chunk| host(self.forward(&self.batch(chunk, device)).risk))
            .collect()
    }

    /// The risk margin (the logit the risk is the sigmoid of) of every clip, in batches of
    /// `batch_size`, on `device`.
    pub fn margins(&self, clips: &[&[GraphTensors]], batch_size: usize, device: &Device) -> Vec<f32> {
        clips
            .chunks(batch_size.max(1))
            .flat_map(|chunk| {
                let logits = self.forward(&self.batch(chunk, device)).logits;
                let [b, _] = logits.dims();
                let margin = logits.clone().slice(s![.., 1..2]) - logits.slice(s![.., 0..1]);
                host(margin.reshape([b]))
            })
            .collect()
    }

    /// The risk and attention of every clip of one batch, on `device`.
    pub fn explanations(&self, clips: &[&[GraphTensors]], device: &Device) -> Vec<Explanation> {
        let batch = self.batch(clips, device);
        let out = self.forward(&batch);
        let host_output = HostOutput {
            risk: host(out.risk),
            scores: out.node_scores.map(host),
            kept: host(out.kept),
            beta: host(out.frame_weights),
        };
        host_output.split(&batch.layout)
    }

    /// [`Self::explanations`] reading the results back without blocking, as WebGPU in a browser
    /// needs.
    pub async fn explanations_async(
        &self,
        clips: &[&[GraphTensors]],
        device: &Device,
    ) -> Result<Vec<Explanation>, String> {
        let batch = self.batch(clips, device);
        let out = self.forward(&batch);
        let scores = match out.node_scores {
            Some(s) => Some(host_async(s).await?),
            None => None,
        };
        let host_output = HostOutput {
            risk: host_async(out.risk).await?,
            scores,
            kept: host_async(out.kept).await?,
            beta: host_async(out.frame_weights).await?,
        };
        Ok(host_output.split(&batch.layout))
    }
}
