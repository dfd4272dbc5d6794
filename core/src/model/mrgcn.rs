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
    pub fn forward(&self, x: Tensor<2>, batch: &GraphBatch) -> Tensor<2> {
        let out = self.root.forward(x.clone());
        if batch.relation_ranges.is_empty() {
            return out;
        }
        let [_, d_in, d_out] = self.relations.dims();
        let weights = self.relations.val();
        let sources = x.select(0, batch.src.clone());
        let messages: Vec<Tensor<2>> = batch
            .relation_ranges
            .iter()
            .map(|(r, range)| {
                let w = weights.clone().slice(s![*r..*r + 1]).reshape([d_in, d_out]);
                sources.clone().slice(s![range.clone()]).matmul(w)
            })
            .collect();
        let messages = Tensor::cat(messages, 0) * batch.edge_weight.clone();
        out.select_assign(0, batch.dst.clone(), messages, IndexingUpdateOp::Add)
    }
}
