//! Scene-graph extraction: one directed multi-relational graph per frame, as in the paper.
//!
//! Node order is fixed: the ego, the other objects within `visible` in frame order, then
//! `Left Lane`, `Middle Lane`, `Right Lane` and `Road`. Edges are "subject REL object".

use petgraph::graph::{DiGraph, NodeIndex};
use serde::Serialize;

mod attributes;

use attributes::{Motion, Vehicle, node_attributes, pair_attributes, wrap_angle};

use crate::clip::{Clip, Object};
use crate::config::{GraphConfig, LaneMode, PairMode};
use crate::kinematics::{FrameKinematics, frame_kinematics};
use crate::vocab::{NodeType, Relation};

/// Names of the three lane nodes, left to right, relative to the ego's lane.
pub const LANE_NODE_NAMES: [&str; 3] = ["Left Lane", "Middle Lane", "Right Lane"];
/// Name of the road node.
pub const ROAD_NODE_NAME: &str = "Road";

/// Angles this close (degrees) to a multiple of 45° are snapped onto it, so that objects placed
/// exactly on a sector boundary fall deterministically into the sector that starts there.
const SECTOR_SNAP_DEG: f64 = 1e-9;

/// A scene-graph node: its type and the object id (or lane/road name) it stands for.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Node {
    /// The node type.
    #[serde(rename = "type")]
    pub kind: NodeType,
    /// Object id for vehicles, `Left Lane` ... for lanes, `Road` for the road.
    pub id: String,
}

/// Why a frame has no scene graph.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GraphError {
    /// The ego is not among the frame's objects.
    #[error("clip {clip}: frame {frame}: ego {ego:?} is missing")]
    EgoMissing {
        /// Clip id.
        clip: String,
        /// Frame index.
        frame: usize,
        /// Ego id.
        ego: String,
    },
    /// No frame with that index.
    #[error("clip {clip}: no frame {frame} (it has {count})")]
    NoSuchFrame {
        /// Clip id.
        clip: String,
        /// Requested frame index.
        frame: usize,
        /// Number of frames.
        count: usize,
    },
    /// The clip has no lanes, so the ego's lane is undefined.
    #[error("clip {0}: has no lanes")]
    NoLanes(String),
}

/// Kinematic features per node: `[Δx / 25 m, Δy / lane width, Δspeed / 10 m/s, Δheading (rad)]`
/// of the object relative to the ego (zero for the ego itself, the lanes and the road).
pub const KINEMATIC_FEATURES: usize = 4;
/// Scale of the longitudinal offset in the kinematic features (the paper's far-distance bound).
const KINEMATIC_DISTANCE_M: f64 = 25.0;
/// Scale of the speed difference in the kinematic features.
const KINEMATIC_SPEED_MS: f64 = 10.0;

/// Continuous attributes of every node with [`GraphConfig::attributes`], each divided by its
/// [`AttributeScales`] entry: `[speed, longitudinal acceleration, lateral velocity, heading (rad),
/// offset from the nearest lane centre, length, width]` (zero for lanes and the road). The
/// acceleration and lateral velocity are central differences over the neighbouring frames (one
/// side at a clip's ends, zero in a one-frame clip), so every frame's values are defined.
pub const NODE_ATTRIBUTES: usize = 7;
/// Continuous attributes of every relation between two vehicles "s REL o" with
/// [`GraphConfig::attributes`] (zero on `is_in`), s as seen from o, each divided by its scale:
/// `[Δx, bumper gap along the road, Δy, footprint gap across the road, closing speed along,
/// closing speed across, time-to-collision (capped), TTC undefined (not closing), time headway
/// of the follower (capped), headway undefined, relative heading (rad), footprints overlap
/// laterally]`.
pub const EDGE_ATTRIBUTES: usize = 12;

/// The scene graph of one frame.
#[derive(Debug, Clone)]
pub struct SceneGraph {
    /// The petgraph graph; node weights are [`Node`], edge weights [`Relation`].
    pub graph: DiGraph<Node, Relation>,
    /// Kinematic features of every node, in node order (see [`KINEMATIC_FEATURES`]).
    pub kinematics: Vec<[f32; KINEMATIC_FEATURES]>,
    /// [`NODE_ATTRIBUTES`] of every node in node order; empty without [`GraphConfig::attributes`].
    pub node_attributes: Vec<[f32; NODE_ATTRIBUTES]>,
    /// [`EDGE_ATTRIBUTES`] of every edge in insertion order; empty without attributes.
    pub edge_attributes: Vec<[f32; EDGE_ATTRIBUTES]>,
    /// What the frame says about the ego's surroundings, for the clip's kinematic statistics; `None` without
    /// attributes.
    pub frame: Option<FrameKinematics>,
}

/// A tensor-ready view of a scene graph: node type ids, kinematic features and one edge list per
/// relation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraphTensors {
    /// `NodeType::id()` of every node, in node order.
    pub node_types: Vec<u32>,
    /// Kinematic features of every node, in node order.
    pub kinematics: Vec<[f32; KINEMATIC_FEATURES]>,
    /// `edges[r]` lists the (subject, object) node indices of relation id `r`.
    pub edges: Vec<Vec<(u32, u32)>>,
    /// [`NODE_ATTRIBUTES`] of every node; empty without [`GraphConfig::attributes`].
    pub node_attributes: Vec<[f32; NODE_ATTRIBUTES]>,
    /// `edge_attributes[r][k]` belongs to `edges[r][k]`; empty without attributes.
    pub edge_attributes: Vec<Vec<[f32; EDGE_ATTRIBUTES]>>,
    /// The frame's ego kinematics ([`SceneGraph::frame`]); `None` without attributes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame: Option<FrameKinematics>,
}

/// One edge as written by `scenerisk graph --format json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct EdgeView {
    /// Subject node index.
    pub src: usize,
    /// Object node index.
    pub dst: usize,
    /// Relation name.
    pub relation: &'static str,
    /// Relation id.
    pub relation_id: usize,
}

/// One node as written by `scenerisk graph --format json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct NodeView {
    /// Node index.
    pub index: usize,
    /// Object id or lane/road name.
    pub id: String,
    /// Node type name.
    #[serde(rename = "type")]
    pub kind: &'static str,
}

/// A frame's graph in the JSON shape of `scenerisk graph`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct GraphView {
    /// Clip id.
    pub clip_id: String,
    /// Frame index within the clip.
    pub frame: usize,
    /// Nodes in index order.
    pub nodes: Vec<NodeView>,
    /// Edges in insertion order.
    pub edges: Vec<EdgeView>,
}

impl SceneGraph {
    /// Builds the graph of frame `frame` of `clip`.
    pub fn of_frame(clip: &Clip, frame: usize, config: &GraphConfig) -> Result<Self, GraphError> {
        let count = clip.frames.len();
        if frame >= count {
            return Err(GraphError::NoSuchFrame {
                clip: clip.clip_id.clone(),
                frame,
                count,
            });
        }
        build(clip, frame, config).ok_or_else(|| {
            if clip.lanes.is_empty() {
                GraphError::NoLanes(clip.clip_id.clone())
            } else {
                GraphError::EgoMissing {
                    clip: clip.clip_id.clone(),
                    frame,
                    ego: clip.ego_id.clone(),
                }
            }
        })
    }

    /// Builds the graphs of every frame of `clip`.
    pub fn of_clip(clip: &Clip, config: &GraphConfig) -> Result<Vec<Self>, GraphError> {
        (0..clip.frames.len())
            .map(|f| Self::of_frame(clip, f, config))
            .collect()
    }

    /// Every edge as (subject index, object index, relation), in insertion order.
    pub fn edges(&self) -> impl Iterator<Item = (usize, usize, Relation)> + '_ {
        self.graph
            .raw_edges()
            .iter()
            .map(|e| (e.source().index(), e.target().index(), e.weight))
    }

    /// The edges as (subject id, relation name, object id) triples, for tests and reports.
    pub fn triples(&self) -> Vec<(String, &'static str, String)> {
        let name = |i: usize| self.graph[NodeIndex::new(i)].id.clone();
        self.edges().map(|(s, d, r)| (name(s), r.name(), name(d))).collect()
    }

    /// The tensor-ready view for the model.
    pub fn tensors(&self) -> GraphTensors {
        let node_types = self.graph.node_weights().map(|n| n.kind.id() as u32).collect();
        let mut edges = vec![Vec::new(); Relation::COUNT];
        let with_attributes = !self.node_attributes.is_empty();
        let mut edge_attributes = vec![Vec::new(); if with_attributes { Relation::COUNT } else { 0 }];
        for (k, (s, d, r)) in self.edges().enumerate() {
            edges[r.id()].push((s as u32, d as u32));
            if with_attributes {
                edge_attributes[r.id()].push(self.edge_attributes[k]);
            }
        }
        GraphTensors {
            node_types,
            kinematics: self.kinematics.clone(),
            edges,
            node_attributes: self.node_attributes.clone(),
            edge_attributes,
            frame: self.frame,
        }
    }

    /// The JSON shape written by `scenerisk graph`.
    pub fn view(&self, clip_id: &str, frame: usize) -> GraphView {
        let nodes = self
            .graph
            .node_weights()
            .enumerate()
            .map(|(index, n)| NodeView {
                index,
                id: n.id.clone(),
                kind: n.kind.name(),
            })
            .collect();
        let edges = self
            .edges()
            .map(|(src, dst, r)| EdgeView {
                src,
                dst,
                relation: r.name(),
                relation_id: r.id(),
            })
            .collect();
        GraphView {
            clip_id: clip_id.to_owned(),
            frame,
            nodes,
            edges,
        }
    }

    /// Graphviz DOT text, with `name` as the graph's name.
    pub fn to_dot(&self, name: &str) -> String {
        let mut out = format!("digraph {} {{\n", dot_quote(name));
        for (i, n) in self.graph.node_weights().enumerate() {
            out.push_str(&format!(
                "  n{i} [label={} type={}];\n",
                dot_quote(&n.id),
                n.kind.name()
            ));
        }
        for (s, d, r) in self.edges() {
            out.push_str(&format!("  n{s} -> n{d} [label={}];\n", r.name()));
        }
        out.push_str("}\n");
        out
    }
}

/// A DOT string literal.
fn dot_quote(text: &str) -> String {
    format!("\"{}\"", text.replace('\\', "\\\\").replace('"', "\\\""))
}

/// The first distance relation whose threshold holds, if any.
pub fn distance_relation(distance: f64, config: &GraphConfig) -> Option<Relation> {
    let thresholds = config.thresholds.as_array();
    Relation::DISTANCE
        .into_iter()
        .zip(thresholds)
        .find(|&(_, t)| distance <= t)
        .map(|(r, _)| r)
}

/// The directional relation of a point at offset (`dx`, `dy`) from a reference with `heading`.
pub fn direction_relation(heading: f64, dx: f64, dy: f64) -> Relation {
    let mut degrees = (dy.atan2(dx) - heading).to_degrees().rem_euclid(360.0);
    let boundary = (degrees / 45.0).round() * 45.0;
    if (degrees - boundary).abs() < SECTOR_SNAP_DEG {
        degrees = boundary % 360.0;
    }
    Relation::DIRECTION[((degrees / 45.0) as usize).min(7)]
}

/// Incrementally fills a frame's graph.
struct Builder<'a> {
    graph: DiGraph<Node, Relation>,
    config: &'a GraphConfig,
    /// One row per edge, with attributes.
    edge_attributes: Vec<[f32; EDGE_ATTRIBUTES]>,
}

impl Builder<'_> {
    /// Adds the edge `s rel o` with its attributes (when the configuration has them).
    fn add(&mut self, s: NodeIndex, o: NodeIndex, rel: Relation, attributes: [f32; EDGE_ATTRIBUTES]) {
        self.graph.add_edge(s, o, rel);
        if self.config.attributes.is_some() {
            self.edge_attributes.push(attributes);
        }
    }

    /// The attributes of `s REL o` (zero without attributes).
    fn pair(&self, s: &Vehicle, o: &Vehicle) -> [f32; EDGE_ATTRIBUTES] {
        match &self.config.attributes {
            Some(scales) => pair_attributes(s, o, scales),
            None => [0.0; EDGE_ATTRIBUTES],
        }
    }

    /// Adds `part is_in whole` (and its reverse with `is_in_both_ways`).
    fn is_in(&mut self, part: NodeIndex, whole: NodeIndex) {
        self.add(part, whole, Relation::IsIn, [0.0; EDGE_ATTRIBUTES]);
        if self.config.is_in_both_ways {
            self.add(whole, part, Relation::IsIn, [0.0; EDGE_ATTRIBUTES]);
        }
    }

    /// Adds `s same_lane o` and `o same_lane s`.
    fn same_lane(&mut self, a: &Vehicle, b: &Vehicle) {
        let (ab, ba) = (self.pair(a, b), self.pair(b, a));
        self.add(b.index, a.index, Relation::SameLane, ba);
        self.add(a.index, b.index, Relation::SameLane, ab);
    }

    /// Adds distance and (within `near`) directional relations in both directions.
    fn relate_pair(&mut self, a: &Vehicle, b: &Vehicle, distance: f64) {
        let Some(near_rel) = distance_relation(distance, self.config) else {
            return;
        };
        let within_near = distance <= self.config.thresholds.near;
        for (s, o) in [(b, a), (a, b)] {
            let attributes = self.pair(s, o);
            self.add(s.index, o.index, near_rel, attributes);
            if within_near {
                let (so, oo) = (s.object, o.object);
                let direction = direction_relation(oo.heading, so.x - oo.x, so.y - oo.y);
                self.add(s.index, o.index, direction, attributes);
            }
        }
    }
}

/// Builds the graph of frame `index`; `None` if the ego is missing or the clip has no lanes.
fn build(clip: &Clip, index: usize, config: &GraphConfig) -> Option<SceneGraph> {
    let frame = &clip.frames[index];
    let ego = frame.object(&clip.ego_id)?;
    let ego_lane_y = clip
        .lanes
        .iter()
        .map(|l| l.y_center_m)
        .min_by(|a, b| (a - ego.y).abs().total_cmp(&(b - ego.y).abs()))?;
    let visible = config.thresholds.visible;
    let others: Vec<(&Object, f64)> = frame
        .objects
        .iter()
        .filter(|o| o.id != ego.id)
        .map(|o| (o, (o.x - ego.x).hypot(o.y - ego.y)))
        .filter(|&(_, d)| d <= visible)
        .collect();

    let mut graph = DiGraph::with_capacity(others.len() + 5, others.len() * 8 + 8);
    let ego_index = graph.add_node(Node {
        kind: NodeType::Ego,
        id: ego.id.clone(),
    });
    let other_indices: Vec<NodeIndex> = others
        .iter()
        .map(|(o, _)| {
            graph.add_node(Node {
                kind: NodeType::of_class(o.class),
                id: o.id.clone(),
            })
        })
        .collect();
    let lane_nodes = LANE_NODE_NAMES.map(|name| {
        graph.add_node(Node {
            kind: NodeType::Lane,
            id: name.to_owned(),
        })
    });
    let road = graph.add_node(Node {
        kind: NodeType::Road,
        id: ROAD_NODE_NAME.to_owned(),
    });
    let with_motion = |node: NodeIndex, object| Vehicle {
        index: node,
        object,
        motion: match config.attributes {
            Some(_) => Motion::of(clip, index, object),
            None => Motion::default(),
        },
    };
    let ego_vehicle = with_motion(ego_index, ego);
    let other_vehicles: Vec<Vehicle> = others
        .iter()
        .zip(&other_indices)
        .map(|(&(o, _), &i)| with_motion(i, o))
        .collect();

    let mut b = Builder {
        graph,
        config,
        edge_attributes: Vec::new(),
    };
    for (&(_, distance), other) in others.iter().zip(&other_vehicles) {
        b.relate_pair(&ego_vehicle, other, distance);
    }
    if config.pairs == PairMode::All {
        for (i, a) in other_vehicles.iter().enumerate() {
            for o in other_vehicles.iter().skip(i + 1) {
                let distance = (o.object.x - a.object.x).hypot(o.object.y - a.object.y);
                b.relate_pair(a, o, distance);
            }
        }
    }
    let half_lane = clip.lane_width_m / 2.0;
    let in_lanes = |object: &Object| {
        let mut in_lane = [false; 3];
        for lane in &clip.lanes {
            let overlaps = object.y - object.width / 2.0 < lane.y_center_m + half_lane
                && object.y + object.width / 2.0 > lane.y_center_m - half_lane;
            if overlaps && let Some(slot) = relative_lane(lane.y_center_m, ego_lane_y, clip.lane_width_m, config.lanes)
            {
                in_lane[slot] = true;
            }
        }
        in_lane
    };
    let ego_lanes = in_lanes(ego);
    let mut sharing = Vec::new();
    for v in std::iter::once(&ego_vehicle).chain(&other_vehicles) {
        let in_lane = in_lanes(v.object);
        for (slot, _) in in_lane.iter().enumerate().filter(|(_, inside)| **inside) {
            b.is_in(v.index, lane_nodes[slot]);
        }
        if v.index != ego_index && in_lane.iter().zip(&ego_lanes).any(|(a, b)| *a && *b) {
            sharing.push(v);
        }
    }
    for lane in lane_nodes {
        b.is_in(lane, road);
    }
    if config.same_lane_relation {
        for other in sharing {
            b.same_lane(&ego_vehicle, other);
        }
    }
    let mut kinematics = vec![[0.0; KINEMATIC_FEATURES]];
    kinematics.extend(
        others
            .iter()
            .map(|(o, _)| relative_kinematics(ego, o, clip.lane_width_m)),
    );
    kinematics.extend([[0.0; KINEMATIC_FEATURES]; 4]);
    let node_attributes = match &config.attributes {
        Some(scales) => {
            let vehicles = std::iter::once(&ego_vehicle).chain(&other_vehicles);
            let mut rows: Vec<_> = vehicles.map(|v| node_attributes(clip, v, scales)).collect();
            rows.extend([[0.0; NODE_ATTRIBUTES]; 4]);
            rows
        }
        None => Vec::new(),
    };
    let edge_attributes = b.edge_attributes;
    let frame = config.attributes.and_then(|_| frame_kinematics(clip, index));
    Some(SceneGraph {
        graph: b.graph,
        kinematics,
        node_attributes,
        edge_attributes,
        frame,
    })
}

/// The kinematic features of `object` relative to `ego` (see [`KINEMATIC_FEATURES`]).
fn relative_kinematics(ego: &Object, object: &Object, lane_width: f64) -> [f32; KINEMATIC_FEATURES] {
    let heading = wrap_angle(object.heading - ego.heading);
    [
        (object.x - ego.x) / KINEMATIC_DISTANCE_M,
        (object.y - ego.y) / lane_width,
        (object.speed - ego.speed) / KINEMATIC_SPEED_MS,
        heading,
    ]
    .map(|v| v as f32)
}

/// 0 (left), 1 (middle) or 2 (right): where a lane centred at `y` lies relative to the ego's lane;
/// `None` for a lane beyond the adjacent ones in [`LaneMode::Adjacent`].
fn relative_lane(y: f64, ego_lane_y: f64, lane_width: f64, mode: LaneMode) -> Option<usize> {
    if mode == LaneMode::Adjacent && (y - ego_lane_y).abs() > 1.5 * lane_width {
        return None;
    }
    Some(match y.total_cmp(&ego_lane_y) {
        std::cmp::Ordering::Greater => 0,
        std::cmp::Ordering::Equal => 1,
        std::cmp::Ordering::Less => 2,
    })
}
