//! One candidate clip: settle the traffic, let the ego change lanes, cut the clip window.
//!
//! Timeline: warm-up of `WARMUP_S` at a coarse 0.1 s step (MOBIL traffic settles; wrecks are
//! then towed away), then the fine step (1/fps divided into steps of at most 0.05 s) with
//! frames and risk measures recorded. The ego starts looking for a gap one clip length later.
//! The clip's anchor is the first of: the ego's centre leaving its lane, an abort, a
//! collision; the window is placed so the anchor falls at a random 30–75 % of it. Candidates
//! whose ego never gets going within `GIVE_UP_S` are dropped.

use crate::clip::{Frame, Object};

use super::SimConfig;
use super::ego::{EGO, EgoPlan};
use super::metrics::{RiskMetrics, StepMeasure, measure};
use super::mobil::{decide_all, start_lane_change};
use super::num::{SimRng, atan, round_to};
use super::traffic::TrafficSetup;
use super::world::World;

/// Warm-up length, s.
const WARMUP_S: f64 = 20.0;
/// Coarse warm-up step, s.
const WARMUP_DT: f64 = 0.1;
/// Candidates whose anchor has not happened this long after the ego starts wanting are dropped.
const GIVE_UP_S: f64 = 20.0;

/// Situation events drawn for the clip, triggered relative to the ego's lane-change start.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Events {
    /// Reaction delay forced on the target-lane follower, s.
    follower_delay_s: Option<f64>,
    /// Origin-lane leader brakes: (offset s, decel m/s², duration s).
    leader_brake: Option<(f64, f64, f64)>,
    /// A neighbour cuts into the target lane at this offset, s.
    cut_in_s: Option<f64>,
    /// When recording starts, the nearest target-lane vehicle behind it becomes a fast
    /// closer: desired and current speed raised to the ego's speed plus this, m/s.
    fast_closer_mps: Option<f64>,
}

impl Events {
    /// Draws the events; `dense` in [0, 1] (free flow to congested) shifts the mix from fast
    /// closers and inattentive followers (free-flow risks) towards cut-ins and braking waves,
    /// so that risk does not simply follow traffic density.
    fn sample(rng: &mut SimRng, dense: f64) -> Self {
        let weights = [0.55 + 0.3 * dense, 0.3 - 0.15 * dense, 0.15 - 0.15 * dense];
        let follower_delay_s = match rng.weighted(&weights) {
            0 => None,
            1 => Some(rng.range(1.2, 2.5)),
            _ => Some(rng.range(2.5, 5.0)),
        };
        Self {
            follower_delay_s,
            leader_brake: rng
                .chance(0.2 - 0.1 * dense)
                .then(|| (rng.range(-1.0, 1.5), rng.range(3.0, 7.0), rng.range(1.0, 2.5))),
            cut_in_s: rng.chance(0.12).then(|| rng.range(-0.5, 1.5)),
            fast_closer_mps: rng.chance(0.35 - 0.3 * dense).then(|| rng.range(5.0, 14.0)),
        }
    }
}

/// A simulated clip before rating: frames, measures and descriptors.
#[derive(Debug, Clone)]
pub struct Episode {
    /// Road setup.
    pub setup: TrafficSetup,
    /// The sampled frames of the window, times from 0.
    pub frames: Vec<Frame>,
    /// Aggregated objective measures over the window.
    pub metrics: RiskMetrics,
    /// +1 left, −1 right.
    pub direction: i32,
    /// Whether the ego aborted.
    pub aborted: bool,
    /// Short description of the situation events, for humans (`+`-joined, or `plain`).
    pub scenario: String,
}

/// Simulates candidate `index` of data set `seed`; None when the ego never got going.
pub fn simulate_episode(config: &SimConfig, seed: u64, index: u64) -> Option<Episode> {
    let mut rng = SimRng::new(seed, index, 0);
    let setup = TrafficSetup::sample_mix(&mut rng, config.traffic);
    let origin = rng.index(setup.lanes);
    let left = origin == 0 || (origin + 1 < setup.lanes && rng.chance(0.55));
    let target = if left { origin + 1 } else { origin - 1 };
    let ring_m = (2.0 * config.radius_m + 280.0).max(400.0);
    let mut world = setup.populate(ring_m, origin, &mut rng);
    let mut plan = EgoPlan::sample(origin, target, &mut rng);
    let dense = ((setup.density_per_km - 10.0) / 40.0).clamp(0.0, 1.0);
    let events = Events::sample(&mut rng, dense);
    let anchor_at = rng.range(0.3, 0.75);

    while world.t < WARMUP_S - 1e-9 {
        decide_all(&mut world, &mut rng);
        world.step(WARMUP_DT);
    }
    world.tow_away_wrecks();
    make_fast_closer(&mut world, &plan, &events);

    let sub = (1.0 / (config.fps * 0.05)).ceil().max(1.0) as usize;
    let dt = 1.0 / (config.fps * sub as f64);
    let clip_s = config.frames as f64 / config.fps;
    let want_at = world.t + clip_s;
    let mut samples: Vec<(f64, Frame)> = Vec::new();
    let mut measures: Vec<StepMeasure> = Vec::new();
    let mut ego_crash: Option<f64> = None;
    let mut fired = (false, false, false);
    let mut step = 0usize;
    loop {
        if step.is_multiple_of(sub) {
            samples.push((world.vehicles[EGO].x, sample_frame(&world, config.radius_m)));
        }
        let anchor = [plan.crossed_at, plan.aborted_at, ego_crash]
            .into_iter()
            .flatten()
            .fold(f64::INFINITY, f64::min);
        let fine_start = WARMUP_S;
        if anchor.is_finite() {
            let start = (anchor - anchor_at * clip_s).max(fine_start);
            let first = ((start - fine_start) * config.fps).floor() as usize;
            if samples.len() >= first + config.frames {
                let window = &samples[first..first + config.frames];
                let steps = &measures[first * sub..(first + config.frames - 1) * sub];
                let t0 = fine_start + first as f64 / config.fps;
                let t1 = t0 + clip_s;
                let collided = ego_crash.is_some_and(|t| t >= t0 && t < t1);
                return Some(finish(config.fps, setup, window, steps, collided, &plan, &events));
            }
        }
        if world.t > want_at + GIVE_UP_S {
            return None;
        }
        if world.t >= want_at - 1e-9 {
            plan.control(&mut world);
            fire_events(&mut world, &plan, &events, &mut fired, &mut rng);
        }
        decide_all(&mut world, &mut rng);
        let before = world.collisions.len();
        world.step(dt);
        if ego_crash.is_none() && world.collisions[before..].iter().any(|c| c.a == EGO || c.b == EGO) {
            ego_crash = Some(world.t);
        }
        measures.push(measure(&world, &plan));
        step += 1;
    }
}

/// Speeds up the nearest target-lane vehicle 15–120 m behind the ego (a fast closer); done
/// before recording starts, so no speed jump is ever seen.
fn make_fast_closer(world: &mut World, plan: &EgoPlan, events: &Events) {
    let Some(extra) = events.fast_closer_mps else {
        return;
    };
    let target = plan.target;
    let behind = world.follower_where(EGO, |j| j != EGO && world.occupies(j, target));
    if let Some((j, _)) = behind.filter(|(_, gap)| (15.0..120.0).contains(gap)) {
        let speed = world.vehicles[EGO].v + extra;
        let v = &mut world.vehicles[j];
        v.driver.desired_speed = v.driver.desired_speed.max(speed + 2.0);
        v.v = v.v.max(speed);
    }
}

/// Triggers the situation events once their time relative to the change start has come.
fn fire_events(world: &mut World, plan: &EgoPlan, events: &Events, fired: &mut (bool, bool, bool), rng: &mut SimRng) {
    let Some(start) = plan.started_at else {
        return;
    };
    let t = world.t;
    if !fired.0 {
        fired.0 = true;
        if let (Some(delay), Some(f)) = (events.follower_delay_s, plan.follower) {
            world.vehicles[f].driver.reaction_s = delay;
        }
    }
    if let Some((offset, decel, duration)) = events.leader_brake.filter(|_| !fired.1)
        && t >= start + offset
    {
        fired.1 = true;
        let origin = plan.origin;
        if let Some((j, _)) = world.leader_where(EGO, |j| j != EGO && world.occupies(j, origin)) {
            world.vehicles[j].override_accel = Some((t + duration, -decel));
        }
    }
    if let Some(offset) = events.cut_in_s.filter(|_| !fired.2)
        && t >= start + offset
    {
        fired.2 = true;
        cut_in(world, plan, rng);
    }
}

/// Makes a neighbour (beyond the target lane, else ahead in the origin lane) move into the
/// target lane near the ego, accepting any hole longer than 1 m.
fn cut_in(world: &mut World, plan: &EgoPlan, rng: &mut SimRng) {
    let (o, k) = (plan.origin as i64, plan.target as i64);
    let beyond = k + (k - o);
    let near = |w: &World, j: usize, lane: i64| {
        lane >= 0
            && w.occupies(j, lane as usize)
            && w.vehicles[j].lateral.is_none()
            && !w.vehicles[j].crashed
            && (-10.0..30.0).contains(&w.dx(EGO, j))
    };
    let pick = (1..world.vehicles.len())
        .find(|&j| beyond < world.lanes as i64 && near(world, j, beyond))
        .or_else(|| (1..world.vehicles.len()).find(|&j| near(world, j, o) && world.dx(EGO, j) > 0.0));
    let Some(j) = pick else {
        return;
    };
    let target = plan.target;
    let lead = world.leader_where(j, |m| m != j && world.occupies(m, target));
    let lag = world.follower_where(j, |m| m != j && world.occupies(m, target));
    if lead.is_some_and(|(_, g)| g < 1.0) || lag.is_some_and(|(_, g)| g < 1.0) {
        return;
    }
    start_lane_change(world, j, target, rng.range(2.0, 3.5));
    world.vehicles[j].next_decision_t = world.t + 30.0;
}

/// The objects within `radius` of the ego, x relative to the ego (shifted later).
fn sample_frame(world: &World, radius: f64) -> Frame {
    let ego_y = world.vehicles[EGO].y;
    let mut objects: Vec<(u32, Object)> = Vec::new();
    for (j, v) in world.vehicles.iter().enumerate() {
        let dx = world.dx(EGO, j);
        let dy = v.y - ego_y;
        if dx * dx + dy * dy > radius * radius {
            continue;
        }
        let id = if j == EGO {
            "ego".to_owned()
        } else {
            format!("v{}", v.id)
        };
        objects.push((
            if j == EGO { 0 } else { v.id },
            Object {
                id,
                class: v.class,
                x: dx,
                y: v.y,
                heading: atan(v.slope),
                speed: v.v * (1.0 + v.slope * v.slope).sqrt(),
                length: v.length,
                width: v.width,
                lane_id: Some(world.nearest_lane(v.y) as i64),
            },
        ));
    }
    objects.sort_by_key(|(k, _)| *k);
    Frame {
        t: world.t,
        objects: objects.into_iter().map(|(_, o)| o).collect(),
        image: None,
    }
}

/// Builds the episode from its window: times from 0, x from the ego's first position, rounded.
fn finish(
    fps: f64,
    setup: TrafficSetup,
    window: &[(f64, Frame)],
    steps: &[StepMeasure],
    collided: bool,
    plan: &EgoPlan,
    events: &Events,
) -> Episode {
    let x_ref = window[0].0;
    let frames = window
        .iter()
        .enumerate()
        .map(|(k, (ego_x, frame))| Frame {
            t: round_to(k as f64 / fps, 1e3),
            objects: frame
                .objects
                .iter()
                .map(|o| Object {
                    x: round_to(ego_x - x_ref + o.x, 1e3),
                    y: round_to(o.y, 1e3),
                    heading: round_to(o.heading, 1e4),
                    speed: round_to(o.speed, 1e3),
                    length: round_to(o.length, 1e3),
                    width: round_to(o.width, 1e3),
                    ..o.clone()
                })
                .collect(),
            image: None,
        })
        .collect();
    let mut tags = Vec::new();
    if events.follower_delay_s.is_some() && plan.follower.is_some() {
        tags.push("slow_follower");
    }
    if events.leader_brake.is_some() {
        tags.push("leader_brakes");
    }
    if events.cut_in_s.is_some() {
        tags.push("cut_in");
    }
    if events.fast_closer_mps.is_some() {
        tags.push("fast_closer");
    }
    if plan.aborted_at.is_some() {
        tags.push("aborted");
    }
    let scenario = if tags.is_empty() {
        "plain".to_owned()
    } else {
        tags.join("+")
    };
    Episode {
        setup,
        frames,
        metrics: RiskMetrics::aggregate(steps, collided),
        direction: if plan.target > plan.origin { 1 } else { -1 },
        aborted: plan.aborted_at.is_some(),
        scenario,
    }
}
