//! A mini-batch of clips as one block-diagonal graph, plus the masks for ragged clips and frames.
//!
//! Every frame slot `f = b * t_max + t` (frame `t` of clip `b`) has a graph `frame_graph[f]`.
//! [`GraphBatch::new`] gives every slot its own graph `g = f`, padded frames empty graphs (as
//! training needs: every frame draws its own dropout masks). [`GraphBatch::sharing_repeats`] lays
//! out a frame equal to its clip's previous frame only once and gives all padded slots one empty
//! graph: consecutive frames of a clip often have the same scene graph, and in inference a graph's
//! embedding depends on nothing else. Edges are
//! grouped by relation; every (destination, relation) pair gets a *slot*, and the slots are cut
//! into equal-sized blocks of one relation each (the last block of a relation padded with empty
//! slots). An MR-GCN layer averages each slot's sources and then applies every relation's matrix
//! with one batched matmul over the blocks: one row per pair rather than per edge.

use std::ops::Range;

use burn::prelude::*;

use crate::graph::{EDGE_ATTRIBUTES, GraphTensors, KINEMATIC_FEATURES, NODE_ATTRIBUTES};
use crate::kinematics::{STATISTICS_LEN, scaled_statistics};
use crate::vocab::{NodeType, Relation};

/// Host-side layout of a batch: what the tensors in [`GraphBatch`] were built from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BatchLayout {
    /// Number of clips.
    pub clips: usize,
    /// Longest clip, in frames.
    pub t_max: usize,
    /// Largest frame, in nodes.
    pub n_max: usize,
    /// Frames of every clip.
    pub lengths: Vec<usize>,
    /// Nodes of every graph (zero for padding).
    pub node_counts: Vec<usize>,
    /// First node of every graph in the block-diagonal node order.
    pub node_offsets: Vec<usize>,
    /// Graph of every frame slot `b * t_max + t`.
    pub frame_graph: Vec<usize>,
}

impl BatchLayout {
    /// The nodes of every frame slot in the model's per-node outputs, which list every frame's
    /// nodes, frames in slot order (empty for padded slots).
    pub fn frame_nodes(&self) -> Vec<Range<usize>> {
        let mut start = 0;
        self.frame_graph
            .iter()
            .map(|&g| {
                let range = start..start + self.node_counts[g];
                start = range.end;
                range
            })
            .collect()
    }
}

/// The tensors of one batch.
#[derive(Debug, Clone)]
pub struct GraphBatch {
    /// Host-side layout.
    pub layout: BatchLayout,
    /// One-hot node types, `[N, NodeType::COUNT]`.
    pub features: Tensor<2>,
    /// Kinematic features relative to the ego, `[N, KINEMATIC_FEATURES]`.
    pub kinematics: Tensor<2>,
    /// Continuous node attributes, `[N, NODE_ATTRIBUTES]` (zero for graphs without them).
    pub node_attributes: Tensor<2>,
    /// Continuous attributes of every edge, in edge order, `[E, EDGE_ATTRIBUTES]` (zero for
    /// graphs without them).
    pub edge_attributes: Tensor<2>,
    /// Relation id of every edge, `[E]`.
    pub edge_relation: Tensor<1, Int>,
    /// Source node of every edge, grouped by relation, `[E]`.
    pub src: Tensor<1, Int>,
    /// `1 / |N_r(dst)|` of every edge, `[E, 1]`.
    pub edge_weight: Tensor<2>,
    /// Slot of every edge's (destination, relation) pair, `[E]`.
    pub edge_slot: Tensor<1, Int>,
    /// Destination node of every edge, `[E]`.
    pub edge_dst: Tensor<1, Int>,
    /// `src * Relation::COUNT + relation` of every edge: its row in per-node, per-relation
    /// messages `[N * Relation::COUNT, d]`, `[E]`.
    pub edge_src_relation: Tensor<1, Int>,
    /// Destination node of every slot, `[edge_blocks * block_size]` (0 for padding).
    pub slot_dst: Tensor<1, Int>,
    /// Relation id of every block, `[edge_blocks]`.
    pub block_relation: Tensor<1, Int>,
    /// Slots of every block that hold a pair, `[edge_blocks]`: `block_size` but in a relation's
    /// last block, whose remaining slots are padding.
    pub block_fill: Tensor<1, Int>,
    /// Number of slot blocks (0 without edges).
    pub edge_blocks: usize,
    /// Slots per block.
    pub block_size: usize,
    /// Graph of every node, `[N]`.
    pub node_graph: Tensor<1, Int>,
    /// Slot `g * n_max + local index` of every node in a padded `[G, n_max]` layout, `[N]`.
    pub node_slot: Tensor<1, Int>,
    /// Local index of every node within its graph, as floats, `[N]` (tie-breaking).
    pub node_local: Tensor<1>,
    /// True where a padded `[G, n_max]` slot holds no node.
    pub slot_empty: Tensor<2, Bool>,
    /// 1 for real frames, 0 for padding, `[B, T_max]`.
    pub frame_mask: Tensor<2>,
    /// Every clip's scaled kinematic statistics ([`kinematic_statistics`]),
    /// `[B, STATISTICS_LEN]`; zeros for a clip whose graphs lack [`GraphTensors::frame`].
    pub kinematic_statistics: Tensor<2>,
    /// Index of every clip's last frame, `[B]`.
    pub last_frame: Tensor<1, Int>,
    /// `layout.frame_graph` as a tensor, `[B * T_max]`; `None` where every slot has its own graph.
    pub frame_graph: Option<Tensor<1, Int>>,
    /// Batch node of every per-node output (see [`BatchLayout::frame_nodes`]); `None` where they
    /// are the batch's nodes.
    pub output_node: Option<Tensor<1, Int>>,
}

/// Host-side arrays gathered while walking the graphs.
#[derive(Default)]
struct Host {
    features: Vec<f32>,
    kinematics: Vec<f32>,
    node_attributes: Vec<f32>,
    edge_attributes: Vec<Vec<[f32; EDGE_ATTRIBUTES]>>,
    node_graph: Vec<i64>,
    node_slot: Vec<i64>,
    node_local: Vec<f32>,
    edges: Vec<Vec<(i64, i64)>>,
}

impl GraphBatch {
    /// Builds the batch of `clips` (each a sequence of frame graphs) on `device`, one graph per
    /// frame slot.
    ///
    /// Panics if a clip has no frames or a graph refers to a node or relation that does not exist.
    pub fn new(clips: &[&[GraphTensors]], device: &Device) -> Self {
        Self::build(clips, None, device)
    }

    /// Builds the batch of `clips` for inference: a frame equal to its clip's previous frame
    /// (node types and edges, and the continuous features where `kinematics` says the model reads
    /// them) shares
    /// that frame's graph, and all padded slots share one empty graph. The model's outputs are
    /// those of [`Self::new`]'s batch up to float rounding.
    ///
    /// Panics as [`Self::new`] does.
    pub fn sharing_repeats(clips: &[&[GraphTensors]], kinematics: bool, device: &Device) -> Self {
        Self::build(clips, Some(kinematics), device)
    }

    /// Builds the batch; `share` is `Some(kinematics)` for [`Self::sharing_repeats`].
    fn build(clips: &[&[GraphTensors]], share: Option<bool>, device: &Device) -> Self {
        assert!(!clips.is_empty(), "a batch needs at least one clip");
        let lengths: Vec<usize> = clips.iter().map(|c| c.len()).collect();
        assert!(lengths.iter().all(|&t| t > 0), "every clip needs a frame");
        let t_max = *lengths.iter().max().unwrap_or(&1);
        let n_max = clips
            .iter()
            .flat_map(|c| c.iter().map(|g| g.node_types.len()))
            .max()
            .unwrap_or(0)
            .max(1);
        let mut host = Host {
            edges: vec![Vec::new(); Relation::COUNT],
            edge_attributes: vec![Vec::new(); Relation::COUNT],
            ..Host::default()
        };
        let (mut node_counts, mut node_offsets) = (Vec::new(), Vec::new());
        let mut new_graph = |host: &mut Host, frame: Option<&GraphTensors>| {
            let g = node_counts.len();
            node_offsets.push(host.node_graph.len());
            node_counts.push(frame.map_or(0, |f| f.node_types.len()));
            if let Some(frame) = frame {
                host.add_graph(g, n_max, frame);
            }
            g
        };
        let mut frame_graph = Vec::with_capacity(clips.len() * t_max);
        let mut shared_empty = None;
        for clip in clips {
            for t in 0..t_max {
                let Some(frame) = clip.get(t) else {
                    let g = match share {
                        Some(_) => *shared_empty.get_or_insert_with(|| new_graph(&mut host, None)),
                        None => new_graph(&mut host, None),
                    };
                    frame_graph.push(g);
                    continue;
                };
                let repeat = match share {
                    Some(kinematics) => t > 0 && same_graph(&clip[t - 1], frame, kinematics),
                    None => false,
                };
                let g = match frame_graph.last() {
                    Some(&previous) if repeat => previous,
                    _ => new_graph(&mut host, Some(frame)),
                };
                frame_graph.push(g);
            }
        }
        let graphs = node_counts.len();
        let n = host.node_graph.len();
        let edges = host.edge_blocks(n);
        let (e, blocks) = (edges.src.len(), edges.relation.len());
        let slots = edges.slot_dst.len();
        let mut slot_empty = vec![true; graphs * n_max];
        for &s in &host.node_slot {
            slot_empty[s as usize] = false;
        }
        let frame_mask: Vec<f32> = lengths
            .iter()
            .flat_map(|&len| (0..t_max).map(move |t| if t < len { 1.0 } else { 0.0 }))
            .collect();
        let last: Vec<i64> = lengths.iter().map(|&len| len as i64 - 1).collect();
        let statistics: Vec<f32> = clips.iter().flat_map(|c| kinematic_statistics(c)).collect();
        let ints = |v: Vec<i64>, len: usize| Tensor::<1, Int>::from_data(TensorData::new(v, [len]), device);
        let layout = BatchLayout {
            clips: clips.len(),
            t_max,
            n_max,
            lengths,
            node_counts,
            node_offsets,
            frame_graph,
        };
        let own_graphs = layout.frame_graph.iter().enumerate().all(|(f, &g)| f == g);
        GraphBatch {
            features: Tensor::from_data(TensorData::new(host.features, [n, NodeType::COUNT]), device),
            kinematics: Tensor::from_data(TensorData::new(host.kinematics, [n, KINEMATIC_FEATURES]), device),
            node_attributes: Tensor::from_data(TensorData::new(host.node_attributes, [n, NODE_ATTRIBUTES]), device),
            edge_attributes: Tensor::from_data(TensorData::new(edges.attributes, [e, EDGE_ATTRIBUTES]), device),
            edge_relation: ints(edges.edge_relation, e),
            src: ints(edges.src, e),
            edge_weight: Tensor::from_data(TensorData::new(edges.weight, [e, 1]), device),
            edge_slot: ints(edges.slot, e),
            edge_dst: ints(edges.dst, e),
            edge_src_relation: ints(edges.src_relation, e),
            slot_dst: ints(edges.slot_dst, slots),
            block_relation: ints(edges.relation, blocks),
            block_fill: ints(edges.fill, blocks),
            edge_blocks: blocks,
            block_size: edges.block_size,
            node_graph: ints(host.node_graph, n),
            node_slot: ints(host.node_slot, n),
            node_local: Tensor::from_data(TensorData::new(host.node_local, [n]), device),
            slot_empty: Tensor::from_data(TensorData::new(slot_empty, [graphs, n_max]), device),
            frame_mask: Tensor::from_data(TensorData::new(frame_mask, [clips.len(), t_max]), device),
            last_frame: ints(last, clips.len()),
            kinematic_statistics: Tensor::from_data(TensorData::new(statistics, [clips.len(), STATISTICS_LEN]), device),
            frame_graph: (!own_graphs).then(|| {
                let slots = layout.frame_graph.len();
                ints(layout.frame_graph.iter().map(|&g| g as i64).collect(), slots)
            }),
            output_node: (!own_graphs).then(|| {
                let nodes: Vec<i64> = layout
                    .frame_graph
                    .iter()
                    .flat_map(|&g| {
                        let start = layout.node_offsets[g] as i64;
                        start..start + layout.node_counts[g] as i64
                    })
                    .collect();
                let len = nodes.len();
                ints(nodes, len)
            }),
            layout,
        }
    }

    /// The row of per-graph `x` (`[G, D]`) for every frame slot: `[B * T_max, D]`.
    pub fn per_frame(&self, x: Tensor<2>) -> Tensor<2> {
        match &self.frame_graph {
            Some(graph) => x.select(0, graph.clone()),
            None => x,
        }
    }

    /// Per-node `x` (`[N]`) as the model outputs it, every frame's nodes in slot order.
    pub fn per_output_node(&self, x: Tensor<1>) -> Tensor<1> {
        match &self.output_node {
            Some(node) => x.select(0, node.clone()),
            None => x,
        }
    }

    /// Number of nodes in the batch.
    pub fn num_nodes(&self) -> usize {
        self.features.dims()[0]
    }

    /// Number of edges in the batch.
    pub fn num_edges(&self) -> usize {
        self.src.dims()[0]
    }

    /// Number of graphs (`clips * t_max`, or fewer where repeats are shared).
    pub fn num_graphs(&self) -> usize {
        self.layout.node_counts.len()
    }

    /// Device of the batch's tensors.
    pub fn device(&self) -> Device {
        self.features.device()
    }
}

impl Host {
    /// Appends one frame graph as graph `g`.
    fn add_graph(&mut self, g: usize, n_max: usize, frame: &GraphTensors) {
        let base = self.node_graph.len() as i64;
        let n = frame.node_types.len();
        assert_eq!(frame.kinematics.len(), n, "one kinematics row per node");
        self.kinematics.extend(frame.kinematics.iter().flatten());
        match frame.node_attributes.len() {
            0 => self
                .node_attributes
                .extend(std::iter::repeat_n(0.0, n * NODE_ATTRIBUTES)),
            rows => {
                assert_eq!(rows, n, "one attribute row per node");
                self.node_attributes.extend(frame.node_attributes.iter().flatten());
            }
        }
        for (local, &ty) in frame.node_types.iter().enumerate() {
            assert!((ty as usize) < NodeType::COUNT, "node type id {ty} out of range");
            let mut one_hot = [0.0; NodeType::COUNT];
            one_hot[ty as usize] = 1.0;
            self.features.extend_from_slice(&one_hot);
            self.node_graph.push(g as i64);
            self.node_slot.push((g * n_max + local) as i64);
            self.node_local.push(local as f32);
        }
        assert!(frame.edges.len() <= Relation::COUNT, "too many relations");
        for (r, edges) in frame.edges.iter().enumerate() {
            for &(s, d) in edges {
                assert!((s as usize) < n && (d as usize) < n, "edge ({s}, {d}) out of range");
                self.edges[r].push((base + s as i64, base + d as i64));
            }
            match frame.edge_attributes.get(r) {
                Some(rows) => {
                    assert_eq!(rows.len(), edges.len(), "one attribute row per edge");
                    self.edge_attributes[r].extend_from_slice(rows);
                }
                None => {
                    let zeros = std::iter::repeat_n([0.0; EDGE_ATTRIBUTES], edges.len());
                    self.edge_attributes[r].extend(zeros);
                }
            }
        }
    }

    /// Lays the per-relation edges out in blocks of (destination, relation) slots.
    fn edge_blocks(&self, n: usize) -> EdgeBlocks {
        let mut slot_of = vec![usize::MAX; n];
        let pairs: Vec<Vec<i64>> = self
            .edges
            .iter()
            .map(|edges| {
                let mut dsts = Vec::new();
                for &(_, d) in edges {
                    if slot_of[d as usize] == usize::MAX {
                        slot_of[d as usize] = dsts.len();
                        dsts.push(d);
                    }
                }
                dsts.iter().for_each(|&d| slot_of[d as usize] = usize::MAX);
                dsts
            })
            .collect();
        let c = block_size(&pairs.iter().map(Vec::len).collect::<Vec<_>>());
        let mut out = EdgeBlocks {
            block_size: c,
            ..EdgeBlocks::default()
        };
        let mut degree = vec![0u32; n];
        for (r, (edges, dsts)) in self.edges.iter().zip(&pairs).enumerate() {
            let base = out.slot_dst.len();
            for (k, &d) in dsts.iter().enumerate() {
                slot_of[d as usize] = base + k;
            }
            for &(_, d) in edges {
                degree[d as usize] += 1;
            }
            out.attributes.extend(self.edge_attributes[r].iter().flatten());
            out.edge_relation.extend(std::iter::repeat_n(r as i64, edges.len()));
            for &(s, d) in edges {
                out.src.push(s);
                out.dst.push(d);
                out.src_relation.push(s * Relation::COUNT as i64 + r as i64);
                out.weight.push(1.0 / degree[d as usize] as f32);
                out.slot.push(slot_of[d as usize] as i64);
            }
            for &(_, d) in edges {
                degree[d as usize] = 0;
            }
            let blocks = dsts.len().div_ceil(c);
            out.slot_dst.extend(dsts);
            out.slot_dst.extend(std::iter::repeat_n(0, blocks * c - dsts.len()));
            out.relation.extend(std::iter::repeat_n(r as i64, blocks));
            out.fill.extend((0..blocks).map(|k| (dsts.len() - k * c).min(c) as i64));
        }
        out
    }
}

/// Edges and slot blocks, as built by [`Host::edge_blocks`].
#[derive(Default)]
struct EdgeBlocks {
    attributes: Vec<f32>,
    edge_relation: Vec<i64>,
    src: Vec<i64>,
    dst: Vec<i64>,
    src_relation: Vec<i64>,
    weight: Vec<f32>,
    slot: Vec<i64>,
    slot_dst: Vec<i64>,
    relation: Vec<i64>,
    fill: Vec<i64>,
    block_size: usize,
}

/// The scaled kinematic statistics of a clip's frames ([`scaled_statistics`]); zeros unless
/// every frame carries its [`GraphTensors::frame`].
pub fn kinematic_statistics(frames: &[GraphTensors]) -> Vec<f32> {
    match frames.iter().map(|g| g.frame).collect::<Option<Vec<_>>>() {
        Some(frames) => scaled_statistics(&frames),
        None => vec![0.0; STATISTICS_LEN],
    }
}

/// Whether frame `b` has the graph of frame `a` as the model sees it (the continuous features
/// only if read).
fn same_graph(a: &GraphTensors, b: &GraphTensors, continuous: bool) -> bool {
    let same_continuous = || {
        a.kinematics == b.kinematics && a.node_attributes == b.node_attributes && a.edge_attributes == b.edge_attributes
    };
    a.node_types == b.node_types && a.edges == b.edges && (!continuous || same_continuous())
}

/// Cost of one block's weight copy, in padded slot rows (both scale with `d_in * d_out`).
const BLOCK_COST: usize = 8;

/// The power-of-two block size that minimises padded rows plus block overhead for slot `counts`.
pub fn block_size(counts: &[usize]) -> usize {
    let cost = |c: usize| -> usize { counts.iter().map(|&e| e.div_ceil(c) * (c + BLOCK_COST)).sum() };
    (0..=12).map(|p| 1usize << p).min_by_key(|&c| (cost(c), c)).unwrap_or(1)
}
