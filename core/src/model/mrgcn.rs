//! Multi-relational graph convolution (R-GCN style, mean aggregation per relation):
//! `h_v' = Φ0·h_v + Σ_r Σ_{u ∈ N_r(v)} Φ_r·h_u / |N_r(v)|`.

use burn::module::Param;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::{Distribution, IndexingUpdateOp};

use super::batch::GraphBatch;
use crate::vocab::Relation;

/// One MR-GCN layer: a self transform `Φ0` (with bias) and one weight matrix per relation.
#[derive(Module, Debug)]
pub struct MrGcnLayer {
    /// `Φ0`, applied to the node itself.
    pub root: Linear,
    /// `Φ_r` for every relation, `[Relation::COUNT, d_in, d_out]`, in one parameter so that the
    /// optimizer (and weight decay) sees every relation even when a batch lacks some.
    pub relations: Param<Tensor<3>>,
}

impl MrGcnLayer {
    /// A layer from `d_in` to `d_out` features, Glorot-uniform initialised.
    pub fn new(d_in: usize, d_out: usize, device: &Device) -> Self {
        let bound = (6.0 / (d_in + d_out) as f64).sqrt();
        let relations = Tensor::random(
            [Relation::COUNT, d_in, d_out],
            Distribution::Uniform(-bound, bound),
            device,
        );
        Self {
            root: LinearConfig::new(d_in, d_out).init(device),
            relations: Param::from_tensor(relations),
        }
    }

    /// Applies the layer to node features `x` (`[N, d_in]`) of `batch`; no activation.
    ///
    /// Mean first, then transform (`Φ_r` is linear): the sources of every (destination, relation)
    /// slot are averaged into `[blocks, block_size, d_in]`, and every block's relation matrix is
    /// applied in one batched matmul.
    pub fn forward(&self, x: Tensor<2>, batch: &GraphBatch) -> Tensor<2> {
        let out = self.root.forward(x.clone());
        let (blocks, c) = (batch.edge_blocks, batch.block_size);
        if blocks == 0 {
            return out;
        }
        let [_, d_in, d_out] = self.relations.dims();
        let sources = x.select(0, batch.src.clone()) * batch.edge_weight.clone();
        let means = Tensor::<2>::zeros([blocks * c, d_in], &out.device())
            .select_assign(0, batch.edge_slot.clone(), sources, IndexingUpdateOp::Add)
            .reshape([blocks, c, d_in]);
        let weights = self.relations.val().select(0, batch.block_relation.clone());
        let messages = means.matmul(weights).reshape([blocks * c, d_out]);
        out.select_assign(0, batch.slot_dst.clone(), messages, IndexingUpdateOp::Add)
    }
}
