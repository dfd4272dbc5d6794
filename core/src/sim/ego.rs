//! The ego's single lane change: gap acceptance, the manoeuvre, an optional abort.
//!
//! The ego waits (up to its patience) for a target-lane gap it accepts:
//! lead gap ≥ min_m + lead_s·v_ego and lag gap ≥ min_m + lag_s·v_follower; an impatient ego
//! then goes into any hole with at least 1.5 m + 0.2 s·v_ego ahead and
//! 2 m + 0.3 s·v_follower behind. The lateral path is a minimum-jerk
//! quintic over travelled distance (2–6 s at the current speed). Longitudinally the ego is an
//! IDM driver whose path covers both lanes while it changes. An abort-capable ego (70 %)
//! returns to its lane when, after drifting 0.4 m and before its centre has gone 60 % of the
//! way, the target-lane follower closes below its abort TTC or either target gap drops under
//! 2 m.

use super::mobil::lateral_length;
use super::num::{Quintic, SimRng};
use super::world::{LateralMove, World};

/// A vehicle index with its bumper-to-bumper gap, m.
type Neighbour = (usize, f64);

/// Index of the ego in the world.
pub const EGO: usize = 0;

/// The ego's personality for this clip and the state of its manoeuvre.
#[derive(Debug, Clone)]
pub struct EgoPlan {
    /// Lane the ego starts in.
    pub origin: usize,
    /// Lane the ego wants.
    pub target: usize,
    /// Accepted lead gap: seconds of own speed.
    pub lead_s: f64,
    /// Accepted lag gap: seconds of the follower's speed.
    pub lag_s: f64,
    /// Accepted gap floor, m.
    pub min_m: f64,
    /// Longest wait for an accepted gap before going anyway, s.
    pub patience_s: f64,
    /// Nominal duration of the lateral move, s.
    pub duration_s: f64,
    /// Whether the ego aborts when the gap closes; with its abort TTC.
    pub abort_ttc_s: Option<f64>,
    /// When the ego began waiting for a gap.
    pub wait_since: Option<f64>,
    /// When the lane change started.
    pub started_at: Option<f64>,
    /// Target-lane follower (vehicle index) when the change started.
    pub follower: Option<usize>,
    /// When the ego decided to abort.
    pub aborted_at: Option<f64>,
    /// When the ego's centre first left the origin lane.
    pub crossed_at: Option<f64>,
}

impl EgoPlan {
    /// Samples a driver style: `aggressiveness` in [0, 1] shrinks accepted gaps and patience.
    pub fn sample(origin: usize, target: usize, rng: &mut SimRng) -> Self {
        let g = rng.unit();
        let care = (1.0 - g) * (1.0 - g);
        Self {
            origin,
            target,
            lead_s: 0.1 + 1.1 * care,
            lag_s: 0.1 + 1.6 * care,
            min_m: 0.5 + 5.0 * (1.0 - g),
            patience_s: rng.range(0.3, 6.0),
            duration_s: rng.range(2.0, 6.0),
            abort_ttc_s: rng.chance(0.7).then(|| rng.range(1.0, 3.0)),
            wait_since: None,
            started_at: None,
            follower: None,
            aborted_at: None,
            crossed_at: None,
        }
    }

    /// Runs the ego's decisions for this step (before the world moves).
    pub fn control(&mut self, world: &mut World) {
        let t = world.t;
        if world.vehicles[EGO].crashed {
            return;
        }
        if self.crossed_at.is_none() && world.vehicles[EGO].lane != self.origin {
            self.crossed_at = Some(t);
        }
        match self.started_at {
            None => self.maybe_start(world, t),
            Some(_) if self.aborted_at.is_none() => self.maybe_abort(world, t),
            Some(_) => {}
        }
    }

    /// The target-lane (leader, follower), each with its gap.
    fn target_gaps(&self, world: &World) -> (Option<Neighbour>, Option<Neighbour>) {
        let k = self.target;
        let lead = world.leader_where(EGO, |j| j != EGO && world.occupies(j, k));
        let lag = world.follower_where(EGO, |j| j != EGO && world.occupies(j, k));
        (lead, lag)
    }

    fn maybe_start(&mut self, world: &mut World, t: f64) {
        let since = *self.wait_since.get_or_insert(t);
        let (lead, lag) = self.target_gaps(world);
        let ego_v = world.vehicles[EGO].v;
        let lead_gap = lead.map_or(f64::INFINITY, |(_, g)| g);
        let (lag_gap, lag_v) = lag.map_or((f64::INFINITY, 0.0), |(j, g)| (g, world.vehicles[j].v));
        let accepted = lead_gap >= self.min_m + self.lead_s * ego_v && lag_gap >= self.min_m + self.lag_s * lag_v;
        let impatient = t - since >= self.patience_s && lead_gap > 1.5 + 0.2 * ego_v && lag_gap > 2.0 + 0.3 * lag_v;
        if !(accepted || impatient) {
            return;
        }
        self.started_at = Some(t);
        self.follower = lag.map(|(j, _)| j);
        let y1 = world.lane_y(self.target);
        let ego = &mut world.vehicles[EGO];
        let len = lateral_length(ego.v, self.duration_s, (y1 - ego.y).abs());
        ego.lateral = Some(LateralMove {
            to_lane: self.target,
            x0: ego.x,
            len,
            poly: Quintic::to_rest(ego.y, 0.0, 0.0, y1),
        });
    }

    fn maybe_abort(&mut self, world: &mut World, t: f64) {
        let Some(abort_ttc) = self.abort_ttc_s else {
            return;
        };
        let Some(m) = world.vehicles[EGO].lateral else {
            return;
        };
        let ego = &world.vehicles[EGO];
        let (y0, y1) = (world.lane_y(self.origin), world.lane_y(self.target));
        let moved = (ego.y - y0).abs();
        if moved < 0.4 || moved > 0.6 * (y1 - y0).abs() {
            return;
        }
        let (lead, lag) = self.target_gaps(world);
        let lag_danger = lag.is_some_and(|(j, gap)| {
            let closing = world.vehicles[j].v - ego.v;
            gap < 2.0 || (closing > 0.0 && gap / closing < abort_ttc)
        });
        let lead_danger = lead.is_some_and(|(_, gap)| gap < 2.0);
        if !(lag_danger || lead_danger) {
            return;
        }
        self.aborted_at = Some(t);
        let u = ((ego.x - m.x0) / m.len).clamp(0.0, 1.0);
        let slope = m.poly.slope(u) / m.len;
        let curvature = m.poly.curvature(u) / (m.len * m.len);
        let len = lateral_length(ego.v, 2.0, (ego.y - y0).abs() + 1.0);
        let poly = Quintic::to_rest(ego.y, slope * len, curvature * len * len, y0);
        let x0 = ego.x;
        world.vehicles[EGO].lateral = Some(LateralMove {
            to_lane: self.origin,
            x0,
            len,
            poly,
        });
    }
}
