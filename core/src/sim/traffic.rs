//! The traffic situation of one clip: road, density, vehicle mix, and its initial placement.

use crate::clip::ObjectClass;

use super::idm::sample_vehicle;
use super::num::SimRng;
use super::world::{Vehicle, World};

/// Road and traffic parameters drawn for one clip.
#[derive(Debug, Clone, PartialEq)]
pub struct TrafficSetup {
    /// Number of lanes, 2..=5.
    pub lanes: usize,
    /// Lane width, m (3.0..3.75).
    pub lane_width: f64,
    /// Vehicles per km and lane, from free flow (~6) to stop-and-go (~65).
    pub density_per_km: f64,
    /// Speed limit that desired speeds scatter around, m/s.
    pub speed_limit: f64,
    /// Share of trucks among vehicles in the two rightmost lanes.
    pub truck_share: f64,
    /// Share of motorcycles.
    pub motorcycle_share: f64,
}

/// Which traffic a data set draws: the paper-like mix, or a variant for transfer tests. A
/// variant draws everything the mix draws, in the same order, then changes one thing with draws of
/// its own, so the mix's data sets stay exactly as they were.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TrafficMix {
    /// Lanes 2–5, free flow to congestion, 3–20 % trucks (every `*-syn` preset).
    #[default]
    Mixed,
    /// Always five lanes.
    FiveLanes,
    /// Dense stop-and-go: 45–80 vehicles per km and lane, speed limits of 8–16 m/s.
    StopAndGo,
    /// Trucks make up 35–60 % of the vehicles in the two rightmost lanes.
    TruckHeavy,
}

impl TrafficSetup {
    /// Samples a setup of `mix` (see [`Self::sample`] for [`TrafficMix::Mixed`]).
    pub fn sample_mix(rng: &mut SimRng, mix: TrafficMix) -> Self {
        let mut setup = Self::sample(rng);
        match mix {
            TrafficMix::Mixed => {}
            TrafficMix::FiveLanes => setup.lanes = 5,
            TrafficMix::StopAndGo => {
                setup.density_per_km = rng.range(45.0, 80.0);
                setup.speed_limit = rng.range(8.0, 16.0);
            }
            TrafficMix::TruckHeavy => setup.truck_share = rng.range(0.35, 0.6),
        }
        setup
    }

    /// Samples a setup: lanes 2/3/4/5 with weights 15/55/20/10 %, densities from three regimes
    /// (free 6–18, moderate 18–35, congested 35–65 veh/km/lane at 35/40/25 %).
    pub fn sample(rng: &mut SimRng) -> Self {
        let lanes = 2 + rng.weighted(&[0.15, 0.55, 0.20, 0.10]);
        let density_per_km = match rng.weighted(&[0.35, 0.40, 0.25]) {
            0 => rng.range(6.0, 18.0),
            1 => rng.range(18.0, 35.0),
            _ => rng.range(35.0, 65.0),
        };
        Self {
            lanes,
            lane_width: rng.range(3.0, 3.75),
            density_per_km,
            speed_limit: rng.range(22.0, 36.0),
            truck_share: rng.range(0.03, 0.2),
            motorcycle_share: rng.range(0.0, 0.08),
        }
    }

    /// Places vehicles lane by lane with jittered gaps near IDM equilibrium speeds; the ego
    /// (index 0, always a car) is the first vehicle of lane `ego_lane`.
    pub fn populate(&self, ring_m: f64, ego_lane: usize, rng: &mut SimRng) -> World {
        let mut vehicles: Vec<Vehicle> = Vec::new();
        let mut next_id = 1u32;
        for lane in 0..self.lanes {
            let wanted = (self.density_per_km * ring_m / 1000.0).round().max(1.0) as usize;
            let mut bodies = Vec::with_capacity(wanted);
            for k in 0..wanted {
                let is_ego = lane == ego_lane && k == 0;
                let class = if is_ego {
                    ObjectClass::Car
                } else if lane < 2 && rng.chance(self.truck_share) {
                    ObjectClass::Truck
                } else if rng.chance(self.motorcycle_share) {
                    ObjectClass::Motorcycle
                } else {
                    ObjectClass::Car
                };
                bodies.push((class, sample_vehicle(class, self.speed_limit, rng)));
            }
            // Drop vehicles (never the ego) until every gap can be at least 4 m.
            while bodies.len() > 1 {
                let used: f64 = bodies.iter().map(|(_, (len, _, _))| len + 4.0).sum();
                if used <= ring_m {
                    break;
                }
                bodies.pop();
            }
            let total_len: f64 = bodies.iter().map(|(_, (len, _, _))| len).sum();
            let jitter: Vec<f64> = bodies.iter().map(|_| rng.range(0.6, 1.4)).collect();
            let jitter_sum: f64 = jitter.iter().sum();
            let free = ring_m - total_len;
            let mut rear = if lane == ego_lane { 0.0 } else { rng.range(0.0, ring_m) };
            for (k, ((class, (length, width, driver)), j)) in bodies.into_iter().zip(jitter).enumerate() {
                let gap = free * j / jitter_sum;
                let v = ((gap - driver.min_gap) / driver.time_headway).clamp(0.0, driver.desired_speed);
                let is_ego = lane == ego_lane && k == 0;
                let id = if is_ego {
                    0
                } else {
                    next_id += 1;
                    next_id - 1
                };
                let vehicle = Vehicle {
                    id,
                    class,
                    length,
                    width,
                    driver,
                    x: rear + length / 2.0,
                    v,
                    a: 0.0,
                    y: lane as f64 * self.lane_width,
                    slope: 0.0,
                    lane,
                    lateral: None,
                    perceived: None,
                    pending: None,
                    crashed: false,
                    override_accel: None,
                    next_decision_t: rng.range(0.0, 1.0),
                };
                if is_ego {
                    vehicles.insert(0, vehicle);
                } else {
                    vehicles.push(vehicle);
                }
                rear += length + gap;
            }
        }
        World::new(ring_m, self.lanes, self.lane_width, vehicles)
    }
}
