//! L2-regularised logistic regression with class-balanced weights, fitted by Newton's method:
//! the learned baseline of `scenerisk eval`. Deterministic (no random start, no shuffling).

/// Most Newton steps before [`Logistic::fit`] stops.
const MAX_STEPS: usize = 100;
/// The fit stops once no coefficient moves by more than this in a step.
const TOLERANCE: f64 = 1e-10;

/// A fitted classifier: standardisation of each feature, then a linear score and the logistic.
#[derive(Debug, Clone, PartialEq)]
pub struct Logistic {
    /// Training mean of every feature.
    mean: Vec<f64>,
    /// Training standard deviation of every feature (1 where it was constant).
    scale: Vec<f64>,
    /// Weights of the standardised features, then the intercept.
    coef: Vec<f64>,
}

impl Logistic {
    /// Fits `rows` (one feature vector per clip, all of one length) to `labels` (0 or 1),
    /// minimising the class-balanced mean log loss plus `l2 / 2 · |w|²` (the intercept is not
    /// penalised). `l2` must be positive, `rows` non-empty. Labels of one class only give a
    /// constant risk: that class's share with half a clip of the other added.
    pub fn fit(rows: &[Vec<f64>], labels: &[u8], l2: f64) -> Self {
        assert!(l2 > 0.0 && !rows.is_empty() && rows.len() == labels.len());
        let d = rows[0].len();
        let n = rows.len() as f64;
        let mean: Vec<f64> = (0..d).map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / n).collect();
        let scale: Vec<f64> = (0..d)
            .map(|j| {
                let var = rows.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f64>() / n;
                if var > 1e-24 { var.sqrt() } else { 1.0 }
            })
            .collect();
        let mut model = Self {
            mean,
            scale,
            coef: vec![0.0; d + 1],
        };
        let risky = labels.iter().filter(|&&l| l == 1).count() as f64;
        if risky == 0.0 || risky == n {
            let share = (risky + 0.5) / (n + 1.0);
            model.coef[d] = (share / (1.0 - share)).ln();
            return model;
        }
        let problem = Problem::new(rows.iter().map(|r| model.design_row(r)).collect(), labels, l2);
        for _ in 0..MAX_STEPS {
            let (gradient, hessian) = problem.derivatives(&model.coef);
            let step = cholesky_solve(hessian, &gradient);
            // Newton's step, halved until the objective does not rise.
            let before = problem.objective(&model.coef);
            let mut length = 1.0;
            let mut next: Vec<f64> = Vec::new();
            for _ in 0..30 {
                next = model.coef.iter().zip(&step).map(|(c, s)| c - length * s).collect();
                if problem.objective(&next) <= before {
                    break;
                }
                length /= 2.0;
            }
            let moved = model
                .coef
                .iter()
                .zip(&next)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            model.coef = next;
            if moved < TOLERANCE {
                break;
            }
        }
        model
    }

    /// The risk (probability of risky) of a clip with features `row`.
    pub fn risk(&self, row: &[f64]) -> f32 {
        sigmoid(dot(&self.design_row(row), &self.coef)) as f32
    }

    /// `row` standardised, with a trailing 1 for the intercept.
    fn design_row(&self, row: &[f64]) -> Vec<f64> {
        let standard = row
            .iter()
            .zip(&self.mean)
            .zip(&self.scale)
            .map(|((v, m), s)| (v - m) / s);
        standard.chain(std::iter::once(1.0)).collect()
    }
}

/// The fit's objective over standardised rows with an intercept column.
struct Problem<'a> {
    /// Design rows (standardised features, then 1).
    x: Vec<Vec<f64>>,
    labels: &'a [u8],
    /// Class-balanced weight of every row (mean 1).
    weights: Vec<f64>,
    l2: f64,
}

impl<'a> Problem<'a> {
    /// The problem of design rows `x` with `labels`, weighting both classes equally.
    fn new(x: Vec<Vec<f64>>, labels: &'a [u8], l2: f64) -> Self {
        let n = labels.len() as f64;
        let risky = labels.iter().filter(|&&l| l == 1).count() as f64;
        let weight = |l: u8| match l {
            1 => n / (2.0 * risky.max(1.0)),
            _ => n / (2.0 * (n - risky).max(1.0)),
        };
        let weights = labels.iter().map(|&l| weight(l)).collect();
        Self { x, labels, weights, l2 }
    }

    /// Weighted mean log loss plus `l2 / 2 · |w|²` at `coef`.
    fn objective(&self, coef: &[f64]) -> f64 {
        let rows = self.x.iter().zip(self.labels).zip(&self.weights);
        let loss: f64 = rows.map(|((xi, &y), wi)| wi * log_loss(dot(xi, coef), y)).sum();
        let penalty: f64 = coef[..coef.len() - 1].iter().map(|c| c * c).sum();
        loss / self.x.len() as f64 + 0.5 * self.l2 * penalty
    }

    /// The objective's gradient and Hessian (row-major) at `coef`.
    fn derivatives(&self, coef: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let k = coef.len();
        let n = self.x.len() as f64;
        let (mut gradient, mut hessian) = (vec![0.0; k], vec![0.0; k * k]);
        for ((xi, &y), wi) in self.x.iter().zip(self.labels).zip(&self.weights) {
            let p = sigmoid(dot(xi, coef));
            let (g, h) = (wi * (p - f64::from(y)) / n, wi * p * (1.0 - p) / n);
            for a in 0..k {
                gradient[a] += g * xi[a];
                for b in 0..=a {
                    hessian[a * k + b] += h * xi[a] * xi[b];
                }
            }
        }
        for a in 0..k {
            if a + 1 < k {
                gradient[a] += self.l2 * coef[a];
                hessian[a * k + a] += self.l2;
            }
            for b in 0..a {
                hessian[b * k + a] = hessian[a * k + b];
            }
        }
        (gradient, hessian)
    }
}

/// `a · b`.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The logistic function.
fn sigmoid(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

/// `-log p(y)` for a score `z`, without overflow.
fn log_loss(z: f64, y: u8) -> f64 {
    let z = if y == 1 { z } else { -z };
    // -log σ(z) = log(1 + e^-z)
    if z > 0.0 {
        (-z).exp().ln_1p()
    } else {
        -z + z.exp().ln_1p()
    }
}

/// Solves `a x = b` for a symmetric positive definite `a` (row-major, `k × k`) by Cholesky.
fn cholesky_solve(mut a: Vec<f64>, b: &[f64]) -> Vec<f64> {
    let k = b.len();
    for j in 0..k {
        let diagonal = (a[j * k + j] - (0..j).map(|m| a[j * k + m].powi(2)).sum::<f64>())
            .max(1e-300)
            .sqrt();
        a[j * k + j] = diagonal;
        for i in j + 1..k {
            let s = a[i * k + j] - (0..j).map(|m| a[i * k + m] * a[j * k + m]).sum::<f64>();
            a[i * k + j] = s / diagonal;
        }
    }
    // L y = b, then Lᵀ x = y.
    let mut y = b.to_vec();
    for i in 0..k {
        y[i] = (y[i] - (0..i).map(|m| a[i * k + m] * y[m]).sum::<f64>()) / a[i * k + i];
    }
    for i in (0..k).rev() {
        y[i] = (y[i] - (i + 1..k).map(|m| a[m * k + i] * y[m]).sum::<f64>()) / a[i * k + i];
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::split::Rng;

    /// Rows of three features; the label follows the first two (with noise), the third is
    /// constant.
    fn data(n: usize, seed: u64) -> (Vec<Vec<f64>>, Vec<u8>) {
        let mut rng = Rng::new(seed);
        let mut unit = || rng.below(1 << 20) as f64 / f64::from(1 << 20);
        (0..n)
            .map(|_| {
                let (a, b) = (unit() * 4.0 - 2.0, unit() * 10.0);
                let noise = unit() - 0.5;
                (vec![a, b, 3.0], u8::from(a - 0.2 * b + 1.0 + noise > 0.0))
            })
            .unzip()
    }

    /// The problem `fit` solved for `rows`, and its solution.
    fn solved(rows: &[Vec<f64>], labels: &[u8], l2: f64) -> (Logistic, Vec<Vec<f64>>) {
        let model = Logistic::fit(rows, labels, l2);
        let x = rows.iter().map(|r| model.design_row(r)).collect();
        (model, x)
    }

    #[test]
    fn the_gradient_is_the_objectives_slope() {
        let (rows, labels) = data(100, 4);
        let (_, x) = solved(&rows, &labels, 0.05);
        let problem = Problem::new(x, &labels, 0.05);
        let coef = [0.3, -0.7, 0.2, 0.1];
        let (gradient, hessian) = problem.derivatives(&coef);
        for a in 0..coef.len() {
            let at = |delta: f64| {
                let mut c = coef;
                c[a] += delta;
                c
            };
            let slope = (problem.objective(&at(1e-6)) - problem.objective(&at(-1e-6))) / 2e-6;
            assert!(
                (slope - gradient[a]).abs() < 1e-6,
                "coefficient {a}: {slope} against {}",
                gradient[a]
            );
            let curvature = (problem.derivatives(&at(1e-6)).0[a] - problem.derivatives(&at(-1e-6)).0[a]) / 2e-6;
            assert!((curvature - hessian[a * 4 + a]).abs() < 1e-6, "coefficient {a}");
        }
    }

    #[test]
    fn the_fit_is_the_objectives_minimum() {
        let (rows, labels) = data(300, 5);
        let (model, x) = solved(&rows, &labels, 0.03);
        let (gradient, _) = Problem::new(x, &labels, 0.03).derivatives(&model.coef);
        let largest = gradient.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        assert!(largest < 1e-9, "gradient {gradient:?}");
        assert_eq!(model.coef[2], 0.0, "a constant feature gets no weight");
        assert!(model.coef[0] > 0.5 && model.coef[1] < -0.5, "{:?}", model.coef);
    }

    #[test]
    fn it_ranks_held_out_rows() {
        let (rows, labels) = data(400, 9);
        let model = Logistic::fit(&rows[..300], &labels[..300], 0.01);
        let risk: Vec<f32> = rows[300..].iter().map(|r| model.risk(r)).collect();
        let m = crate::metrics::Metrics::of(&labels[300..], &risk);
        assert!(m.auc > 0.95 && m.accuracy > 0.85, "auc {} acc {}", m.auc, m.accuracy);
        assert!(risk.iter().all(|r| (0.0..=1.0).contains(r)));
    }

    #[test]
    fn fitting_twice_gives_the_same_model() {
        let (rows, labels) = data(200, 2);
        assert_eq!(Logistic::fit(&rows, &labels, 0.1), Logistic::fit(&rows, &labels, 0.1));
    }

    #[test]
    fn one_class_gives_a_constant_risk() {
        let rows = vec![vec![1.0, 2.0], vec![3.0, 1.0], vec![0.0, 0.0]];
        let safe = Logistic::fit(&rows, &[0, 0, 0], 0.1);
        assert!(rows.iter().all(|r| (safe.risk(r) - 0.125).abs() < 1e-6));
        let risky = Logistic::fit(&rows, &[1, 1, 1], 0.1);
        assert!((risky.risk(&[5.0, 5.0]) - 0.875).abs() < 1e-6);
    }

    #[test]
    fn cholesky_solves_a_small_system() {
        let a = vec![4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let x = cholesky_solve(a.clone(), &[1.0, 2.0, 3.0]);
        for i in 0..3 {
            let row: f64 = (0..3).map(|j| a[i * 3 + j] * x[j]).sum();
            assert!((row - [1.0, 2.0, 3.0][i]).abs() < 1e-12);
        }
    }
}
