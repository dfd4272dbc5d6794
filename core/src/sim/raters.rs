//! A simulated annotator panel (the label rules live in `crate::labels`).
//!
//! Rater k rates a clip with objective risk r (see `RiskMetrics::objective_risk`) as
//! clamp(round(−2 + 4·r + b_k + e + ε_k), −2, 2), where b_k ~ N(0, 0.3²) is the rater's
//! personal bias (fixed for a whole data set), e ~ N(0, 0.35²) is how the clip looks to
//! everyone (shared by the panel: the latent risk is noisy), and ε_k ~ N(0, 0.55²) is the
//! rater's noise on this clip. Clips with −2 + 4·r near 0 therefore get mixed ratings.

use super::num::SimRng;

/// Sd of a rater's personal bias.
pub const BIAS_SD: f64 = 0.3;
/// Sd of the clip impression shared by all raters.
const SHARED_SD: f64 = 0.35;
/// Sd of a single rating's noise.
pub const NOISE_SD: f64 = 0.55;

/// The panel: one personal bias per rater.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    biases: Vec<f64>,
    noise_sd: f64,
}

impl Panel {
    /// K raters whose biases are drawn from the data-set seed.
    pub fn new(raters: usize, seed: u64) -> Self {
        Self::with_spread(raters, seed, BIAS_SD, NOISE_SD)
    }

    /// K raters whose biases are drawn from N(0, `bias_sd`²) with the data-set seed, each rating
    /// with noise N(0, `noise_sd`²) (the simulated crowd of `scenerisk crowd-sim` varies both).
    pub fn with_spread(raters: usize, seed: u64, bias_sd: f64, noise_sd: f64) -> Self {
        let mut rng = SimRng::new(seed, u64::MAX, 7);
        Self {
            biases: (0..raters).map(|_| bias_sd * rng.normal()).collect(),
            noise_sd,
        }
    }

    /// The raters' personal biases.
    pub fn biases(&self) -> &[f64] {
        &self.biases
    }

    /// The ratings of a clip with objective risk `risk`; `rng` is the clip's rating stream.
    pub fn rate(&self, risk: f64, rng: &mut SimRng) -> Vec<i8> {
        let shared = impression(rng);
        (0..self.biases.len())
            .map(|k| self.rate_as(k, risk, shared, rng))
            .collect()
    }

    /// Rater `k`'s rating of a clip with objective risk `risk` and shared impression `shared`
    /// (see [`impression`]); `rng` draws the rater's noise.
    pub fn rate_as(&self, k: usize, risk: f64, shared: f64, rng: &mut SimRng) -> i8 {
        let raw = -2.0 + 4.0 * risk + self.biases[k] + shared + self.noise_sd * rng.normal();
        raw.round().clamp(-2.0, 2.0) as i8
    }
}

/// How a clip looks to every rater alike (drawn once per clip from its rating stream).
pub fn impression(rng: &mut SimRng) -> f64 {
    SHARED_SD * rng.normal()
}

/// Mean of ratings (0 for none).
pub fn mean_rating(ratings: &[i8]) -> f64 {
    if ratings.is_empty() {
        return 0.0;
    }
    ratings.iter().map(|&r| f64::from(r)).sum::<f64>() / ratings.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn safe_and_risky_extremes_are_rated_consistently() {
        let panel = Panel::new(5, 1);
        let mut rng = SimRng::new(1, 2, 3);
        for _ in 0..50 {
            assert!(mean_rating(&panel.rate(0.0, &mut rng)) < 0.0);
            assert!(mean_rating(&panel.rate(1.25, &mut rng)) > 0.0);
        }
    }
}
