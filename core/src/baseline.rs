//! Baselines to measure models against. Two are hand-made, one number per clip turned into a
//! classifier by one threshold fitted on training clips (no learning beyond that threshold):
//! - from the frames: the closest the ego came, bumper to bumper, to a vehicle in its lane corridor;
//! - from the scene graphs (what the model sees): the closest distance relation between the ego
//!   and a vehicle that shares one of its lanes.
//!
//! Three are learned: a logistic regression ([`logistic`]) on a fixed-length profile of the
//! distance relations in the clip's scene graphs ([`relation_profile`]), a yardstick for what a
//! simple learner gets out of the same graphs, and the same on the clip's kinematic statistics
//! ([`crate::kinematics`]: gaps, closing speeds, time-to-collision), what it gets out of the
//! frames themselves; and gradient-boosted trees ([`boosted`], with the `train` feature) on the
//! kinematic statistics, a stronger learner on them (which also fits the model's own trees).
//! And one from pixels ([`pixel`], with the `train` feature): a DeepTL-style CNN + LSTM on
//! bird's-eye rasters of the frames, the kind of model the paper compares against.

use crate::clip::Clip;
use crate::config::GraphConfig;
use crate::graph::GraphTensors;
use crate::kinematics::CORRIDOR_LANE_WIDTHS;
use crate::metrics::Confusion;
use crate::vocab::{NodeType, Relation};

#[cfg(feature = "train")]
pub mod boosted;
pub mod logistic;
#[cfg(feature = "train")]
pub mod pixel;
pub mod relation_profile;

/// Strength of the logistic baselines' L2 penalty on the standardised inputs' weights: picked
/// from four tried (0.003, 0.01, 0.03, 0.1) on `1043-syn`'s splits (AUC 0.822–0.833).
pub const LOGISTIC_L2: f64 = 0.03;
/// Metres over which the baseline's risk falls from about 0.73 to 0.27 around the threshold.
const SOFTNESS_M: f64 = 1.0;

/// The smallest bumper-to-bumper gap (m, ≥ 0) between the ego and any vehicle in its lane
/// corridor over the clip's frames; infinite when no vehicle was ever in it.
pub fn min_corridor_gap_m(clip: &Clip) -> f64 {
    let corridor = CORRIDOR_LANE_WIDTHS * clip.lane_width_m;
    let mut min = f64::INFINITY;
    for frame in &clip.frames {
        let Some(ego) = frame.object(&clip.ego_id) else {
            continue;
        };
        for other in frame.objects.iter().filter(|o| o.id != ego.id) {
            if (other.y - ego.y).abs() < corridor {
                let gap = (other.x - ego.x).abs() - (other.length + ego.length) / 2.0;
                min = min.min(gap.max(0.0));
            }
        }
    }
    min
}

/// Which vehicles [`closest_relation_m`] looks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Vehicles {
    /// Only those that `is_in` one of the ego's lanes.
    SharingALane,
    /// Every vehicle related to the ego.
    All,
}

/// The upper bound (m, centre to centre) of the closest distance relation between the ego (node 0)
/// and one of `vehicles`, over the clip's graphs; infinite when there was none within `visible`.
///
/// Only what the scene graphs say: distance bins and lane membership, no positions.
pub fn closest_relation_m(graphs: &[GraphTensors], config: &GraphConfig, vehicles: Vehicles) -> f64 {
    let bounds = config.thresholds.as_array();
    let mut min = f64::INFINITY;
    for graph in graphs {
        let lanes = ego_lanes(graph);
        let counts = |v: u32| vehicles == Vehicles::All || shares_a_lane(graph, v, &lanes);
        for (relation, bound) in Relation::DISTANCE.into_iter().zip(bounds) {
            if graph.edges[relation.id()]
                .iter()
                .any(|&(s, d)| d == 0 && s != 0 && counts(s))
            {
                min = min.min(bound);
                break;
            }
        }
    }
    min
}

/// The lane nodes the ego (node 0) `is_in`.
fn ego_lanes(graph: &GraphTensors) -> Vec<u32> {
    let is_lane = |n: u32| graph.node_types[n as usize] == NodeType::Lane.id() as u32;
    graph.edges[Relation::IsIn.id()]
        .iter()
        .filter(|&&(s, d)| s == 0 && is_lane(d))
        .map(|&(_, d)| d)
        .collect()
}

/// Whether node `v` `is_in` one of `lanes`.
fn shares_a_lane(graph: &GraphTensors, v: u32, lanes: &[u32]) -> bool {
    graph.edges[Relation::IsIn.id()]
        .iter()
        .any(|&(s, d)| s == v && lanes.contains(&d))
}

/// The value (gap or distance, m) below which a baseline calls a clip risky.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GapThreshold {
    /// Threshold in metres.
    pub metres: f64,
}

impl GapThreshold {
    /// The threshold with the best balanced accuracy on training clips' values and labels (the
    /// midpoint between neighbouring values; the smallest such value on ties).
    pub fn fit(gaps: &[f64], labels: &[u8]) -> Self {
        let mut sorted: Vec<f64> = gaps.iter().copied().filter(|g| g.is_finite()).collect();
        sorted.sort_by(f64::total_cmp);
        sorted.dedup();
        let candidates = sorted.windows(2).map(|w| (w[0] + w[1]) / 2.0);
        let balanced = |t: f64| Confusion::of_predictions(labels, gaps.iter().map(|&g| g < t)).balanced_accuracy();
        let best = candidates.fold((0.0, f64::NEG_INFINITY), |best, t| {
            let score = balanced(t);
            if score > best.1 { (t, score) } else { best }
        });
        Self { metres: best.0 }
    }

    /// A risk in (0, 1) that falls as the value grows and crosses 0.5 at the threshold.
    pub fn risk(&self, gap: f64) -> f32 {
        if gap.is_infinite() {
            return 0.0;
        }
        (1.0 / (1.0 + ((gap - self.metres) / SOFTNESS_M).exp())) as f32
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn the_threshold_separates_close_calls_from_wide_gaps() {
        let gaps = [0.5, 1.0, 2.0, 8.0, 9.0, 12.0, f64::INFINITY];
        let labels = [1, 1, 1, 0, 0, 0, 0];
        let fitted = GapThreshold::fit(&gaps, &labels);
        assert_eq!(fitted.metres, 5.0);
        assert!(fitted.risk(2.0) > 0.5 && fitted.risk(8.0) < 0.5);
        assert!(fitted.risk(0.0) > fitted.risk(1.0), "closer is riskier");
        assert_eq!(fitted.risk(f64::INFINITY), 0.0);
    }

    #[test]
    fn only_vehicles_in_the_corridor_count() {
        let line = r#"{"clip_id":"c","source":"test","fps":10,"lane_width_m":3.5,"lanes":[{"id":0,"y_center_m":0},{"id":1,"y_center_m":3.5}],"ego_id":"ego","frames":[
            {"t":0,"objects":[
                {"id":"ego","class":"car","x":0,"y":0,"heading":0,"speed":20,"length":4,"width":2,"lane_id":0},
                {"id":"ahead","class":"car","x":14,"y":0.4,"heading":0,"speed":18,"length":4,"width":2,"lane_id":0},
                {"id":"beside","class":"car","x":5,"y":3.5,"heading":0,"speed":20,"length":4,"width":2,"lane_id":1}]},
            {"t":0.1,"objects":[
                {"id":"ego","class":"car","x":2,"y":1.5,"heading":0,"speed":20,"length":4,"width":2,"lane_id":0},
                {"id":"ahead","class":"car","x":15.8,"y":0.4,"heading":0,"speed":18,"length":4,"width":2,"lane_id":0},
                {"id":"beside","class":"car","x":7,"y":3.5,"heading":0,"speed":20,"length":4,"width":2,"lane_id":1}]}]}"#
            .replace('\n', "");
        let clip = crate::parse_clip_line("test", 1, &line).unwrap();
        // Frame 0: only "ahead" (gap 10 m) is in the corridor (3.15 m); in frame 1 the ego has moved
        // to y = 1.5, 2 m from "beside", which joins with a gap of 5 - 4 = 1 m.
        assert!((min_corridor_gap_m(&clip) - 1.0).abs() < 1e-9);
    }

    /// The ego (node 0), a car in its lane (1), a closer car in the next lane (2), lanes 3 and 4.
    pub(super) fn two_lane_graph(car_lane: u32) -> GraphTensors {
        let mut edges = vec![Vec::new(); Relation::COUNT];
        edges[Relation::Near.id()] = vec![(1, 0), (0, 1)];
        edges[Relation::SuperNear.id()] = vec![(2, 0), (0, 2)];
        edges[Relation::IsIn.id()] = vec![(0, 3), (1, 3), (2, car_lane)];
        let (car, lane) = (NodeType::Car.id() as u32, NodeType::Lane.id() as u32);
        GraphTensors {
            node_types: vec![NodeType::Ego.id() as u32, car, car, lane, lane],
            kinematics: vec![[0.0; 4]; 5],
            edges,
            node_attributes: Vec::new(),
            edge_attributes: Vec::new(),
            frame: None,
        }
    }

    #[test]
    fn only_vehicles_sharing_a_lane_with_the_ego_count() {
        let config = GraphConfig::paper();
        let t = config.thresholds;
        let closest = |graphs: &[GraphTensors]| closest_relation_m(graphs, &config, Vehicles::SharingALane);
        let beside = two_lane_graph(4);
        assert_eq!(closest(std::slice::from_ref(&beside)), t.near);
        assert_eq!(
            closest_relation_m(std::slice::from_ref(&beside), &config, Vehicles::All),
            t.super_near,
            "every vehicle counts with `All`"
        );
        let both = [beside, two_lane_graph(3)];
        assert_eq!(closest(&both), t.super_near, "the closest frame wins");
        let mut alone = two_lane_graph(4);
        alone.edges[Relation::IsIn.id()].retain(|&(s, _)| s != 1);
        assert_eq!(closest(&[alone]), f64::INFINITY);
    }
}
