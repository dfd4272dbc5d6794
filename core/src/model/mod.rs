//! The scene-graph sequence risk model of the paper (§III): MR-GCN layers with jumping
//! knowledge, node pooling and readout per frame, a temporal model per clip, and an MLP to two
//! logits ([`RiskModel`]); and what a model file holds around it ([`Ensemble`]: networks trained
//! apart and averaged, gradient-boosted trees on the clip's kinematic statistics, the calibration
//! of the final margin). One code path for every burn backend; see [`device`] for the backend
//! choice.

mod backend;
pub mod batch;
pub mod calibration;
pub mod config;
pub mod device;
pub mod dropout;
pub mod edge;
pub mod ensemble;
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
pub use config::{Aggregation, Conv, ModelConfig, Pooling, Readout, Temporal};
use dropout::Dropout;
use edge::EdgeLayer;
pub use ensemble::{Ensemble, EnsembleConfig};
use mrgcn::MrGcnLayer;
use pool::Pool;
use temporal::TemporalModel;

/// The paper's network: relational layers, pooling, temporal attention and classifier.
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
}

impl ModelConfig {
    /// Builds a freshly initialised network on `device`.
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
            head: LinearConfig::new(clip_dim + self.statistics_dim(), h).init(device),
            out: LinearConfig::new(h, 2).init(device),
            dropout: Dropout::new(self.dropout),
            config: self.clone(),
        }
    }
}

impl RiskModel {
    /// The network with every MR-GCN layer (SAGPool's score included) knowing every relation of this
    /// build; a model from an older file hears nothing over the relations appended since.
    pub fn with_all_relations(self) -> Self {
        let config = ModelConfig {
            relations: crate::vocab::Relation::COUNT,
            ..self.config.clone()
        };
        Self {
            layers: self.layers.into_iter().map(MrGcnLayer::with_all_relations).collect(),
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

    /// The forward pass over `batch`: node embeddings, pooling and readout per frame, the
    /// temporal model over the frames, then the classifier (with `clip_summary`, on the clip
    /// embedding and the clip's kinematic statistics).
    pub fn forward(&self, batch: &GraphBatch) -> RiskOutput {
        let b = batch.layout.clips;
        let pooled = self.pool.forward(self.embed(batch), batch);
        let graphs = pool::readout(self.config.readout, &pooled, batch);
        let (mut clip, beta) = self.temporal.forward(graphs, batch);
        if self.config.clip_summary {
            let mut statistics = batch.kinematic_statistics.clone();
            if self.config.summary_dropout > 0.0 {
                let shown = Dropout::new(self.config.summary_dropout).forward(Tensor::ones([b, 1], &batch.device()));
                statistics = statistics * shown;
            }
            clip = Tensor::cat(vec![clip, statistics], 1);
        }
        let hidden = self.dropout.forward(relu(self.head.forward(clip)));
        let logits = self.out.forward(hidden);
        let risk = softmax(logits.clone(), 1).slice(s![.., 1..2]).reshape([b]);
        let n = batch.num_nodes();
        RiskOutput {
            logits,
            risk,
            node_scores: pooled.scores.map(|s| batch.per_output_node(s)),
            kept: batch.per_output_node(pooled.keep.reshape([n])),
            frame_weights: beta,
        }
    }
}
