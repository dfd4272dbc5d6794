//! Gradient-boosted decision trees (the `gbdt` crate) with class-balanced weights: the stronger
//! learned baseline of `scenerisk eval`, on the same kinematic statistics as the regression, and
//! the fitting of the model's own trees ([`kinematic_trees`]), which the model then scores as
//! tensors. Every tree sees every clip and every feature (no sampling), so a fit is
//! deterministic.

use gbdt::config::Config;
use gbdt::decision_tree::{Data, DataVec};
use gbdt::gradient_boost::GBDT;

use burn::prelude::Device;

use crate::model::batch::kinematic_statistics;
use crate::model::train::{Dataset, class_weights};
use crate::model::trees::{KinematicTrees, Tree};

/// Boosting rounds, chosen with the other settings on validation data (`1043-syn --seed 11`, see
/// `docs/evaluation.md`): 24 settings of rounds, depth, shrinkage and leaf size scored within
/// 0.002 ROC AUC of one another, and the cheapest of the best was kept.
pub const ROUNDS: usize = 100;
/// Depth of every tree: pairs of statistics, no more.
pub const DEPTH: u32 = 2;
/// Shrinkage (learning rate) of every tree's output.
pub const SHRINKAGE: f32 = 0.1;
/// Fewest training clips in a leaf.
pub const MIN_LEAF: usize = 5;

/// A fitted ensemble of trees, or the constant risk of a one-class training set.
pub struct BoostedTrees(Fitted);

enum Fitted {
    Trees(Box<GBDT>),
    /// The risk, and the number of trees asked for.
    Constant(f32, usize),
}

impl BoostedTrees {
    /// Fits `rows` (one feature vector per clip, all of one non-zero length) to `labels` (0 or 1),
    /// both classes weighing the same (the model's [`class_weights`]). Labels of one class only give a constant risk: that
    /// class's share with half a clip of the other added.
    pub fn fit(rows: &[Vec<f64>], labels: &[u8]) -> Self {
        Self::fit_rounds(rows, labels, ROUNDS)
    }

    /// [`Self::fit`] with `rounds` trees instead of [`ROUNDS`].
    pub fn fit_rounds(rows: &[Vec<f64>], labels: &[u8], rounds: usize) -> Self {
        assert!(!rows.is_empty() && rows.len() == labels.len() && !rows[0].is_empty());
        let n = rows.len() as f32;
        let risky = labels.iter().filter(|&&y| y == 1).count() as f32;
        if risky == 0.0 || risky == n {
            return Self(Fitted::Constant((risky + 0.5) / (n + 1.0), rounds));
        }
        let weights = class_weights(labels);
        let mut config = Config::new();
        config.set_feature_size(rows[0].len());
        config.set_iterations(rounds);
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
            Fitted::Constant(risk, _) => vec![*risk; rows.len()],
            Fitted::Trees(trees) => {
                let data: DataVec = rows.iter().map(|r| Data::new_test_data(features(r), None)).collect();
                trees.predict(&data)
            }
        }
    }

    /// Every tree as the model's tensors hold it ([`Tree`], in margin units: the risk is the
    /// logistic of the bias plus every tree's leaf), and the bias.
    pub fn tables(&self) -> (Vec<Tree>, f32) {
        match &self.0 {
            Fitted::Constant(risk, rounds) => (vec![Tree::constant(0.0); *rounds], (risk / (1.0 - risk)).ln()),
            Fitted::Trees(trees) => {
                let stored: Stored = serde_json::to_value(trees.as_ref())
                    .and_then(serde_json::from_value)
                    .expect("gbdt 0.1.3 serialises its trees in this layout");
                // Its log-likelihood loss gives the risk as 1 / (1 + exp(-2 (bias + shrinkage Σ leaf))).
                let scale = 2.0 * SHRINKAGE;
                let tables = stored.trees.iter().map(|t| t.table(scale)).collect();
                (tables, 2.0 * stored.bias)
            }
        }
    }
}

/// The parts of gbdt's serialised model that predict (its fields are private).
#[derive(serde::Deserialize)]
struct Stored {
    trees: Vec<StoredTree>,
    bias: f32,
}

/// One serialised tree: nodes by index, the root first.
#[derive(serde::Deserialize)]
struct StoredTree {
    tree: StoredNodes,
}

#[derive(serde::Deserialize)]
struct StoredNodes {
    tree: Vec<StoredNode>,
}

/// A node; a child index of 0 means none.
#[derive(serde::Deserialize)]
struct StoredNode {
    value: StoredSplit,
    left: usize,
    right: usize,
}

#[derive(serde::Deserialize)]
struct StoredSplit {
    feature_index: usize,
    feature_value: f32,
    pred: f32,
    is_leaf: bool,
}

impl StoredTree {
    /// The tree as a depth-2 [`Tree`], its leaves times `scale`.
    fn table(&self, scale: f32) -> Tree {
        let nodes = &self.tree.tree;
        let leaf = |i: usize| nodes[i].value.is_leaf;
        let mut tree = Tree::constant(0.0);
        let root = &nodes[0];
        if root.value.is_leaf {
            return Tree::constant(scale * root.value.pred);
        }
        tree.features[0] = root.value.feature_index;
        tree.thresholds[0] = root.value.feature_value;
        for (side, child) in [root.left, root.right].into_iter().enumerate() {
            let node = &nodes[child];
            let split = 1 + side;
            if leaf(child) {
                tree.leaves[2 * side] = scale * node.value.pred;
                tree.leaves[2 * side + 1] = scale * node.value.pred;
            } else {
                assert!(leaf(node.left) && leaf(node.right), "trees are of depth {DEPTH}");
                tree.features[split] = node.value.feature_index;
                tree.thresholds[split] = node.value.feature_value;
                tree.leaves[2 * side] = scale * nodes[node.left].value.pred;
                tree.leaves[2 * side + 1] = scale * nodes[node.right].value.pred;
            }
        }
        tree
    }
}

/// The model's `rounds` trees ([`KinematicTrees`]) on `device`, fitted to the scaled kinematic
/// statistics ([`kinematic_statistics`]) and labels of `data`, both classes weighing the same.
pub fn kinematic_trees(data: &Dataset, rounds: usize, device: &Device) -> KinematicTrees {
    let rows: Vec<Vec<f64>> = data
        .clips
        .iter()
        .map(|c| kinematic_statistics(c).into_iter().map(f64::from).collect())
        .collect();
    let (trees, bias) = BoostedTrees::fit_rounds(&rows, &data.labels, rounds).tables();
    KinematicTrees::new(&trees, bias, crate::kinematics::STATISTICS_LEN, device)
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
    fn the_tables_as_tensors_give_the_risks_of_the_trees() {
        use crate::model::trees::KinematicTrees;
        use burn::prelude::*;
        let (rows, labels) = interaction(300, 3);
        let fitted = BoostedTrees::fit_rounds(&rows, &labels, 40);
        let (tables, bias) = fitted.tables();
        assert_eq!(tables.len(), 40);
        let device = crate::model::device::inference_device();
        let trees = KinematicTrees::new(&tables, bias, 3, &device);
        let values: Vec<f32> = rows.iter().flat_map(|r| features(r)).collect();
        let margins = trees.forward(Tensor::from_data(TensorData::new(values, [rows.len(), 3]), &device));
        let margins = margins.into_data().try_to_vec::<f32>().unwrap();
        for (margin, risk) in margins.iter().zip(fitted.risks(&rows)) {
            let from_tables = 1.0 / (1.0 + (-margin).exp());
            assert!((from_tables - risk).abs() < 1e-5, "{from_tables} against {risk}");
        }
    }

    #[test]
    fn one_class_gives_a_constant_risk() {
        let rows = vec![vec![1.0, 2.0], vec![3.0, 1.0], vec![0.0, 0.0]];
        let safe = BoostedTrees::fit(&rows, &[0, 0, 0]);
        assert_eq!(safe.risks(&rows), vec![0.125; 3]);
        let (tables, bias) = BoostedTrees::fit_rounds(&rows, &[0, 0, 0], 7).tables();
        assert_eq!(tables, vec![Tree::constant(0.0); 7]);
        assert!((bias - (0.125f32 / 0.875).ln()).abs() < 1e-6);
    }
}
