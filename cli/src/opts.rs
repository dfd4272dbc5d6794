//! Command-line options shared by several subcommands: the clip to use, the scene-graph,
//! model and training settings, and `--on-error`.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use scenerisk_core::import::OnError;
use scenerisk_core::model::calibration::Calibration;
use scenerisk_core::model::calibration::CalibrationKind;
use scenerisk_core::model::ensemble::KINEMATIC_TREES;
use scenerisk_core::model::train::TrainConfig;
use scenerisk_core::model::{Aggregation, Conv, EnsembleConfig, ModelConfig, Pooling, Readout, Temporal};
use scenerisk_core::{Clip, GraphConfig};

use crate::input::{find, read_text};

/// One clip of a clip file, as `render`, `graph` and `explain` take it.
#[derive(clap::Args)]
pub struct ClipChoice {
    /// Clip file in JSON Lines format.
    file: PathBuf,
    /// Id of the clip.
    #[arg(long)]
    clip: String,
}

impl ClipChoice {
    /// The chosen clip (see [`find`]).
    pub fn load(&self) -> anyhow::Result<Clip> {
        find(&self.file, &self.clip)
    }
}

/// Scene-graph settings shared by the subcommands that build graphs.
#[derive(clap::Args, Clone)]
pub struct GraphArgs {
    /// Graph preset: `paper` (the paper's thresholds in metres), `paper-ft` (in feet) or
    /// `kinematic` (beyond the paper: continuous attributes on vehicles and their relations).
    /// Graphs with attributes (this preset's, or a `--graph-config` with `[attributes]`) take the
    /// `kinematic` model and training defaults, the others the paper's.
    #[arg(long, default_value = "paper", conflicts_with = "graph_config")]
    pub preset: String,
    /// A TOML graph configuration (thresholds, pairs, lanes, is_in_both_ways, same_lane_relation)
    /// instead of a preset.
    #[arg(long)]
    pub graph_config: Option<PathBuf>,
}

impl GraphArgs {
    /// The graph configuration these arguments name.
    pub fn config(&self) -> anyhow::Result<GraphConfig> {
        graph_config(&self.preset, self.graph_config.as_deref())
    }

    /// The model and training defaults for graphs of `graph`: those of the `kinematic` preset for
    /// graphs with attributes, the paper's otherwise.
    pub fn defaults(graph: &GraphConfig) -> (ModelConfig, TrainConfig) {
        match graph.attributes {
            Some(_) => (ModelConfig::kinematic(), TrainConfig::kinematic()),
            None => (ModelConfig::new(), TrainConfig::new()),
        }
    }

    /// The graph, model and training configurations of these arguments and `model` and `train`'s
    /// (with `--seed` as the seed).
    pub fn configs(&self, model: &ModelArgs, train: &TrainArgs) -> anyhow::Result<Configs> {
        let graph = self.config()?;
        let (model_base, train_base) = Self::defaults(&graph);
        let trees = summary_trees(model, &graph);
        let model = model.config(&model_base)?;
        if model.attributes && graph.attributes.is_none() {
            bail!(
                "--attributes needs graphs with attributes (`--preset kinematic`, or `[attributes]` in --graph-config)"
            );
        }
        let train_config = train.config(&train_base);
        let shape = EnsembleConfig {
            network: model.clone(),
            members: train_config.independent_members,
            trees,
            calibration: Calibration::IDENTITY,
        };
        shape.validate().map_err(anyhow::Error::msg)?;
        Ok(Configs {
            graph,
            model,
            train: train_config,
            trees,
        })
    }
}

/// What the model subcommands train with.
#[derive(Debug, Clone)]
pub struct Configs {
    /// The scene-graph settings.
    pub graph: GraphConfig,
    /// The model's hyper-parameters.
    pub model: ModelConfig,
    /// The optimisation settings (the seed is `--seed`).
    pub train: TrainConfig,
    /// The gradient-boosted trees on the kinematic statistics fitted once the networks are
    /// trained (`--summary-trees`; 0: none).
    pub trees: usize,
}

/// `--summary-trees`, or the preset's: [`KINEMATIC_TREES`] for graphs with attributes, none for the
/// others.
fn summary_trees(model: &ModelArgs, graph: &GraphConfig) -> usize {
    let preset = if graph.attributes.is_some() { KINEMATIC_TREES } else { 0 };
    model.summary_trees.unwrap_or(preset)
}

/// The graph configuration of the TOML file `path`, or else of the preset named `preset`.
pub fn graph_config(preset: &str, path: Option<&Path>) -> anyhow::Result<GraphConfig> {
    match path {
        Some(path) => {
            let text = read_text(path)?;
            GraphConfig::from_toml_str(&text).with_context(|| path.display().to_string())
        }
        None => Ok(GraphConfig::preset(preset)?),
    }
}

/// `--on-error skip|stop`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum OnErrorArg {
    /// Report each bad row and leave it out.
    Skip,
    /// Report the first bad row and stop.
    Stop,
}

impl From<OnErrorArg> for OnError {
    fn from(arg: OnErrorArg) -> Self {
        match arg {
            OnErrorArg::Skip => OnError::Skip,
            OnErrorArg::Stop => OnError::Stop,
        }
    }
}

/// Model hyper-parameters; an option left out is the preset's (`--preset`): the paper's best
/// configuration for `paper` and `paper-ft`, [`ModelConfig::kinematic`] for `kinematic`.
#[derive(clap::Args, Clone)]
pub struct ModelArgs {
    /// Relational layers, 0..=3 (0 = "No MR-GCN") [paper: 2, kinematic: 2].
    #[arg(long)]
    pub layers: Option<usize>,
    /// Width of every relational layer [paper: 100, kinematic: 64].
    #[arg(long)]
    pub hidden: Option<usize>,
    /// Node pooling: none, topk, sagpool or attention [paper: sagpool, kinematic: attention].
    #[arg(long, hide_possible_values = true)]
    pub pooling: Option<Pooling>,
    /// Fraction of nodes topk and sagpool keep [0.5].
    #[arg(long)]
    pub pool_ratio: Option<f64>,
    /// Frame readout: sum, mean or max [sum].
    #[arg(long, hide_possible_values = true)]
    pub readout: Option<Readout>,
    /// Temporal model: mean, lstm-last or lstm-attn [lstm-attn].
    #[arg(long, hide_possible_values = true)]
    pub temporal: Option<Temporal>,
    /// LSTM width [paper: 100, kinematic: 64].
    #[arg(long)]
    pub lstm_hidden: Option<usize>,
    /// Dropout probability [0.1].
    #[arg(long)]
    pub dropout: Option<f64>,
    /// Add each vehicle's position, speed and heading relative to the ego to its node features
    /// (`--kinematic` alone means true) [paper: false, kinematic: true].
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub kinematic: Option<bool>,
    /// Read the graphs' continuous node and edge attributes (needs graphs with attributes, such as
    /// `--preset kinematic`'s) [paper: false, kinematic: true].
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub attributes: Option<bool>,
    /// How each relational layer combines a relation's sources: mean (the paper) or sum [mean].
    #[arg(long, hide_possible_values = true)]
    pub aggregation: Option<Aggregation>,
    /// Relational layer: mr-gcn (the paper) or edge (edge-conditioned messages) [paper: mr-gcn,
    /// kinematic: edge].
    #[arg(long, hide_possible_values = true)]
    pub conv: Option<Conv>,
    /// Hybrid readout: the classifier also reads the clip's kinematic summary (needs graphs with
    /// attributes; `--clip-summary` alone means true) [paper: false, kinematic: true].
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub clip_summary: Option<bool>,
    /// With `--clip-summary`: probability of hiding a clip's summary in a training step [paper:
    /// 0, kinematic: 0.5].
    #[arg(long)]
    pub summary_dropout: Option<f64>,
    /// With `--clip-summary`: gradient-boosted trees of depth 2 on the clip summary, this many,
    /// fitted on the training clips once the network is trained; the risk margin is the mean of
    /// theirs and the network's (0: none) [paper: 0, kinematic: 100].
    #[arg(long)]
    pub summary_trees: Option<usize>,
}

/// Optimisation options; an option left out is the preset's (the paper's for `paper`).
#[derive(clap::Args, Clone)]
pub struct TrainArgs {
    /// Adam learning rate (the paper tried 5e-4, 1e-4 and 5e-5) [paper: 5e-5, kinematic: 1e-3].
    #[arg(long, value_parser = positive)]
    pub lr: Option<f64>,
    /// L2 weight decay [5e-4].
    #[arg(long, value_parser = non_negative)]
    pub weight_decay: Option<f32>,
    /// Clips per mini-batch [16].
    #[arg(long, value_parser = at_least_one)]
    pub batch_size: Option<usize>,
    /// Training epochs [200].
    #[arg(long, value_parser = at_least_one)]
    pub epochs: Option<usize>,
    /// Seed of initialisation, dropout, shuffling and splits.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Stop once the validation loss has not improved for this many epochs [paper: run every
    /// epoch, kinematic: 20].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub patience: Option<u64>,
    /// Fraction of the training clips held out (stratified) for model selection, in [0, 1)
    /// (0: keep the last epoch).
    #[arg(long, default_value_t = 0.15, value_parser = fraction_below_one)]
    pub val_frac: f64,
    /// Select the epoch with the lowest *test* loss, as the reference code did (optimistic; for
    /// comparison with the paper only).
    #[arg(long)]
    pub paper_selection: bool,
    /// Train on each clip or its mirror image (left and right swapped), drawn anew every epoch
    /// (data augmentation; not in the paper; `--mirror` alone means true). Validation and test
    /// clips are never mirrored [paper: false, kinematic: true].
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub mirror: Option<bool>,
    /// Split every mini-batch into this many shards, trained at once on threads of their own
    /// (faster on several cores; with `eval --jobs`, jobs × shards threads). The trained model
    /// depends on the shard count, not on the machine.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=64))]
    pub shards: u64,
    /// Train towards each clip's raters' mean rating (its `risk_score`, −2 … +2, as a probability
    /// `(mean + 2) / 4`) instead of its 0/1 label, where the clip has one and the two agree (not
    /// in the paper; `--soft-labels` alone means true) [false].
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub soft_labels: Option<bool>,
    /// Weigh each clip's loss by its class's inverse frequency, as the paper does (`false`: every
    /// clip counts the same, which favours accuracy over balanced accuracy) [true].
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    pub balance_classes: Option<bool>,
    /// Train this many models one after the other (seeds `--seed`, `--seed` + 1, …, each with a
    /// validation split of its own) and average their outputs in one model file (not in the
    /// paper) [paper: 1, kinematic: 3].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=8))]
    pub independent_members: Option<u64>,
    /// How to calibrate the trained model's risk on the clips `--calibration-frac` sets aside
    /// (not in the paper): `platt` (σ(a · margin + b)), `temperature` (σ(a · margin)) or `none`
    /// (no clip set aside, the risk as trained) [platt].
    #[arg(long, default_value = "platt", hide_possible_values = true)]
    pub calibration: CalibrationKind,
    /// Fraction of the training clips set aside (stratified, before anything is trained) to
    /// calibrate the risk on, in [0, 1) (0: no calibration) [paper: 0, kinematic: 0.15].
    #[arg(long, value_parser = fraction_below_one)]
    pub calibration_frac: Option<f64>,
}

/// A count of at least 1.
pub fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("expected at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// A number that passes `ok`, or `expected` as the error.
fn number_where<T: std::str::FromStr<Err = std::num::ParseFloatError>>(
    s: &str,
    ok: impl Fn(&T) -> bool,
    expected: &str,
) -> Result<T, String> {
    let x = s.parse::<T>().map_err(|e| e.to_string())?;
    if ok(&x) {
        Ok(x)
    } else {
        Err(format!("expected {expected}"))
    }
}

/// A finite number above 0.
fn positive(s: &str) -> Result<f64, String> {
    number_where(s, |x: &f64| x.is_finite() && *x > 0.0, "a finite number above 0")
}

/// A finite number of at least 0.
fn non_negative(s: &str) -> Result<f32, String> {
    number_where(s, |x: &f32| x.is_finite() && *x >= 0.0, "a finite number of at least 0")
}

/// A fraction in [0, 1).
fn fraction_below_one(s: &str) -> Result<f64, String> {
    number_where(s, |x: &f64| (0.0..1.0).contains(x), "a fraction in [0, 1)")
}

/// A fraction strictly between 0 and 1.
pub fn open_fraction(s: &str) -> Result<f64, String> {
    number_where(s, |x: &f64| *x > 0.0 && *x < 1.0, "a fraction strictly between 0 and 1")
}

impl ModelArgs {
    /// `base` with these arguments' options in place of its own, checked.
    pub fn config(&self, base: &ModelConfig) -> anyhow::Result<ModelConfig> {
        let config = ModelConfig {
            layers: self.layers.unwrap_or(base.layers),
            hidden: self.hidden.unwrap_or(base.hidden),
            pooling: self.pooling.unwrap_or(base.pooling),
            pool_ratio: self.pool_ratio.unwrap_or(base.pool_ratio),
            readout: self.readout.unwrap_or(base.readout),
            temporal: self.temporal.unwrap_or(base.temporal),
            lstm_hidden: self.lstm_hidden.unwrap_or(base.lstm_hidden),
            dropout: self.dropout.unwrap_or(base.dropout),
            kinematic: self.kinematic.unwrap_or(base.kinematic),
            aggregation: self.aggregation.unwrap_or(base.aggregation),
            relations: scenerisk_core::Relation::COUNT,
            attributes: self.attributes.unwrap_or(base.attributes),
            conv: self.conv.unwrap_or(base.conv),
            clip_summary: self.clip_summary.unwrap_or(base.clip_summary),
            summary_dropout: self.summary_dropout.unwrap_or(base.summary_dropout),
        };
        config.validate().map_err(anyhow::Error::msg)?;
        Ok(config)
    }
}

impl TrainArgs {
    /// `base` with these arguments' options (`--seed` included) in place of its own.
    pub fn config(&self, base: &TrainConfig) -> TrainConfig {
        TrainConfig {
            lr: self.lr.unwrap_or(base.lr),
            weight_decay: self.weight_decay.unwrap_or(base.weight_decay),
            batch_size: self.batch_size.unwrap_or(base.batch_size),
            epochs: self.epochs.unwrap_or(base.epochs),
            seed: self.seed,
            patience: self.patience.map(|p| p as usize).or(base.patience),
            mirror: self.mirror.unwrap_or(base.mirror),
            shards: self.shards as usize,
            soft_labels: self.soft_labels.unwrap_or(base.soft_labels),
            balance_classes: self.balance_classes.unwrap_or(base.balance_classes),
            independent_members: self
                .independent_members
                .map_or(base.independent_members, |n| n as usize),
            calibration_frac: match self.calibration {
                CalibrationKind::None => 0.0,
                _ => self.calibration_frac.unwrap_or(base.calibration_frac),
            },
        }
    }
}
