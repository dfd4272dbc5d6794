//! Node pooling (TopKPool / SAGPool) with per-graph top-k computed by tensor ops, and readouts.
//!
//! Top-k per graph: the detached scores are scattered into a padded `[G, n_max]` matrix, the
//! largest `max k` of every row taken in descending order, and a node is kept if its score
//! reaches its graph's k-th largest score. Ties are broken towards lower node indices by
//! subtracting `1e-6 × local index` from the ranking score.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;

use super::batch::GraphBatch;
use super::config::{ModelConfig, Pooling, Readout};
use super::mrgcn::MrGcnLayer;

/// Weight of the local index in the tie-breaking ranking score.
const TIE_BREAK: f32 = 1e-6;
/// Stands for minus infinity in masked maxima.
const NEG_LARGE: f32 = -1e9;

/// The scoring part of a pooling layer; neither score for `Pooling::None`.
#[derive(Module, Debug)]
pub struct Pool {
    /// TopKPool score: a linear projection.
    pub topk: Option<Linear>,
    /// SAGPool score: one MR-GCN layer.
    pub sag: Option<MrGcnLayer>,
    /// Attention score: a linear projection (no bias: the softmax ignores one), softmaxed over each frame's nodes.
    pub attention: Option<Linear>,
    /// Fraction of nodes kept.
    pub ratio: f64,
}

/// What pooling returns: gated embeddings and what it kept.
#[derive(Debug, Clone)]
pub struct Pooled {
    /// Embeddings gated by `tanh(α)` and zeroed where not kept, `[N, D]`.
    pub x: Tensor<2>,
    /// 1 where the node was kept, `[N, 1]`.
    pub keep: Tensor<2>,
    /// The node scores α, `[N]`; `None` without pooling.
    pub scores: Option<Tensor<1>>,
    /// Kept nodes per graph (at least 1), `[G, 1]`.
    pub counts: Tensor<2>,
}

impl Pool {
    /// The pooling layer of `config` for embeddings of width `dim`.
    pub fn new(config: &ModelConfig, dim: usize, device: &Device) -> Self {
        Self {
            topk: (config.pooling == Pooling::TopK).then(|| LinearConfig::new(dim, 1).with_bias(false).init(device)),
            sag: (config.pooling == Pooling::SagPool)
                .then(|| MrGcnLayer::new(dim, 1, config.relations, config.aggregation, device)),
            attention: (config.pooling == Pooling::Attention)
                .then(|| LinearConfig::new(dim, 1).with_bias(false).init(device)),
            ratio: config.pool_ratio,
        }
    }

    /// Scores, selects and gates the nodes of `x` (`[N, D]`).
    pub fn forward(&self, x: Tensor<2>, batch: &GraphBatch) -> Pooled {
        let device = x.device();
        let n = batch.num_nodes();
        let counts = |per_graph: Vec<f32>| {
            let g = per_graph.len();
            Tensor::<2>::from_data(TensorData::new(per_graph, [g, 1]), &device)
        };
        if let Some(linear) = &self.attention {
            let alpha = segment_softmax(linear.forward(x.clone()).reshape([n]), batch);
            let all = batch.layout.node_counts.iter().map(|&c| c.max(1) as f32);
            return Pooled {
                x: x * alpha.clone().reshape([n, 1]),
                keep: Tensor::ones([n, 1], &device),
                scores: Some(alpha),
                counts: counts(all.collect()),
            };
        }
        let score = match (&self.topk, &self.sag) {
            (Some(linear), _) => linear.forward(x.clone()),
            (None, Some(layer)) => layer.forward(x.clone(), batch),
            (None, None) => {
                let all = batch.layout.node_counts.iter().map(|&c| c.max(1) as f32);
                return Pooled {
                    keep: Tensor::ones([n, 1], &device),
                    x,
                    scores: None,
                    counts: counts(all.collect()),
                };
            }
        };
        let kept_counts: Vec<usize> = batch
            .layout
            .node_counts
            .iter()
            .map(|&c| (self.ratio * c as f64).ceil() as usize)
            .collect();
        let keep = self.keep_mask(score.clone().detach().reshape([n]), &kept_counts, batch);
        let gate = score.clone().tanh();
        Pooled {
            x: x * gate * keep.clone(),
            keep,
            scores: Some(score.reshape([n])),
            counts: counts(kept_counts.iter().map(|&k| k.max(1) as f32).collect()),
        }
    }

    /// 1 for the `k[g]` highest-scoring nodes of every graph `g`, `[N, 1]`.
    fn keep_mask(&self, score: Tensor<1>, k: &[usize], batch: &GraphBatch) -> Tensor<2> {
        let device = score.device();
        let (g, n_max, n) = (batch.num_graphs(), batch.layout.n_max, batch.num_nodes());
        let rank = score - batch.node_local.clone() * TIE_BREAK;
        let padded = padded_by_graph(rank.clone(), batch)
            // `topk` (not a full sort): burn-wgpu 0.22 has no GPU sort, and only the k-th is needed.
            .topk(k.iter().copied().max().unwrap_or(1).clamp(1, n_max), 1);
        let kth: Vec<i64> = k.iter().map(|&k| k.saturating_sub(1) as i64).collect();
        let kth = Tensor::<2, Int>::from_data(TensorData::new(kth, [g, 1]), &device);
        let threshold = padded.gather(1, kth).reshape([g]).select(0, batch.node_graph.clone());
        rank.greater_equal(threshold).float().reshape([n, 1])
    }
}

/// The softmax of `score` (`[N]`) over the nodes of every graph: `[N]`, each graph's summing to 1.
fn segment_softmax(score: Tensor<1>, batch: &GraphBatch) -> Tensor<1> {
    let (g, n_max) = (batch.num_graphs(), batch.layout.n_max);
    burn::tensor::activation::softmax(padded_by_graph(score, batch), 1)
        .reshape([g * n_max])
        .select(0, batch.node_slot.clone())
}

/// Per-node `score` (`[N]`) in the padded `[G, n_max]` layout, empty slots at minus infinity.
fn padded_by_graph(score: Tensor<1>, batch: &GraphBatch) -> Tensor<2> {
    let (g, n_max) = (batch.num_graphs(), batch.layout.n_max);
    Tensor::<1>::zeros([g * n_max], &score.device())
        .select_assign(0, batch.node_slot.clone(), score, IndexingUpdateOp::Add)
        .reshape([g, n_max])
        .mask_fill(batch.slot_empty.clone(), NEG_LARGE)
}

/// Sums, averages or maxes the pooled nodes of every graph: `[G, D]`.
pub fn readout(kind: Readout, pooled: &Pooled, batch: &GraphBatch) -> Tensor<2> {
    let [_, d] = pooled.x.dims();
    let g = batch.num_graphs();
    let device = pooled.x.device();
    match kind {
        Readout::Sum | Readout::Mean => {
            let sum = Tensor::<2>::zeros([g, d], &device).select_assign(
                0,
                batch.node_graph.clone(),
                pooled.x.clone(),
                IndexingUpdateOp::Add,
            );
            match kind {
                Readout::Mean => sum / pooled.counts.clone(),
                _ => sum,
            }
        }
        Readout::Max => {
            let n_max = batch.layout.n_max;
            let dropped = (pooled.keep.clone() - 1.0) * -NEG_LARGE;
            let values = pooled.x.clone() + dropped;
            let empty = batch.slot_empty.clone().float().reshape([g * n_max, 1]) * NEG_LARGE;
            let padded = Tensor::<2>::zeros([g * n_max, d], &device)
                .select_assign(0, batch.node_slot.clone(), values, IndexingUpdateOp::Add)
                .add(empty)
                .reshape([g, n_max, d])
                .max_dim(1)
                .reshape([g, d]);
            let nonempty: Vec<f32> = batch
                .layout
                .node_counts
                .iter()
                .map(|&c| if c > 0 { 1.0 } else { 0.0 })
                .collect();
            padded * Tensor::<2>::from_data(TensorData::new(nonempty, [g, 1]), &device)
        }
    }
}
