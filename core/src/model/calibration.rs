//! Calibration of the model's risk (not in the paper): an affine map of the final risk margin
//! (the logit the risk is the sigmoid of, after the networks and the trees are averaged), fitted
//! by unweighted log loss on clips no fitted part trained on, so that a risk of 0.3 means about
//! 30 % of such clips are risky. The class-weighted training balances the classes instead, which
//! pushes every risk up; a rising map keeps the ranking, so ROC AUC and α are unchanged.

use serde::Serialize;

/// Most Newton steps of a fit.
const MAX_STEPS: usize = 100;
/// A fit stops once no parameter moves by more than this in a step.
const TOLERANCE: f64 = 1e-12;

/// Which map to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum CalibrationKind {
    /// No map: the margin as trained.
    None,
    /// Temperature scaling: `scale · margin` (the shift stays 0).
    Temperature,
    /// Platt scaling: `scale · margin + shift`.
    Platt,
}

/// The affine map `risk = σ(scale · margin + shift)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Calibration {
    /// Multiplies the margin (above 0, so the map rises).
    pub scale: f64,
    /// Added to the scaled margin.
    pub shift: f64,
}

impl Calibration {
    /// The map that changes nothing.
    pub const IDENTITY: Self = Self { scale: 1.0, shift: 0.0 };

    /// True for [`Self::IDENTITY`].
    pub fn is_identity(&self) -> bool {
        *self == Self::IDENTITY
    }

    /// The calibrated margin of `margin`.
    pub fn margin(&self, margin: f64) -> f64 {
        self.scale * margin + self.shift
    }

    /// The calibrated risk of `margin`.
    pub fn risk(&self, margin: f64) -> f64 {
        sigmoid(self.margin(margin))
    }

    /// The `kind` of map that minimises the mean log loss of `margins` against `labels` (0 or
    /// 1), every clip weighing the same; the identity for [`CalibrationKind::None`], for fewer
    /// than two clips, or with one class only. Deterministic (Newton's method from the identity).
    pub fn fit(kind: CalibrationKind, margins: &[f64], labels: &[u8]) -> Self {
        assert_eq!(margins.len(), labels.len(), "one margin per label");
        let risky = labels.iter().filter(|&&y| y == 1).count();
        if kind == CalibrationKind::None || risky == 0 || risky == labels.len() {
            return Self::IDENTITY;
        }
        let with_shift = kind == CalibrationKind::Platt;
        let mut at = Self::IDENTITY;
        for _ in 0..MAX_STEPS {
            let (mut g, mut h) = ([0.0; 2], [[0.0; 2]; 2]);
            for (&m, &y) in margins.iter().zip(labels) {
                let p = at.risk(m);
                let (r, w) = (p - f64::from(y), p * (1.0 - p));
                g[0] += r * m;
                g[1] += r;
                h[0][0] += w * m * m;
                h[0][1] += w * m;
                h[1][1] += w;
            }
            let step = if with_shift {
                let det = h[0][0] * h[1][1] - h[0][1] * h[0][1];
                if det <= 1e-300 {
                    break;
                }
                [
                    (h[1][1] * g[0] - h[0][1] * g[1]) / det,
                    (h[0][0] * g[1] - h[0][1] * g[0]) / det,
                ]
            } else if h[0][0] > 1e-300 {
                [g[0] / h[0][0], 0.0]
            } else {
                break;
            };
            // Newton's step, halved until the loss does not rise and the map still rises.
            let before = log_loss(&at, margins, labels);
            let mut length = 1.0;
            let mut next = at;
            for _ in 0..40 {
                next = Self {
                    scale: at.scale - length * step[0],
                    shift: at.shift - length * step[1],
                };
                if next.scale > 0.0 && log_loss(&next, margins, labels) <= before {
                    break;
                }
                length /= 2.0;
            }
            if !(next.scale > 0.0 && log_loss(&next, margins, labels) <= before) {
                break;
            }
            let moved = (next.scale - at.scale).abs().max((next.shift - at.shift).abs());
            at = next;
            if moved < TOLERANCE {
                break;
            }
        }
        at
    }
}

/// The logistic function.
fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// The mean log loss of `calibration`'s risks of `margins` against `labels`.
pub fn log_loss(calibration: &Calibration, margins: &[f64], labels: &[u8]) -> f64 {
    let total: f64 = margins
        .iter()
        .zip(labels)
        .map(|(&m, &y)| {
            // log σ(z) = −log(1 + e^{−z}), computed without overflow.
            let z = calibration.margin(m);
            let z = if y == 1 { z } else { -z };
            if z > 0.0 {
                (-z).exp().ln_1p()
            } else {
                -z + z.exp().ln_1p()
            }
        })
        .sum();
    total / margins.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn platt_recovers_the_map_that_made_the_labels() {
        // Labels drawn (deterministically) from σ(0.5 · m − 1): the fit lands near (0.5, −1).
        let mut rng = crate::split::Rng::new(3);
        let margins: Vec<f64> = (0..20_000).map(|i| (i % 200) as f64 / 10.0 - 10.0).collect();
        let labels: Vec<u8> = margins
            .iter()
            .map(|&m| u8::from(((rng.next_u64() >> 11) as f64) / ((1u64 << 53) as f64) < sigmoid(0.5 * m - 1.0)))
            .collect();
        let c = Calibration::fit(CalibrationKind::Platt, &margins, &labels);
        assert!((c.scale - 0.5).abs() < 0.03 && (c.shift + 1.0).abs() < 0.06, "{c:?}");
        let t = Calibration::fit(CalibrationKind::Temperature, &margins, &labels);
        assert_eq!(t.shift, 0.0);
        assert!(log_loss(&c, &margins, &labels) < log_loss(&t, &margins, &labels));
        assert!(log_loss(&t, &margins, &labels) < log_loss(&Calibration::IDENTITY, &margins, &labels));
    }

    #[test]
    fn one_class_none_and_the_identity_change_nothing() {
        let margins = [1.0, 2.0, -1.0];
        assert!(Calibration::fit(CalibrationKind::Platt, &margins, &[1, 1, 1]).is_identity());
        assert!(Calibration::fit(CalibrationKind::None, &margins, &[1, 0, 1]).is_identity());
        assert_eq!(Calibration::IDENTITY.risk(0.0), 0.5);
    }

    #[test]
    fn separable_margins_give_a_rising_map() {
        let c = Calibration::fit(CalibrationKind::Platt, &[-2.0, -1.0, 1.0, 2.0], &[0, 0, 1, 1]);
        assert!(c.scale > 1.0 && c.scale.is_finite() && c.shift.is_finite(), "{c:?}");
    }
}
