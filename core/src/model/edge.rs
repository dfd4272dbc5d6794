//! The edge-conditioned relational layer (not in the paper; GINE-style): every edge `u → v` of
//! relation `r` with continuous attributes `a_uv` sends `relu(W h_u + U a_uv + b_r)`, and a node
//! adds what it hears to its own transform: `h'_v = W_0 h_v + Σ_(u, r) w_uv · message`, with
//! `w_uv = 1 / |N_r(v)|` for the mean aggregation and 1 for the sum. Unlike an MR-GCN message,
//! which is linear in the source, this one sees the gap, closing speed and time-to-collision of
//! the pair itself, so "a vehicle in my lane is closing fast" is one edge's message.

use burn::module::Param;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;
use burn::tensor::activation::relu;

use super::batch::GraphBatch;
use super::config::Aggregation;
use crate::graph::EDGE_ATTRIBUTES;
use crate::vocab::Relation;

/// One edge-conditioned layer.
#[derive(Module, Debug)]
pub struct EdgeLayer {
    /// The node's own transform `W_0` (with bias).
    pub root: Linear,
    /// The source's transform `W`.
    pub source: Linear,
    /// The edge attributes' transform `U`.
    pub attributes: Linear,
    /// The relation's bias `b_r`, `[Relation::COUNT, d_out]`.
    pub relation_bias: Param<Tensor<2>>,
    /// Sum instead of mean aggregation.
    pub sum: bool,
}

impl EdgeLayer {
    /// A layer from `d_in` to `d_out` features.
    pub fn new(d_in: usize, d_out: usize, aggregation: Aggregation, device: &Device) -> Self {
        let no_bias = |d| LinearConfig::new(d, d_out).with_bias(false).init(device);
        Self {
            root: LinearConfig::new(d_in, d_out).init(device),
            source: no_bias(d_in),
            attributes: no_bias(EDGE_ATTRIBUTES),
            relation_bias: Param::from_tensor(Tensor::zeros([Relation::COUNT, d_out], device)),
            sum: aggregation == Aggregation::Sum,
        }
    }

    /// Applies the layer to node features `x` (`[N, d_in]`) of `batch`; no activation.
    pub fn forward(&self, x: Tensor<2>, batch: &GraphBatch) -> Tensor<2> {
        let out = self.root.forward(x.clone());
        if batch.num_edges() == 0 {
            return out;
        }
        let from_source = self.source.forward(x).select(0, batch.src.clone());
        let from_edge = self.attributes.forward(batch.edge_attributes.clone());
        let bias = self.relation_bias.val().select(0, batch.edge_relation.clone());
        let mut messages = relu(from_source + from_edge + bias);
        if !self.sum {
            messages = messages * batch.edge_weight.clone();
        }
        out.select_assign(0, batch.edge_dst.clone(), messages, IndexingUpdateOp::Add)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::GraphTensors;
    use crate::model::device;

    /// Two vehicles (nodes 1, 2) send to the ego (node 0) under one relation with different
    /// attributes: the message depends on the attributes, and the sum is twice the mean for
    /// equal messages.
    #[test]
    fn messages_see_the_edge_attributes() {
        let device = device::seeded(device::inference_device(), 9);
        let graph = |a: f32| {
            let mut edges = vec![Vec::new(); Relation::COUNT];
            edges[Relation::SameLane.id()] = vec![(1, 0), (2, 0)];
            let mut edge_attributes = vec![Vec::new(); Relation::COUNT];
            edge_attributes[Relation::SameLane.id()] = vec![[a; EDGE_ATTRIBUTES], [a; EDGE_ATTRIBUTES]];
            GraphTensors {
                node_types: vec![0, 1, 1],
                kinematics: vec![[0.0; 4]; 3],
                edges,
                node_attributes: vec![[0.0; crate::graph::NODE_ATTRIBUTES]; 3],
                edge_attributes,
                frame: None,
            }
        };
        let x = Tensor::<2>::ones([3, 5], &*device);
        let ego_row = |layer: &EdgeLayer, g: &GraphTensors| {
            let batch = GraphBatch::new(&[std::slice::from_ref(g)], &device);
            let y = layer.forward(x.clone(), &batch) - layer.root.forward(x.clone());
            y.slice(s![0..1, ..]).into_data().try_to_vec::<f32>().expect("floats")
        };
        let mean = EdgeLayer::new(5, 16, Aggregation::Mean, &device);
        let (near, far) = (ego_row(&mean, &graph(1.0)), ego_row(&mean, &graph(-1.0)));
        assert_ne!(near, far, "the attributes change the message");
        let sum = EdgeLayer {
            sum: true,
            ..mean.clone()
        };
        for (m, s) in near.iter().zip(ego_row(&sum, &graph(1.0))) {
            assert!((2.0 * m - s).abs() < 1e-5, "sum {s} vs 2 × mean {m}");
        }
    }
}
