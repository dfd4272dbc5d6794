//! Gradient-boosted decision trees (the `gbdt` crate) with class-balanced weights: the stronger
//! learned baseline of `scenerisk eval`, on the same kinematic summaries as the regression.
//! Every tree sees every clip and every feature (no sampling), so a fit is deterministic.

use gbdt::config::Config;
use gbdt::decision_tree::{Data, DataVec};
use gbdt::gradient_boost::GBDT;

use crate::model::train::class_weights;

/// Boosting rounds, chosen with the other settings on validation data (`1043-syn --seed 11`, see
/// `docs/evaluation.md`): 24 settings of rounds, depth, shrinkage and leaf size scored within
/// 0.002 ROC AUC of one another, and the cheapest of the best was kept.
pub const ROUNDS: usize = 100;
/// Depth of every tree: pairs of summary values, no more.
pub const DEPTH: u32 = 2;
/// Shrinkage (learning rate) of every tree's output.
pub const SHRINKAGE: f32 = 0.1;
/// Fewest training clips in a leaf.
pub const MIN_LEAF: usize = 5;

/// A fitted ensemble of trees, or the constant risk of a one-class training set.
pub struct BoostedTrees(Fitted);

enum Fitted {
    Trees(Box<GBDT>),
    Constant(f32),
}

impl BoostedTrees {
    /// Fits `rows` (one feature vector per clip, all of one non-zero length) to `labels` (0 or 1),
    /// both classes weighing the same (the model's [`class_weights`]). Labels of one class only give a constant risk: that
    /// class's share with half a clip of the other added.
    pub fn fit(rows: &[Vec<f64>], labels: &[u8]) -> Self {
        assert!(!rows.is_empty() && rows.len() == labels.len() && !rows[0].is_empty());
        let n = rows.len() as f32;
        let risky = labels.iter().filter(|&&y| y == 1).count() as f32;
        if risky == 0.0 || risky == n {
            return Self(Fitted::Constant((risky + 0.5) / (n + 1.0)));
        }
        let weights = class_weights(labels);
        let mut config = Config::new();
        config.set_feature_size(rows[0].len());
        config.set_iterations(ROUNDS);
        config.set_max_depth(DEPTH);
        config.set_shrinkage(SHRINKAGE);
        config.set_min_leaf_size(MIN_LEAF);
        config.set_loss("LogLikelyhood");
        let mut data: DataVec = rows
            .iter()
            .zip(labels)
            .map(|(row, &y)| {
                let (weight, label) = if y == 1 { (weights[1], 1.0) } else { (weights[0], -1.0) };
                Data::new_training_data(features(row), weight, label, None)
            })
            .collect();
        let mut trees = GBDT::new(&config);
        trees.fit(&mut data);
        Self(Fitted::Trees(Box::new(trees)))
    }

    /// The risk (probability of risky) of every clip with features `rows`.
    pub fn risks(&self, rows: &[Vec<f64>]) -> Vec<f32> {
        match &self.0 {
            Fitted::Constant(risk) => vec![*risk; rows.len()],
            Fitted::Trees(trees) => {
                let data: DataVec = rows.iter().map(|r| Data::new_test_data(features(r), None)).collect();
                trees.predict(&data)
            }
        }
    }
}

/// A row as the trees read it.
fn features(row: &[f64]) -> Vec<f32> {
    row.iter().map(|&v| v as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::split::Rng;

    /// Rows whose label needs both features at once (risky where both are high), plus noise.
    fn interaction(n: usize, seed: u64) -> (Vec<Vec<f64>>, Vec<u8>) {
        let mut rng = Rng::new(seed);
        let mut unit = || rng.below(1 << 20) as f64 / f64::from(1 << 20);
        (0..n)
            .map(|_| {
                let (a, b, noise) = (unit(), unit(), unit());
                (vec![a, b, noise], u8::from(a > 0.5 && b > 0.5))
            })
            .unzip()
    }

    #[test]
    fn trees_learn_an_interaction_on_held_out_rows() {
        let (rows, labels) = interaction(600, 1);
        let trees = BoostedTrees::fit(&rows[..400], &labels[..400]);
        let risk = trees.risks(&rows[400..]);
        let m = crate::metrics::Metrics::of(&labels[400..], &risk);
        assert!(m.auc > 0.97 && m.accuracy > 0.9, "auc {} acc {}", m.auc, m.accuracy);
        assert!(risk.iter().all(|r| (0.0..=1.0).contains(r)));
    }

    #[test]
    fn fitting_twice_gives_the_same_risks() {
        let (rows, labels) = interaction(200, 2);
        let risks = |_| BoostedTrees::fit(&rows, &labels).risks(&rows);
        assert_eq!(risks(0), risks(1));
    }

    #[test]
    fn one_class_gives_a_constant_risk() {
        let rows = vec![vec![1.0, 2.0], vec![3.0, 1.0], vec![0.0, 0.0]];
        let safe = BoostedTrees::fit(&rows, &[0, 0, 0]);
        assert_eq!(safe.risks(&rows), vec![0.125; 3]);
    }
}
