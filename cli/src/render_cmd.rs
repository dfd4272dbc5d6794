//! `scenerisk render FILE --clip ID --out clip.svg`: draw a clip as a bird's-eye-view strip.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use scenerisk_core::render::render_svg;

use crate::opts::ClipChoice;

/// Arguments of `scenerisk render`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    chosen: ClipChoice,
    /// Output SVG file.
    #[arg(long)]
    out: PathBuf,
    /// One panel every this many frames.
    #[arg(long, default_value_t = 6)]
    every: usize,
    /// Half the road length shown around the ego, m.
    #[arg(long, default_value_t = 60.0)]
    span: f64,
}

/// Writes the SVG.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let clip = args.chosen.load()?;
    let svg = render_svg(&clip, args.every, args.span);
    std::fs::write(&args.out, svg).with_context(|| format!("{}: cannot write", args.out.display()))?;
    Ok(ExitCode::SUCCESS)
}
