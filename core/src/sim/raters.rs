//! A simulated annotator panel and the rules that turn ratings into binary labels.
//!
//! Rater k rates a clip with objective risk r (see `RiskMetrics::objective_risk`) as
//! clamp(round(−2 + 4·r + b_k + e + ε_k), −2, 2), where b_k ~ N(0, 0.3²) is the rater's
//! personal bias (fixed for a whole data set), e ~ N(0, 0.35²) is how the clip looks to
//! everyone (shared by the panel: the latent risk is noisy), and ε_k ~ N(0, 0.55²) is the
//! rater's noise on this clip. Clips with −2 + 4·r near 0 therefore get mixed ratings.

use super::num::SimRng;

/// Sd of a rater's personal bias.
const BIAS_SD: f64 = 0.3;
/// Sd of the clip impression shared by all raters.
const SHARED_SD: f64 = 0.35;
/// Sd of a single rating's noise.
const NOISE_SD: f64 = 0.55;

/// How ratings become a label.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LabelRule {
    /// Risky when the mean rating is > 0 (the paper).
    MeanAboveZero,
    /// Risky when the mean rating is >= 0 (the reference code).
    MeanAtLeastZero,
    /// Risky for the top `q` percent of risk scores in the data set (the DeepTL baseline);
    /// ties broken by generation order.
    TopPercent(f64),
}

impl LabelRule {
    /// Parses `gt0`, `ge0` or `top:Q` (Q a percentage in (0, 100]).
    pub fn parse(text: &str) -> Result<Self, String> {
        match text {
            "gt0" => Ok(Self::MeanAboveZero),
            "ge0" => Ok(Self::MeanAtLeastZero),
            _ => {
                let q = text
                    .strip_prefix("top:")
                    .and_then(|q| q.parse::<f64>().ok())
                    .filter(|q| *q > 0.0 && *q <= 100.0)
                    .ok_or_else(|| format!("label rule {text:?}: expected gt0, ge0 or top:Q"))?;
                Ok(Self::TopPercent(q))
            }
        }
    }

    /// The label of one clip for the per-clip rules; None for `TopPercent`.
    pub fn label(&self, mean: f64) -> Option<u8> {
        match self {
            Self::MeanAboveZero => Some(u8::from(mean > 0.0)),
            Self::MeanAtLeastZero => Some(u8::from(mean >= 0.0)),
            Self::TopPercent(_) => None,
        }
    }
}

/// The panel: one personal bias per rater.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    biases: Vec<f64>,
}

impl Panel {
    /// K raters whose biases are drawn from the data-set seed.
    pub fn new(raters: usize, seed: u64) -> Self {
        let mut rng = SimRng::new(seed, u64::MAX, 7);
        Self {
            biases: (0..raters).map(|_| BIAS_SD * rng.normal()).collect(),
        }
    }

    /// The ratings of a clip with objective risk `risk`; `rng` is the clip's rating stream.
    pub fn rate(&self, risk: f64, rng: &mut SimRng) -> Vec<i8> {
        let shared = SHARED_SD * rng.normal();
        self.biases
            .iter()
            .map(|b| {
                let raw = -2.0 + 4.0 * risk + b + shared + NOISE_SD * rng.normal();
                raw.round().clamp(-2.0, 2.0) as i8
            })
            .collect()
    }
}

/// Mean of ratings (0 for none).
pub fn mean_rating(ratings: &[i8]) -> f64 {
    if ratings.is_empty() {
        return 0.0;
    }
    ratings.iter().map(|&r| f64::from(r)).sum::<f64>() / ratings.len() as f64
}

/// Labels for `TopPercent(q)`: the ceil(q % · n) highest scores are risky (earlier first on ties).
pub fn top_percent_labels(scores: &[f64], q: f64) -> Vec<u8> {
    let n = scores.len();
    let risky = ((q / 100.0) * n as f64).ceil() as usize;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    let mut labels = vec![0; n];
    for &i in order.iter().take(risky.min(n)) {
        labels[i] = 1;
    }
    labels
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules_parse_and_apply() {
        assert_eq!(LabelRule::parse("gt0").unwrap().label(0.0), Some(0));
        assert_eq!(LabelRule::parse("ge0").unwrap().label(0.0), Some(1));
        assert_eq!(
            LabelRule::parse("top:5").unwrap(),
            LabelRule::TopPercent(5.0)
        );
        assert!(LabelRule::parse("top:0").is_err() && LabelRule::parse("x").is_err());
        assert_eq!(
            top_percent_labels(&[0.1, 0.9, 0.5, 0.9], 50.0),
            vec![0, 1, 0, 1]
        );
    }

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
