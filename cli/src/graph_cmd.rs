//! `scenerisk graph FILE --clip ID`: print a clip's scene graphs.

use crate::output::{out, outln};
use std::path::PathBuf;
use std::process::ExitCode;

use scenerisk_core::SceneGraph;

use crate::opts::ClipChoice;
use crate::opts::graph_config;

/// Output format of `scenerisk graph`.
#[derive(Clone, Copy, clap::ValueEnum)]
enum Format {
    /// One JSON object per frame and line: nodes and edges.
    Json,
    /// One Graphviz digraph per frame.
    Dot,
}

/// Arguments of `scenerisk graph`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    chosen: ClipChoice,
    /// Only this frame (0-based); all frames when absent.
    #[arg(long)]
    frame: Option<usize>,
    /// Output format.
    #[arg(long, value_enum, default_value = "json")]
    format: Format,
    /// Distance-threshold preset: `paper` (metres) or `paper-ft` (feet).
    #[arg(long, default_value = "paper", conflicts_with = "config")]
    preset: String,
    /// A TOML graph configuration (thresholds, pairs, lanes, is_in_both_ways, same_lane_relation)
    /// instead of a preset.
    #[arg(long)]
    config: Option<PathBuf>,
}

/// Prints the requested graphs to stdout.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let config = graph_config(&args.preset, args.config.as_deref())?;
    let clip = args.chosen.load()?;
    let frames = match args.frame {
        Some(f) => f..f + 1,
        None => 0..clip.frames.len(),
    };
    for frame in frames {
        let graph = SceneGraph::of_frame(&clip, frame, &config)?;
        match args.format {
            Format::Json => {
                let json = serde_json::to_string(&graph.view(&clip.clip_id, frame))?;
                outln!("{json}");
            }
            Format::Dot => out!("{}", graph.to_dot(&format!("{} frame {frame}", clip.clip_id))),
        }
    }
    Ok(ExitCode::SUCCESS)
}
