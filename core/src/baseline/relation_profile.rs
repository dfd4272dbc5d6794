//! A fixed-length profile of the distance relations in a clip's scene graphs, for the learned
//! graph baseline: how close the vehicles related to the ego came, split by whether they share
//! one of its lanes and whether they are ahead, behind or beyond `near` (no direction), over the
//! clip and over six stretches of it; how often each distance relation occurred; how often the
//! ego straddled two lanes.
//!
//! Only what the graphs state (node types, relations, lane membership), never positions.

use super::{ego_lanes, shares_a_lane};
use crate::graph::GraphTensors;
use crate::vocab::Relation;

/// Stretches of equal length the clip is cut into for the per-stretch maxima.
pub const STRETCHES: usize = 6;
/// Where a related vehicle is: ahead of the ego, behind it, or beyond `near` (no direction).
const PLACES: usize = 3;
/// Number of values in a [`relation_profile`].
pub const RELATION_PROFILE_LEN: usize = 2 * PLACES * (STRETCHES + 2) + 2 * Relation::DISTANCE.len() + STRETCHES + 2;

/// One frame as the profile reads it.
struct FrameRelations {
    /// Closest `closeness` per (shares a lane, place): 5 for `near_collision` … 1 for
    /// `visible`, 0 when no such vehicle.
    closest: [[f64; PLACES]; 2],
    /// Whether a vehicle of each distance relation (nearest first) was there, per shares-a-lane.
    relations: [[bool; 2]; Relation::DISTANCE.len()],
    /// Whether the ego is in more than one lane.
    straddles: bool,
    /// Number of vehicles related to the ego.
    vehicles: usize,
}

/// The relation profile of `graphs` (the frames of one clip, node 0 the ego): [`RELATION_PROFILE_LEN`] values,
/// zero for a clip without frames.
///
/// Layout: for shares-a-lane in (no, yes), for place in (ahead, behind, beyond `near`): the
/// closest closeness in each of the [`STRETCHES`] stretches, over the clip, and the fraction of
/// frames with such a vehicle; then for each distance relation (nearest first) and shares-a-lane
/// (no, yes) the fraction of frames with such a vehicle; then the fraction of frames in which the
/// ego straddles two lanes, per stretch and over the clip; last the mean number of related
/// vehicles.
pub fn relation_profile(graphs: &[GraphTensors]) -> Vec<f64> {
    let frames: Vec<FrameRelations> = graphs.iter().map(frame_relations).collect();
    let n = frames.len().max(1) as f64;
    let stretch = |t: usize| t * STRETCHES / frames.len();
    let fraction = |pick: &dyn Fn(&FrameRelations) -> bool| frames.iter().filter(|f| pick(f)).count() as f64 / n;
    let mut out = Vec::with_capacity(RELATION_PROFILE_LEN);
    for shares in 0..2 {
        for place in 0..PLACES {
            let mut per_stretch = [0.0f64; STRETCHES];
            for (t, f) in frames.iter().enumerate() {
                per_stretch[stretch(t)] = per_stretch[stretch(t)].max(f.closest[shares][place]);
            }
            out.extend(per_stretch);
            out.push(per_stretch.into_iter().fold(0.0, f64::max));
            out.push(fraction(&|f| f.closest[shares][place] > 0.0));
        }
    }
    for bin in 0..Relation::DISTANCE.len() {
        for shares in 0..2 {
            out.push(fraction(&|f| f.relations[bin][shares]));
        }
    }
    let mut straddling = [0usize; STRETCHES];
    let mut frames_in = [0usize; STRETCHES];
    for (t, f) in frames.iter().enumerate() {
        frames_in[stretch(t)] += 1;
        straddling[stretch(t)] += usize::from(f.straddles);
    }
    out.extend((0..STRETCHES).map(|s| straddling[s] as f64 / frames_in[s].max(1) as f64));
    out.push(fraction(&|f| f.straddles));
    out.push(frames.iter().map(|f| f.vehicles as f64).sum::<f64>() / n);
    debug_assert_eq!(out.len(), RELATION_PROFILE_LEN);
    out
}

/// What [`relation_profile`] reads off one frame.
fn frame_relations(graph: &GraphTensors) -> FrameRelations {
    let lanes = ego_lanes(graph);
    let mut frame = FrameRelations {
        closest: [[0.0; PLACES]; 2],
        relations: [[false; 2]; Relation::DISTANCE.len()],
        straddles: lanes.len() > 1,
        vehicles: 0,
    };
    let into_ego = |relation: Relation, v: u32| graph.edges[relation.id()].contains(&(v, 0));
    let related = (1..graph.node_types.len() as u32).filter_map(|v| {
        let bin = Relation::DISTANCE.iter().position(|&r| into_ego(r, v))?;
        Some((v, bin))
    });
    for (v, bin) in related {
        let shares = usize::from(shares_a_lane(graph, v, &lanes));
        let place = match Relation::DIRECTION.iter().position(|&r| into_ego(r, v)) {
            // Sectors 0, 1, 6 and 7 lie ahead of the ego (the subject is the vehicle).
            Some(0 | 1 | 6 | 7) => 0,
            Some(_) => 1,
            None => 2,
        };
        let closeness = (Relation::DISTANCE.len() - bin) as f64;
        let closest = &mut frame.closest[shares][place];
        *closest = closest.max(closeness);
        frame.relations[bin][shares] = true;
        frame.vehicles += 1;
    }
    frame
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baseline::tests::two_lane_graph;

    /// Index of the clip-wide closeness of (shares, place) in the profile.
    fn clip_closest(shares: usize, place: usize) -> usize {
        (shares * PLACES + place) * (STRETCHES + 2) + STRETCHES
    }

    #[test]
    fn the_profile_separates_lane_sharers_from_other_vehicles() {
        // Car 1 `near` (closeness 2) shares the ego's lane, car 2 `super_near` (4) is beside it;
        // neither has a direction, so both are beyond-near in place.
        let frames = vec![two_lane_graph(4); 12];
        let s = relation_profile(&frames);
        assert_eq!(s.len(), RELATION_PROFILE_LEN);
        assert_eq!(s[clip_closest(1, 2)], 2.0, "the lane sharer");
        assert_eq!(s[clip_closest(0, 2)], 4.0, "the car in the next lane");
        assert_eq!(s[clip_closest(1, 0)], 0.0, "nothing ahead");
        let relations = 2 * PLACES * (STRETCHES + 2);
        // super_near (bin 1) from a non-sharer in every frame, near (bin 3) from a sharer.
        assert_eq!(s[relations + 2], 1.0);
        assert_eq!(s[relations + 7], 1.0);
        assert_eq!(s[relations], 0.0);
        assert_eq!(s[RELATION_PROFILE_LEN - 1], 2.0, "two related vehicles per frame");
        assert_eq!(s[RELATION_PROFILE_LEN - 2], 0.0, "the ego never straddles");
    }

    #[test]
    fn stretches_keep_when_a_vehicle_came_close() {
        let mut frames = vec![two_lane_graph(4); 12];
        // In the last two frames car 2 drives ahead into the ego's lane.
        for frame in &mut frames[10..] {
            frame.edges[Relation::IsIn.id()] = vec![(0, 3), (1, 3), (2, 3)];
            frame.edges[Relation::FrontLeft.id()] = vec![(2, 0)];
        }
        let s = relation_profile(&frames);
        let ahead = clip_closest(1, 0) - STRETCHES;
        assert_eq!(&s[ahead..ahead + STRETCHES], &[0.0, 0.0, 0.0, 0.0, 0.0, 4.0]);
        assert_eq!(s[ahead + STRETCHES + 1], 2.0 / 12.0, "in 2 of 12 frames");
    }

    #[test]
    fn an_empty_clip_profiles_to_zeros() {
        assert_eq!(relation_profile(&[]), vec![0.0; RELATION_PROFILE_LEN]);
    }
}
