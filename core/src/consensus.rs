//! Crowd consensus: a rater model estimated from a campaign's own blind ratings and the settling
//! rule of dynamic overlap.
//!
//! The model: annotator a's rating of clip c is `s_c + b_a + ε` with ε ~ N(0, σ²), where `s_c` is
//! the clip's score, `b_a` the annotator's additive bias and σ the campaign's rating noise.
//! [`fit`] estimates all of them by alternating least squares, with a ridge on the biases (the
//! weight of [`BIAS_PRIOR_RATINGS`] ratings at zero bias, which also pins the scale's origin
//! when there are no gold clips) and gold clips as anchors (their score is the gold value).
//! Without debiasing every bias is 0 and `s_c` is the plain mean.
//!
//! Settling: the clip's score gets a normal prior fitted to the campaign's clip scores
//! (empirical Bayes) and the debiased ratings as evidence; the clip is settled when the posterior
//! puts at least `confidence` on one side of 0 and the label score is on that side too, after
//! at least `min` ratings, or when it has `max` ratings.

use serde::{Deserialize, Serialize};

/// A bias is shrunk towards 0 with the weight of this many ratings.
pub const BIAS_PRIOR_RATINGS: f64 = 3.0;
/// The noise variance starts from 1 rating point² with the weight of this many degrees of freedom.
const NOISE_PRIOR_DF: f64 = 10.0;
/// The prior noise variance (ratings are −2 … +2).
const NOISE_PRIOR_VAR: f64 = 1.0;
/// The prior on clip scores is never narrower than this variance (so it cannot decide a clip).
const MIN_SCORE_PRIOR_VAR: f64 = 0.5;
/// The score prior before the campaign has rated clips: N(0, 1.5²).
const DEFAULT_SCORE_PRIOR: (f64, f64) = (0.0, 2.25);
/// Alternating least squares stops after this many sweeps, or once no estimate moves by 1e-9.
const MAX_SWEEPS: usize = 200;

/// One blind rating: clip index, rater index, value −2 … +2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rating {
    /// Index of the clip.
    pub clip: usize,
    /// Index of the rater.
    pub rater: usize,
    /// The rating.
    pub value: f64,
}

/// The fitted rater model of one campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct RaterFit {
    /// Each clip's score (`None` for a clip without ratings that is no anchor).
    pub scores: Vec<Option<f64>>,
    /// Each rater's additive bias (0 for raters without ratings, and all 0 without debiasing).
    pub biases: Vec<f64>,
    /// The rating noise variance σ² (residuals after scores and biases, with its prior).
    pub noise_var: f64,
    /// The normal prior on clip scores fitted to the campaign: (mean, variance).
    pub score_prior: (f64, f64),
}

/// Fits the rater model. `anchors[c]` is clip c's known score (a gold value) or `None`;
/// `debias = false` keeps every bias at 0 (the plain mean per clip).
pub fn fit(clips: usize, raters: usize, ratings: &[Rating], anchors: &[Option<f64>], debias: bool) -> RaterFit {
    let mut by_clip = vec![Vec::new(); clips];
    let mut by_rater = vec![Vec::new(); raters];
    for (i, r) in ratings.iter().enumerate() {
        by_clip[r.clip].push(i);
        by_rater[r.rater].push(i);
    }
    let anchor = |c: usize| anchors.get(c).copied().flatten();
    let mut biases = vec![0.0; raters];
    let mut scores: Vec<Option<f64>> = (0..clips).map(anchor).collect();
    for _ in 0..MAX_SWEEPS {
        let mut moved: f64 = 0.0;
        for (c, rows) in by_clip.iter().enumerate() {
            if anchor(c).is_some() || rows.is_empty() {
                continue;
            }
            let s = rows
                .iter()
                .map(|&i| ratings[i].value - biases[ratings[i].rater])
                .sum::<f64>()
                / rows.len() as f64;
            moved = moved.max((s - scores[c].unwrap_or(f64::INFINITY)).abs());
            scores[c] = Some(s);
        }
        if !debias {
            break;
        }
        for (a, rows) in by_rater.iter().enumerate() {
            let residual: f64 = rows
                .iter()
                .map(|&i| ratings[i].value - scores[ratings[i].clip].unwrap_or(0.0))
                .sum();
            let b = residual / (rows.len() as f64 + BIAS_PRIOR_RATINGS);
            moved = moved.max((b - biases[a]).abs());
            biases[a] = b;
        }
        if moved < 1e-9 {
            break;
        }
    }
    let residuals: f64 = ratings
        .iter()
        .map(|r| (r.value - biases[r.rater] - scores[r.clip].unwrap_or(0.0)).powi(2))
        .sum();
    // Each free clip's score uses up one degree of freedom (the biases are shrunk, not free).
    let free_clips = (0..clips)
        .filter(|&c| anchor(c).is_none() && !by_clip[c].is_empty())
        .count();
    let df = ratings.len().saturating_sub(free_clips) as f64;
    let noise_var = (NOISE_PRIOR_DF * NOISE_PRIOR_VAR + residuals) / (NOISE_PRIOR_DF + df);
    let score_prior = score_prior(&scores, &by_clip, anchors, noise_var);
    RaterFit {
        scores,
        biases,
        noise_var,
        score_prior,
    }
}

/// The normal prior on clip scores: the mean and spread of the rated, non-anchor clips' scores,
/// less the spread their own noise explains (never narrower than [`MIN_SCORE_PRIOR_VAR`]).
fn score_prior(scores: &[Option<f64>], by_clip: &[Vec<usize>], anchors: &[Option<f64>], noise_var: f64) -> (f64, f64) {
    let rated: Vec<(f64, usize)> = (0..scores.len())
        .filter(|&c| anchors.get(c).copied().flatten().is_none())
        .filter_map(|c| Some((scores[c]?, by_clip[c].len())))
        .collect();
    if rated.len() < 2 {
        return DEFAULT_SCORE_PRIOR;
    }
    let n = rated.len() as f64;
    let mean = rated.iter().map(|&(s, _)| s).sum::<f64>() / n;
    let spread = rated.iter().map(|&(s, _)| (s - mean).powi(2)).sum::<f64>() / (n - 1.0);
    let own_noise = rated.iter().map(|&(_, k)| noise_var / k as f64).sum::<f64>() / n;
    (mean, (spread - own_noise).max(MIN_SCORE_PRIOR_VAR))
}

/// Normal distribution function Φ(z).
pub fn normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z / std::f64::consts::SQRT_2)
}

/// A campaign's dynamic overlap: at least `min`, at most `max` blind ratings per clip, stopping
/// once the sign of the clip's score is known with probability `confidence`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DynamicOverlap {
    /// Ratings every clip gets.
    pub min: usize,
    /// Ratings no clip gets more of (the campaign's k).
    pub max: usize,
    /// Posterior probability of the label's side of 0 that settles a clip.
    #[serde(default = "default_confidence")]
    pub confidence: f64,
}

/// The confidence a campaign gets unless it sets one: chosen with `scenerisk crowd-sim` on the
/// validation seeds 11 and 12 (0.75, 0.8, 0.85 tried), never on the seeds the docs report.
pub const DEFAULT_CONFIDENCE: f64 = 0.8;

fn default_confidence() -> f64 {
    DEFAULT_CONFIDENCE
}

/// Where one clip stands under dynamic overlap.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Settling {
    /// Whether the clip needs no more ratings.
    pub settled: bool,
    /// Posterior probability that the clip's score is above 0.
    pub p_above_zero: f64,
    /// Expected further ratings before it settles (0 once settled).
    pub expected_more: f64,
}

impl DynamicOverlap {
    /// Where a clip with these debiased ratings stands; `label_score` is the score its label is
    /// read from (the plain mean or the debiased score), `fit` the campaign's rater model.
    pub fn settling(&self, debiased: &[f64], label_score: Option<f64>, fit: &RaterFit) -> Settling {
        let n = debiased.len();
        let (mean, precision) = posterior(debiased, fit);
        let p_above_zero = normal_cdf(mean * precision.sqrt());
        let settled = self.decided(n, mean, p_above_zero, label_score);
        let expected_more = if settled {
            0.0
        } else {
            self.expected_total(n, mean, precision.sqrt().recip(), fit.noise_var) - n as f64
        };
        Settling {
            settled,
            p_above_zero,
            expected_more,
        }
    }

    /// Whether the clip is settled ([`Self::settling`]'s `settled`, without the expected count
    /// that assignment does not need).
    pub fn settled(&self, debiased: &[f64], label_score: Option<f64>, fit: &RaterFit) -> bool {
        let (mean, precision) = posterior(debiased, fit);
        self.decided(debiased.len(), mean, normal_cdf(mean * precision.sqrt()), label_score)
    }

    /// The settling rule on a clip's `n` ratings, posterior mean and P(score > 0).
    fn decided(&self, n: usize, mean: f64, p_above_zero: f64, label_score: Option<f64>) -> bool {
        let sure = p_above_zero.max(1.0 - p_above_zero) >= self.confidence;
        let agrees = label_score.is_some_and(|s| (s > 0.0) == (mean > 0.0) && s != 0.0);
        n >= self.max || (n >= self.min && sure && agrees)
    }
}

/// The clip score's posterior given its debiased ratings: (mean, precision).
fn posterior(debiased: &[f64], fit: &RaterFit) -> (f64, f64) {
    let (prior_mean, prior_var) = fit.score_prior;
    let precision = 1.0 / prior_var + debiased.len() as f64 / fit.noise_var;
    let mean = (prior_mean / prior_var + debiased.iter().sum::<f64>() / fit.noise_var) / precision;
    (mean, precision)
}

impl DynamicOverlap {
    /// The ratings an unsettled clip with `n` of them is expected to end with: the count at
    /// which a clip of score s would reach the confidence's z (z²σ²/s², between `n + 1` or `min`
    /// and `max`), averaged over the clip's posterior N(`mean`, `sd`²) on a 61-point grid.
    fn expected_total(&self, n: usize, mean: f64, sd: f64, noise_var: f64) -> f64 {
        let z = inverse_normal_cdf(self.confidence);
        let (low, high) = ((n + 1).max(self.min) as f64, self.max as f64);
        let (mut total, mut weights) = (0.0, 0.0);
        for k in -30..=30 {
            let x = f64::from(k) / 10.0;
            let weight = (-0.5 * x * x).exp();
            let s = (mean + sd * x).abs().max(1e-6);
            total += weight * (z * z * noise_var / (s * s)).ceil().clamp(low, high);
            weights += weight;
        }
        total / weights
    }
}

/// z with Φ(z) = p, for 0.5 ≤ p < 1, by bisection on [`normal_cdf`].
fn inverse_normal_cdf(p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if normal_cdf(mid) < p { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests;
