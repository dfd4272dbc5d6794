//! Gradient-boosted trees on the clip's kinematic statistics as part of the model (not in the
//! paper): every tree of depth 2 as tensors, so that every backend (WebGPU included) scores them
//! in the forward pass beside the networks. The trees are fitted after the networks, on their
//! training clips (`baseline::boosted::kinematic_trees`, with the `train` feature); a model file
//! stores them as parameters, and inference needs no tree library.

use burn::module::Param;
use burn::prelude::*;

/// Splits of one tree: the root, then its left and its right child.
pub const SPLITS: usize = 3;
/// Leaves of one tree, left to right.
pub const LEAVES: usize = 4;

/// One depth-2 tree in the order of its tensors: a leaf above depth 2 is spelled as a split whose
/// leaves all hold its value.
#[derive(Debug, Clone, PartialEq)]
pub struct Tree {
    /// The statistic each split reads (root, left child, right child).
    pub features: [usize; SPLITS],
    /// A value below a split's threshold goes left, any other right.
    pub thresholds: [f32; SPLITS],
    /// The margin each leaf adds (its prediction times the shrinkage and the loss's scale).
    pub leaves: [f32; LEAVES],
}

impl Tree {
    /// A tree whose every leaf adds `margin`.
    pub fn constant(margin: f32) -> Self {
        Self {
            features: [0; SPLITS],
            thresholds: [0.0; SPLITS],
            leaves: [margin; LEAVES],
        }
    }
}

/// The trees' risk margin (logit of "risky") of every clip's kinematic statistics.
#[derive(Module, Debug)]
pub struct KinematicTrees {
    /// `[statistics, trees * SPLITS]`: column `s` is the one-hot of the statistic split `s` reads.
    pub select: Param<Tensor<2>>,
    /// `[1, trees * SPLITS]`: every split's threshold.
    pub thresholds: Param<Tensor<2>>,
    /// `[trees, LEAVES]`: every leaf's margin.
    pub leaves: Param<Tensor<2>>,
    /// `[1]`: the margin before any tree.
    pub bias: Param<Tensor<1>>,
}

impl KinematicTrees {
    /// `trees` trees that add nothing to a margin of 0, over `statistics` values per clip (the
    /// shape a model file's parameters load into).
    pub fn zeros(trees: usize, statistics: usize, device: &Device) -> Self {
        Self {
            select: Param::from_tensor(Tensor::zeros([statistics, trees * SPLITS], device)),
            thresholds: Param::from_tensor(Tensor::zeros([1, trees * SPLITS], device)),
            leaves: Param::from_tensor(Tensor::zeros([trees, LEAVES], device)),
            bias: Param::from_tensor(Tensor::zeros([1], device)),
        }
    }

    /// The tensors of `trees` over `statistics` values per clip, after margin `bias`.
    pub fn new(trees: &[Tree], bias: f32, statistics: usize, device: &Device) -> Self {
        let mut select = vec![0.0f32; statistics * trees.len() * SPLITS];
        let columns = trees.len() * SPLITS;
        for (t, tree) in trees.iter().enumerate() {
            for (s, &feature) in tree.features.iter().enumerate() {
                select[feature * columns + t * SPLITS + s] = 1.0;
            }
        }
        let thresholds: Vec<f32> = trees.iter().flat_map(|t| t.thresholds).collect();
        let leaves: Vec<f32> = trees.iter().flat_map(|t| t.leaves).collect();
        let tensor = |values: Vec<f32>, shape: [usize; 2]| Tensor::from_data(TensorData::new(values, shape), device);
        Self {
            select: Param::from_tensor(tensor(select, [statistics, columns])),
            thresholds: Param::from_tensor(tensor(thresholds, [1, columns])),
            leaves: Param::from_tensor(tensor(leaves, [trees.len(), LEAVES])),
            bias: Param::from_tensor(Tensor::from_data(TensorData::new(vec![bias], [1]), device)),
        }
    }

    /// The number of trees.
    pub fn count(&self) -> usize {
        self.leaves.dims()[0]
    }

    /// The margin `[B]` of statistics `[B, statistics]`: the bias plus every tree's leaf.
    pub fn forward(&self, statistics: Tensor<2>) -> Tensor<1> {
        let [b, _] = statistics.dims();
        let [trees, _] = self.leaves.dims();
        let values = statistics.matmul(self.select.val());
        let right = values
            .greater_equal(self.thresholds.val())
            .float()
            .reshape([b, trees, SPLITS]);
        let part = |s: usize| right.clone().slice(s![.., .., s..s + 1]);
        let (root, left, right_child) = (part(0), part(1), part(2));
        let (go_left, go_right) = (root.clone().neg() + 1.0, root);
        let reach = Tensor::cat(
            vec![
                go_left.clone() * (left.clone().neg() + 1.0),
                go_left * left,
                go_right.clone() * (right_child.clone().neg() + 1.0),
                go_right * right_child,
            ],
            2,
        );
        let leaves = self.leaves.val().reshape([1, trees, LEAVES]);
        (reach * leaves).sum_dim(2).sum_dim(1).reshape([b]) + self.bias.val()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn device() -> Device {
        super::super::device::inference_device()
    }

    #[test]
    fn each_clip_lands_in_the_leaf_its_values_choose() {
        // Root on value 0 at 0.5; left child on value 1 at 0, right child on value 2 at 1.
        let tree = Tree {
            features: [0, 1, 2],
            thresholds: [0.5, 0.0, 1.0],
            leaves: [1.0, 2.0, 3.0, 4.0],
        };
        let trees = KinematicTrees::new(&[tree.clone(), tree], 0.25, 3, &device());
        let rows = [[0.0, -1.0, 9.0], [0.4, 0.0, 9.0], [0.5, 9.0, 0.9], [2.0, -9.0, 1.0]];
        let statistics = Tensor::from_data(TensorData::new(rows.concat(), [4, 3]), &device());
        let margins = trees.forward(statistics).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(margins, vec![2.25, 4.25, 6.25, 8.25]);
    }

    #[test]
    fn zero_trees_give_a_zero_margin() {
        let trees = KinematicTrees::zeros(5, 3, &device());
        let margins = trees.forward(Tensor::ones([2, 3], &device()));
        assert_eq!(margins.into_data().try_to_vec::<f32>().unwrap(), vec![0.0, 0.0]);
    }
}
