//! Turning a simulated episode into a rated, labelled clip.

use serde_json::{Map, Value};

use crate::clip::{Clip, Lane};

use super::episode::{Episode, simulate_episode};
use super::num::{SimRng, round_to};
use super::raters::mean_rating;
use super::{Panel, SimConfig};

/// Simulates and rates candidate `index`; None when the candidate was dropped.
pub fn generate_candidate(config: &SimConfig, panel: &Panel, seed: u64, index: u64) -> Option<Clip> {
    let episode = simulate_episode(config, seed, index)?;
    Some(build_clip(config, panel, seed, index, &episode))
}

/// The clip of an episode: lanes, rounded frames, metrics, ratings and label.
pub fn build_clip(config: &SimConfig, panel: &Panel, seed: u64, index: u64, e: &Episode) -> Clip {
    let w = e.setup.lane_width;
    let lanes = (0..e.setup.lanes)
        .map(|k| Lane {
            id: k as i64,
            y_center_m: round_to(k as f64 * w, 1e3),
        })
        .collect();
    let risk = e.metrics.objective_risk();
    let mut rng = SimRng::new(seed, index, 1);
    let ratings = panel.rate(risk, &mut rng);
    let mean = mean_rating(&ratings);
    let m = &e.metrics;
    let num = |v: Option<f64>| v.map_or(Value::Null, |v| Value::from(round_to(v, 1e3)));
    let mut metrics = Map::new();
    metrics.insert("min_ttc_s".into(), num(m.min_ttc_s));
    metrics.insert("min_ttc_fast_s".into(), num(m.min_ttc_fast_s));
    metrics.insert("min_gap_m".into(), num(m.min_gap_m));
    metrics.insert("min_thw_s".into(), num(m.min_thw_s));
    metrics.insert("max_follower_decel_mps2".into(), num(m.max_follower_decel_mps2));
    metrics.insert("max_drac_mps2".into(), num(Some(m.max_drac_mps2)));
    metrics.insert("max_ego_decel_mps2".into(), num(Some(m.max_ego_decel_mps2)));
    metrics.insert("collision".into(), Value::Bool(m.collision));
    metrics.insert("objective_risk".into(), num(Some(risk)));
    let direction = if e.direction > 0 { "left" } else { "right" };
    metrics.insert("lane_change_direction".into(), direction.into());
    metrics.insert("aborted".into(), Value::Bool(e.aborted));
    metrics.insert("scenario".into(), e.scenario.clone().into());
    metrics.insert("density_veh_per_km_lane".into(), num(Some(e.setup.density_per_km)));
    metrics.insert("speed_limit_mps".into(), num(Some(e.setup.speed_limit)));
    Clip {
        clip_id: format!("sim{seed}-{index:05}"),
        source: format!("scenerisk-sim/1 {} seed={seed} candidate={index}", config.name),
        fps: config.fps,
        lane_width_m: round_to(w, 1e3),
        lanes,
        ego_id: "ego".into(),
        frames: e.frames.clone(),
        label: config.label_rule.label(mean),
        risk_score: Some(mean),
        ratings: Some(ratings),
        metrics: Some(metrics),
    }
}
