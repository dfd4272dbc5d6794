//! One training run with its progress report: carve the validation split, train, select; the
//! runs averaged, the summary trees fitted, and the risk calibrated on a split none of them saw.

use indicatif::{ProgressBar, ProgressStyle};
use scenerisk_core::GraphTensors;
use scenerisk_core::baseline::boosted::kinematic_trees;
use scenerisk_core::metrics::{expected_calibration_error, reliability};
use scenerisk_core::model::calibration::{Calibration, CalibrationKind, log_loss};
use scenerisk_core::model::train::{Dataset, TrainConfig, Trained, train};
use scenerisk_core::model::{Ensemble, ModelConfig, device};
use scenerisk_core::split::{Rng, stratified_split};
use serde::Serialize;

use crate::opts::TrainArgs;

/// Trains networks of `model` on `data` with `config`, selecting on a stratified validation split
/// of it, or on `test` with `--paper-selection`; with [`TrainConfig::independent_members`] N, N
/// such runs (seeds `seed`, `seed + 1`, …, each with a validation split of its own) averaged in
/// one [`Ensemble`], whose selected epoch and history are the first run's; with `trees` above 0,
/// that many trees on the kinematic statistics fitted on all of `data` once the networks are
/// trained. With `args.calibration` (not `none`) and
/// [`TrainConfig::calibration_frac`] above 0, that stratified share of `data` is first set aside
/// from all of this (no network trains or selects on it, no tree is fitted on it), and the
/// finished model's risk margin is calibrated on it ([`Calibrated`]). Also returns every run's [`Run`] and the
/// calibration. With `show_bar`, progress shows as a bar prefixed by `label`; without, not at all
/// (for worker processes, whose bars would garble one another).
pub fn fit(
    (model, trees): (&ModelConfig, usize),
    config: &TrainConfig,
    args: &TrainArgs,
    data: &Dataset,
    test: Option<&Dataset>,
    label: &str,
    show_bar: bool,
) -> (Trained<Ensemble>, Vec<Run>, Option<Calibrated>) {
    let calibrating = args.calibration != CalibrationKind::None && config.calibration_frac > 0.0;
    let Some((rest, held_out)) = calibrating.then(|| {
        stratified_split(
            &data.labels,
            config.calibration_frac,
            &mut Rng::new(config.seed ^ 0xCA11),
        )
    }) else {
        let (trained, runs) = fit_uncalibrated((model, trees), config, args, data, test, label, show_bar);
        return (trained, runs, None);
    };
    let (trained, runs) = fit_uncalibrated((model, trees), config, args, &data.subset(&rest), test, label, show_bar);
    let calibrated = Calibrated::fit(args.calibration, &trained.model, &data.subset(&held_out));
    let trained = Trained {
        model: trained.model.with_calibration(calibrated.calibration),
        ..trained
    };
    (trained, runs, Some(calibrated))
}

/// What [`fit`] does before the calibration, on all of `data`.
fn fit_uncalibrated(
    (model, trees): (&ModelConfig, usize),
    config: &TrainConfig,
    args: &TrainArgs,
    data: &Dataset,
    test: Option<&Dataset>,
    label: &str,
    show_bar: bool,
) -> (Trained<Ensemble>, Vec<Run>) {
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
    let mut ensemble = Ensemble::new(std::iter::once(first.model).chain(trained.map(|t| t.model)).collect());
    if trees > 0 {
        let device = ensemble.device();
        ensemble = ensemble.with_trees(kinematic_trees(data, trees, &device));
    }
    let trained = Trained {
        model: ensemble,
        best_epoch: first.best_epoch,
        history: first.history,
        class_weights: first.class_weights,
    };
    (trained, runs)
}

/// The calibration of [`fit`]: the map and what it was fitted on.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Calibrated {
    /// The kind of map.
    pub kind: CalibrationKind,
    /// The map.
    pub calibration: Calibration,
    /// The clips it was fitted on (set aside before training), and the risky ones among them.
    pub clips: usize,
    /// See `clips`.
    pub risky: usize,
    /// The expected calibration error (10 bins) on those clips without a map and with the
    /// temperature and the Platt map fitted on them.
    pub ece_none_temperature_platt: [f64; 3],
    /// The mean log loss, in the same order.
    pub log_loss_none_temperature_platt: [f64; 3],
}

impl Calibrated {
    /// The `kind` map fitted on the risk margins `model` gives the clips of `held_out`.
    fn fit(kind: CalibrationKind, model: &Ensemble, held_out: &Dataset) -> Self {
        let clips: Vec<&[GraphTensors]> = held_out.clips.iter().map(Vec::as_slice).collect();
        let margins: Vec<f64> = model
            .margins(&clips, 64, &device::inference_device())
            .into_iter()
            .map(f64::from)
            .collect();
        let labels = &held_out.labels;
        let (mut ece, mut loss) = ([0.0; 3], [0.0; 3]);
        let kinds = [
            CalibrationKind::None,
            CalibrationKind::Temperature,
            CalibrationKind::Platt,
        ];
        for (i, k) in kinds.into_iter().enumerate() {
            let c = Calibration::fit(k, &margins, labels);
            let risks: Vec<f32> = margins.iter().map(|&m| c.risk(m) as f32).collect();
            ece[i] = expected_calibration_error(&reliability(labels, &risks, 10));
            loss[i] = log_loss(&c, &margins, labels);
        }
        Self {
            kind,
            calibration: Calibration::fit(kind, &margins, labels),
            clips: labels.len(),
            risky: labels.iter().filter(|&&y| y == 1).count(),
            ece_none_temperature_platt: ece,
            log_loss_none_temperature_platt: loss,
        }
    }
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

/// The (training, validation) indices of a run with `seed` on clips with `labels`: the
/// stratified `val_frac` share held out for model selection (the pixel baseline's runs carve
/// theirs the same way).
pub fn validation_split(labels: &[u8], val_frac: f64, seed: u64) -> (Vec<usize>, Vec<usize>) {
    stratified_split(labels, val_frac, &mut Rng::new(seed ^ 0xA11))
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
        let (rest, val) = validation_split(&data.labels, args.val_frac, config.seed);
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
