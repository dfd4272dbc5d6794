//! Loading clips as frame-graph sequences for the model subcommands.

use std::path::{Path, PathBuf};

use scenerisk_core::model::ModelConfig;
use scenerisk_core::model::train::{Dataset, TrainConfig};
use scenerisk_core::{Clip, GraphConfig, SceneGraph};

use crate::clips::{CliError, open};
use crate::opts::{ModelArgs, TrainArgs};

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
    pub fn config(&self) -> Result<GraphConfig, CliError> {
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
    pub fn configs(&self, model: &ModelArgs, train: &TrainArgs) -> Result<Configs, CliError> {
        let graph = self.config()?;
        let (model_base, train_base) = Self::defaults(&graph);
        let model = model.config(&model_base)?;
        if model.attributes && graph.attributes.is_none() {
            return Err(
                "--attributes needs graphs with attributes (`--preset kinematic`, or `[attributes]` in --graph-config)"
                    .into(),
            );
        }
        let train_config = train.config(&train_base);
        Ok(Configs {
            graph,
            model,
            train: train_config,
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
}

/// The graph configuration of the TOML file `path`, or else of the preset named `preset`.
pub fn graph_config(preset: &str, path: Option<&Path>) -> Result<GraphConfig, CliError> {
    match path {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
            GraphConfig::from_toml_str(&text).map_err(|e| format!("{}: {e}", path.display()))
        }
        None => GraphConfig::preset(preset).map_err(|e| e.to_string()),
    }
}

/// Every valid clip of `path`; bad lines are reported as warnings and skipped.
pub fn read_clips(path: &Path) -> Result<Vec<Clip>, CliError> {
    let mut clips = Vec::new();
    for item in open(path)? {
        match item {
            Ok(clip) => clips.push(clip),
            Err(err @ scenerisk_core::ReadError::Io { .. }) => return Err(err.to_string()),
            Err(err) => eprintln!("warning: skipping a bad line:\n{err}"),
        }
    }
    Ok(clips)
}

/// Checks that `labels`, those of the clips of `path`, hold at least `min` risky and `min` safe
/// clips, as `purpose` needs (a model trained on one class learns nothing, and a test set of one
/// class has no ROC AUC).
pub fn require_both_classes(path: &Path, labels: &[u8], min: usize, purpose: &str) -> Result<(), CliError> {
    let risky = labels.iter().filter(|&&label| label == 1).count();
    let safe = labels.len() - risky;
    if risky >= min && safe >= min {
        return Ok(());
    }
    Err(format!(
        "{}: {purpose} needs at least {min} risky and {min} safe labelled clips; it has {risky} risky and {safe} safe",
        path.display()
    ))
}

/// The labelled clips of `path`, and the same clips as a dataset (with their mirror images when
/// `mirror`); unlabelled clips are skipped.
pub fn labelled(path: &Path, config: &GraphConfig, mirror: bool) -> Result<(Vec<Clip>, Dataset), CliError> {
    let (mut kept, mut data, mut unlabelled) = (Vec::new(), Dataset::default(), 0);
    for clip in read_clips(path)? {
        let Some(label) = clip.label else {
            unlabelled += 1;
            continue;
        };
        let tensors = |clip: &Clip| -> Result<Vec<_>, CliError> {
            let graphs = SceneGraph::of_clip(clip, config).map_err(|e| e.to_string())?;
            Ok(graphs.iter().map(SceneGraph::tensors).collect())
        };
        data.clips.push(tensors(&clip)?);
        if mirror {
            data.mirrored.push(tensors(&clip.mirrored())?);
        }
        data.labels.push(label);
        kept.push(clip);
    }
    if unlabelled > 0 {
        eprintln!("warning: {}: skipped {unlabelled} unlabelled clips", path.display());
    }
    if data.is_empty() {
        return Err(format!("{}: no labelled clips", path.display()));
    }
    Ok((kept, data))
}
