//! Objective risk of a clip, measured at every simulation step inside the clip's window.
//!
//! Candidates: every other vehicle j that laterally overlaps the ego, or occupies the target
//! lane once the change has started, or occupies the origin lane while the ego is still in it.
//! With gap g = |x_j − x_ego| − (L_j + L_ego)/2 (bumper to bumper) and the closing speed
//! c = v_rear − v_front (the rear vehicle of the pair being the one behind):
//! - `min_ttc_s` = min g / c over candidates with g > 0 and c > 0.1 m/s; 0 for a collision;
//!   null when the ego never closes on nor is closed on by anyone.
//! - `min_gap_m` = min max(g, 0) over candidates in the ego's lane or overlapping it laterally
//!   (|y_j − y_ego| < (W_j + W_ego)/2); null when there are none.
//! - `min_thw_s` = min g / v_rear over the same pairs with v_rear > 1 m/s (time headway).
//! - `min_ttc_fast_s` = min TTC over the pairs closing at >= 2 m/s (crawling in a queue at
//!   1 m/s towards a car 2 m ahead is a 2 s TTC nobody calls dangerous); null when none.
//! - `max_drac_mps2` = max c² / (2·g) over the TTC pairs: the deceleration the rear vehicle
//!   would need to avoid a collision (DRAC); unlike TTC it is small at crawling speeds.
//! - `max_follower_decel_mps2` = max(0, −a_f) of the target-lane follower f (the vehicle
//!   behind the ego in the target lane when the change started); null without one.
//! - `max_ego_decel_mps2` = max(0, −a_ego): braking the situation forced on the ego.
//! - `collision`: the ego's body overlapped another one.

use super::ego::{EGO, EgoPlan};
use super::world::World;

/// Closing speed from which a TTC counts for `min_ttc_fast_s`, m/s.
const FAST_CLOSING_MPS: f64 = 2.0;
/// How far (m) along the road other vehicles count for the metrics.
const RANGE_M: f64 = 100.0;

/// The measures of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepMeasure {
    /// Smallest time to collision, s (infinite when no one closes).
    pub ttc: f64,
    /// Smallest in-path gap, m (infinite when no one is in the path).
    pub gap: f64,
    /// Smallest in-path time headway, s (infinite when none).
    pub thw: f64,
    /// Smallest time to collision over pairs closing at >= 2 m/s, s.
    pub ttc_fast: f64,
    /// Largest deceleration rate to avoid a crash, m/s² (0 when no one closes).
    pub drac: f64,
    /// Braking of the target-lane follower, m/s² (None without one).
    pub follower_decel: Option<f64>,
    /// Braking of the ego, m/s².
    pub ego_decel: f64,
}

/// Measures the current step.
pub fn measure(world: &World, plan: &EgoPlan) -> StepMeasure {
    let ego = &world.vehicles[EGO];
    let started = plan.started_at.is_some();
    let mut m = StepMeasure {
        ttc: f64::INFINITY,
        gap: f64::INFINITY,
        thw: f64::INFINITY,
        ttc_fast: f64::INFINITY,
        drac: 0.0,
        follower_decel: plan.follower.map(|f| (-world.vehicles[f].a).max(0.0)),
        ego_decel: (-ego.a).max(0.0),
    };
    for j in 1..world.vehicles.len() {
        let dx = world.dx(EGO, j);
        if dx.abs() > RANGE_M {
            continue;
        }
        let other = &world.vehicles[j];
        let overlap = world.lateral_overlap(EGO, j, 0.0);
        let relevant = world.lateral_overlap(EGO, j, 0.3)
            || (started && world.occupies(j, plan.target))
            || (ego.lane == plan.origin && world.occupies(j, plan.origin));
        if !relevant {
            continue;
        }
        let gap = world.gap(EGO, j);
        let (rear_v, front_v) = if dx >= 0.0 { (ego.v, other.v) } else { (other.v, ego.v) };
        if gap <= 0.0 {
            if overlap {
                m.ttc = 0.0;
                m.ttc_fast = 0.0;
            } else {
                continue;
            }
        } else if rear_v - front_v > 0.1 {
            let closing = rear_v - front_v;
            m.ttc = m.ttc.min(gap / closing);
            if closing >= FAST_CLOSING_MPS {
                m.ttc_fast = m.ttc_fast.min(gap / closing);
            }
            m.drac = m.drac.max(closing * closing / (2.0 * gap));
        }
        if overlap || other.lane == ego.lane {
            m.gap = m.gap.min(gap.max(0.0));
            if rear_v > 1.0 {
                m.thw = m.thw.min(gap.max(0.0) / rear_v);
            }
        }
    }
    m
}

/// The objective measures of a clip, aggregated over its window.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RiskMetrics {
    /// Minimum time to collision, s.
    pub min_ttc_s: Option<f64>,
    /// Minimum bumper-to-bumper in-path gap, m.
    pub min_gap_m: Option<f64>,
    /// Minimum time to collision at closing speeds >= 2 m/s, s.
    pub min_ttc_fast_s: Option<f64>,
    /// Minimum in-path time headway, s.
    pub min_thw_s: Option<f64>,
    /// Maximum deceleration rate to avoid a crash, m/s².
    pub max_drac_mps2: f64,
    /// Hardest braking of the target-lane follower, m/s².
    pub max_follower_decel_mps2: Option<f64>,
    /// Hardest braking of the ego, m/s².
    pub max_ego_decel_mps2: f64,
    /// Whether the ego collided.
    pub collision: bool,
}

impl RiskMetrics {
    /// Aggregates step measures (min/max as documented above).
    pub fn aggregate(steps: &[StepMeasure], collision: bool) -> Self {
        let finite = |v: f64| v.is_finite().then_some(v);
        let min = |f: fn(&StepMeasure) -> f64| steps.iter().map(f).fold(f64::INFINITY, f64::min);
        let follower = steps
            .iter()
            .filter_map(|s| s.follower_decel)
            .fold(None, |acc: Option<f64>, d| Some(acc.map_or(d, |a| a.max(d))));
        Self {
            min_ttc_s: if collision { Some(0.0) } else { finite(min(|s| s.ttc)) },
            min_gap_m: if collision { Some(0.0) } else { finite(min(|s| s.gap)) },
            min_ttc_fast_s: if collision {
                Some(0.0)
            } else {
                finite(min(|s| s.ttc_fast))
            },
            min_thw_s: finite(min(|s| s.thw)),
            max_drac_mps2: steps.iter().map(|s| s.drac).fold(0.0, f64::max).min(50.0),
            max_follower_decel_mps2: follower,
            max_ego_decel_mps2: steps.iter().map(|s| s.ego_decel).fold(0.0, f64::max),
            collision,
        }
    }

    /// Objective risk in [0, 1.25]: 1.25 for a collision, otherwise
    /// 0.7·max(s) + 0.3·mean(s) over the severities
    /// s_ttc = clamp((2 − ttc_fast)/1.5), s_drac = clamp((drac − 1)/5), s_thw = clamp((0.5 − thw)/0.4),
    /// s_follower = clamp((decel_f − 2)/4), s_ego = clamp((decel_ego − 2.5)/4.5),
    /// each clamped to [0, 1] and 0 when its measure is null.
    pub fn objective_risk(&self) -> f64 {
        if self.collision {
            return 1.25;
        }
        use super::num::unit_clamp;
        let s = [
            self.min_ttc_fast_s.map_or(0.0, |t| unit_clamp((2.0 - t) / 1.5)),
            unit_clamp((self.max_drac_mps2 - 1.0) / 5.0),
            self.min_thw_s.map_or(0.0, |t| unit_clamp((0.5 - t) / 0.4)),
            self.max_follower_decel_mps2
                .map_or(0.0, |d| unit_clamp((d - 2.0) / 4.0)),
            unit_clamp((self.max_ego_decel_mps2 - 2.5) / 4.5),
        ];
        let max = s.iter().copied().fold(0.0, f64::max);
        let mean = s.iter().sum::<f64>() / s.len() as f64;
        0.7 * max + 0.3 * mean
    }
}
