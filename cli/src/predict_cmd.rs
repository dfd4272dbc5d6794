//! `scenerisk predict --model M FILE`: risk and attention of every clip, as JSON Lines.

use crate::output::outln;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use scenerisk_core::model::explain::Explanation;
use scenerisk_core::model::file::{ModelHeader, from_bytes};
use scenerisk_core::model::{RiskModel, device};
use scenerisk_core::{Clip, GraphTensors, SceneGraph};

use crate::clips::CliError;
use crate::data::read_clips;

/// Arguments of `scenerisk predict`.
#[derive(clap::Args)]
pub struct Args {
    /// Model file written by `scenerisk train`.
    #[arg(long)]
    model: PathBuf,
    /// Clip file in JSON Lines format.
    file: PathBuf,
    /// Clips per forward pass.
    #[arg(long, default_value_t = 16, value_parser = crate::opts::at_least_one)]
    batch_size: usize,
}

/// Reads a model file onto the inference device.
pub fn load_model(path: &Path) -> Result<(RiskModel, ModelHeader), CliError> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    from_bytes(&bytes, &device::inference_device()).map_err(|e| format!("{}: {e}", path.display()))
}

/// A clip's explanation with node ids, as written by `predict`.
pub fn explain_json(clip: &Clip, graphs: &[SceneGraph], e: &Explanation) -> serde_json::Value {
    let frames: Vec<serde_json::Value> = e
        .by_node_id(graphs)
        .into_iter()
        .enumerate()
        .map(|(t, f)| serde_json::json!({ "frame": t, "beta": f.beta, "alpha": f.alpha, "kept": f.kept }))
        .collect();
    serde_json::json!({ "clip_id": clip.clip_id, "risk": e.risk, "label": clip.label, "frames": frames })
}

/// The scene graphs and explanations of `clips`, in batches.
pub fn explain_clips(
    model: &RiskModel,
    header: &ModelHeader,
    clips: &[Clip],
    batch_size: usize,
) -> Result<Vec<(Vec<SceneGraph>, Explanation)>, CliError> {
    let mut out = Vec::with_capacity(clips.len());
    for chunk in clips.chunks(batch_size.max(1)) {
        let graphs: Vec<Vec<SceneGraph>> = chunk
            .iter()
            .map(|c| SceneGraph::of_clip(c, &header.graph).map_err(|e| e.to_string()))
            .collect::<Result<_, _>>()?;
        let tensors: Vec<Vec<GraphTensors>> = graphs
            .iter()
            .map(|g| g.iter().map(SceneGraph::tensors).collect())
            .collect();
        let refs: Vec<&[GraphTensors]> = tensors.iter().map(Vec::as_slice).collect();
        let explained = model.explain(&refs, &device::inference_device());
        out.extend(graphs.into_iter().zip(explained));
    }
    Ok(out)
}

/// Prints one JSON line per clip.
pub fn run(args: &Args) -> Result<ExitCode, CliError> {
    let (model, header) = load_model(&args.model)?;
    let clips = read_clips(&args.file)?;
    for (clip, (graphs, e)) in clips
        .iter()
        .zip(explain_clips(&model, &header, &clips, args.batch_size)?)
    {
        outln!("{}", explain_json(clip, &graphs, &e));
    }
    Ok(ExitCode::SUCCESS)
}
