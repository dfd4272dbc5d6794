//! `scenerisk predict --model M FILE`: risk and attention of every clip, as JSON Lines.

use crate::output::outln;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use scenerisk_core::model::device;
use scenerisk_core::model::predict::Predictor;

use crate::input::read_clips;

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
pub fn load_model(path: &Path) -> anyhow::Result<Predictor> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    Predictor::from_bytes(&bytes, device::inference_device()).with_context(|| path.display().to_string())
}

/// Prints one JSON line per clip.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let predictor = load_model(&args.model)?;
    let clips = read_clips(&args.file)?;
    for chunk in clips.chunks(args.batch_size) {
        for prediction in predictor.predict_batch(chunk)? {
            outln!("{}", prediction.to_json_line());
        }
    }
    Ok(ExitCode::SUCCESS)
}
