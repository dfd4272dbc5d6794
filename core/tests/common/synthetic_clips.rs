//! Synthetic lane-change clips for the model's tests and benchmarks (included by `#[path]`).
//!
//! A "risky" clip has one car that closes to within 4 m of the ego mid-clip; in a "safe" clip
//! every other car stays more than 16 m away.

#![allow(dead_code)]

use scenerisk_core::split::Rng;
use scenerisk_core::{Clip, Frame, Lane, Object, ObjectClass};

/// Lane width of the synthetic road, metres.
const LANE_WIDTH: f64 = 3.5;

/// A car at (`x`, `y`) driving along +x at `speed`.
fn car(id: String, x: f64, y: f64, speed: f64) -> Object {
    Object {
        id,
        class: ObjectClass::Car,
        x,
        y,
        heading: 0.0,
        speed,
        length: 4.6,
        width: 1.9,
        lane_id: None,
    }
}

/// A clip of `frames` frames at 10 fps with `others` other cars; `risky` sets the label and
/// whether car 0 comes within 4 m of the ego. `seed` varies the placement.
pub fn clip(id: &str, risky: bool, frames: usize, others: usize, seed: u64) -> Clip {
    let mut rng = Rng::new(seed);
    let mut jitter = move || (rng.below(1000) as f64 / 1000.0) - 0.5;
    let lanes = (0..3)
        .map(|i| Lane {
            id: i,
            y_center_m: LANE_WIDTH * (1.0 - i as f64),
        })
        .collect();
    let starts: Vec<(f64, f64)> = (0..others)
        .map(|k| {
            let side = if k % 2 == 0 { 1.0 } else { -1.0 };
            let gap = 17.5 + 1.5 * k as f64 + jitter();
            (side * gap, LANE_WIDTH * ((k % 3) as f64 - 1.0))
        })
        .collect();
    let frames = (0..frames)
        .map(|f| {
            let t = f as f64 / 10.0;
            let progress = f as f64 / frames.max(2) as f64;
            let ego = car("ego".into(), 25.0 * t, LANE_WIDTH * progress, 25.0);
            let mut objects = vec![ego.clone()];
            for (k, &(dx, y)) in starts.iter().enumerate() {
                let (dx, y) = if risky && k == 0 {
                    // Closes from 18 m to about 2 m in the ego's path mid-clip, then stays close.
                    ((18.0 - 32.0 * progress).max(2.0 + jitter()), ego.y)
                } else {
                    (dx, y)
                };
                objects.push(car(format!("car-{k}"), ego.x + dx, y, 25.0));
            }
            Frame {
                t,
                objects,
                image: None,
            }
        })
        .collect();
    Clip {
        clip_id: id.into(),
        source: "synthetic".into(),
        fps: 10.0,
        lane_width_m: LANE_WIDTH,
        lanes,
        ego_id: "ego".into(),
        frames,
        label: Some(u8::from(risky)),
        risk_score: None,
        ratings: None,
        metrics: None,
    }
}
