//! The traffic world: vehicles on a straight multi-lane ring carriageway.
//!
//! The road is a ring of length `ring_m` so traffic can settle into an equilibrium (free flow or
//! stop-and-go waves) without inflow boundaries; positions are kept unwrapped and compared with
//! the wrapped difference, so within the sampling radius the road looks straight and endless.
//! Lane `k` is centred at `y = k · lane_width` (lane 0 is the rightmost, y grows to the left).

use crate::clip::ObjectClass;

use super::idm::{Driver, MAX_BRAKE, idm_accel};
use super::num::Quintic;

/// Extra lateral clearance (m) within which a vehicle ahead counts as being in one's path.
const PATH_MARGIN_M: f64 = 0.3;
/// How far ahead (m) a driver looks for a leader.
const LOOK_AHEAD_M: f64 = 150.0;
/// Wrecks are separated to this clearance (m), so rounded output never shows them overlapping.
const CONTACT_CLEARANCE_M: f64 = 0.01;
/// Deceleration of wrecked vehicles after a collision, m/s².
pub const CRASH_DECEL: f64 = 7.0;

/// A lateral move along a quintic in travelled distance: y(x) = poly((x − x0) / len).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralMove {
    /// The lane the move ends in.
    pub to_lane: usize,
    /// Longitudinal position where the move started (unwrapped).
    pub x0: f64,
    /// Longitudinal distance the move takes, m.
    pub len: f64,
    /// Lateral profile over progress u in [0, 1].
    pub poly: Quintic,
}

/// One simulated road user.
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// Numeric id; written as `v{id}` (the ego as `ego`).
    pub id: u32,
    /// Vehicle class.
    pub class: ObjectClass,
    /// Body length, m.
    pub length: f64,
    /// Body width, m.
    pub width: f64,
    /// Behaviour parameters.
    pub driver: Driver,
    /// Unwrapped longitudinal position of the centre, m.
    pub x: f64,
    /// Longitudinal speed, m/s (>= 0).
    pub v: f64,
    /// Longitudinal acceleration applied in the last step, m/s².
    pub a: f64,
    /// Lateral position of the centre, m.
    pub y: f64,
    /// dy/dx of the path (tan of the heading).
    pub slope: f64,
    /// The lane whose centre is nearest.
    pub lane: usize,
    /// The lane change in progress, if any.
    pub lateral: Option<LateralMove>,
    /// The leader this driver has noticed and follows.
    pub perceived: Option<usize>,
    /// A new leader seen since the given time but not yet noticed.
    pub pending: Option<(usize, f64)>,
    /// Wrecked in a collision: brakes to a stop, no more lateral motion.
    pub crashed: bool,
    /// A forced acceleration (e.g. an emergency stop) until the given time: (until, accel).
    pub override_accel: Option<(f64, f64)>,
    /// Earliest time of the next MOBIL decision.
    pub next_decision_t: f64,
}

/// A collision between two vehicles (indices) at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collision {
    /// First vehicle index.
    pub a: usize,
    /// Second vehicle index.
    pub b: usize,
    /// Simulation time, s.
    pub t: f64,
}

/// The whole traffic state.
#[derive(Debug, Clone)]
pub struct World {
    /// Ring length, m.
    pub ring_m: f64,
    /// Number of lanes.
    pub lanes: usize,
    /// Lane width, m.
    pub lane_width: f64,
    /// Every vehicle; index 0 is the ego.
    pub vehicles: Vec<Vehicle>,
    /// Vehicle indices sorted by wrapped position.
    order: Vec<usize>,
    /// Position of each vehicle in `order`.
    rank: Vec<usize>,
    /// Simulation time, s.
    pub t: f64,
    /// Collisions so far, in order.
    pub collisions: Vec<Collision>,
}

impl World {
    /// A world holding `vehicles` (index 0 the ego).
    pub fn new(ring_m: f64, lanes: usize, lane_width: f64, vehicles: Vec<Vehicle>) -> Self {
        let mut world = Self {
            ring_m,
            lanes,
            lane_width,
            order: (0..vehicles.len()).collect(),
            rank: (0..vehicles.len()).collect(),
            vehicles,
            t: 0.0,
            collisions: Vec::new(),
        };
        world.sort_order();
        world
    }

    /// Centre y of lane `k`.
    pub fn lane_y(&self, k: usize) -> f64 {
        k as f64 * self.lane_width
    }

    /// The lane whose centre is nearest to `y`.
    pub fn nearest_lane(&self, y: f64) -> usize {
        ((y / self.lane_width).round().max(0.0) as usize).min(self.lanes - 1)
    }

    /// x_j − x_i wrapped to [−ring/2, ring/2).
    pub fn dx(&self, i: usize, j: usize) -> f64 {
        let half = self.ring_m / 2.0;
        (self.vehicles[j].x - self.vehicles[i].x + half).rem_euclid(self.ring_m) - half
    }

    /// Bumper-to-bumper longitudinal gap between i and j (negative when they overlap in x).
    pub fn gap(&self, i: usize, j: usize) -> f64 {
        let (a, b) = (&self.vehicles[i], &self.vehicles[j]);
        self.dx(i, j).abs() - (a.length + b.length) / 2.0
    }

    /// Whether the lateral extents of i and j (bodies rotated to their headings) overlap, with
    /// `margin` metres of extra clearance.
    pub fn lateral_overlap(&self, i: usize, j: usize, margin: f64) -> bool {
        let (a, b) = (&self.vehicles[i], &self.vehicles[j]);
        (a.y - b.y).abs() < half_extents(a).1 + half_extents(b).1 + margin
    }

    /// Whether j occupies lane k: its nearest lane, or the lane it is changing into.
    pub fn occupies(&self, j: usize, k: usize) -> bool {
        let v = &self.vehicles[j];
        v.lane == k || v.lateral.is_some_and(|m| m.to_lane == k)
    }

    /// The nearest vehicle ahead of i (centre ahead) satisfying `pred`, with its gap.
    pub fn leader_where(&self, i: usize, pred: impl Fn(usize) -> bool) -> Option<(usize, f64)> {
        self.scan(i, true, pred)
    }

    /// The nearest vehicle behind i (centre behind) satisfying `pred`, with its gap.
    pub fn follower_where(&self, i: usize, pred: impl Fn(usize) -> bool) -> Option<(usize, f64)> {
        self.scan(i, false, pred)
    }

    fn scan(&self, i: usize, ahead: bool, pred: impl Fn(usize) -> bool) -> Option<(usize, f64)> {
        let n = self.order.len();
        let pos = self.rank[i];
        for step in 1..n {
            let j = if ahead {
                self.order[(pos + step) % n]
            } else {
                self.order[(pos + n - step) % n]
            };
            let dx = self.dx(i, j);
            if (ahead && dx < 0.0) || (!ahead && dx > 0.0) || dx.abs() > LOOK_AHEAD_M {
                return None;
            }
            if pred(j) {
                return Some((j, self.gap(i, j)));
            }
        }
        None
    }

    /// The vehicle ahead in i's path: laterally overlapping, or in the lane i changes into.
    pub fn path_leader(&self, i: usize) -> Option<(usize, f64)> {
        let target = self.vehicles[i].lateral.map(|m| m.to_lane);
        self.leader_where(i, |j| {
            self.lateral_overlap(i, j, PATH_MARGIN_M) || target.is_some_and(|k| self.occupies(j, k))
        })
    }

    /// IDM acceleration of i if it followed `leader` (None: free road).
    pub fn accel_behind(&self, i: usize, leader: Option<usize>) -> f64 {
        let me = &self.vehicles[i];
        let lead = leader.map(|j| (self.gap(i, j), self.vehicles[j].v, self.vehicles[j].a));
        idm_accel(&me.driver, me.v, lead)
    }

    /// Removes wrecked vehicles other than the ego (index 0) and forgets past collisions.
    pub fn tow_away_wrecks(&mut self) {
        let keep: Vec<bool> = (0..self.vehicles.len())
            .map(|i| i == 0 || !self.vehicles[i].crashed)
            .collect();
        let mut new_index = vec![None; keep.len()];
        let mut next = 0;
        for (i, &k) in keep.iter().enumerate() {
            if k {
                new_index[i] = Some(next);
                next += 1;
            }
        }
        let mut index = 0;
        self.vehicles.retain(|_| {
            index += 1;
            keep[index - 1]
        });
        for v in &mut self.vehicles {
            v.perceived = v.perceived.and_then(|p| new_index[p]);
            v.pending = v.pending.and_then(|(p, t)| new_index[p].map(|q| (q, t)));
        }
        self.order = (0..self.vehicles.len()).collect();
        self.rank = self.order.clone();
        self.sort_order();
        self.collisions.clear();
    }

    /// Advances the world by `dt` seconds: perception, accelerations, motion, collisions.
    pub fn step(&mut self, dt: f64) {
        let n = self.vehicles.len();
        let mut accels = Vec::with_capacity(n);
        for i in 0..n {
            self.update_perception(i);
            accels.push(self.decide_accel(i));
        }
        for (i, &a) in accels.iter().enumerate() {
            let lane_width = self.lane_width;
            let v = &mut self.vehicles[i];
            let v_new = (v.v + a * dt).max(0.0);
            v.a = (v_new - v.v) / dt;
            v.x += (v.v + v_new) / 2.0 * dt;
            v.v = v_new;
            if let Some(m) = v.lateral.filter(|_| !v.crashed) {
                let u = (v.x - m.x0) / m.len;
                if u >= 1.0 {
                    v.y = m.poly.value(1.0);
                    v.slope = 0.0;
                    v.lateral = None;
                } else {
                    v.y = m.poly.value(u);
                    v.slope = m.poly.slope(u) / m.len;
                }
            }
            let lanes = self.lanes;
            v.lane = ((v.y / lane_width).round().max(0.0) as usize).min(lanes - 1);
        }
        self.t += dt;
        self.sort_order();
        self.detect_collisions();
    }

    /// Notices a new leader after the driver's reaction delay; a vanished leader is dropped
    /// at once (the road ahead opening up needs no reaction), and a driver who is changing
    /// lanes is watching its new lane, so it sees leaders there at once too.
    fn update_perception(&mut self, i: usize) {
        let actual = self.path_leader(i).map(|(j, _)| j);
        let perceived = self.vehicles[i].perceived;
        let still_valid = perceived.is_some_and(|p| {
            self.dx(i, p) > 0.0 && self.dx(i, p) <= LOOK_AHEAD_M && {
                let target = self.vehicles[i].lateral.map(|m| m.to_lane);
                self.lateral_overlap(i, p, PATH_MARGIN_M) || target.is_some_and(|k| self.occupies(p, k))
            }
        });
        let t = self.t;
        let v = &mut self.vehicles[i];
        if actual == perceived {
            v.pending = None;
        } else if !still_valid || perceived.is_none() || v.lateral.is_some() {
            v.perceived = actual;
            v.pending = None;
        } else if let Some(new) = actual {
            match v.pending {
                Some((p, since)) if p == new => {
                    if t - since >= v.driver.reaction_s {
                        v.perceived = Some(new);
                        v.pending = None;
                    }
                }
                _ => v.pending = Some((new, t)),
            }
        }
    }

    fn decide_accel(&self, i: usize) -> f64 {
        let v = &self.vehicles[i];
        if v.crashed {
            return -CRASH_DECEL;
        }
        let mut a = self.accel_behind(i, v.perceived);
        if let Some((_, forced)) = v.override_accel.filter(|(until, _)| self.t < *until) {
            a = a.min(forced);
        }
        a.max(-MAX_BRAKE)
    }

    /// Insertion sort by wrapped position: O(n) on the nearly sorted order of the last step.
    fn sort_order(&mut self) {
        let key = |w: &World, k: usize| w.vehicles[k].x.rem_euclid(w.ring_m);
        for i in 1..self.order.len() {
            let mut j = i;
            while j > 0 && key(self, self.order[j - 1]) > key(self, self.order[j]) {
                self.order.swap(j - 1, j);
                j -= 1;
            }
        }
        for (pos, &k) in self.order.iter().enumerate() {
            self.rank[k] = pos;
        }
    }

    /// Finds overlapping bodies; wrecks both, merges their speeds (equal masses per unit
    /// length: m ∝ length) and separates them along the axis of least penetration.
    fn detect_collisions(&mut self) {
        let n = self.order.len();
        for oi in 0..n {
            let i = self.order[oi];
            for step in 1..n.min(8) {
                let j = self.order[(oi + step) % n];
                let dx = self.dx(i, j);
                if dx > 20.0 {
                    break;
                }
                let (a, b) = (&self.vehicles[i], &self.vehicles[j]);
                let reach = (a.length + b.length + a.width + b.width) / 2.0;
                if dx.abs() > reach || (a.y - b.y).abs() > reach {
                    continue;
                }
                if !bodies_overlap(a, b, dx) {
                    continue;
                }
                let (pen_x, pen_y) = self.penetration(i, j, dx);
                let first = !(self.vehicles[i].crashed && self.vehicles[j].crashed);
                if first {
                    self.collisions.push(Collision {
                        a: i.min(j),
                        b: i.max(j),
                        t: self.t,
                    });
                }
                let (mi, mj) = (self.vehicles[i].length, self.vehicles[j].length);
                let v_common = (mi * self.vehicles[i].v + mj * self.vehicles[j].v) / (mi + mj);
                let v_rear = if first {
                    v_common
                } else {
                    self.vehicles[i].v.min(self.vehicles[j].v)
                };
                self.vehicles[i].v = v_rear;
                if first {
                    self.vehicles[j].v = v_common;
                }
                for k in [i, j] {
                    self.vehicles[k].crashed = true;
                    self.vehicles[k].lateral = None;
                }
                if pen_x <= pen_y {
                    self.vehicles[i].x -= pen_x + CONTACT_CLEARANCE_M;
                } else {
                    let dir = if self.vehicles[i].y < self.vehicles[j].y {
                        -1.0
                    } else {
                        1.0
                    };
                    self.vehicles[i].y += dir * (pen_y + CONTACT_CLEARANCE_M);
                }
            }
        }
    }

    /// Overlap depths in x and y of the axis-aligned boxes bounding the two rotated bodies.
    fn penetration(&self, i: usize, j: usize, dx: f64) -> (f64, f64) {
        let (hx_i, hy_i) = half_extents(&self.vehicles[i]);
        let (hx_j, hy_j) = half_extents(&self.vehicles[j]);
        let dy = (self.vehicles[j].y - self.vehicles[i].y).abs();
        (hx_i + hx_j - dx.abs(), hy_i + hy_j - dy)
    }
}

/// cos and sin of the heading atan(slope), without libm.
fn cos_sin(slope: f64) -> (f64, f64) {
    let norm = (1.0 + slope * slope).sqrt();
    (1.0 / norm, slope / norm)
}

/// Exact overlap test of two oriented rectangles (separating-axis theorem); `dx` is x_b − x_a.
pub fn bodies_overlap(a: &Vehicle, b: &Vehicle, dx: f64) -> bool {
    let (ca, sa) = cos_sin(a.slope);
    let (cb, sb) = cos_sin(b.slope);
    let dy = b.y - a.y;
    let radius = |c: f64, s: f64, length: f64, width: f64, ux: f64, uy: f64| {
        length / 2.0 * (c * ux + s * uy).abs() + width / 2.0 * (-s * ux + c * uy).abs()
    };
    [(ca, sa), (-sa, ca), (cb, sb), (-sb, cb)].into_iter().all(|(ux, uy)| {
        let ra = radius(ca, sa, a.length, a.width, ux, uy);
        let rb = radius(cb, sb, b.length, b.width, ux, uy);
        (dx * ux + dy * uy).abs() < ra + rb
    })
}

/// Half extents (x, y) of the box bounding a body rotated to its path slope.
pub fn half_extents(v: &Vehicle) -> (f64, f64) {
    let norm = (1.0 + v.slope * v.slope).sqrt();
    let (cos, sin) = (1.0 / norm, v.slope.abs() / norm);
    let (hl, hw) = (v.length / 2.0, v.width / 2.0);
    (hl * cos + hw * sin, hl * sin + hw * cos)
}
