//! Scene-graph extraction: exact edge sets for directions, distance boundaries and lanes.

mod common;

use std::collections::BTreeSet;
use std::f64::consts::FRAC_PI_2;

use common::{car, one_frame};
use scenerisk_core::{Clip, GraphConfig, LaneMode, PairMode, SceneGraph};

const THREE_LANES: [f64; 3] = [3.5, 0.0, -3.5];

type Triple = (String, &'static str, String);

/// The edge set of frame 0 under the paper preset.
fn edges(clip: &Clip) -> BTreeSet<Triple> {
    edges_with(clip, &GraphConfig::paper())
}

fn edges_with(clip: &Clip, config: &GraphConfig) -> BTreeSet<Triple> {
    SceneGraph::of_frame(clip, 0, config)
        .unwrap()
        .triples()
        .into_iter()
        .collect()
}

fn set(triples: &[(&str, &'static str, &str)]) -> BTreeSet<Triple> {
    triples
        .iter()
        .map(|&(s, r, o)| (s.to_owned(), r, o.to_owned()))
        .collect()
}

/// The lane-to-road edges every graph has.
const LANES_IN_ROAD: [(&str, &str, &str); 3] = [
    ("Left Lane", "is_in", "Road"),
    ("Middle Lane", "is_in", "Road"),
    ("Right Lane", "is_in", "Road"),
];

#[test]
fn eight_compass_positions_get_their_sector_both_ways() {
    // (other's sector relative to the ego, ego's sector relative to the other, other's lane)
    let table = [
        ("front_left", "rear_right", Some("Middle Lane")),
        ("left_front", "right_rear", Some("Left Lane")),
        ("left_rear", "right_front", None),
        ("rear_left", "front_right", Some("Left Lane")),
        ("rear_right", "front_left", Some("Middle Lane")),
        ("right_rear", "left_front", Some("Right Lane")),
        ("right_front", "left_rear", None),
        ("front_right", "rear_left", Some("Right Lane")),
    ];
    for (k, (seen_from_ego, seen_from_other, lane)) in table.into_iter().enumerate() {
        let angle = (k as f64 * 45.0).to_radians();
        let (x, y) = (8.0 * angle.cos(), 8.0 * angle.sin());
        let clip = one_frame(&THREE_LANES, vec![car("ego", 0.0, 0.0), car("c", x, y)]);
        let mut expected = vec![
            ("c", "very_near", "ego"),
            ("c", seen_from_ego, "ego"),
            ("ego", "very_near", "c"),
            ("ego", seen_from_other, "c"),
            ("ego", "is_in", "Middle Lane"),
        ];
        expected.extend(lane.map(|l| ("c", "is_in", l)));
        expected.extend(LANES_IN_ROAD);
        assert_eq!(edges(&clip), set(&expected), "compass position {k} ({x:.3}, {y:.3})");
    }
}

#[test]
fn sectors_follow_the_reference_heading() {
    // The ego faces +y, so a car at +x is on its right; the ego is straight behind the car (heading 0).
    let mut ego = car("ego", 0.0, 0.0);
    ego.heading = FRAC_PI_2;
    let clip = one_frame(&[0.0], vec![ego, car("c", 5.0, 0.0)]);
    let got = edges(&clip);
    assert!(got.contains(&("c".into(), "right_front", "ego".into())), "{got:?}");
    assert!(got.contains(&("ego".into(), "rear_right", "c".into())), "{got:?}");
}

#[test]
fn each_distance_boundary_is_inclusive() {
    let cases = [
        (4.0, Some("near_collision"), true),
        (4.0001, Some("super_near"), true),
        (7.0, Some("super_near"), true),
        (7.0001, Some("very_near"), true),
        (10.0, Some("very_near"), true),
        (10.0001, Some("near"), true),
        (16.0, Some("near"), true),
        (16.0001, Some("visible"), false),
        (25.0, Some("visible"), false),
        (25.0001, None, false),
    ];
    for (distance, relation, directional) in cases {
        let clip = one_frame(&THREE_LANES, vec![car("ego", 0.0, 0.0), car("c", distance, 0.0)]);
        let mut expected = vec![("ego", "is_in", "Middle Lane")];
        if let Some(r) = relation {
            expected.extend([("c", r, "ego"), ("ego", r, "c"), ("c", "is_in", "Middle Lane")]);
        }
        if directional {
            expected.extend([("c", "front_left", "ego"), ("ego", "rear_right", "c")]);
        }
        expected.extend(LANES_IN_ROAD);
        assert_eq!(edges(&clip), set(&expected), "distance {distance}");
        let nodes = SceneGraph::of_frame(&clip, 0, &GraphConfig::paper())
            .unwrap()
            .graph
            .node_count();
        assert_eq!(nodes, if relation.is_some() { 6 } else { 5 }, "distance {distance}");
    }
}

#[test]
fn distance_is_two_dimensional() {
    // (3, 4) is exactly 5 m away: super_near, not near_collision by |dx| = 3 alone.
    let clip = one_frame(&THREE_LANES, vec![car("ego", 0.0, 0.0), car("c", 3.0, 4.0)]);
    assert!(edges(&clip).contains(&("c".into(), "super_near", "ego".into())));
}

/// The lane nodes a car at lateral `y` (width 1.8 m) is in, ego in the middle lane at y = 0.
fn lanes_of(lane_ys: &[f64], y: f64) -> BTreeSet<String> {
    lanes_with(lane_ys, y, LaneMode::Relative)
}

/// [`lanes_of`] under lane mode `lanes`.
fn lanes_with(lane_ys: &[f64], y: f64, lanes: LaneMode) -> BTreeSet<String> {
    let clip = one_frame(lane_ys, vec![car("ego", 0.0, 0.0), car("c", -20.0, y)]);
    let config = GraphConfig {
        lanes,
        ..GraphConfig::paper()
    };
    edges_with(&clip, &config)
        .into_iter()
        .filter(|(s, r, _)| s == "c" && *r == "is_in")
        .map(|(_, _, o)| o)
        .collect()
}

fn names(list: &[&str]) -> BTreeSet<String> {
    list.iter().map(|s| s.to_string()).collect()
}

#[test]
fn straddling_vehicles_are_in_both_lanes() {
    assert_eq!(lanes_of(&THREE_LANES, 1.75), names(&["Left Lane", "Middle Lane"]));
    assert_eq!(lanes_of(&THREE_LANES, -1.0), names(&["Middle Lane", "Right Lane"]));
    // Footprint [1.75, 3.55] only touches the middle lane's edge at 1.75: not in it.
    assert_eq!(lanes_of(&THREE_LANES, 2.65), names(&["Left Lane"]));
    // Off the carriageway entirely.
    assert_eq!(lanes_of(&THREE_LANES, 8.0), names(&[]));
}

#[test]
fn lanes_beyond_the_adjacent_ones_map_to_left_and_right() {
    let five = [7.0, 3.5, 0.0, -3.5, -7.0];
    assert_eq!(lanes_of(&five, 7.0), names(&["Left Lane"]));
    assert_eq!(lanes_of(&five, -7.0), names(&["Right Lane"]));
    assert_eq!(lanes_of(&five, 5.25), names(&["Left Lane"]));
}

#[test]
fn adjacent_lane_mode_leaves_the_far_lanes_out() {
    let five = [7.0, 3.5, 0.0, -3.5, -7.0];
    let adjacent = |y| lanes_with(&five, y, LaneMode::Adjacent);
    assert_eq!(adjacent(7.0), names(&[]));
    assert_eq!(adjacent(-7.0), names(&[]));
    assert_eq!(adjacent(3.5), names(&["Left Lane"]));
    assert_eq!(adjacent(-3.5), names(&["Right Lane"]));
    // Straddling the left lane and the one beyond it: only the adjacent one counts.
    assert_eq!(adjacent(5.25), names(&["Left Lane"]));
    assert_eq!(adjacent(0.0), names(&["Middle Lane"]));
}

#[test]
fn ego_lane_is_the_nearest_centre_and_the_ego_can_straddle() {
    // Ego at y = 1.5 is nearest the centre 0.0 but its footprint [0.55, 2.45] reaches the left lane.
    let clip = one_frame(&THREE_LANES, vec![car("ego", 0.0, 1.5), car("c", -20.0, 0.0)]);
    let got = edges(&clip);
    assert!(got.contains(&("ego".into(), "is_in", "Middle Lane".into())));
    assert!(got.contains(&("ego".into(), "is_in", "Left Lane".into())));
    assert!(got.contains(&("c".into(), "is_in", "Middle Lane".into())));
    // Ego in the leftmost lane: the car one lane right of it is in `Right Lane`; `Left Lane` is empty.
    let clip = one_frame(&THREE_LANES, vec![car("ego", 0.0, 3.5), car("c", -20.0, 0.0)]);
    let got = edges(&clip);
    assert!(got.contains(&("c".into(), "is_in", "Right Lane".into())));
    assert!(!got.iter().any(|(_, r, o)| *r == "is_in" && o == "Left Lane"));
}

#[test]
fn is_in_edges_run_both_ways_on_request() {
    let clip = one_frame(&THREE_LANES, vec![car("ego", 0.0, 0.0), car("c", -20.0, 3.5)]);
    let forward =
        |e: &BTreeSet<Triple>| -> BTreeSet<Triple> { e.iter().filter(|(_, r, _)| *r == "is_in").cloned().collect() };
    let one_way = forward(&edges(&clip));
    let mut expected = set(&[("ego", "is_in", "Middle Lane"), ("c", "is_in", "Left Lane")]);
    expected.extend(set(&LANES_IN_ROAD));
    assert_eq!(one_way, expected);
    let both = GraphConfig {
        is_in_both_ways: true,
        ..GraphConfig::paper()
    };
    let reversed: BTreeSet<Triple> = expected.iter().map(|(s, r, o)| (o.clone(), *r, s.clone())).collect();
    assert_eq!(forward(&edges_with(&clip, &both)), &expected | &reversed);
}

#[test]
fn same_lane_relates_the_ego_to_the_vehicles_in_its_lanes_on_request() {
    // "ahead" shares the ego's lane, "beside" is one lane left, "far" two lanes left.
    let five = [7.0, 3.5, 0.0, -3.5, -7.0];
    let objects = vec![
        car("ego", 0.0, 1.5),
        car("ahead", 12.0, 0.0),
        car("beside", -6.0, 3.5),
        car("far", 5.0, 7.0),
    ];
    let clip = one_frame(&five, objects);
    let same_lane = |config: &GraphConfig| -> BTreeSet<Triple> {
        edges_with(&clip, config)
            .into_iter()
            .filter(|(_, r, _)| *r == "same_lane")
            .collect()
    };
    assert_eq!(same_lane(&GraphConfig::paper()), BTreeSet::new(), "off by default");
    let on = GraphConfig {
        same_lane_relation: true,
        ..GraphConfig::paper()
    };
    // The ego straddles into the left lane (footprint up to 2.45 m), which "beside" is in; with
    // the paper's relative lanes "far" is in `Left Lane` too, with adjacent lanes it is in none.
    let ego_and = |ids: &[&str]| {
        let pairs: Vec<(&str, &'static str, &str)> = ids
            .iter()
            .flat_map(|id| [(*id, "same_lane", "ego"), ("ego", "same_lane", *id)])
            .collect();
        set(&pairs)
    };
    assert_eq!(same_lane(&on), ego_and(&["ahead", "beside", "far"]));
    let adjacent = GraphConfig {
        lanes: LaneMode::Adjacent,
        ..on
    };
    assert_eq!(same_lane(&adjacent), ego_and(&["ahead", "beside"]));
}

#[test]
fn ego_pairs_only_by_default_all_pairs_on_request() {
    let objects = vec![car("ego", 0.0, 0.0), car("a", 10.0, 0.0), car("b", 14.0, 0.0)];
    let clip = one_frame(&THREE_LANES, objects);
    let between = |e: &BTreeSet<Triple>| -> BTreeSet<Triple> {
        e.iter()
            .filter(|(s, r, o)| s != "ego" && o != "ego" && *r != "is_in")
            .cloned()
            .collect()
    };
    assert_eq!(between(&edges(&clip)), BTreeSet::new());
    let all = GraphConfig {
        pairs: PairMode::All,
        ..GraphConfig::paper()
    };
    let got = edges_with(&clip, &all);
    let expected = set(&[
        ("b", "near_collision", "a"),
        ("b", "front_left", "a"),
        ("a", "near_collision", "b"),
        ("a", "rear_right", "b"),
    ]);
    assert_eq!(between(&got), expected);
}

#[test]
fn feet_preset_shrinks_the_visible_range() {
    // 8 m is `very_near` in the metre preset but beyond `visible` (7.62 m) in the feet preset.
    let clip = one_frame(&THREE_LANES, vec![car("ego", 0.0, 0.0), car("c", 8.0, 0.0)]);
    let graph = SceneGraph::of_frame(&clip, 0, &GraphConfig::paper_ft()).unwrap();
    assert_eq!(graph.graph.node_count(), 5);
    let clip = one_frame(&THREE_LANES, vec![car("ego", 0.0, 0.0), car("c", 1.0, 0.0)]);
    assert!(edges_with(&clip, &GraphConfig::paper_ft()).contains(&("c".into(), "near_collision", "ego".into())));
}

#[test]
fn node_order_and_tensor_view_are_fixed() {
    let objects = vec![
        car("x", 30.0, 0.0),
        car("ego", 0.0, 0.0),
        car("b", 5.0, 3.5),
        car("a", -5.0, -3.5),
    ];
    let mut clip = one_frame(&THREE_LANES, objects);
    clip.ego_id = "ego".into();
    let graph = SceneGraph::of_frame(&clip, 0, &GraphConfig::paper()).unwrap();
    let ids: Vec<_> = graph.graph.node_weights().map(|n| n.id.as_str()).collect();
    assert_eq!(ids, ["ego", "b", "a", "Left Lane", "Middle Lane", "Right Lane", "Road"]);
    let tensors = graph.tensors();
    assert_eq!(tensors.node_types, [0, 1, 1, 6, 6, 6, 7]);
    assert_eq!(tensors.edges.len(), scenerisk_core::Relation::COUNT);
    assert_eq!(
        tensors.edges[13].len(),
        3 + 3,
        "is_in: ego, b, a, and three lanes in the road"
    );
    assert_eq!(
        tensors.edges.iter().map(Vec::len).sum::<usize>(),
        graph.graph.edge_count()
    );
}

#[test]
fn kinematic_features_are_relative_to_the_ego() {
    let mut b = car("b", 5.0, 3.5);
    (b.speed, b.heading) = (25.0, 0.1);
    let mut a = car("a", -5.0, -3.5);
    (a.speed, a.heading) = (15.0, -3.0);
    let mut ego = car("ego", 0.0, 0.0);
    ego.heading = 0.5;
    let clip = one_frame(&THREE_LANES, vec![ego, b, a]);
    let kinematics = SceneGraph::of_frame(&clip, 0, &GraphConfig::paper())
        .unwrap()
        .tensors()
        .kinematics;
    assert_eq!(kinematics.len(), 7, "ego, b, a, three lanes, road");
    let expect = [
        [0.0, 0.0, 0.0, 0.0],
        [0.2, 1.0, 0.5, -0.4],
        // -3.0 - 0.5 = -3.5 rad wraps to 2π - 3.5.
        [-0.2, -1.0, -0.5, (std::f64::consts::TAU - 3.5) as f32],
    ];
    for (row, want) in kinematics.iter().zip(&expect) {
        for (got, want) in row.iter().zip(want) {
            assert!((got - want).abs() < 1e-6, "{row:?} != {want:?}");
        }
    }
    assert!(
        kinematics[3..].iter().all(|row| *row == [0.0; 4]),
        "lanes and road carry none"
    );
}

#[test]
fn missing_frame_and_missing_ego_are_errors() {
    let clip = one_frame(&THREE_LANES, vec![car("ego", 0.0, 0.0)]);
    let err = SceneGraph::of_frame(&clip, 3, &GraphConfig::paper()).unwrap_err();
    assert_eq!(err.to_string(), "clip test: no frame 3 (it has 1)");
    let mut clip = clip;
    clip.ego_id = "nobody".into();
    let err = SceneGraph::of_frame(&clip, 0, &GraphConfig::paper()).unwrap_err();
    assert_eq!(err.to_string(), "clip test: frame 0: ego \"nobody\" is missing");
}

#[test]
fn sample_graphs_match_the_golden_file() {
    let native = common::sample_graph_lines();
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::write(
            concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/sample.graphs.jsonl"),
            &native,
        )
        .unwrap();
    }
    assert_eq!(
        native.lines().count(),
        common::SAMPLE_GRAPHS.lines().count(),
        "frame count"
    );
    for (frame, (got, want)) in native.lines().zip(common::SAMPLE_GRAPHS.lines()).enumerate() {
        assert_eq!(
            got, want,
            "frame {frame} differs; rerun with UPDATE_GOLDEN=1 if the change is intended"
        );
    }
}

#[test]
fn a_mirrored_clip_has_the_mirrored_graph() {
    let mut turned = car("c", 8.0, 2.0);
    turned.heading = 0.1;
    let objects = vec![
        car("ego", 0.0, 0.0),
        turned,
        car("d", -6.0, -3.4),
        car("e", 3.0, 5.0),
        car("ahead", 12.0, 0.0),
    ];
    let clip = one_frame(&THREE_LANES, objects);
    let mirror = clip.mirrored();
    assert_eq!(mirror.mirrored(), clip, "mirroring twice gives the clip back");
    let mut simulated = clip.clone();
    simulated.metrics = Some(serde_json::Map::from_iter([(
        "lane_change_direction".to_owned(),
        "left".into(),
    )]));
    assert_eq!(simulated.mirrored().metrics.unwrap()["lane_change_direction"], "right");
    let side = |relation: &'static str| match relation {
        "front_left" => "front_right",
        "left_front" => "right_front",
        "left_rear" => "right_rear",
        "rear_left" => "rear_right",
        "rear_right" => "rear_left",
        "right_rear" => "left_rear",
        "right_front" => "left_front",
        "front_right" => "front_left",
        other => other,
    };
    let lane = |node: String| match node.as_str() {
        "Left Lane" => "Right Lane".to_owned(),
        "Right Lane" => "Left Lane".to_owned(),
        _ => node,
    };
    // The car straight ahead lies on the mirror's axis: its sectors (front_left / rear_right, the
    // boundary's side) stay.
    let on_axis = |s: &str, o: &str| matches!((s, o), ("ego", "ahead") | ("ahead", "ego"));
    let expected: BTreeSet<Triple> = edges(&clip)
        .into_iter()
        .map(|(s, r, o)| {
            let r = if on_axis(&s, &o) { r } else { side(r) };
            (lane(s), r, lane(o))
        })
        .collect();
    let got = edges(&mirror);
    assert!(got.contains(&("ahead".into(), "front_left", "ego".into())), "{got:?}");
    assert!(got.contains(&("c".into(), "is_in", "Right Lane".into())), "{got:?}");
    assert_eq!(got, expected);
}
