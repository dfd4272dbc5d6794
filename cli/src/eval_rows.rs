//! `eval`'s rows: the results of one row over every split, and the baseline rows that need no
//! training run (the threshold rules, the logistic regressions, the gradient-boosted trees), each
//! fitted on a split's training clips and scored on its test clips.

use crate::output::outln;
use scenerisk_core::baseline::boosted::{BoostedTrees, DEPTH, ROUNDS};
use scenerisk_core::baseline::logistic::Logistic;
use scenerisk_core::baseline::pixel::PixelConfig;
use scenerisk_core::baseline::{GapThreshold, LOGISTIC_L2};
use scenerisk_core::metrics::{Metrics, ReliabilityBin, mean_sd};
use scenerisk_core::model::ModelConfig;
use scenerisk_core::model::faithfulness::Faithfulness;
use serde::Serialize;

use crate::eval_cmd::Labelled;

/// The results of one configuration (or of the baseline) over every split.
#[derive(Serialize)]
pub(crate) struct RowResult {
    pub name: String,
    /// `None` for the baseline.
    pub model: Option<ModelConfig>,
    pub splits: Vec<Metrics>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub best_epochs: Vec<usize>,
    /// A baseline's fitted threshold (m) per split.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub gap_thresholds_m: Vec<f64>,
    /// The learned baseline's L2 penalty.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub l2: Option<f64>,
    /// With `--faithfulness`: the removal test over every split's risky test clips.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub faithfulness: Option<Faithfulness>,
    /// A model row's expected calibration error ([`BINS`] bins) per split.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub ece: Vec<f64>,
    /// A model row's reliability diagram over every split's test clips pooled.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub reliability: Vec<ReliabilityBin>,
    /// The pixel baseline's settings (`crate::pixel_row`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pixel: Option<PixelConfig>,
}

/// Names of the baseline rows, in [`Labelled::baselines`] order.
pub(crate) const BASELINES: [&str; 2] = [
    "baseline: min corridor gap (no learning)",
    "baseline: closest distance relation in the ego's lanes, from the graphs (no learning)",
];

/// Names of the learned baselines' rows, printed after the [`BASELINES`]: on the graph summaries
/// and on the kinematic summaries of the frames, in [`Labelled::summaries`] order.
pub(crate) const LEARNED_BASELINES: [&str; 2] = [
    "baseline: logistic regression on per-clip summaries of the graphs (learned)",
    "baseline: logistic regression on per-clip kinematic summaries of the frames (learned)",
];

/// Name of the gradient-boosted trees' row, printed after the [`LEARNED_BASELINES`] (on the
/// kinematic summaries, as the second of them).
pub(crate) const BOOSTED_BASELINE: &str =
    "baseline: gradient-boosted trees on per-clip kinematic summaries of the frames (learned)";

/// An empty row named `name`, for `model`'s results (`None` for a baseline).
pub(crate) fn empty_row(name: &str, model: Option<ModelConfig>) -> RowResult {
    RowResult {
        name: name.into(),
        model,
        splits: vec![],
        best_epochs: vec![],
        gap_thresholds_m: vec![],
        l2: None,
        faithfulness: None,
        ece: vec![],
        reliability: vec![],
        pixel: None,
    }
}

/// Baseline `b` on every split: a threshold fitted on the training clips, scored on the test clips.
pub(crate) fn baseline_row(
    b: usize,
    splits: &[(Vec<usize>, Vec<usize>)],
    train_set: &Labelled,
    test_set: &Labelled,
) -> RowResult {
    let name = BASELINES[b];
    let mut row = empty_row(name, None);
    for (split, (train, test)) in splits.iter().enumerate() {
        let ((train_values, train_labels), (test_values, test_labels)) = (
            train_set.pick(|s| &s.baselines[b], train),
            test_set.pick(|s| &s.baselines[b], test),
        );
        let threshold = GapThreshold::fit(&train_values, &train_labels);
        let risk: Vec<f32> = test_values.iter().map(|&v| threshold.risk(v)).collect();
        let m = Metrics::of(&test_labels, &risk);
        print_split(name, split, &m, &format!("threshold {:.2} m", threshold.metres));
        row.splits.push(m);
        row.gap_thresholds_m.push(threshold.metres);
    }
    row
}

/// Learned baseline `b` on every split: fitted on the training clips' summaries, scored on the
/// test clips'.
pub(crate) fn learned_baseline_row(
    b: usize,
    splits: &[(Vec<usize>, Vec<usize>)],
    train_set: &Labelled,
    test_set: &Labelled,
) -> RowResult {
    let name = LEARNED_BASELINES[b];
    let mut row = RowResult {
        l2: Some(LOGISTIC_L2),
        ..empty_row(name, None)
    };
    for (split, (train, test)) in splits.iter().enumerate() {
        let ((train_rows, train_labels), (test_rows, test_labels)) = (
            train_set.pick(|s| &s.summaries[b], train),
            test_set.pick(|s| &s.summaries[b], test),
        );
        let model = Logistic::fit(&train_rows, &train_labels, LOGISTIC_L2);
        let risk: Vec<f32> = test_rows.iter().map(|r| model.risk(r)).collect();
        let m = Metrics::of(&test_labels, &risk);
        print_split(name, split, &m, &format!("l2 {LOGISTIC_L2}"));
        row.splits.push(m);
    }
    row
}

/// The gradient-boosted trees on every split: fitted on the training clips' kinematic summaries,
/// scored on the test clips'.
pub(crate) fn boosted_baseline_row(
    splits: &[(Vec<usize>, Vec<usize>)],
    train_set: &Labelled,
    test_set: &Labelled,
) -> RowResult {
    let mut row = empty_row(BOOSTED_BASELINE, None);
    for (split, (train, test)) in splits.iter().enumerate() {
        let ((train_rows, train_labels), (test_rows, test_labels)) = (
            train_set.pick(|s| &s.summaries[1], train),
            test_set.pick(|s| &s.summaries[1], test),
        );
        let risk = BoostedTrees::fit(&train_rows, &train_labels).risks(&test_rows);
        let m = Metrics::of(&test_labels, &risk);
        print_split(BOOSTED_BASELINE, split, &m, &format!("{ROUNDS} trees of depth {DEPTH}"));
        row.splits.push(m);
    }
    row
}

/// `mean±sd` of one metric over the splits.
pub(crate) fn cell(splits: &[Metrics], metric: impl Fn(&Metrics) -> f64) -> String {
    let (mean, sd) = mean_sd(&splits.iter().map(metric).collect::<Vec<_>>());
    format!("{mean:.3}±{sd:.3}")
}

/// Prints one split's scores.
pub(crate) fn print_split(name: &str, split: usize, m: &Metrics, note: &str) {
    outln!(
        "{name} | split {:>2}: acc {:.3} auc {:.3} f1 {:.3} mcc {:.3} bacc {:.3} tp {} fp {} tn {} fn {} ({note})",
        split + 1,
        m.accuracy,
        m.auc,
        m.f1,
        m.mcc,
        m.balanced_accuracy,
        m.confusion.tp,
        m.confusion.fp,
        m.confusion.tn,
        m.confusion.fn_
    );
}
