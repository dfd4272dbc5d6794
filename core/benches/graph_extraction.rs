//! Scene-graph extraction speed: a 36-frame clip with 10 vehicles per frame on a 3-lane road.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use scenerisk_core::{Clip, Frame, GraphConfig, Lane, Object, ObjectClass, SceneGraph};

/// A deterministic 36-frame clip: the ego drifts one lane left among 9 cars spread over 3 lanes.
fn bench_clip() -> Clip {
    let lanes = (0..3)
        .map(|i| Lane {
            id: i,
            y_center_m: 3.5 * (i as f64 - 1.0),
        })
        .collect();
    let frames = (0..36)
        .map(|f| {
            let t = f as f64 / 10.0;
            let ego = vehicle("ego", 25.0 * t, 3.5 * (t / 3.6), 25.0);
            let others = (0..9).map(|k| {
                let lane = (k % 3) as f64 - 1.0;
                let speed = 20.0 + k as f64;
                vehicle(
                    &format!("car-{k}"),
                    -20.0 + 5.0 * k as f64 + speed * t,
                    3.5 * lane,
                    speed,
                )
            });
            Frame {
                t,
                objects: std::iter::once(ego).chain(others).collect(),
                image: None,
            }
        })
        .collect();
    Clip {
        clip_id: "bench".into(),
        source: "bench".into(),
        fps: 10.0,
        lane_width_m: 3.5,
        lanes,
        ego_id: "ego".into(),
        frames,
        label: None,
        risk_score: None,
        ratings: None,
        metrics: None,
    }
}

fn vehicle(id: &str, x: f64, y: f64, speed: f64) -> Object {
    Object {
        id: id.into(),
        class: ObjectClass::Car,
        x,
        y,
        heading: 0.0,
        speed,
        length: 4.5,
        width: 1.8,
        lane_id: None,
    }
}

fn graph_extraction(c: &mut Criterion) {
    let clip = bench_clip();
    let config = GraphConfig::paper();
    let mut group = c.benchmark_group("graph_extraction");
    group.throughput(Throughput::Elements(clip.frames.len() as u64));
    group.bench_function("clip_36_frames_10_vehicles", |b| {
        b.iter(|| SceneGraph::of_clip(black_box(&clip), &config).expect("valid clip"))
    });
    group.finish();
}

criterion_group!(benches, graph_extraction);
criterion_main!(benches);
