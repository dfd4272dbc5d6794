//! The `kinematic` preset's continuous attributes: exact node and edge values on a hand-built
//! clip, edge rows aligned with the edges, and none in the paper's graphs.

mod common;

use common::{car, one_frame};
use scenerisk_core::graph::{EDGE_ATTRIBUTES, NODE_ATTRIBUTES};
use scenerisk_core::{Clip, Frame, GraphConfig, Relation, SceneGraph};

/// Two frames 0.1 s apart: the ego (speed 20 → 21 m/s, drifting left at 1 m/s) behind a leader
/// in its lane, 15 m/s, 9.5 m bumper to bumper in frame 0.
fn following() -> Clip {
    let mut ego = car("ego", 0.0, 0.0);
    let mut lead = car("lead", 14.0, 0.0);
    lead.speed = 15.0;
    let mut clip = one_frame(&[0.0, 3.5], vec![ego.clone(), lead.clone()]);
    (ego.x, ego.y, ego.speed) = (2.0, 0.1, 21.0);
    lead.x = 15.5;
    clip.frames.push(Frame {
        t: 0.1,
        objects: vec![ego, lead],
        image: None,
    });
    clip
}

fn close(got: f32, want: f64, what: &str) {
    assert!((f64::from(got) - want).abs() < 1e-5, "{what}: {got} vs {want}");
}

#[test]
fn node_attributes_are_speed_acceleration_lateral_velocity_heading_offset_and_size() {
    let graph = SceneGraph::of_frame(&following(), 0, &GraphConfig::kinematic()).unwrap();
    assert_eq!(graph.node_attributes.len(), graph.graph.node_count());
    let ego = graph.node_attributes[0];
    // One-sided differences at the clip's start: (21 − 20) / 0.1 s and (0.1 − 0) / 0.1 s.
    let want = [20.0 / 10.0, 10.0 / 3.0, 1.0, 0.0, 0.0, 4.5 / 5.0, 1.8 / 2.0];
    for (k, (got, want)) in ego.iter().zip(want).enumerate() {
        close(*got, want, &format!("ego attribute {k}"));
    }
    let lanes_and_road = &graph.node_attributes[2..];
    assert_eq!(lanes_and_road.len(), 4);
    assert!(lanes_and_road.iter().flatten().all(|v| *v == 0.0));
    // In frame 1 the ego's offset from its lane centre is 0.1 m.
    let later = SceneGraph::of_frame(&following(), 1, &GraphConfig::kinematic()).unwrap();
    close(later.node_attributes[0][4], 0.1 / 3.5, "lane offset");
}

#[test]
fn an_edge_carries_gap_closing_speed_ttc_and_headway_of_its_pair() {
    let graph = SceneGraph::of_frame(&following(), 0, &GraphConfig::kinematic()).unwrap();
    let lead_to_ego = graph
        .edges()
        .position(|(s, d, r)| s == 1 && d == 0 && r == Relation::Near)
        .expect("the leader is `near` the ego (14 m)");
    // The leader seen from the ego: 14 m ahead, 9.5 m bumper gap, closing at 5 m/s (TTC 1.9 s),
    // the ego (the follower, 20 m/s) 0.475 s behind, no lateral gap; with Δy = 0 the leader counts
    // as on the left, so the ego's drift left at 1 m/s closes across at +1 m/s.
    let want = [
        14.0 / 25.0,
        9.5 / 25.0,
        0.0,
        0.0,
        5.0 / 10.0,
        1.0,
        1.9 / 10.0,
        0.0,
        0.475 / 5.0,
        0.0,
        0.0,
        1.0,
    ];
    let got = graph.edge_attributes[lead_to_ego];
    for (k, (got, want)) in got.iter().zip(want).enumerate() {
        close(*got, want, &format!("edge attribute {k}"));
    }
    // Seen from the leader, the ego is behind: the same gap and closing speed, Δx negated.
    let ego_to_lead = graph
        .edges()
        .position(|(s, d, r)| s == 0 && d == 1 && r == Relation::Near)
        .unwrap();
    let back = graph.edge_attributes[ego_to_lead];
    close(back[0], -14.0 / 25.0, "Δx seen from the leader");
    close(back[4], 0.5, "closing speed seen from the leader");
}

#[test]
fn tensor_rows_follow_their_edges_and_is_in_rows_are_zero() {
    let graph = SceneGraph::of_frame(&following(), 0, &GraphConfig::kinematic()).unwrap();
    assert_eq!(graph.edge_attributes.len(), graph.graph.edge_count());
    let tensors = graph.tensors();
    assert_eq!(tensors.node_attributes.len(), tensors.node_types.len());
    assert!(tensors.node_attributes.iter().all(|row| row.len() == NODE_ATTRIBUTES));
    for (r, edges) in tensors.edges.iter().enumerate() {
        assert_eq!(tensors.edge_attributes[r].len(), edges.len(), "relation {r}");
    }
    let is_in = &tensors.edge_attributes[Relation::IsIn.id()];
    assert!(!is_in.is_empty() && is_in.iter().flatten().all(|v| *v == 0.0));
    let near = &tensors.edge_attributes[Relation::Near.id()];
    assert_eq!(near.len(), 2, "leader → ego and ego → leader");
    assert!(near.iter().all(|row| row.len() == EDGE_ATTRIBUTES && row[1] > 0.0));
}

#[test]
fn a_one_frame_clip_has_defined_attributes_and_the_paper_graphs_have_none() {
    let clip = one_frame(&[0.0], vec![car("ego", 0.0, 0.0), car("far", 40.0, 0.0)]);
    let kinematic = SceneGraph::of_frame(&clip, 0, &GraphConfig::kinematic()).unwrap();
    assert!(kinematic.node_attributes.iter().flatten().all(|v| v.is_finite()));
    close(
        kinematic.node_attributes[0][1],
        0.0,
        "no acceleration without neighbours",
    );
    assert!(
        kinematic.triples().iter().any(|(s, _, _)| s == "far"),
        "50 m field of view"
    );
    let paper = SceneGraph::of_frame(&clip, 0, &GraphConfig::paper()).unwrap();
    assert!(paper.node_attributes.is_empty() && paper.edge_attributes.is_empty());
    assert!(paper.tensors().edge_attributes.is_empty());
    assert!(!paper.triples().iter().any(|(s, _, _)| s == "far"), "25 m in the paper");
}
