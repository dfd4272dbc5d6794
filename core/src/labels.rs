//! Label statistics: per-clip rating summaries and the rules that binarise them.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// How a clip's mean rating becomes a binary label (1 = risky).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum LabelRule {
    /// mean > 0 → risky, as the paper states (`gt0`).
    #[default]
    MeanAboveZero,
    /// mean >= 0 → risky, as the reference code did (`ge0`).
    MeanAtLeastZero,
    /// The `q` percent of clips with the highest means are risky (`top:q`), as the DeepTL baseline.
    TopPercent(f64),
    /// score > 0 → risky, where the score is the clip's rating with each rater's estimated bias
    /// removed (`gt0-debiased`, see `crate::consensus`).
    DebiasedAboveZero,
}

impl fmt::Display for LabelRule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::MeanAboveZero => write!(f, "gt0"),
            Self::MeanAtLeastZero => write!(f, "ge0"),
            Self::TopPercent(q) => write!(f, "top:{q}"),
            Self::DebiasedAboveZero => write!(f, "gt0-debiased"),
        }
    }
}

impl FromStr for LabelRule {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "gt0" => Ok(Self::MeanAboveZero),
            "ge0" => Ok(Self::MeanAtLeastZero),
            "gt0-debiased" => Ok(Self::DebiasedAboveZero),
            _ => {
                let q = text.strip_prefix("top:").and_then(|q| q.parse::<f64>().ok());
                match q {
                    Some(q) if q > 0.0 && q < 100.0 => Ok(Self::TopPercent(q)),
                    _ => Err(format!(
                        "unknown label rule {text:?}; expected gt0, ge0, gt0-debiased or top:Q with 0 < Q < 100"
                    )),
                }
            }
        }
    }
}

impl TryFrom<String> for LabelRule {
    type Error = String;
    fn try_from(text: String) -> Result<Self, String> {
        text.parse()
    }
}

impl From<LabelRule> for String {
    fn from(rule: LabelRule) -> String {
        rule.to_string()
    }
}

impl LabelRule {
    /// A human description, written into exports.
    pub fn describe(&self) -> String {
        match self {
            Self::MeanAboveZero => "risky if mean rating > 0".into(),
            Self::MeanAtLeastZero => "risky if mean rating >= 0".into(),
            Self::TopPercent(q) => format!("risky if the mean rating is in the top {q}% of clips"),
            Self::DebiasedAboveZero => {
                "risky if the clip's score with each rater's estimated bias removed is > 0".into()
            }
        }
    }

    /// Whether the rule reads the debiased score (`crate::consensus`) rather than the mean.
    pub fn debiased(&self) -> bool {
        matches!(self, Self::DebiasedAboveZero)
    }

    /// The label of one clip for the per-clip rules, from its mean (its debiased score for
    /// `gt0-debiased`); `None` for `top:q`, which needs every clip.
    pub fn label(&self, mean: f64) -> Option<u8> {
        match self {
            Self::MeanAboveZero | Self::DebiasedAboveZero => Some(u8::from(mean > 0.0)),
            Self::MeanAtLeastZero => Some(u8::from(mean >= 0.0)),
            Self::TopPercent(_) => None,
        }
    }

    /// Labels for clips with the given mean ratings (same order). For `top:q` the ⌈q% · n⌉ highest
    /// means are risky; ties at the cut are broken by position (earlier clip first).
    pub fn apply(&self, means: &[f64]) -> Vec<u8> {
        match *self {
            Self::MeanAboveZero | Self::MeanAtLeastZero | Self::DebiasedAboveZero => {
                means.iter().filter_map(|&m| self.label(m)).collect()
            }
            Self::TopPercent(q) => {
                let risky = ((q / 100.0) * means.len() as f64).ceil() as usize;
                let mut order: Vec<usize> = (0..means.len()).collect();
                order.sort_by(|&a, &b| means[b].total_cmp(&means[a]).then(a.cmp(&b)));
                let mut labels = vec![0; means.len()];
                for &i in order.iter().take(risky) {
                    labels[i] = 1;
                }
                labels
            }
        }
    }
}

/// Summary statistics of one clip's ratings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RatingSummary {
    /// Number of ratings.
    pub n: usize,
    /// Mean rating.
    pub mean: f64,
    /// Median rating (mean of the two middle values for even n).
    pub median: f64,
    /// Sample standard deviation (n − 1 denominator); `None` for a single rating.
    pub sd: Option<f64>,
}

impl RatingSummary {
    /// Summarises `ratings`; `None` when empty.
    pub fn of(ratings: &[i8]) -> Option<Self> {
        let n = ratings.len();
        if n == 0 {
            return None;
        }
        let values: Vec<f64> = ratings.iter().map(|&r| f64::from(r)).collect();
        let mean = values.iter().sum::<f64>() / n as f64;
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        let median = if n % 2 == 1 {
            sorted[n / 2]
        } else {
            (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
        };
        let sd = (n > 1).then(|| (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n as f64 - 1.0)).sqrt());
        Some(Self { n, mean, median, sd })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules_parse_print_and_apply() {
        for text in ["gt0", "ge0", "top:5", "gt0-debiased"] {
            assert_eq!(text.parse::<LabelRule>().unwrap().to_string(), text);
        }
        assert!("top:0".parse::<LabelRule>().is_err());
        assert!("top:100.5".parse::<LabelRule>().is_err());
        assert_eq!(LabelRule::MeanAtLeastZero.label(0.0), Some(1));
        assert_eq!(LabelRule::TopPercent(5.0).label(0.0), None);
        assert!("mean".parse::<LabelRule>().is_err());
        let means = [0.0, 0.2, -1.0, 1.6, 0.2];
        assert_eq!(LabelRule::MeanAboveZero.apply(&means), [0, 1, 0, 1, 1]);
        assert_eq!(LabelRule::MeanAtLeastZero.apply(&means), [1, 1, 0, 1, 1]);
        // top 40% of 5 clips = 2 clips: 1.6 and the first 0.2.
        assert_eq!(LabelRule::TopPercent(40.0).apply(&means), [0, 1, 0, 1, 0]);
    }

    #[test]
    fn summary_statistics() {
        let s = RatingSummary::of(&[1, 1, 0, 2, -1]).unwrap();
        assert_eq!((s.n, s.mean, s.median), (5, 0.6, 1.0));
        assert!((s.sd.unwrap() - 1.140175425).abs() < 1e-9);
        let even = RatingSummary::of(&[-2, 1]).unwrap();
        assert_eq!(
            (even.median, even.sd.map(|v| (v * 1e6).round())),
            (-0.5, Some(2121320.0))
        );
        assert_eq!(RatingSummary::of(&[2]).unwrap().sd, None);
        assert_eq!(RatingSummary::of(&[]), None);
    }
}
