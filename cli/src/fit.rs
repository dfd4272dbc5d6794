//! One training run with its progress report: carve the validation split, train, select.

use indicatif::{ProgressBar, ProgressStyle};
use scenerisk_core::model::train::{Dataset, TrainConfig, Trained, train};
use scenerisk_core::model::trees::SummaryTrees;
use scenerisk_core::model::{ModelConfig, RiskModel};
use scenerisk_core::split::{Rng, stratified_split};
use serde::Serialize;

use crate::opts::TrainArgs;

/// Trains on `data` with `config`, selecting on a stratified validation split of it, or on `test`
/// with `--paper-selection`; with [`TrainConfig::independent_members`] N, N such runs (seeds
/// `seed`, `seed + 1`, …, each with a validation split of its own) averaged in one model, whose
/// selected epoch and history are the first run's; with [`ModelConfig::summary_trees`], the trees
/// fitted on all of `data` once the network is trained. Also returns every run's [`Run`]. With
/// `show_bar`, progress shows as a bar prefixed by `label`; without, not at all (for worker
/// processes, whose bars would garble one another).
pub fn fit(
    model: &ModelConfig,
    config: &TrainConfig,
    args: &TrainArgs,
    data: &Dataset,
    test: Option<&Dataset>,
    label: &str,
    show_bar: bool,
) -> (Trained, Vec<Run>) {
    let trained: Vec<Trained> = (0..config.independent_members.max(1))
        .map(|k| {
            let config = TrainConfig {
                seed: config.seed.wrapping_add(k as u64),
                ..config.clone()
            };
            let label = if k == 0 {
                label.to_owned()
            } else {
                format!("{label} member {}", k + 1)
            };
            fit_one(model, &config, args, data, test, &label, show_bar)
        })
        .collect();
    let runs = trained.iter().map(Run::of).collect();
    let mut trained = trained.into_iter();
    let first = trained.next().expect("at least one run");
    let mut ensemble = RiskModel::ensemble(first.model, trained.map(|t| t.model).collect());
    if model.summary_trees > 0 {
        let device = ensemble.out.weight.val().device();
        ensemble = ensemble.with_summary_trees(SummaryTrees::fit(data, model.summary_trees, &device));
    }
    let trained = Trained {
        model: ensemble,
        ..first
    };
    (trained, runs)
}

/// What one training run of [`fit`] did.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Run {
    /// The epoch it selected.
    pub best_epoch: usize,
    /// The epochs it ran.
    pub epochs: usize,
}

impl Run {
    /// The run that gave `trained`.
    fn of(trained: &Trained) -> Self {
        Self {
            best_epoch: trained.best_epoch,
            epochs: trained.history.len(),
        }
    }
}

/// One training run of [`fit`].
fn fit_one(
    model: &ModelConfig,
    config: &TrainConfig,
    args: &TrainArgs,
    data: &Dataset,
    test: Option<&Dataset>,
    label: &str,
    show_bar: bool,
) -> Trained {
    let (train_set, select) = if args.paper_selection {
        (data.clone(), test.cloned())
    } else if args.val_frac > 0.0 {
        let (rest, val) = stratified_split(&data.labels, args.val_frac, &mut Rng::new(config.seed ^ 0xA11));
        (data.subset(&rest), Some(data.subset(&val)))
    } else {
        (data.clone(), None)
    };
    let bar = if show_bar {
        ProgressBar::new(config.epochs as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} epochs {msg} ({elapsed})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_prefix(label.to_owned());
    let trained = train(model, config, &train_set, select.as_ref(), &mut |s| {
        let select = s.select_loss.map_or(String::new(), |l| format!(" select {l:.4}"));
        bar.set_message(format!(
            "train {:.4}{select}{}",
            s.train_loss,
            if s.selected { " *" } else { "" }
        ));
        bar.inc(1);
    });
    bar.finish_and_clear();
    trained
}
