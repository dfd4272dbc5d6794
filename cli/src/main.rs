//! `scenerisk`: the SceneRisk command line.

mod clips;
mod data;
mod eval_cmd;
mod explain_cmd;
mod fit;
mod graph_cmd;
mod opts;
mod predict_cmd;
mod train_cmd;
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
    /// Train the risk model on labelled clips and write a model file.
    Train(train_cmd::Args),
    /// Evaluate on repeated stratified splits, the paper's ablation, or a transfer pair.
    Eval(eval_cmd::Args),
    /// Predict the risk of clips, with the attention weights, as JSON Lines.
    Predict(predict_cmd::Args),
    /// Draw the attention of one clip as an SVG figure.
    Explain(explain_cmd::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Validate(args) => validate_cmd::run(&args),
        Command::Graph(args) => graph_cmd::run(&args),
        Command::Train(args) => train_cmd::run(&args),
        Command::Eval(args) => eval_cmd::run(&args),
        Command::Predict(args) => predict_cmd::run(&args),
        Command::Explain(args) => explain_cmd::run(&args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("error: {err}");
            ExitCode::FAILURE
        }
    }
}
