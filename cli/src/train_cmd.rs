//! `scenerisk train --data D --out M`: train the risk model and write a model file.

use crate::output::outln;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use scenerisk_core::model::file::{ModelHeader, to_bytes};

use crate::data::{labelled, require_both_classes};
use crate::fit::fit;
use crate::opts::GraphArgs;
use crate::opts::{ModelArgs, TrainArgs};

/// Arguments of `scenerisk train`.
#[derive(clap::Args)]
pub struct Args {
    /// Labelled training clips (JSON Lines).
    #[arg(long)]
    data: PathBuf,
    /// Where to write the model file.
    #[arg(long)]
    out: PathBuf,
    /// Test clips; required by `--paper-selection`, which selects on their loss.
    #[arg(long)]
    test: Option<PathBuf>,
    /// Where to write the run summary (JSON); default: the model path with `.json` appended.
    #[arg(long)]
    summary: Option<PathBuf>,
    #[command(flatten)]
    graph: GraphArgs,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    train: TrainArgs,
}

/// Trains, writes the model file and the summary.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let configs = args.graph.configs(&args.model, &args.train)?;
    let (graph, model, train, trees) = (configs.graph, configs.model, configs.train, configs.trees);
    let (_, data) = labelled(&args.data, &graph, train.mirror)?;
    require_both_classes(&args.data, &data.labels, 1, "training")?;
    let test = match (&args.test, args.train.paper_selection) {
        (Some(path), _) => Some(labelled(path, &graph, false)?.1),
        (None, true) => bail!("--paper-selection needs --test"),
        (None, false) => None,
    };
    let started = std::time::Instant::now();
    let (trained, runs, calibrated) = fit(
        (&model, trees),
        &train,
        &args.train,
        &data,
        test.as_ref(),
        "train",
        true,
    );
    let seconds = started.elapsed().as_secs_f64();
    for s in &trained.history {
        let select = s.select_loss.map_or(String::new(), |l| format!(" select_loss {l:.5}"));
        eprintln!(
            "epoch {:>4} train_loss {:.5}{select}{}",
            s.epoch,
            s.train_loss,
            if s.selected { " *" } else { "" }
        );
    }
    if let Some(c) = &calibrated {
        let [e0, e1, e2] = c.ece_none_temperature_platt;
        let [l0, l1, l2] = c.log_loss_none_temperature_platt;
        eprintln!(
            "calibration ({:?}) on {} set-aside clips ({} risky): risk = σ({:.4} · margin + {:.4}); on them, ECE (10 bins) / log loss: none {e0:.4} / {l0:.4}, temperature {e1:.4} / {l1:.4}, platt {e2:.4} / {l2:.4}",
            c.kind, c.clips, c.risky, c.calibration.scale, c.calibration.shift
        );
    }
    // The model file carries everything but the timing, so the same command writes the same bytes.
    let metadata = serde_json::json!({
        "data": args.data,
        "clips": data.len(),
        "risky": data.labels.iter().filter(|&&y| y == 1).count(),
        "model": trained.model.config(),
        "train": train,
        "val_frac": args.train.val_frac,
        "selection": if args.train.paper_selection { "test-loss (paper)" } else { "validation-loss" },
        "best_epoch": trained.best_epoch,
        "runs": runs,
        "class_weights": trained.class_weights,
        "calibration": calibrated,
        "history": trained.history,
    });
    let mut summary = metadata.clone();
    summary["seconds"] = seconds.into();
    let epochs_run = runs.iter().map(|r| r.epochs).sum::<usize>().max(1);
    let trained_on = data.len() - calibrated.as_ref().map_or(0, |c| c.clips);
    summary["clips_per_second"] = ((trained_on * epochs_run) as f64 / seconds).into();
    let header = ModelHeader::new(trained.model.config(), graph, metadata);
    let bytes = to_bytes(&trained.model, &header)?;
    std::fs::write(&args.out, bytes).with_context(|| args.out.display().to_string())?;
    let summary_path = args.summary.clone().unwrap_or_else(|| {
        let mut p = args.out.clone().into_os_string();
        p.push(".json");
        p.into()
    });
    let text = serde_json::to_string_pretty(&summary)?;
    std::fs::write(&summary_path, text).with_context(|| summary_path.display().to_string())?;
    outln!(
        "trained on {trained_on} clips ({} set aside for the calibration) in {seconds:.1} s; selected epoch {}; wrote {} and {}",
        data.len() - trained_on,
        trained.best_epoch,
        args.out.display(),
        summary_path.display()
    );
    Ok(ExitCode::SUCCESS)
}
