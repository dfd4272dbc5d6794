//! MOBIL lane-change decisions (Kesting, Treiber & Helbing 2007) for the background traffic.
//!
//! A driver i moves to lane k when it is safe, ã_f ≥ −b_safe and both new gaps are acceptable,
//! and worthwhile: (ã_i − a_i) + p·[(ã_f − a_f) + (ã_o − a_o)] > Δa_th ± a_bias, where f is the
//! new follower, o the old follower, tildes mark accelerations after the change, p the
//! politeness. A keep-right bias makes moves to the left need `KEEP_RIGHT_BIAS` more advantage
//! and moves to the right that much less. Trucks stay in the two rightmost lanes.

use crate::clip::ObjectClass;

use super::num::{Quintic, SimRng};
use super::world::{LateralMove, World};

/// Advantage threshold Δa_th, m/s².
const THRESHOLD: f64 = 0.2;
/// Keep-right bias, m/s².
const KEEP_RIGHT_BIAS: f64 = 0.25;
/// Seconds between two decisions of the same driver.
pub const DECISION_PERIOD_S: f64 = 1.0;

/// Whether vehicle i would move to lane `k` under MOBIL (ignoring the timing rules).
pub fn wants_lane(world: &World, i: usize, k: usize) -> bool {
    let me = &world.vehicles[i];
    if me.class == ObjectClass::Truck && k >= 2 {
        return false;
    }
    let in_k = |j: usize| j != i && world.occupies(j, k);
    let new_lead = world.leader_where(i, in_k);
    let new_follow = world.follower_where(i, in_k);
    if new_lead.is_some_and(|(_, gap)| gap < 2.0 + 0.3 * me.v) {
        return false;
    }
    let mut safety_loss = 0.0;
    if let Some((f, gap)) = new_follow {
        let fv = &world.vehicles[f];
        if gap < fv.driver.min_gap + 0.5 * fv.v {
            return false;
        }
        let a_new = idm_with(world, f, Some((gap, me.v, me.a)));
        if a_new < -me.driver.safe_decel {
            return false;
        }
        let a_old = world.accel_behind(f, world.path_leader(f).map(|(j, _)| j));
        safety_loss += a_new - a_old;
    }
    let current_lead = world.path_leader(i).map(|(j, _)| j);
    let a_self = world.accel_behind(i, current_lead);
    let a_self_new = idm_with(
        world,
        i,
        new_lead.map(|(j, gap)| (gap, world.vehicles[j].v, world.vehicles[j].a)),
    );
    let own_lane = me.lane;
    if let Some((o, _)) = world.follower_where(i, |j| j != i && world.occupies(j, own_lane)) {
        let a_old = world.accel_behind(o, Some(i));
        let a_new = world.accel_behind(o, current_lead);
        safety_loss += a_new - a_old;
    }
    let bias = if k > own_lane {
        KEEP_RIGHT_BIAS
    } else {
        -KEEP_RIGHT_BIAS
    };
    a_self_new - a_self + me.driver.politeness * safety_loss > THRESHOLD + bias
}

/// IDM acceleration of vehicle i behind a hypothetical leader `(gap, speed)`.
fn idm_with(world: &World, i: usize, leader: Option<(f64, f64, f64)>) -> f64 {
    let me = &world.vehicles[i];
    super::idm::idm_accel(&me.driver, me.v, leader)
}

/// Starts a lane change of vehicle i into lane `k` lasting about `duration_s`.
pub fn start_lane_change(world: &mut World, i: usize, k: usize, duration_s: f64) {
    let y1 = world.lane_y(k);
    let v = &mut world.vehicles[i];
    let len = lateral_length(v.v, duration_s, (y1 - v.y).abs());
    v.lateral = Some(LateralMove {
        to_lane: k,
        x0: v.x,
        len,
        poly: Quintic::to_rest(v.y, v.slope * len, 0.0, y1),
    });
}

/// Distance a lateral move of `dy` metres takes: speed × duration, but long enough that the
/// minimum-jerk peak slope 1.875·dy/len stays below 0.2 (heading under ~0.2 rad).
pub fn lateral_length(speed: f64, duration_s: f64, dy: f64) -> f64 {
    (speed * duration_s).max(1.875 * dy / 0.2).max(5.0)
}

/// Runs the MOBIL decisions that are due at this step for every background vehicle.
pub fn decide_all(world: &mut World, rng: &mut SimRng) {
    let t = world.t;
    for i in 1..world.vehicles.len() {
        let v = &world.vehicles[i];
        if v.crashed || v.lateral.is_some() || v.next_decision_t > t {
            continue;
        }
        let lane = v.lane;
        world.vehicles[i].next_decision_t = t + DECISION_PERIOD_S;
        let mut options = Vec::with_capacity(2);
        if lane + 1 < world.lanes {
            options.push(lane + 1);
        }
        if lane > 0 {
            options.push(lane - 1);
        }
        if let Some(&k) = options.iter().find(|&&k| wants_lane(world, i, k)) {
            let duration = rng.range(3.0, 6.0);
            start_lane_change(world, i, k, duration);
            world.vehicles[i].next_decision_t = t + duration + 4.0;
        }
    }
}
