//! What a clip's raw frames say about the ego's motion and its surroundings, read by the scene
//! graphs of the `kinematic` encoding, by the model's hybrid readout and by the kinematic
//! baselines: per frame ([`FrameKinematics`]) bumper gaps ahead and behind in the ego's lane
//! corridor, closing speeds, time-to-collision, time headway (and their inverses, which grow with
//! the danger instead of flattening at a cap), the ego's speed and acceleration, how many vehicles
//! came within 10 and 25 m; per clip ([`clip_statistics`]) each of them as its minimum, maximum
//! and mean over the clip and its mean over the first and the last third, then the largest
//! deceleration rate to avoid a crash, the largest deceleration of the ego and of its followers,
//! and the smallest footprint gap.
//!
//! Positions and speeds straight from the clip, none of the scene graph.

use serde::Serialize;

use crate::clip::{Clip, Object};

/// Half-width of the ego's lane corridor, in lane widths: a vehicle whose centre is laterally
/// closer than this counts as ahead of or behind the ego (so target-lane vehicles count during the
/// change). Picked once, from three tried (0.9 lane widths, touching widths, touching + 0.5 m).
pub const CORRIDOR_LANE_WIDTHS: f64 = 0.9;
/// Gaps are capped at this (m): no vehicle in the corridor reads as this far.
const GAP_CAP_M: f64 = 60.0;
/// Time-to-collision and headway are capped at this (s): not closing reads as this long.
const TIME_CAP_S: f64 = 10.0;
/// Inverse times (1/s) are capped at this: a time-to-collision or headway of 0.1 s.
const INVERSE_CAP_PER_S: f64 = 10.0;
/// Per-frame quantities summarised.
const QUANTITIES: usize = 15;
/// Statistics of each quantity: minimum, maximum, mean, mean of the first and of the last third.
const PER_QUANTITY: usize = 5;
/// Number of values in a [`clip_statistics`].
pub const STATISTICS_LEN: usize = QUANTITIES * PER_QUANTITY + 4;

/// Fixed scales of the statistics as the model reads them ([`scaled_statistics`]): one per
/// quantity (gaps and the footprint gap 60 m, closing speeds 10 m/s, times 10 s, the ego's speed
/// 30 m/s, vehicles within 10 / 25 m 5 / 10, inverse times 1/s, decelerations 5 m/s², DRAC
/// 10 m/s²).
const QUANTITY_SCALES: [f64; QUANTITIES] = [
    60.0, 60.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 30.0, 5.0, 10.0, 1.0, 1.0, 1.0, 1.0,
];
/// Scales of the four values after the quantities' statistics: DRAC, ego and follower
/// decelerations, footprint gap.
const EXTRA_SCALES: [f64; 4] = [10.0, 5.0, 5.0, 60.0];
/// A scaled value is clipped to ± this, so a heavy tail (a DRAC of 500 m/s²) stays in range.
const SCALED_CLIP: f64 = 5.0;

/// What one frame says about the ego and its surroundings (the scene graphs of the `kinematic`
/// encoding carry it, so a model can read the clip's statistics).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrameKinematics {
    /// [`QUANTITIES`] values: gap ahead, gap behind, closing speed ahead, closing speed behind,
    /// TTC ahead, TTC behind, ego headway, follower headway, ego speed, vehicles within 10 m,
    /// vehicles within 25 m, then the inverses of the four times (1/s, 0 when not closing).
    values: [f64; QUANTITIES],
    /// Deceleration needed to avoid the leader (m/s², 0 when not closing).
    drac: f64,
    /// Smallest gap between the ego's footprint and another's (m).
    footprint_gap: f64,
    /// The ego's deceleration to the next frame that holds it (m/s², 0 at the last).
    ego_decel: f64,
    /// The largest deceleration to the next frame of a vehicle behind the ego in its corridor.
    follower_decel: f64,
}

/// The kinematic statistics of `clip`: [`STATISTICS_LEN`] finite values (zeros for a clip whose ego
/// is in no frame).
pub fn clip_statistics(clip: &Clip) -> Vec<f64> {
    let frames: Vec<FrameKinematics> = (0..clip.frames.len())
        .filter_map(|i| frame_kinematics(clip, i))
        .collect();
    statistics(&frames)
}

/// The statistics of a clip's frames (as [`clip_statistics`]): each quantity's minimum, maximum,
/// mean and means over the first and last third, then the largest DRAC, ego and follower
/// decelerations and the smallest footprint gap.
pub fn statistics(frames: &[FrameKinematics]) -> Vec<f64> {
    if frames.is_empty() {
        return vec![0.0; STATISTICS_LEN];
    }
    let mut out = Vec::with_capacity(STATISTICS_LEN);
    let n = frames.len();
    let third = n.div_ceil(3);
    let mean = |values: &[f64]| values.iter().sum::<f64>() / values.len().max(1) as f64;
    for q in 0..QUANTITIES {
        let series: Vec<f64> = frames.iter().map(|k| k.values[q]).collect();
        out.push(series.iter().copied().fold(f64::INFINITY, f64::min));
        out.push(series.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        out.push(mean(&series));
        out.push(mean(&series[..third]));
        out.push(mean(&series[n - third..]));
    }
    let largest = |f: fn(&FrameKinematics) -> f64| frames.iter().map(f).fold(0.0, f64::max);
    out.push(largest(|k| k.drac));
    out.push(largest(|k| k.ego_decel));
    out.push(largest(|k| k.follower_decel));
    out.push(frames.iter().map(|k| k.footprint_gap).fold(GAP_CAP_M, f64::min));
    out
}

/// [`statistics`] with every value divided by its fixed scale and clipped to ±5: what a model
/// with `clip_summary` reads (nothing fitted to the training data, so nothing to store).
pub fn scaled_statistics(frames: &[FrameKinematics]) -> Vec<f32> {
    let scales = QUANTITY_SCALES
        .iter()
        .flat_map(|&s| [s; PER_QUANTITY])
        .chain(EXTRA_SCALES);
    statistics(frames)
        .iter()
        .zip(scales)
        .map(|(v, s)| (v / s).clamp(-SCALED_CLIP, SCALED_CLIP) as f32)
        .collect()
}

/// What frame `index` of `clip` says about its ego; `None` when the ego is not in it.
pub fn frame_kinematics(clip: &Clip, index: usize) -> Option<FrameKinematics> {
    let frame = &clip.frames[index];
    let ego = frame.object(&clip.ego_id)?;
    let mut kinematics = surroundings(clip, ego, &frame.objects);
    let next = clip.frames.get(index + 1).filter(|next| next.t > frame.t);
    if let Some(next) = next {
        let dt = next.t - frame.t;
        if let Some(after) = next.object(&ego.id) {
            kinematics.ego_decel = (ego.speed - after.speed) / dt;
        }
        let corridor = CORRIDOR_LANE_WIDTHS * clip.lane_width_m;
        for before in frame.objects.iter().filter(|o| o.id != ego.id) {
            let behind = before.x < ego.x && (before.y - ego.y).abs() < corridor;
            if let (true, Some(after)) = (behind, next.object(&before.id)) {
                kinematics.follower_decel = kinematics.follower_decel.max((before.speed - after.speed) / dt);
            }
        }
    }
    Some(kinematics)
}

/// The nearest vehicle on one side of the ego in its corridor: its bumper gap (m) and itself.
type Nearest<'a> = Option<(f64, &'a Object)>;

/// The quantities of one frame with ego `ego` among `objects` (no decelerations).
fn surroundings(clip: &Clip, ego: &Object, objects: &[Object]) -> FrameKinematics {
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
    let inverse_time = |gap: f64, speed: f64| (speed.max(0.0) / gap.max(0.1)).min(INVERSE_CAP_PER_S);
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
            inverse_time(gap_ahead, closing_ahead),
            inverse_time(gap_behind, closing_behind),
            inverse_time(gap_ahead, ego_vx),
            inverse_time(gap_behind, follower_vx),
        ],
        drac,
        footprint_gap,
        ego_decel: 0.0,
        follower_decel: 0.0,
    }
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
        let stats = clip_statistics(&clip);
        assert_eq!(stats.len(), STATISTICS_LEN);
        assert!(stats.iter().all(|v| v.is_finite()));
        // Gap ahead: min over the frames is 9.5 m (frame 1), max 10 m (frame 0).
        assert!((stats[0] - 9.5).abs() < 1e-9 && (stats[1] - 10.0).abs() < 1e-9);
        // Closing speed ahead 5 m/s throughout; TTC ahead min 9.5 / 5 = 1.9 s.
        assert!((stats[2 * PER_QUANTITY + 2] - 5.0).abs() < 1e-9);
        assert!((stats[4 * PER_QUANTITY] - 1.9).abs() < 1e-9);
        // Inverse TTC ahead at most 5 / 9.5 per second; the ego's inverse headway at least 20 / 10.
        assert!((stats[11 * PER_QUANTITY + 1] - 5.0 / 9.5).abs() < 1e-9);
        assert!((stats[13 * PER_QUANTITY] - 2.0).abs() < 1e-9);
        // No one behind: the gap reads as the cap, its inverse TTC as 0.
        assert_eq!(stats[PER_QUANTITY], GAP_CAP_M);
        assert_eq!(stats[12 * PER_QUANTITY + 1], 0.0);
        // DRAC: 25 / (2 · 9.5).
        assert!((stats[QUANTITIES * PER_QUANTITY] - 25.0 / 19.0).abs() < 1e-9);
    }

    /// The ego brakes from 20 to 19 m/s in 0.1 s while a follower 8 m behind brakes by 3 m/s:
    /// frame 0 holds both decelerations, the statistics their largest, and the scaled statistics
    /// divides by the fixed scales and clips.
    #[test]
    fn decelerations_belong_to_the_frame_before_and_the_scaled_statistics_clips() {
        let line = r#"{"clip_id":"c","source":"test","fps":10,"lane_width_m":3.5,"lanes":[{"id":0,"y_center_m":0}],"ego_id":"ego","frames":[
            {"t":0,"objects":[
                {"id":"ego","class":"car","x":0,"y":0,"heading":0,"speed":20,"length":4,"width":2},
                {"id":"back","class":"car","x":-12,"y":0,"heading":0,"speed":25,"length":4,"width":2},
                {"id":"lead","class":"car","x":4.2,"y":0,"heading":0,"speed":5,"length":4,"width":2}]},
            {"t":0.1,"objects":[
                {"id":"ego","class":"car","x":2,"y":0,"heading":0,"speed":19,"length":4,"width":2},
                {"id":"back","class":"car","x":-9.5,"y":0,"heading":0,"speed":22,"length":4,"width":2},
                {"id":"lead","class":"car","x":4.7,"y":0,"heading":0,"speed":5,"length":4,"width":2}]}]}"#
            .replace('\n', "");
        let clip = crate::parse_clip_line("test", 1, &line).unwrap();
        let first = frame_kinematics(&clip, 0).unwrap();
        assert!((first.ego_decel - 10.0).abs() < 1e-9 && (first.follower_decel - 30.0).abs() < 1e-9);
        let last = frame_kinematics(&clip, 1).unwrap();
        assert_eq!((last.ego_decel, last.follower_decel), (0.0, 0.0));
        let frames = [first, last];
        let stats = statistics(&frames);
        assert_eq!(stats, clip_statistics(&clip));
        let extras = QUANTITIES * PER_QUANTITY;
        assert!((stats[extras + 1] - 10.0).abs() < 1e-9 && (stats[extras + 2] - 30.0).abs() < 1e-9);
        let scaled = scaled_statistics(&frames);
        assert_eq!(scaled.len(), STATISTICS_LEN);
        // Ego speed (quantity 8) at most 20 m/s over a 30 m/s scale; the follower's 30 m/s² over
        // 5 m/s² clipped to 5; DRAC (hundreds of m/s², the gap all but closed) clipped to 5.
        assert!((scaled[8 * PER_QUANTITY + 1] - 20.0 / 30.0).abs() < 1e-6);
        assert_eq!((scaled[extras], scaled[extras + 2]), (5.0, 5.0));
        assert!((scaled[extras + 1] - 2.0).abs() < 1e-6);
    }
}
