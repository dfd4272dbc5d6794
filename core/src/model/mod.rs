//! The scene-graph sequence risk model of the paper (§III): MR-GCN layers with jumping
//! knowledge, node pooling and readout per frame, a temporal model per clip, and an MLP to two
//! logits. One code path for every burn backend; see [`device`] for the backend choice.

mod backend;
pub mod batch;
pub mod calibration;
pub mod config;
pub mod device;
pub mod dropout;
pub mod edge;
pub mod explain;
pub mod faithfulness;
pub mod file;
pub mod mrgcn;
pub mod pool;
pub mod predict;
pub mod temporal;
#[cfg(feature = "train")]
pub mod train;
pub mod trees;

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};

pub use batch::GraphBatch;
use calibration::Calibration;
pub use config::{Aggregation, Conv, ModelConfig, Pooling, Readout, Temporal};
use dropout::Dropout;
use edge::EdgeLayer;
use mrgcn::MrGcnLayer;
use pool::Pool;
use temporal::TemporalModel;
use trees::SummaryTrees;

/// The risk model.
#[derive(Module, Debug)]
pub struct RiskModel {
    /// The MR-GCN layers (empty for the "No MR-GCN" ablation and for [`Conv::Edge`]).
    pub layers: Vec<MrGcnLayer>,
    /// The edge-conditioned layers of [`Conv::Edge`] (empty otherwise).
    pub edge_layers: Vec<EdgeLayer>,
    /// The dense node layer that replaces the MR-GCN layers when there are none.
    pub node_mlp: Option<Linear>,
    /// Node pooling.
    pub pool: Pool,
    /// The temporal model.
    pub temporal: TemporalModel,
    /// Classifier hidden layer.
    pub head: Linear,
    /// Classifier output layer (2 logits: safe, risky).
    pub out: Linear,
    /// Dropout after every hidden layer.
    pub dropout: Dropout,
    /// The ensemble's other members (`members - 1` models of one member each; empty for one).
    pub members: Vec<RiskModel>,
    /// The gradient-boosted trees on the clip summary whose margin is averaged with the
    /// network's ([`ModelConfig::summary_trees`]; `None` without).
    pub trees: Option<SummaryTrees>,
    /// The configuration the model was built from.
    #[module(skip)]
    pub config: ModelConfig,
}

/// What one forward pass returns.
#[derive(Debug, Clone)]
pub struct RiskOutput {
    /// Logits `[B, 2]` (safe, risky).
    pub logits: Tensor<2>,
    /// Probability of "risky", `[B]`.
    pub risk: Tensor<1>,
    /// Node scores α of the pooling layer, every frame's nodes in frame slot order
    /// ([`batch::BatchLayout::frame_nodes`]); `None` without pooling.
    pub node_scores: Option<Tensor<1>>,
    /// 1 where pooling kept the node, in the order of `node_scores`.
    pub kept: Tensor<1>,
    /// Temporal weights β `[B, T_max]` (attention; uniform for `mean`, one-hot for `lstm_last`).
    pub frame_weights: Tensor<2>,
    /// Every ensemble member's logits `[B, 2]` (one entry, equal to `logits`, for one member):
    /// training fits each member to its own loss.
    pub member_logits: Vec<Tensor<2>>,
}

impl ModelConfig {
    /// Builds a freshly initialised model on `device`.
    pub fn init(&self, device: &Device) -> RiskModel {
        let f = self.input_dim();
        let h = self.hidden;
        let d_in = |i| if i == 0 { f } else { h };
        let (mr_gcn, edge) = match self.conv {
            Conv::MrGcn => (self.layers, 0),
            Conv::Edge => (0, self.layers),
        };
        let layers = (0..mr_gcn)
            .map(|i| MrGcnLayer::new(d_in(i), h, self.relations, self.aggregation, device))
            .collect();
        let edge_layers = (0..edge)
            .map(|i| EdgeLayer::new(d_in(i), h, self.aggregation, device))
            .collect();
        let dim = self.embedding_dim();
        let clip_dim = TemporalModel::output_dim(self, dim);
        RiskModel {
            layers,
            edge_layers,
            node_mlp: (self.layers == 0).then(|| LinearConfig::new(f, h).init(device)),
            pool: Pool::new(self, dim, device),
            temporal: TemporalModel::new(self, dim, device),
            head: LinearConfig::new(clip_dim + self.summary_dim(), h).init(device),
            out: LinearConfig::new(h, 2).init(device),
            dropout: Dropout::new(self.dropout),
            members: (1..self.members)
                .map(|_| {
                    Self {
                        members: 1,
                        summary_trees: 0,
                        calibration_scale: 1.0,
                        calibration_shift: 0.0,
                        ..self.clone()
                    }
                    .init(device)
                })
                .collect(),
            trees: (self.summary_trees > 0).then(|| {
                SummaryTrees::zeros(
                    self.summary_trees,
                    crate::baseline::kinematic::KINEMATIC_SUMMARY_LEN,
                    device,
                )
            }),
            config: self.clone(),
        }
    }
}

impl RiskModel {
    /// One model that averages the outputs of `first`'s members and `others` (one member each,
    /// of one configuration), as [`ModelConfig::members`] does for members trained together;
    /// `first` itself without others.
    pub fn ensemble(mut first: RiskModel, others: Vec<RiskModel>) -> RiskModel {
        first.members.extend(others);
        first.config.members = 1 + first.members.len();
        first
    }

    /// The model with every MR-GCN layer (SAGPool's score included) knowing every relation of this
    /// build; a model from an older file hears nothing over the relations appended since.
    pub fn with_all_relations(self) -> Self {
        let config = ModelConfig {
            relations: crate::vocab::Relation::COUNT,
            ..self.config.clone()
        };
        Self {
            layers: self.layers.into_iter().map(MrGcnLayer::with_all_relations).collect(),
            members: self.members.into_iter().map(Self::with_all_relations).collect(),
            pool: Pool {
                sag: self.pool.sag.map(MrGcnLayer::with_all_relations),
                ..self.pool
            },
            config,
            ..self
        }
    }

    /// Node embeddings `[N, embedding_dim]`: the input features and every layer, concatenated.
    pub fn embed(&self, batch: &GraphBatch) -> Tensor<2> {
        let mut inputs = vec![batch.features.clone()];
        if self.config.kinematic {
            inputs.push(batch.kinematics.clone());
        }
        if self.config.attributes {
            inputs.push(batch.node_attributes.clone());
        }
        let mut h = Tensor::cat(inputs, 1);
        let mut all = vec![h.clone()];
        if let Some(mlp) = &self.node_mlp {
            all.push(self.dropout.forward(relu(mlp.forward(h))));
        } else {
            for layer in &self.layers {
                h = self.dropout.forward(relu(layer.forward(h, batch)));
                all.push(h.clone());
            }
            for layer in &self.edge_layers {
                h = self.dropout.forward(relu(layer.forward(h, batch)));
                all.push(h.clone());
            }
        }
        Tensor::cat(all, 1)
    }

    /// The model with `trees` on the clip summary beside its network (the same network: a
    /// model trained without trees gets them once it is trained).
    pub fn with_summary_trees(self, trees: SummaryTrees) -> Self {
        let [count, _] = trees.leaves.dims();
        let config = ModelConfig {
            summary_trees: count,
            ..self.config.clone()
        };
        Self {
            trees: Some(trees),
            config,
            ..self
        }
    }

    /// The model with its risk margin mapped by `calibration` (fitted once it is trained).
    pub fn with_calibration(self, calibration: Calibration) -> Self {
        let config = ModelConfig {
            calibration_scale: calibration.scale,
            calibration_shift: calibration.shift,
            ..self.config.clone()
        };
        Self { config, ..self }
    }

    /// The calibration of the model's risk margin ([`ModelConfig::calibration_scale`]).
    pub fn calibration(&self) -> Calibration {
        Calibration {
            scale: self.config.calibration_scale,
            shift: self.config.calibration_shift,
        }
    }

    /// The forward pass over `batch`, the one every risk comes from: the network's
    /// ([`Self::network_forward`]) with, if the model has trees, its risk margin averaged with
    /// theirs, then the margin calibrated ([`Self::calibration`]; α and β are the network's).
    pub fn forward(&self, batch: &GraphBatch) -> RiskOutput {
        let mut out = self.network_forward(batch);
        let b = batch.layout.clips;
        if let Some(trees) = &self.trees {
            let margin = trees.forward(batch.clip_summary.clone());
            let shift = Tensor::cat(vec![Tensor::zeros([b, 1], &batch.device()), margin.reshape([b, 1])], 1);
            let logits = (out.logits + shift) * 0.5;
            let risk = softmax(logits.clone(), 1).slice(s![.., 1..2]).reshape([b]);
            out = RiskOutput { logits, risk, ..out };
        }
        let calibration = self.calibration();
        if calibration.is_identity() {
            return out;
        }
        // Scaling both logits scales their difference, the margin; the shift goes to "risky".
        let (scale, shift) = (calibration.scale as f32, calibration.shift as f32);
        let shift = Tensor::cat(
            vec![
                Tensor::zeros([b, 1], &batch.device()),
                Tensor::full([b, 1], shift, &batch.device()),
            ],
            1,
        );
        let logits = out.logits * scale + shift;
        let risk = softmax(logits.clone(), 1).slice(s![.., 1..2]).reshape([b]);
        RiskOutput { logits, risk, ..out }
    }

    /// The graph network's forward pass over `batch`: one member's, or the ensemble's average
    /// (logits, α, β; a node is kept where a member kept it).
    pub fn network_forward(&self, batch: &GraphBatch) -> RiskOutput {
        let own = self.member_forward(batch);
        if self.members.is_empty() {
            return own;
        }
        let outputs: Vec<RiskOutput> = std::iter::once(own)
            .chain(self.members.iter().map(|m| m.member_forward(batch)))
            .collect();
        let mean = |f: fn(&RiskOutput) -> Tensor<2>| mean_of(outputs.iter().map(f));
        let logits = mean(|o| o.logits.clone());
        let b = batch.layout.clips;
        let risk = softmax(logits.clone(), 1).slice(s![.., 1..2]).reshape([b]);
        let scores: Option<Vec<Tensor<1>>> = outputs.iter().map(|o| o.node_scores.clone()).collect();
        let kept = outputs.iter().map(|o| o.kept.clone()).reduce(|a, b| a.max_pair(b));
        RiskOutput {
            logits,
            risk,
            node_scores: scores.map(|s| mean_of(s.into_iter())),
            kept: kept.expect("an ensemble has members"),
            frame_weights: mean(|o| o.frame_weights.clone()),
            member_logits: outputs.into_iter().map(|o| o.logits).collect(),
        }
    }

    /// One member's forward pass over `batch`.
    fn member_forward(&self, batch: &GraphBatch) -> RiskOutput {
        let b = batch.layout.clips;
        let pooled = self.pool.forward(self.embed(batch), batch);
        let graphs = pool::readout(self.config.readout, &pooled, batch);
        let (mut clip, beta) = self.temporal.forward(graphs, batch);
        if self.config.clip_summary {
            let mut summary = batch.clip_summary.clone();
            if self.config.summary_dropout > 0.0 {
                let p = self.config.summary_dropout;
                let mut shown = Dropout::new(p).forward(Tensor::ones([b, 1], &batch.device()));
                if !self.config.rescale_shown_summary {
                    shown = shown * (1.0 - p);
                }
                summary = summary * shown;
            }
            clip = Tensor::cat(vec![clip, summary], 1);
        }
        let hidden = self.dropout.forward(relu(self.head.forward(clip)));
        let logits = self.out.forward(hidden);
        let risk = softmax(logits.clone(), 1).slice(s![.., 1..2]).reshape([b]);
        let n = batch.num_nodes();
        RiskOutput {
            member_logits: vec![logits.clone()],
            logits,
            risk,
            node_scores: pooled.scores.map(|s| batch.per_output_node(s)),
            kept: batch.per_output_node(pooled.keep.reshape([n])),
            frame_weights: beta,
        }
    }
}

/// The mean of a non-empty sequence of equally shaped tensors.
fn mean_of<const D: usize>(tensors: impl ExactSizeIterator<Item = Tensor<D>>) -> Tensor<D> {
    let k = tensors.len() as f32;
    tensors.reduce(|a, b| a + b).expect("at least one tensor") / k
}
