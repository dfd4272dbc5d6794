//! Multi-relational graph convolution (R-GCN style, mean aggregation per relation):
//! `h_v' = Φ0·h_v + Σ_r Σ_{u ∈ N_r(v)} Φ_r·h_u / |N_r(v)|`; with [`Aggregation::Sum`] without the
//! `1 / |N_r(v)|`.

use burn::module::Param;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::{Distribution, IndexingUpdateOp};

use super::backend::{block_matmul, gather_scatter};
use super::batch::GraphBatch;
use super::config::Aggregation;
use crate::vocab::Relation;

/// One MR-GCN layer: a self transform `Φ0` (with bias) and one weight matrix per relation.
#[derive(Module, Debug)]
pub struct MrGcnLayer {
    /// `Φ0`, applied to the node itself.
    pub root: Linear,
    /// `Φ_r` for every relation the model knows, `[relations, d_in, d_out]`, in one parameter so
    /// that the optimizer (and weight decay) sees every relation even when a batch lacks some.
    pub relations: Param<Tensor<3>>,
    /// Sum each relation's sources instead of averaging them (a constant, not a parameter).
    pub sum: bool,
}

impl MrGcnLayer {
    /// A layer from `d_in` to `d_out` features with matrices for the first `relations` relations,
    /// Glorot-uniform initialised, combining each relation's sources by `aggregation`.
    pub fn new(d_in: usize, d_out: usize, relations: usize, aggregation: Aggregation, device: &Device) -> Self {
        let bound = (6.0 / (d_in + d_out) as f64).sqrt();
        let relations = Tensor::random([relations, d_in, d_out], Distribution::Uniform(-bound, bound), device);
        Self {
            root: LinearConfig::new(d_in, d_out).init(device),
            relations: Param::from_tensor(relations),
            sum: aggregation == Aggregation::Sum,
        }
    }

    /// Applies the layer to node features `x` (`[N, d_in]`) of `batch`; no activation.
    ///
    /// The layer must know every relation of this build (see [`Self::with_all_relations`]).
    ///
    /// Narrow outputs (`Relation::COUNT * d_out <= d_in`, e.g. SAGPool's score) transform first:
    /// one matmul gives every node's message under every relation, and each edge adds its row.
    /// Otherwise mean first, then transform (`Φ_r` is linear): the sources of every
    /// (destination, relation) slot are averaged into `[blocks, block_size, d_in]`, and every
    /// block's relation matrix is applied in one batched matmul.
    pub fn forward(&self, x: Tensor<2>, batch: &GraphBatch) -> Tensor<2> {
        let out = self.root.forward(x.clone());
        if batch.edge_blocks == 0 {
            return out;
        }
        let [relations, d_in, d_out] = self.relations.dims();
        debug_assert_eq!(
            relations,
            Relation::COUNT,
            "an older layer needs `with_all_relations` first"
        );
        if relations * d_out <= d_in {
            self.transform_first(x, batch, out)
        } else {
            self.mean_first(x, batch, out)
        }
    }

    /// This layer with a zero matrix for every relation of this build that it lacks: a layer from
    /// a model file written before a relation was appended then hears nothing over it.
    pub fn with_all_relations(self) -> Self {
        let [known, d_in, d_out] = self.relations.dims();
        if known == Relation::COUNT {
            return self;
        }
        let weights = self.relations.val();
        let missing = Tensor::<3>::zeros([Relation::COUNT - known, d_in, d_out], &weights.device());
        Self {
            relations: Param::from_tensor(Tensor::cat(vec![weights, missing], 0)),
            ..self
        }
    }

    /// The per-edge weights of the aggregation: `1 / |N_r(v)|` for the mean, none for the sum.
    fn edge_weight(&self, batch: &GraphBatch) -> Option<Tensor<2>> {
        (!self.sum).then(|| batch.edge_weight.clone())
    }

    /// Adds `Σ_r Σ_u Φ_r·h_u / |N_r(v)|` to every node's row of `acc`, transforming every node
    /// under every relation.
    fn transform_first(&self, x: Tensor<2>, batch: &GraphBatch, acc: Tensor<2>) -> Tensor<2> {
        let [relations, d_in, d_out] = self.relations.dims();
        let all = self.relations.val().swap_dims(0, 1).reshape([d_in, relations * d_out]);
        let per_relation = x.matmul(all).reshape([-1, d_out as i32]);
        let mut messages = per_relation.select(0, batch.edge_src_relation.clone());
        if let Some(weight) = self.edge_weight(batch) {
            messages = messages * weight;
        }
        acc.select_assign(0, batch.edge_dst.clone(), messages, IndexingUpdateOp::Add)
    }

    /// Adds the same sum, averaging every (destination, relation) slot's sources before
    /// transforming.
    fn mean_first(&self, x: Tensor<2>, batch: &GraphBatch, acc: Tensor<2>) -> Tensor<2> {
        let (blocks, c) = (batch.edge_blocks, batch.block_size);
        let (src, slot) = (batch.src.clone(), batch.edge_slot.clone());
        let means = gather_scatter(x, src, slot, self.edge_weight(batch), blocks * c);
        let blocks_of = (batch.block_relation.clone(), batch.block_fill.clone());
        let messages = block_matmul(means, self.relations.val(), blocks_of, c);
        acc.select_assign(0, batch.slot_dst.clone(), messages, IndexingUpdateOp::Add)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::device;
    use crate::{GraphConfig, GraphTensors, SceneGraph};

    /// Both aggregation orders give the same messages, for narrow and wide outputs.
    #[test]
    fn transform_first_and_mean_first_agree() {
        let device = device::seeded(device::inference_device(), 3);
        let sample = include_str!("../../samples/lane-change.jsonl");
        let clip = crate::parse_clip_line("lane-change.jsonl", 1, sample.trim()).expect("the sample clip");
        let graphs: Vec<GraphTensors> = SceneGraph::of_clip(&clip, &GraphConfig::paper())
            .expect("sample graphs")
            .iter()
            .map(SceneGraph::tensors)
            .collect();
        let batch = GraphBatch::new(&[graphs.as_slice()], &device);
        for (d_in, d_out) in [(40, 1), (8, 30)] {
            let layer = MrGcnLayer::new(d_in, d_out, Relation::COUNT, Aggregation::Mean, &device);
            let x = Tensor::<2>::random([batch.num_nodes(), d_in], Distribution::Normal(0.0, 1.0), &*device);
            let zeros = || Tensor::<2>::zeros([batch.num_nodes(), d_out], &*device);
            let a = layer
                .transform_first(x.clone(), &batch, zeros())
                .into_data()
                .try_to_vec::<f32>();
            let b = layer.mean_first(x, &batch, zeros()).into_data().try_to_vec::<f32>();
            let (a, b) = (a.expect("floats"), b.expect("floats"));
            assert!(a.iter().any(|v| v.abs() > 1e-3), "the messages are not all zero");
            let worst = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0.0, f32::max);
            assert!(worst < 1e-4, "d_in {d_in}, d_out {d_out}: differ by {worst}");
        }
    }

    /// Node 0 hears from nodes 1..=3 under one relation: the sum is three times the mean, in
    /// both aggregation orders.
    #[test]
    fn sum_aggregation_keeps_the_count() {
        let device = device::seeded(device::inference_device(), 5);
        let mut edges = vec![Vec::new(); Relation::COUNT];
        edges[Relation::IsIn.id()] = vec![(1, 0), (2, 0), (3, 0)];
        let graph = GraphTensors {
            node_types: vec![0, 1, 1, 1],
            kinematics: vec![[0.0; 4]; 4],
            edges,
            node_attributes: Vec::new(),
            edge_attributes: Vec::new(),
            frame: None,
        };
        let batch = GraphBatch::new(&[std::slice::from_ref(&graph)], &device);
        for (d_in, d_out) in [(40, 1), (8, 30)] {
            let mean = MrGcnLayer::new(d_in, d_out, Relation::COUNT, Aggregation::Mean, &device);
            let sum = MrGcnLayer {
                sum: true,
                ..mean.clone()
            };
            let x = Tensor::<2>::random([4, d_in], Distribution::Normal(0.0, 1.0), &*device);
            let message = |layer: &MrGcnLayer| {
                let out = layer.forward(x.clone(), &batch) - layer.root.forward(x.clone());
                out.slice(s![0..1, ..]).into_data().try_to_vec::<f32>().expect("floats")
            };
            let (m, s) = (message(&mean), message(&sum));
            assert!(m.iter().any(|v| v.abs() > 1e-3), "the message is not zero");
            for (m, s) in m.iter().zip(&s) {
                assert!((3.0 * m - s).abs() < 1e-4, "sum {s} vs 3 × mean {m}");
            }
        }
    }

    /// A layer from before `same_lane` was appended hears nothing over it once given the missing
    /// matrix, in both aggregation orders; a current layer does hear it.
    #[test]
    fn relations_a_layer_did_not_know_carry_nothing() {
        let device = device::seeded(device::inference_device(), 7);
        let mut edges = vec![Vec::new(); Relation::COUNT];
        edges[Relation::SuperNear.id()] = vec![(1, 0), (0, 1)];
        let without = GraphTensors {
            node_types: vec![0, 1, 1],
            kinematics: vec![[0.0; 4]; 3],
            edges,
            node_attributes: Vec::new(),
            edge_attributes: Vec::new(),
            frame: None,
        };
        let mut with = without.clone();
        with.edges[Relation::SameLane.id()] = vec![(2, 0), (0, 2)];
        let batch = |g: &GraphTensors| GraphBatch::new(&[std::slice::from_ref(g)], &device);
        for (d_in, d_out) in [(40, 1), (8, 30)] {
            let x = Tensor::<2>::random([3, d_in], Distribution::Normal(0.0, 1.0), &*device);
            let out = |layer: &MrGcnLayer, g| {
                let y = layer.forward(x.clone(), &batch(g));
                y.into_data().try_to_vec::<f32>().expect("floats")
            };
            let old = MrGcnLayer::new(d_in, d_out, Relation::SameLane.id(), Aggregation::Mean, &device);
            let old = old.with_all_relations();
            assert_eq!(old.relations.dims()[0], Relation::COUNT);
            assert_eq!(out(&old, &with), out(&old, &without), "d_in {d_in}, d_out {d_out}");
            let current = MrGcnLayer::new(d_in, d_out, Relation::COUNT, Aggregation::Mean, &device);
            assert_ne!(
                out(&current, &with),
                out(&current, &without),
                "a current layer hears same_lane"
            );
        }
    }
}
