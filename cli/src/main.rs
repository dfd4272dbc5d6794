//! `scenerisk`: the SceneRisk command line.

/// mimalloc keeps the model's large, short-lived tensor buffers in its own pages; with glibc's
/// allocator every one of them was a fresh `mmap` and a round of page faults (about 1.6× slower).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// mimalloc's `mi_option_purge_delay`: its index in `mimalloc.h` of the mimalloc 3 that
/// `libmimalloc-sys` 0.1.49 builds and links.
const PURGE_DELAY: std::ffi::c_int = 15;

unsafe extern "C" {
    /// mimalloc's `mi_option_set` (in the library the `mimalloc` crate links).
    fn mi_option_set(option: std::ffi::c_int, value: std::ffi::c_long);
    /// mimalloc's `mi_option_get`.
    #[cfg(test)]
    fn mi_option_get(option: std::ffi::c_int) -> std::ffi::c_long;
}

/// Keeps the memory that training frees committed instead of handing it back to the OS after
/// mimalloc's purge delay: every training step frees and allocates the same large tensor buffers
/// again, and faulting their pages back in cost 5–15 % of a step (docs/speed.md).
fn keep_freed_memory() {
    // SAFETY: mimalloc's options are atomics that may be set at any time, to any value.
    unsafe { mi_option_set(PURGE_DELAY, -1) }
}

mod admin_cmd;
mod calibrate_cmd;
mod campaign_cmd;
mod crowd_sim;
mod data;
mod demo;
mod eval_cmd;
mod eval_rows;
mod explain_cmd;
mod fit;
mod graph_cmd;
mod image_clip_cmd;
mod import_cmd;
mod input;
mod opts;
mod output;
mod pixel_row;
mod predict_cmd;
mod reliability;
mod render_cmd;
mod serve_cmd;
mod simulate_cmd;
mod stats_cmd;
mod train_cmd;
mod validate_cmd;
mod workers;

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
    /// Run the annotation server (SQLite in the data dir, or PostgreSQL).
    Serve(serve_cmd::Args),
    /// Create campaigns, import clips and make invite links on a running server.
    Campaign(campaign_cmd::Args),
    /// Simulated crowds rate on a real server under each assignment policy: ratings spent
    /// against label accuracy (and the test AUC of models trained on the labels).
    CrowdSim(crowd_sim::Args),
    /// Operate a server's database: rotate the admin token.
    Admin(admin_cmd::Args),
    /// Generate lane-change clips with the built-in traffic simulator.
    Simulate(simulate_cmd::Args),
    /// Draw a clip as a bird's-eye-view SVG strip.
    Render(render_cmd::Args),
    /// Summarise a clip file: counts, label balance, metric distributions.
    Stats(stats_cmd::Args),
    /// Write a camera file from four image/ground point pairs or a pinhole model.
    Calibrate(calibrate_cmd::Args),
    /// Turn dash-cam frames and detections into an ego-centred clip.
    ImageClip(image_clip_cmd::Args),
    /// Import CARLA raw clip folders or highD tracks as clips.
    Import(import_cmd::Args),
    /// Train the risk model on labelled clips and write a model file.
    Train(train_cmd::Args),
    /// Evaluate on repeated stratified splits, the paper's ablation, or a transfer pair, beside three
    /// baselines (two hand-made, one learned on summaries of the graphs).
    Eval(eval_cmd::Args),
    /// Predict the risk of clips, with the attention weights, as JSON Lines.
    Predict(predict_cmd::Args),
    /// Draw the attention of one clip as an SVG figure.
    Explain(explain_cmd::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if matches!(cli.command, Command::Train(_) | Command::Eval(_)) {
        keep_freed_memory();
    }
    let result = match cli.command {
        Command::Validate(args) => validate_cmd::run(&args),
        Command::Graph(args) => graph_cmd::run(&args),
        Command::Serve(args) => serve_cmd::run(&args),
        Command::Campaign(args) => campaign_cmd::run(&args),
        Command::CrowdSim(args) => crowd_sim::run(&args),
        Command::Admin(args) => admin_cmd::run(&args),
        Command::Simulate(args) => simulate_cmd::run(&args),
        Command::Render(args) => render_cmd::run(&args),
        Command::Stats(args) => stats_cmd::run(&args),
        Command::Calibrate(args) => calibrate_cmd::run(&args),
        Command::ImageClip(args) => image_clip_cmd::run(&args),
        Command::Import(args) => import_cmd::run(&args),
        Command::Train(args) => train_cmd::run(&args),
        Command::Eval(args) => eval_cmd::run(&args),
        Command::Predict(args) => predict_cmd::run(&args),
        Command::Explain(args) => explain_cmd::run(&args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The index set is mimalloc's purge delay: it reads mimalloc 3's default (1000 ms) until
    /// set, then the value set.
    #[test]
    fn keep_freed_memory_sets_the_purge_delay() {
        // SAFETY: reading an option is always allowed.
        let read = || unsafe { mi_option_get(PURGE_DELAY) };
        if std::env::var_os("MIMALLOC_PURGE_DELAY").is_none() {
            assert_eq!(read(), 1000);
        }
        keep_freed_memory();
        assert_eq!(read(), -1);
    }
}
