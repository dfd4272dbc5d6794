//! Hyper-parameters of the risk model, with the paper's best configuration as the default.

use burn::prelude::*;

/// How nodes are selected before the readout.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum), value(rename_all = "lower"))]
pub enum Pooling {
    /// Keep every node.
    None,
    /// TopKPool: node score = a linear projection of its embedding.
    TopK,
    /// SAGPool: node score = one MR-GCN layer over the embeddings.
    SagPool,
    /// Attention over every node of a frame (not in the paper): node score = a linear projection
    /// of its embedding, α = its softmax over the frame's nodes; every node is kept, weighted by α
    /// (so a `sum` readout is the α-weighted mean).
    Attention,
}

/// How a frame's kept nodes are summarised into one vector.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Readout {
    /// Sum of the node embeddings.
    Sum,
    /// Mean of the node embeddings.
    Mean,
    /// Element-wise maximum of the node embeddings.
    Max,
}

/// How an MR-GCN layer combines the sources of one (node, relation) pair.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Aggregation {
    /// Their mean, as in the paper (`1 / |N_r(v)|`).
    Mean,
    /// Their sum: a count survives, so "the ego is among this lane's vehicles" stays as strong in
    /// a busy lane as in an empty one.
    Sum,
}

/// Which relational layer embeds the nodes.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Conv {
    /// The paper's MR-GCN: one matrix per relation, messages from the source's embedding only.
    MrGcn,
    /// Edge-conditioned messages (not in the paper, GINE-style): `relu(W h_u + U a_uv + b_r)`
    /// from the embedding of the source, the edge's continuous attributes and its relation.
    Edge,
}

/// How the sequence of frame embeddings becomes one clip embedding.
#[derive(Config, Debug, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Temporal {
    /// Mean over the clip's frames.
    Mean,
    /// The LSTM's output at the clip's last frame.
    LstmLast,
    /// Attention over the LSTM outputs (query: last hidden state), then one decoder LSTM step.
    LstmAttn,
}

/// The network's configuration; `ModelConfig::new()` is the paper's best configuration.
#[derive(Config, Debug, PartialEq)]
pub struct ModelConfig {
    /// Number of MR-GCN layers (0 = the paper's "No MR-GCN": one dense layer on node features).
    #[config(default = 2)]
    pub layers: usize,
    /// Width of every MR-GCN layer.
    #[config(default = 100)]
    pub hidden: usize,
    /// Node pooling.
    #[config(default = "Pooling::SagPool")]
    pub pooling: Pooling,
    /// Fraction of each frame's nodes that pooling keeps (ceil(ratio * n)).
    #[config(default = 0.5)]
    pub pool_ratio: f64,
    /// Frame readout.
    #[config(default = "Readout::Sum")]
    pub readout: Readout,
    /// Temporal model.
    #[config(default = "Temporal::LstmAttn")]
    pub temporal: Temporal,
    /// Hidden width of the LSTMs.
    #[config(default = 100)]
    pub lstm_hidden: usize,
    /// Dropout probability after every hidden layer (training only).
    #[config(default = 0.1)]
    pub dropout: f64,
    /// Append the kinematic features relative to the ego to the one-hot node types (off, as in
    /// the paper).
    #[config(default = false)]
    pub kinematic: bool,
    /// How every MR-GCN layer (SAGPool's score included) combines each relation's sources.
    #[config(default = "Aggregation::Mean")]
    pub aggregation: Aggregation,
    /// Relations the MR-GCN layers hold a matrix for: the relation vocabulary's length when the
    /// model was made. Files from before a relation was appended know fewer; loading one gives its
    /// layers zero matrices for the rest.
    #[config(default = "crate::vocab::Relation::COUNT")]
    pub relations: usize,
    /// Append the graphs' continuous node attributes ([`crate::graph::NODE_ATTRIBUTES`]) to the
    /// node features, and give [`Conv::Edge`] layers the edge attributes (off, as in the paper;
    /// needs graphs built with [`crate::GraphConfig::attributes`]).
    #[config(default = false)]
    pub attributes: bool,
    /// The relational layer.
    #[config(default = "Conv::MrGcn")]
    pub conv: Conv,
    /// Hybrid readout (not in the paper): the classifier also reads the clip's kinematic
    /// statistics ([`crate::kinematics::scaled_statistics`], from graphs built with attributes)
    /// beside the temporal model's clip embedding (off: the clip embedding alone).
    #[config(default = false)]
    pub clip_summary: bool,
    /// Probability of hiding a clip's kinematic statistics from the classifier in a training step
    /// (`clip_summary` only; inverted dropout per clip), so the graph path must carry the risk too.
    #[config(default = 0.0)]
    pub summary_dropout: f64,
}

impl ModelConfig {
    /// Width of the node input features: the one-hot type, plus the kinematics if enabled.
    pub fn input_dim(&self) -> usize {
        let kinematic = if self.kinematic {
            crate::graph::KINEMATIC_FEATURES
        } else {
            0
        };
        let attributes = if self.attributes {
            crate::graph::NODE_ATTRIBUTES
        } else {
            0
        };
        crate::vocab::NodeType::COUNT + kinematic + attributes
    }

    /// Beyond the paper, for graphs of [`crate::GraphConfig::kinematic`]: the node and edge
    /// attributes read by two edge-conditioned layers of 32 units, attention over the nodes and
    /// attention over the frames, and a classifier that also reads the clip's kinematic
    /// statistics, hidden from it in half the training steps so that α stays faithful (chosen on
    /// validation data: see `docs/model-card.md`).
    pub fn kinematic() -> Self {
        Self {
            hidden: 32,
            lstm_hidden: 32,
            pooling: Pooling::Attention,
            kinematic: true,
            attributes: true,
            conv: Conv::Edge,
            clip_summary: true,
            summary_dropout: 0.5,
            ..Self::new()
        }
    }

    /// The rows of the paper's ablation study, each this configuration with one
    /// part taken away or swapped, the configuration itself last ("best config").
    pub fn ablation(&self) -> Vec<(String, ModelConfig)> {
        let plain = |layers, temporal| ModelConfig {
            layers,
            pooling: Pooling::None,
            temporal,
            ..self.clone()
        };
        let pooled = |pooling| ModelConfig {
            pooling,
            ..plain(1, Temporal::Mean)
        };
        vec![
            ("No MR-GCN + mean".into(), plain(0, Temporal::Mean)),
            ("No MR-GCN + LSTM-last".into(), plain(0, Temporal::LstmLast)),
            ("No MR-GCN + LSTM-attn".into(), plain(0, Temporal::LstmAttn)),
            ("1 MR-GCN + mean".into(), plain(1, Temporal::Mean)),
            ("1 MR-GCN + LSTM-last".into(), plain(1, Temporal::LstmLast)),
            ("1 MR-GCN + LSTM-attn".into(), plain(1, Temporal::LstmAttn)),
            ("1 MR-GCN + TopkPool + mean".into(), pooled(Pooling::TopK)),
            ("1 MR-GCN + SAGPool + mean".into(), pooled(Pooling::SagPool)),
            ("best config".into(), self.clone()),
        ]
    }

    /// Width of the classifier's input beyond the clip embedding: the kinematic statistics, if read.
    pub fn statistics_dim(&self) -> usize {
        if self.clip_summary {
            crate::kinematics::STATISTICS_LEN
        } else {
            0
        }
    }

    /// Width of a node embedding: the input features plus every layer (jumping knowledge).
    pub fn embedding_dim(&self) -> usize {
        self.input_dim() + self.hidden * self.layers.max(1)
    }

    /// Checks ranges the model relies on.
    pub fn validate(&self) -> Result<(), String> {
        if self.layers > 3 {
            return Err(format!("layers must be 0..=3, got {}", self.layers));
        }
        if self.hidden == 0 || self.lstm_hidden == 0 {
            return Err("hidden and lstm_hidden must be > 0".into());
        }
        if !(self.pool_ratio > 0.0 && self.pool_ratio <= 1.0) {
            return Err(format!("pool_ratio must be in (0, 1], got {}", self.pool_ratio));
        }
        if self.relations == 0 || self.relations > crate::vocab::Relation::COUNT {
            return Err(format!(
                "relations must be 1..={}, got {}",
                crate::vocab::Relation::COUNT,
                self.relations
            ));
        }
        if !(0.0..1.0).contains(&self.summary_dropout) {
            return Err(format!(
                "summary_dropout must be in [0, 1), got {}",
                self.summary_dropout
            ));
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return Err(format!("dropout must be in [0, 1), got {}", self.dropout));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ablation_takes_one_part_away_per_row_and_ends_with_the_configuration_itself() {
        let best = ModelConfig::new();
        let rows = best.ablation();
        assert_eq!(rows.len(), 9);
        assert_eq!(rows[0].1.layers, 0);
        assert_eq!(rows[0].1.temporal, Temporal::Mean);
        assert_eq!(rows[7].1.pooling, Pooling::SagPool);
        assert_eq!(rows[7].1.layers, 1);
        let (name, last) = rows.last().unwrap();
        assert_eq!(
            (name.as_str(), last.pooling, last.layers),
            ("best config", best.pooling, best.layers)
        );
    }
}
