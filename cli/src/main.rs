//! `scenerisk`: the SceneRisk command line.

mod calibrate_cmd;
mod clips;
mod graph_cmd;
mod image_clip_cmd;
mod import_cmd;
mod output;
mod validate_cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Scene-graph risk assessment of lane changes.
#[derive(Parser)]
#[command(name = "scenerisk", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Check clip files (JSON Lines) and report every bad clip.
    Validate(validate_cmd::Args),
    /// Print the scene graphs of one clip as JSON Lines or Graphviz DOT.
    Graph(graph_cmd::Args),
    /// Write a camera file from four image/ground point pairs or a pinhole model.
    Calibrate(calibrate_cmd::Args),
    /// Turn dash-cam frames and detections into an ego-centred clip.
    ImageClip(image_clip_cmd::Args),
    /// Import CARLA raw clip folders or highD tracks as clips.
    Import(import_cmd::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Validate(args) => validate_cmd::run(&args),
        Command::Graph(args) => graph_cmd::run(&args),
        Command::Calibrate(args) => calibrate_cmd::run(&args),
        Command::ImageClip(args) => image_clip_cmd::run(&args),
        Command::Import(args) => import_cmd::run(&args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err}");
            ExitCode::FAILURE
        }
    }
}
