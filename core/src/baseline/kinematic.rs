//! A fixed-length summary of a clip's raw frames, for the learned kinematic baseline: how the ego
//! and the vehicles around it moved — bumper gaps ahead and behind in the ego's lane corridor,
//! closing speeds, time-to-collision, time headway, the ego's speed and acceleration, how many
//! vehicles came within 10 and 25 m — each as its minimum, maximum and mean over the clip and its
//! mean over the first and the last third; then the largest deceleration rate to avoid a crash,
//! the largest deceleration of the ego and of its followers, and the smallest footprint gap.
//!
//! Positions and speeds straight from the clip, none of the scene graph: a yardstick for what a
//! simple learner gets from the same frames the graphs are built from.

use super::CORRIDOR_LANE_WIDTHS;
use crate::clip::{Clip, Object};

/// Gaps are capped at this (m): no vehicle in the corridor reads as this far.
const GAP_CAP_M: f64 = 60.0;
/// Time-to-collision and headway are capped at this (s): not closing reads as this long.
const TIME_CAP_S: f64 = 10.0;
/// Per-frame quantities summarised.
const QUANTITIES: usize = 11;
/// Statistics of each quantity: minimum, maximum, mean, mean of the first and of the last third.
const STATISTICS: usize = 5;
/// Number of values in a [`kinematic_summary`].
pub const KINEMATIC_SUMMARY_LEN: usize = QUANTITIES * STATISTICS + 4;

/// What one frame says about the ego and its surroundings.
#[derive(Debug, Clone, Copy)]
struct FrameKinematics {
    /// [`QUANTITIES`] values: gap ahead, gap behind, closing speed ahead, closing speed behind,
    /// TTC ahead, TTC behind, ego headway, follower headway, ego speed, vehicles within 10 m,
    /// vehicles within 25 m.
    values: [f64; QUANTITIES],
    /// Deceleration needed to avoid the leader (m/s², 0 when not closing).
    drac: f64,
    /// Smallest gap between the ego's footprint and another's (m).
    footprint_gap: f64,
}

/// The summary of `clip`: [`KINEMATIC_SUMMARY_LEN`] finite values (zeros for a clip whose ego
/// is in no frame).
pub fn kinematic_summary(clip: &Clip) -> Vec<f64> {
    let frames: Vec<(f64, FrameKinematics, f64)> = clip
        .frames
        .iter()
        .filter_map(|f| {
            let ego = f.object(&clip.ego_id)?;
            Some((f.t, frame_kinematics(clip, ego, &f.objects), ego.speed))
        })
        .collect();
    if frames.is_empty() {
        return vec![0.0; KINEMATIC_SUMMARY_LEN];
    }
    let mut out = Vec::with_capacity(KINEMATIC_SUMMARY_LEN);
    let n = frames.len();
    let third = n.div_ceil(3);
    let mean = |values: &[f64]| values.iter().sum::<f64>() / values.len().max(1) as f64;
    for q in 0..QUANTITIES {
        let series: Vec<f64> = frames.iter().map(|(_, k, _)| k.values[q]).collect();
        out.push(series.iter().copied().fold(f64::INFINITY, f64::min));
        out.push(series.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        out.push(mean(&series));
        out.push(mean(&series[..third]));
        out.push(mean(&series[n - third..]));
    }
    out.push(frames.iter().map(|(_, k, _)| k.drac).fold(0.0, f64::max));
    let ego_decel = frames
        .windows(2)
        .map(|w| {
            let dt = w[1].0 - w[0].0;
            if dt > 0.0 { (w[0].2 - w[1].2) / dt } else { 0.0 }
        })
        .fold(0.0, f64::max);
    out.push(ego_decel);
    out.push(follower_decel(clip));
    out.push(frames.iter().map(|(_, k, _)| k.footprint_gap).fold(GAP_CAP_M, f64::min));
    out
}

/// The nearest vehicle on one side of the ego in its corridor: its bumper gap (m) and itself.
type Nearest<'a> = Option<(f64, &'a Object)>;

/// The quantities of one frame with ego `ego` among `objects`.
fn frame_kinematics(clip: &Clip, ego: &Object, objects: &[Object]) -> FrameKinematics {
    let corridor = CORRIDOR_LANE_WIDTHS * clip.lane_width_m;
    let vx = |o: &Object| o.speed * o.heading.cos();
    let (mut ahead, mut behind): (Nearest, Nearest) = (None, None);
    let (mut within_10, mut within_25, mut footprint_gap) = (0.0, 0.0, GAP_CAP_M);
    for other in objects.iter().filter(|o| o.id != ego.id) {
        let (dx, dy) = (other.x - ego.x, other.y - ego.y);
        let distance = dx.hypot(dy);
        within_10 += f64::from(u8::from(distance <= 10.0));
        within_25 += f64::from(u8::from(distance <= 25.0));
        let along = (dx.abs() - (other.length + ego.length) / 2.0).max(0.0);
        let across = (dy.abs() - (other.width + ego.width) / 2.0).max(0.0);
        footprint_gap = footprint_gap.min(along.hypot(across));
        if dy.abs() >= corridor {
            continue;
        }
        let slot = if dx >= 0.0 { &mut ahead } else { &mut behind };
        if slot.is_none_or(|(gap, _)| along < gap) {
            *slot = Some((along, other));
        }
    }
    let ego_vx = vx(ego);
    let gap = |s: Nearest| s.map_or(GAP_CAP_M, |(g, _)| g.min(GAP_CAP_M));
    // Closing speeds: positive when the gap shrinks.
    let closing_ahead = ahead.map_or(0.0, |(_, o)| ego_vx - vx(o));
    let closing_behind = behind.map_or(0.0, |(_, o)| vx(o) - ego_vx);
    let time = |gap: f64, speed: f64| {
        if speed > 1e-3 {
            (gap / speed).min(TIME_CAP_S)
        } else {
            TIME_CAP_S
        }
    };
    let (gap_ahead, gap_behind) = (gap(ahead), gap(behind));
    let follower_vx = behind.map_or(0.0, |(_, o)| vx(o));
    let drac = match ahead {
        Some((g, _)) if closing_ahead > 0.0 => closing_ahead.powi(2) / (2.0 * g.max(0.1)),
        _ => 0.0,
    };
    FrameKinematics {
        values: [
            gap_ahead,
            gap_behind,
            closing_ahead,
            closing_behind,
            time(gap_ahead, closing_ahead),
            time(gap_behind, closing_behind),
            time(gap_ahead, ego_vx),
            time(gap_behind, follower_vx),
            ego.speed,
            within_10,
            within_25,
        ],
        drac,
        footprint_gap,
    }
}

/// The largest deceleration (m/s²) of any vehicle while it was behind the ego in its corridor.
fn follower_decel(clip: &Clip) -> f64 {
    let corridor = CORRIDOR_LANE_WIDTHS * clip.lane_width_m;
    let mut largest: f64 = 0.0;
    for pair in clip.frames.windows(2) {
        let dt = pair[1].t - pair[0].t;
        let Some(ego) = pair[0].object(&clip.ego_id) else {
            continue;
        };
        if dt <= 0.0 {
            continue;
        }
        for before in pair[0].objects.iter().filter(|o| o.id != ego.id) {
            let behind = before.x < ego.x && (before.y - ego.y).abs() < corridor;
            if let (true, Some(after)) = (behind, pair[1].object(&before.id)) {
                largest = largest.max((before.speed - after.speed) / dt);
            }
        }
    }
    largest
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A leader 10 m ahead (bumper to bumper) in the ego's lane, 5 m/s slower: TTC 2 s.
    #[test]
    fn a_slower_leader_gives_gap_closing_speed_and_ttc() {
        let line = r#"{"clip_id":"c","source":"test","fps":10,"lane_width_m":3.5,"lanes":[{"id":0,"y_center_m":0}],"ego_id":"ego","frames":[
            {"t":0,"objects":[
                {"id":"ego","class":"car","x":0,"y":0,"heading":0,"speed":20,"length":4,"width":2},
                {"id":"lead","class":"car","x":14,"y":0,"heading":0,"speed":15,"length":4,"width":2}]},
            {"t":0.1,"objects":[
                {"id":"ego","class":"car","x":2,"y":0,"heading":0,"speed":20,"length":4,"width":2},
                {"id":"lead","class":"car","x":15.5,"y":0,"heading":0,"speed":15,"length":4,"width":2}]}]}"#
            .replace('\n', "");
        let clip = crate::parse_clip_line("test", 1, &line).unwrap();
        let summary = kinematic_summary(&clip);
        assert_eq!(summary.len(), KINEMATIC_SUMMARY_LEN);
        assert!(summary.iter().all(|v| v.is_finite()));
        // Gap ahead: min over the frames is 9.5 m (frame 1), max 10 m (frame 0).
        assert!((summary[0] - 9.5).abs() < 1e-9 && (summary[1] - 10.0).abs() < 1e-9);
        // Closing speed ahead 5 m/s throughout; TTC ahead min 9.5 / 5 = 1.9 s.
        assert!((summary[2 * STATISTICS + 2] - 5.0).abs() < 1e-9);
        assert!((summary[4 * STATISTICS] - 1.9).abs() < 1e-9);
        // No one behind: the gap reads as the cap.
        assert_eq!(summary[STATISTICS], GAP_CAP_M);
        // DRAC: 25 / (2 · 9.5).
        assert!((summary[QUANTITIES * STATISTICS] - 25.0 / 19.0).abs() < 1e-9);
    }
}
