//! Car following: the IDM (Treiber, Hennecke & Helbing 2000) with the constant-acceleration
//! heuristic of the ACC model (Treiber & Kesting, *Traffic Flow Dynamics*, 2013, §11.3.7).
//!
//! IDM: a = a_max · [1 − (v/v0)⁴ − (s*/s)²],  s* = s0 + max(0, v·T + v·Δv / (2·√(a_max·b))),
//! with gap `s` bumper to bumper and Δv = v − v_l (positive when closing). Plain IDM brakes
//! absurdly hard when someone merges in at a short gap but the same speed; the CAH
//! acceleration a_CAH = v²·ã_l / (v_l² − 2·s·ã_l) if v_l·(v − v_l) ≤ −2·s·ã_l, else
//! ã_l − max(0, v − v_l)² / (2·s), with ã_l = min(a_l, a_max), tells whether the situation
//! really is critical. ACC: a_IDM when a_IDM ≥ a_CAH, else
//! (1 − c)·a_IDM + c·[a_CAH + b·tanh((a_IDM − a_CAH)/b)] with coolness c = 0.99.
//! The result is clamped to [−[`MAX_BRAKE`], a_max]: no car brakes harder than about 0.9 g.

use crate::clip::ObjectClass;

use super::num::SimRng;

/// Hardest physically possible braking, m/s² (positive number).
pub const MAX_BRAKE: f64 = 9.0;

/// Per-driver behaviour: IDM parameters, MOBIL politeness and perception.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Driver {
    /// Desired speed v0, m/s.
    pub desired_speed: f64,
    /// Desired time headway T, s.
    pub time_headway: f64,
    /// Minimum standstill gap s0, m.
    pub min_gap: f64,
    /// Maximum acceleration a_max, m/s².
    pub max_accel: f64,
    /// Comfortable deceleration b, m/s² (positive).
    pub comfort_decel: f64,
    /// MOBIL politeness factor p in [0, 1].
    pub politeness: f64,
    /// Braking MOBIL accepts imposing on the new follower, m/s² (positive).
    pub safe_decel: f64,
    /// Delay before a vehicle that cuts in ahead is noticed, s.
    pub reaction_s: f64,
}

/// A vehicle body and the driver that comes with it, sampled for a class.
pub fn sample_vehicle(class: ObjectClass, speed_limit: f64, rng: &mut SimRng) -> (f64, f64, Driver) {
    let reaction_s = if rng.chance(0.08) {
        rng.range(1.2, 2.5)
    } else {
        rng.range(0.3, 1.0)
    };
    let politeness = rng.range(0.0, 0.6);
    let safe_decel = rng.range(3.0, 4.5);
    let (length, width, driver) = match class {
        ObjectClass::Truck => (
            rng.range(12.0, 16.5),
            rng.range(2.45, 2.55),
            Driver {
                desired_speed: (speed_limit * rng.range(0.72, 0.85)).min(25.0),
                time_headway: rng.range(1.4, 2.2),
                min_gap: rng.range(2.5, 3.5),
                max_accel: rng.range(0.5, 1.0),
                comfort_decel: rng.range(1.2, 2.0),
                politeness,
                safe_decel: safe_decel - 1.0,
                reaction_s,
            },
        ),
        ObjectClass::Motorcycle => (
            rng.range(2.0, 2.3),
            rng.range(0.7, 0.9),
            Driver {
                desired_speed: speed_limit * rng.range(0.95, 1.2),
                time_headway: rng.range(0.6, 1.4),
                min_gap: rng.range(1.0, 2.0),
                max_accel: rng.range(2.0, 3.5),
                comfort_decel: rng.range(2.0, 3.0),
                politeness,
                safe_decel,
                reaction_s,
            },
        ),
        _ => (
            rng.range(4.0, 5.0),
            rng.range(1.7, 1.95),
            Driver {
                desired_speed: speed_limit * rng.range(0.85, 1.15),
                time_headway: rng.range(0.9, 1.8),
                min_gap: rng.range(1.5, 2.5),
                max_accel: rng.range(1.2, 2.2),
                comfort_decel: rng.range(1.5, 2.5),
                politeness,
                safe_decel,
                reaction_s,
            },
        ),
    };
    (length, width, driver)
}

/// Coolness factor c of the ACC model.
const COOLNESS: f64 = 0.99;

/// ACC acceleration at speed `v`, with an optional leader `(gap_m, speed, accel)`.
pub fn idm_accel(d: &Driver, v: f64, leader: Option<(f64, f64, f64)>) -> f64 {
    let ratio = v / d.desired_speed;
    let ratio2 = ratio * ratio;
    let free = 1.0 - ratio2 * ratio2;
    let interaction = match leader {
        Some((gap, v_lead, _)) => {
            let dv = v - v_lead;
            let wanted =
                d.min_gap + (v * d.time_headway + v * dv / (2.0 * (d.max_accel * d.comfort_decel).sqrt())).max(0.0);
            let s = gap.max(0.1);
            let r = wanted / s;
            r * r
        }
        None => 0.0,
    };
    let a_idm = d.max_accel * (free - interaction);
    let a = match leader {
        Some((gap, v_lead, a_lead)) => {
            let a_cah = cah(d, v, gap.max(0.1), v_lead, a_lead);
            if a_idm >= a_cah {
                a_idm
            } else {
                let b = d.comfort_decel;
                (1.0 - COOLNESS) * a_idm + COOLNESS * (a_cah + b * tanh((a_idm - a_cah) / b))
            }
        }
        None => a_idm,
    };
    a.clamp(-MAX_BRAKE, d.max_accel)
}

/// Constant-acceleration heuristic: the braking that just avoids a collision if the leader
/// keeps its current acceleration.
fn cah(d: &Driver, v: f64, s: f64, v_l: f64, a_l: f64) -> f64 {
    let a_l = a_l.min(d.max_accel);
    if v_l * (v - v_l) <= -2.0 * s * a_l {
        let denom = v_l * v_l - 2.0 * s * a_l;
        if denom <= 1e-9 {
            return a_l;
        }
        v * v * a_l / denom
    } else {
        let closing = (v - v_l).max(0.0);
        a_l - closing * closing / (2.0 * s)
    }
}

/// tanh without libm: the [3/2] Padé approximant x(27 + x²)/(27 + 9x²), clamped to ±1
/// (exact at 0, error < 2 % everywhere, monotone).
fn tanh(x: f64) -> f64 {
    let x2 = x * x;
    (x * (27.0 + x2) / (27.0 + 9.0 * x2)).clamp(-1.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car() -> Driver {
        Driver {
            desired_speed: 30.0,
            time_headway: 1.5,
            min_gap: 2.0,
            max_accel: 1.5,
            comfort_decel: 2.0,
            politeness: 0.3,
            safe_decel: 4.0,
            reaction_s: 0.5,
        }
    }

    #[test]
    fn free_road_accelerates_until_desired_speed() {
        assert!((idm_accel(&car(), 0.0, None) - 1.5).abs() < 1e-12);
        assert!(idm_accel(&car(), 30.0, None).abs() < 1e-12);
    }

    #[test]
    fn closing_fast_on_a_short_gap_brakes_hard() {
        let a = idm_accel(&car(), 30.0, Some((10.0, 10.0, 0.0)));
        assert_eq!(a, -MAX_BRAKE);
        let cruise = idm_accel(&car(), 25.0, Some((60.0, 25.0, 0.0)));
        assert!(cruise.abs() < 1.0, "{cruise}");
    }

    #[test]
    fn a_merge_at_equal_speed_needs_only_moderate_braking() {
        let a = idm_accel(&car(), 20.0, Some((6.0, 20.0, 0.0)));
        assert!((-3.5..-1.0).contains(&a), "{a}");
    }
}
