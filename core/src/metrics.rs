//! Binary classification metrics, pure Rust: accuracy, ROC AUC, F1, MCC, balanced accuracy and
//! the confusion matrix, and the calibration of risks (reliability bins, expected calibration
//! error). Label 1 (risky) is the positive class.

use serde::Serialize;

/// Counts of a binary confusion matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Confusion {
    /// True positives.
    pub tp: usize,
    /// False positives.
    pub fp: usize,
    /// True negatives.
    pub tn: usize,
    /// False negatives.
    pub fn_: usize,
}

/// Every metric of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    /// Fraction correct.
    pub accuracy: f64,
    /// Area under the ROC curve (ties count one half); NaN with a single class.
    pub auc: f64,
    /// F1 of the positive class (0 when undefined).
    pub f1: f64,
    /// Matthews correlation coefficient (0 when undefined).
    pub mcc: f64,
    /// Mean of sensitivity and specificity.
    pub balanced_accuracy: f64,
    /// The confusion matrix at threshold 0.5.
    pub confusion: Confusion,
}

impl Confusion {
    /// The confusion matrix of `scores >= threshold` against `labels`.
    pub fn of(labels: &[u8], scores: &[f32], threshold: f32) -> Self {
        Self::of_predictions(labels, scores.iter().map(|&s| s >= threshold))
    }

    /// The confusion matrix of `predicted` (true = positive) against `labels`.
    pub fn of_predictions(labels: &[u8], predicted: impl IntoIterator<Item = bool>) -> Self {
        let mut c = Self::default();
        for (&y, p) in labels.iter().zip(predicted) {
            match (y == 1, p) {
                (true, true) => c.tp += 1,
                (false, true) => c.fp += 1,
                (false, false) => c.tn += 1,
                (true, false) => c.fn_ += 1,
            }
        }
        c
    }

    /// Mean of sensitivity and specificity (each 0 when its class is absent).
    pub fn balanced_accuracy(&self) -> f64 {
        let (tp, fp, tn, fn_) = (self.tp as f64, self.fp as f64, self.tn as f64, self.fn_ as f64);
        (ratio(tp, tp + fn_) + ratio(tn, tn + fp)) / 2.0
    }
}

/// A ratio that is 0 when the denominator is 0.
fn ratio(num: f64, den: f64) -> f64 {
    if den == 0.0 { 0.0 } else { num / den }
}

/// ROC AUC by the rank-sum (Mann-Whitney) statistic, with average ranks for ties.
pub fn roc_auc(labels: &[u8], scores: &[f32]) -> f64 {
    let mut order: Vec<usize> = (0..labels.len()).collect();
    order.sort_by(|&a, &b| scores[a].total_cmp(&scores[b]));
    let mut rank_sum = 0.0;
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && scores[order[j + 1]] == scores[order[i]] {
            j += 1;
        }
        let rank = (i + j) as f64 / 2.0 + 1.0;
        rank_sum += rank * order[i..=j].iter().filter(|&&k| labels[k] == 1).count() as f64;
        i = j + 1;
    }
    let pos = labels.iter().filter(|&&y| y == 1).count() as f64;
    let neg = labels.len() as f64 - pos;
    if pos == 0.0 || neg == 0.0 {
        return f64::NAN;
    }
    (rank_sum - pos * (pos + 1.0) / 2.0) / (pos * neg)
}

/// ROC curve points (false-positive rate, true-positive rate) from (0, 0) to (1, 1): one point per
/// distinct score, thresholds descending (`score >= t` is positive); empty with a single class.
pub fn roc_curve(labels: &[u8], scores: &[f32]) -> Vec<(f64, f64)> {
    let pos = labels.iter().filter(|&&y| y == 1).count() as f64;
    let neg = labels.len() as f64 - pos;
    if pos == 0.0 || neg == 0.0 {
        return Vec::new();
    }
    let mut order: Vec<usize> = (0..labels.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
    let mut points = vec![(0.0, 0.0)];
    let (mut tp, mut fp) = (0.0, 0.0);
    for (i, &k) in order.iter().enumerate() {
        if labels[k] == 1 {
            tp += 1.0;
        } else {
            fp += 1.0;
        }
        if order.get(i + 1).is_none_or(|&next| scores[next] != scores[k]) {
            points.push((fp / neg, tp / pos));
        }
    }
    points
}

impl Metrics {
    /// The metrics of risk `scores` against `labels`, thresholded at 0.5.
    pub fn of(labels: &[u8], scores: &[f32]) -> Self {
        assert_eq!(labels.len(), scores.len(), "one score per label");
        let c = Confusion::of(labels, scores, 0.5);
        let (tp, fp, tn, fn_) = (c.tp as f64, c.fp as f64, c.tn as f64, c.fn_ as f64);
        let mcc_den = ((tp + fp) * (tp + fn_) * (tn + fp) * (tn + fn_)).sqrt();
        Self {
            accuracy: ratio(tp + tn, tp + tn + fp + fn_),
            auc: roc_auc(labels, scores),
            f1: ratio(2.0 * tp, 2.0 * tp + fp + fn_),
            mcc: ratio(tp * tn - fp * fn_, mcc_den),
            balanced_accuracy: c.balanced_accuracy(),
            confusion: c,
        }
    }
}

/// One bin of a reliability diagram: the clips whose risk falls in `[lower, upper)` (the last
/// bin includes 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReliabilityBin {
    /// Lowest risk of the bin.
    pub lower: f64,
    /// Risk above the bin.
    pub upper: f64,
    /// Clips in the bin.
    pub clips: usize,
    /// Their mean risk (NaN without clips).
    pub mean_predicted: f64,
    /// The fraction of them that is risky (NaN without clips).
    pub observed: f64,
}

/// The reliability diagram of risk `scores` against `labels` in `bins` equal-width bins of [0, 1].
pub fn reliability(labels: &[u8], scores: &[f32], bins: usize) -> Vec<ReliabilityBin> {
    assert_eq!(labels.len(), scores.len(), "one score per label");
    let bins = bins.max(1);
    let mut sums = vec![(0usize, 0.0f64, 0usize); bins];
    for (&y, &p) in labels.iter().zip(scores) {
        let bin = ((f64::from(p) * bins as f64) as usize).min(bins - 1);
        sums[bin].0 += 1;
        sums[bin].1 += f64::from(p);
        sums[bin].2 += usize::from(y == 1);
    }
    sums.into_iter()
        .enumerate()
        .map(|(b, (clips, predicted, risky))| ReliabilityBin {
            lower: b as f64 / bins as f64,
            upper: (b + 1) as f64 / bins as f64,
            clips,
            mean_predicted: predicted / clips as f64,
            observed: risky as f64 / clips as f64,
        })
        .collect()
}

/// The expected calibration error of a reliability diagram: the clip-weighted mean gap between
/// a bin's mean risk and its observed risky fraction.
pub fn expected_calibration_error(bins: &[ReliabilityBin]) -> f64 {
    let total: usize = bins.iter().map(|b| b.clips).sum();
    bins.iter()
        .filter(|b| b.clips > 0)
        .map(|b| b.clips as f64 * (b.mean_predicted - b.observed).abs())
        .sum::<f64>()
        / total.max(1) as f64
}

/// Mean and sample standard deviation of `values` (sd 0 for fewer than two).
pub fn mean_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_example() {
        // scores >= 0.5: predictions 1 1 0 1 0 0 against labels 1 0 1 1 0 0.
        let labels = [1, 0, 1, 1, 0, 0];
        let scores = [0.9, 0.6, 0.4, 0.7, 0.2, 0.1];
        let m = Metrics::of(&labels, &scores);
        assert_eq!(
            m.confusion,
            Confusion {
                tp: 2,
                fp: 1,
                tn: 2,
                fn_: 1
            }
        );
        assert!((m.accuracy - 4.0 / 6.0).abs() < 1e-12);
        assert!((m.f1 - 4.0 / 6.0).abs() < 1e-12);
        // MCC = (2*2 - 1*1) / sqrt(3*3*3*3) = 3/9.
        assert!((m.mcc - 1.0 / 3.0).abs() < 1e-12);
        assert!((m.balanced_accuracy - 2.0 / 3.0).abs() < 1e-12);
        // Positive/negative pairs ranked right: 0.9 beats all 3, 0.7 all 3, 0.4 beats 0.2, 0.1.
        assert!((m.auc - 8.0 / 9.0).abs() < 1e-12);
    }

    /// Trapezoid area under a curve.
    fn area(points: &[(f64, f64)]) -> f64 {
        points
            .windows(2)
            .map(|w| (w[1].0 - w[0].0) * (w[1].1 + w[0].1) / 2.0)
            .sum()
    }

    #[test]
    fn roc_curve_steps_through_the_thresholds_and_its_area_is_the_auc() {
        let labels = [1, 0, 1, 1, 0, 0];
        let scores = [0.9, 0.6, 0.4, 0.7, 0.2, 0.1];
        let t = 1.0 / 3.0;
        let expected = [
            (0.0, 0.0),
            (0.0, t),
            (0.0, 2.0 * t),
            (t, 2.0 * t),
            (t, 1.0),
            (2.0 * t, 1.0),
            (1.0, 1.0),
        ];
        let curve = roc_curve(&labels, &scores);
        assert_eq!(curve.len(), expected.len());
        for (got, want) in curve.iter().zip(expected) {
            assert!(
                (got.0 - want.0).abs() < 1e-12 && (got.1 - want.1).abs() < 1e-12,
                "{curve:?}"
            );
        }
        assert!((area(&curve) - roc_auc(&labels, &scores)).abs() < 1e-12);
        // Tied scores are one threshold: a diagonal step, worth half (as in `roc_auc`).
        let (labels, scores) = ([1, 0, 1, 0, 0], [0.8, 0.5, 0.5, 0.5, 0.1]);
        let curve = roc_curve(&labels, &scores);
        assert_eq!(curve, [(0.0, 0.0), (0.0, 0.5), (2.0 / 3.0, 1.0), (1.0, 1.0)]);
        assert!((area(&curve) - roc_auc(&labels, &scores)).abs() < 1e-12);
        assert!(roc_curve(&[1, 1], &[0.2, 0.3]).is_empty());
    }

    #[test]
    fn reliability_bins_and_their_calibration_error_by_hand() {
        // Two bins of width 0.5: [0.1, 0.3] and [0.6, 0.9, 1.0] (1.0 in the last).
        let labels = [0, 1, 1, 0, 1];
        let scores = [0.1, 0.3, 0.6, 0.9, 1.0];
        let bins = reliability(&labels, &scores, 2);
        assert_eq!((bins[0].clips, bins[1].clips), (2, 3));
        assert!((bins[0].mean_predicted - 0.2).abs() < 1e-7 && (bins[0].observed - 0.5).abs() < 1e-12);
        assert!((bins[1].mean_predicted - 2.5 / 3.0).abs() < 1e-7);
        assert!((bins[1].observed - 2.0 / 3.0).abs() < 1e-12);
        let ece = expected_calibration_error(&bins);
        assert!((ece - (2.0 * 0.3 + 3.0 * (2.5 / 3.0 - 2.0 / 3.0)) / 5.0).abs() < 1e-7);
        let empty = reliability(&[0], &[0.05], 10);
        assert!(empty[5].mean_predicted.is_nan() && expected_calibration_error(&empty) < 0.051);
    }

    #[test]
    fn ties_count_half_and_degenerate_cases() {
        assert!((roc_auc(&[1, 0], &[0.5, 0.5]) - 0.5).abs() < 1e-12);
        assert!(roc_auc(&[1, 1], &[0.2, 0.3]).is_nan());
        let m = Metrics::of(&[0, 0], &[0.1, 0.2]);
        assert_eq!((m.f1, m.mcc, m.accuracy), (0.0, 0.0, 1.0));
        assert_eq!(mean_sd(&[1.0, 3.0]), (2.0, 2f64.sqrt()));
    }
}
