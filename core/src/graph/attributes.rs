//! The continuous attributes of [`super::GraphConfig::attributes`]: a vehicle's motion from the
//! neighbouring frames, its node attributes and those of a relation between two vehicles.

use petgraph::graph::NodeIndex;

use super::{EDGE_ATTRIBUTES, NODE_ATTRIBUTES};
use crate::clip::{Clip, Object};
use crate::config::AttributeScales;

/// A vehicle as the builder relates it: its object and its motion in the frame.
#[derive(Clone, Copy)]
pub(super) struct Vehicle<'a> {
    /// Its node.
    pub index: NodeIndex,
    /// The object.
    pub object: &'a Object,
    /// Its motion.
    pub motion: Motion,
}

/// How a vehicle moves in one frame: velocity along and across the road, acceleration along it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct Motion {
    /// Velocity along the road (m/s): its speed along its heading, projected.
    vx: f64,
    /// Velocity across the road (m/s, left positive), from the neighbouring frames.
    vy: f64,
    /// Acceleration along the road (m/s²), from the neighbouring frames.
    ax: f64,
}

impl Motion {
    /// The motion of `object` in frame `index` of `clip`: central differences over the frames
    /// before and after that hold the same id, one-sided where only one does, zero where none.
    pub fn of(clip: &Clip, index: usize, object: &Object) -> Self {
        let vx = |o: &Object| o.speed * o.heading.cos();
        let near = |k: Option<usize>| {
            let k = k?;
            let frame = clip.frames.get(k)?;
            Some((frame.t, frame.object(&object.id)?))
        };
        let t = clip.frames[index].t;
        let before = near(index.checked_sub(1)).unwrap_or((t, object));
        let after = near(Some(index + 1)).unwrap_or((t, object));
        let dt = after.0 - before.0;
        let (vy, ax) = if dt > 0.0 {
            ((after.1.y - before.1.y) / dt, (vx(after.1) - vx(before.1)) / dt)
        } else {
            (0.0, 0.0)
        };
        Self { vx: vx(object), vy, ax }
    }
}

/// The [`NODE_ATTRIBUTES`] of vehicle `v`.
pub(super) fn node_attributes(clip: &Clip, v: &Vehicle, scales: &AttributeScales) -> [f32; NODE_ATTRIBUTES] {
    let o = v.object;
    let lane_offset = clip
        .lanes
        .iter()
        .map(|l| o.y - l.y_center_m)
        .min_by(|a, b| a.abs().total_cmp(&b.abs()))
        .unwrap_or(0.0);
    [
        o.speed / scales.speed_ms,
        v.motion.ax / scales.accel_ms2,
        v.motion.vy / scales.lateral_speed_ms,
        wrap_angle(o.heading),
        lane_offset / scales.lateral_m,
        o.length / scales.length_m,
        o.width / scales.width_m,
    ]
    .map(|x| x as f32)
}

/// The [`EDGE_ATTRIBUTES`] of `s REL o`: s as seen from o.
pub(super) fn pair_attributes(s: &Vehicle, o: &Vehicle, scales: &AttributeScales) -> [f32; EDGE_ATTRIBUTES] {
    let (so, oo) = (s.object, o.object);
    let (dx, dy) = (so.x - oo.x, so.y - oo.y);
    let gap_along = (dx.abs() - (so.length + oo.length) / 2.0).max(0.0);
    let gap_across = (dy.abs() - (so.width + oo.width) / 2.0).max(0.0);
    // Positive when the gap shrinks: the one ahead is slower (or the one to the left moves right).
    let closing_along = if dx >= 0.0 {
        o.motion.vx - s.motion.vx
    } else {
        s.motion.vx - o.motion.vx
    };
    let closing_across = if dy >= 0.0 {
        o.motion.vy - s.motion.vy
    } else {
        s.motion.vy - o.motion.vy
    };
    let capped = |value: Option<f64>, cap: f64| match value {
        Some(v) => (v.min(cap) / cap, 0.0),
        None => (1.0, 1.0),
    };
    let (ttc, ttc_undefined) = capped(
        (closing_along > 1e-3).then(|| gap_along / closing_along),
        scales.ttc_cap_s,
    );
    let follower_speed = if dx >= 0.0 { o.motion.vx } else { s.motion.vx };
    let (headway, headway_undefined) = capped(
        (follower_speed > 0.1).then(|| gap_along / follower_speed),
        scales.headway_cap_s,
    );
    [
        dx / scales.distance_m,
        gap_along / scales.distance_m,
        dy / scales.lateral_m,
        gap_across / scales.lateral_m,
        closing_along / scales.speed_ms,
        closing_across / scales.lateral_speed_ms,
        ttc,
        ttc_undefined,
        headway,
        headway_undefined,
        wrap_angle(so.heading - oo.heading),
        f64::from(u8::from(dy.abs() < (so.width + oo.width) / 2.0)),
    ]
    .map(|x| x as f32)
}

/// `angle` wrapped into [−π, π).
pub(super) fn wrap_angle(angle: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (angle + PI).rem_euclid(TAU) - PI
}
