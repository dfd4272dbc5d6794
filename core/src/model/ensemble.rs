//! What a model file holds and every risk comes from (beyond the paper's one network): one or
//! more networks of one configuration, trained apart and their logits averaged; optionally
//! gradient-boosted trees on the clip's kinematic statistics, their risk margin averaged with the
//! networks'; then the calibration of the final margin.

use burn::prelude::*;
use burn::tensor::activation::softmax;
use serde::{Deserialize, Serialize};

use super::calibration::Calibration;
use super::trees::KinematicTrees;
use super::{GraphBatch, ModelConfig, RiskModel, RiskOutput};
use crate::graph::GraphTensors;

/// The shape of an [`Ensemble`]: what a model file's header states to rebuild it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "StoredConfig", from = "StoredConfig")]
pub struct EnsembleConfig {
    /// Every member network's configuration.
    pub network: ModelConfig,
    /// The number of member networks, 1..=8.
    pub members: usize,
    /// The number of trees on the kinematic statistics, 0..=1000 (0: none; more needs the
    /// network's `clip_summary`).
    pub trees: usize,
    /// The map of the final risk margin (fitted on held-out clips once the model is trained).
    pub calibration: Calibration,
}

/// The trees of the kinematic preset, chosen on validation data (see `docs/model-card.md`).
pub const KINEMATIC_TREES: usize = 100;

impl EnsembleConfig {
    /// One `network`, without trees or calibration.
    pub fn single(network: ModelConfig) -> Self {
        Self {
            network,
            members: 1,
            trees: 0,
            calibration: Calibration::IDENTITY,
        }
    }

    /// Checks ranges the model relies on.
    pub fn validate(&self) -> Result<(), String> {
        self.network.validate()?;
        if !(1..=8).contains(&self.members) {
            return Err(format!("members must be 1..=8, got {}", self.members));
        }
        if self.trees > 1000 || (self.trees > 0 && !self.network.clip_summary) {
            return Err(format!(
                "summary_trees must be 0..=1000 and needs clip_summary, got {} (clip_summary {})",
                self.trees, self.network.clip_summary
            ));
        }
        let Calibration { scale, shift } = self.calibration;
        if !(scale.is_finite() && scale > 0.0 && shift.is_finite()) {
            return Err(format!(
                "calibration_scale must be finite and above 0 and calibration_shift finite, got {scale} and {shift}"
            ));
        }
        Ok(())
    }

    /// A freshly initialised ensemble of this shape on `device` (trees that add nothing), the
    /// shape a model file's parameters load into.
    pub fn init(&self, device: &Device) -> Ensemble {
        Ensemble {
            members: (0..self.members).map(|_| self.network.init(device)).collect(),
            trees: (self.trees > 0)
                .then(|| KinematicTrees::zeros(self.trees, crate::kinematics::STATISTICS_LEN, device)),
            calibration: self.calibration,
        }
    }
}

/// An [`EnsembleConfig`] as format version 1 of the model file spells it: the network's options,
/// then the ensemble's, in this order.
#[derive(Serialize, Deserialize)]
struct StoredConfig {
    #[serde(flatten)]
    network: ModelConfig,
    /// A training option of earlier builds (whether inverted dropout rescaled the shown
    /// statistics); inference never read it, and this build always writes `true`.
    rescale_shown_summary: bool,
    members: usize,
    summary_trees: usize,
    calibration_scale: f64,
    calibration_shift: f64,
}

impl From<EnsembleConfig> for StoredConfig {
    fn from(config: EnsembleConfig) -> Self {
        Self {
            network: config.network,
            rescale_shown_summary: true,
            members: config.members,
            summary_trees: config.trees,
            calibration_scale: config.calibration.scale,
            calibration_shift: config.calibration.shift,
        }
    }
}

impl From<StoredConfig> for EnsembleConfig {
    fn from(stored: StoredConfig) -> Self {
        Self {
            network: stored.network,
            members: stored.members,
            trees: stored.summary_trees,
            calibration: Calibration {
                scale: stored.calibration_scale,
                shift: stored.calibration_shift,
            },
        }
    }
}

/// Networks of one configuration averaged, the trees beside them and the calibration after.
#[derive(Debug, Clone)]
pub struct Ensemble {
    /// The member networks (at least one), each trained on its own.
    pub members: Vec<RiskModel>,
    /// The gradient-boosted trees on the clip's kinematic statistics (`None` without).
    pub trees: Option<KinematicTrees>,
    /// The map of the final risk margin.
    pub calibration: Calibration,
}

impl Ensemble {
    /// The average of `members` (networks of one configuration; at least one), without trees or
    /// calibration.
    pub fn new(members: Vec<RiskModel>) -> Self {
        assert!(!members.is_empty(), "an ensemble has at least one member");
        Self {
            members,
            trees: None,
            calibration: Calibration::IDENTITY,
        }
    }

    /// The ensemble with `trees` on the kinematic statistics beside its networks.
    pub fn with_trees(self, trees: KinematicTrees) -> Self {
        Self {
            trees: Some(trees),
            ..self
        }
    }

    /// The ensemble with its risk margin mapped by `calibration`.
    pub fn with_calibration(self, calibration: Calibration) -> Self {
        Self { calibration, ..self }
    }

    /// The members' network configuration.
    pub fn network(&self) -> &ModelConfig {
        &self.members[0].config
    }

    /// The configuration that rebuilds this ensemble's shape, as a model file's header states it.
    pub fn config(&self) -> EnsembleConfig {
        EnsembleConfig {
            network: self.network().clone(),
            members: self.members.len(),
            trees: self.trees.as_ref().map_or(0, KinematicTrees::count),
            calibration: self.calibration,
        }
    }

    /// The device the ensemble's parameters live on.
    pub fn device(&self) -> Device {
        self.members[0].out.weight.val().device()
    }

    /// The inference batch of `clips` on `device`: repeated frames share their graph
    /// ([`GraphBatch::sharing_repeats`], comparing the continuous features where the networks
    /// read them).
    pub fn batch(&self, clips: &[&[GraphTensors]], device: &Device) -> GraphBatch {
        let network = self.network();
        GraphBatch::sharing_repeats(clips, network.kinematic || network.attributes, device)
    }

    /// The forward pass over `batch`, the one every risk comes from: the members' average
    /// ([`Self::members_forward`]); with trees, its risk margin averaged with theirs; then the
    /// margin calibrated (α and β are the members').
    pub fn forward(&self, batch: &GraphBatch) -> RiskOutput {
        let mut out = self.members_forward(batch);
        let b = batch.layout.clips;
        if let Some(trees) = &self.trees {
            let margin = trees.forward(batch.kinematic_statistics.clone());
            let shift = Tensor::cat(vec![Tensor::zeros([b, 1], &batch.device()), margin.reshape([b, 1])], 1);
            let logits = (out.logits + shift) * 0.5;
            let risk = softmax(logits.clone(), 1).slice(s![.., 1..2]).reshape([b]);
            out = RiskOutput { logits, risk, ..out };
        }
        if self.calibration.is_identity() {
            return out;
        }
        // Scaling both logits scales their difference, the margin; the shift goes to "risky".
        let (scale, shift) = (self.calibration.scale as f32, self.calibration.shift as f32);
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

    /// The members' forward pass over `batch`: one member's own, or the mean of their logits, α
    /// and β (a node is kept where a member kept it).
    fn members_forward(&self, batch: &GraphBatch) -> RiskOutput {
        if let [only] = self.members.as_slice() {
            return only.forward(batch);
        }
        let outputs: Vec<RiskOutput> = self.members.iter().map(|m| m.forward(batch)).collect();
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
        }
    }
}

/// The mean of a non-empty sequence of equally shaped tensors.
fn mean_of<const D: usize>(tensors: impl ExactSizeIterator<Item = Tensor<D>>) -> Tensor<D> {
    let k = tensors.len() as f32;
    tensors.reduce(|a, b| a + b).expect("at least one tensor") / k
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The header of a paper-preset file written before the ensemble had a type of its own.
    const FORMAT_1_PAPER: &str = r#"{"layers":2,"hidden":100,"pooling":"SagPool","pool_ratio":0.5,"readout":"Sum","temporal":"LstmAttn","lstm_hidden":100,"dropout":0.1,"kinematic":false,"aggregation":"Mean","relations":15,"attributes":false,"conv":"MrGcn","clip_summary":false,"summary_dropout":0.0,"rescale_shown_summary":true,"members":1,"summary_trees":0,"calibration_scale":1.0,"calibration_shift":0.0}"#;

    #[test]
    fn the_config_is_spelled_as_format_version_1_spells_it() {
        let config = EnsembleConfig::single(ModelConfig::new());
        assert_eq!(serde_json::to_string(&config).unwrap(), FORMAT_1_PAPER);
        let read: EnsembleConfig = serde_json::from_str(FORMAT_1_PAPER).unwrap();
        assert_eq!(read, config);
        let unscaled = FORMAT_1_PAPER.replace("\"rescale_shown_summary\":true", "\"rescale_shown_summary\":false");
        let read: EnsembleConfig = serde_json::from_str(&unscaled).unwrap();
        assert_eq!(read, config, "a training option inference never read");
    }
}
