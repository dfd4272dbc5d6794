//! Realistic synthetic lane-change clips and a dash-cam that films them, for round-trip tests.

#![allow(dead_code)]

use scenerisk_core::image::Pinhole;
use scenerisk_core::image::detections::Detection;
use scenerisk_core::{Clip, Frame, Lane, Object, ObjectClass};

/// Image size of the test camera (the paper's Honda clips are 1280 × 720).
pub const IMAGE: [f64; 2] = [1280.0, 720.0];

/// A 1280 × 720 dash-cam, f = 1000 px, 1.4 m above the road, pitched down 2°.
pub fn camera() -> Pinhole {
    Pinhole {
        focal_px: 1000.0,
        cx: 640.0,
        cy: 360.0,
        height_m: 1.4,
        pitch_deg: 2.0,
    }
}

/// A vehicle's plan: class, start (x, y), speed, and an optional lane change (start time, dy).
pub struct Plan {
    pub id: &'static str,
    pub class: ObjectClass,
    pub x0: f64,
    pub y0: f64,
    pub speed: f64,
    pub change: Option<(f64, f64)>,
}

/// Duration of every lane change (s).
const CHANGE_S: f64 = 3.0;

/// Lateral offset and lateral speed at time `t` of a cosine lane change of `dy` starting at `t0`.
fn lateral(t: f64, change: Option<(f64, f64)>) -> (f64, f64) {
    let Some((t0, dy)) = change else { return (0.0, 0.0) };
    let s = ((t - t0) / CHANGE_S).clamp(0.0, 1.0);
    let rate = if (0.0..1.0).contains(&s) {
        dy * std::f64::consts::PI / (2.0 * CHANGE_S) * (std::f64::consts::PI * s).sin()
    } else {
        0.0
    };
    (dy * (1.0 - (std::f64::consts::PI * s).cos()) / 2.0, rate)
}

/// A 36-frame, 10 fps clip on three 3.5 m lanes; the first plan is the ego.
pub fn clip(id: &str, plans: &[Plan]) -> Clip {
    let frames = (0..36)
        .map(|f| {
            let t = f as f64 / 10.0;
            let objects = plans
                .iter()
                .map(|p| {
                    let (dy, vy) = lateral(t, p.change);
                    let (length, width) = p.class.typical_size();
                    Object {
                        id: p.id.into(),
                        class: p.class,
                        x: p.x0 + p.speed * t,
                        y: p.y0 + dy,
                        heading: vy.atan2(p.speed),
                        speed: p.speed.hypot(vy),
                        length,
                        width,
                        lane_id: Some(((p.y0 + dy) / 3.5).round() as i64),
                    }
                })
                .collect();
            Frame {
                t,
                objects,
                image: None,
            }
        })
        .collect();
    Clip {
        clip_id: id.into(),
        source: "synthetic round-trip test".into(),
        fps: 10.0,
        lane_width_m: 3.5,
        lanes: [1, 0, -1]
            .map(|k| Lane {
                id: k,
                y_center_m: k as f64 * 3.5,
            })
            .to_vec(),
        ego_id: plans[0].id.into(),
        frames,
        label: None,
        risk_score: None,
        ratings: None,
        metrics: None,
    }
}

/// Three multi-vehicle lane-change scenes: ego changes left, right, and with a cut-in ahead.
pub fn scenes() -> Vec<Clip> {
    use ObjectClass::{Car, Motorcycle, Truck};
    let p = |id, class, x0, y0, speed, change| Plan {
        id,
        class,
        x0,
        y0,
        speed,
        change,
    };
    vec![
        clip(
            "left",
            &[
                p("ego", Car, 0.0, 0.0, 25.0, Some((0.3, 3.5))),
                p("lead", Car, 22.0, 0.0, 22.0, None),
                p("left-ahead", Car, 14.0, 3.5, 27.0, None),
                p("right-truck", Truck, 30.0, -3.5, 21.0, None),
                p("far", Car, 55.0, 3.5, 24.0, None),
                p("behind", Car, -12.0, 3.5, 28.0, None),
            ],
        ),
        clip(
            "right",
            &[
                p("ego", Car, 0.0, 0.0, 24.0, Some((0.5, -3.5))),
                p("lead", Car, 18.0, 0.0, 23.0, None),
                p("moto", Motorcycle, 11.0, -3.5, 26.0, None),
                p("right-lead", Car, 35.0, -3.5, 22.0, None),
                p("left", Truck, 25.0, 3.5, 24.0, None),
            ],
        ),
        clip(
            "cut-in",
            &[
                p("ego", Car, 0.0, 0.0, 26.0, Some((1.0, 3.5))),
                p("cutter", Car, 20.0, -3.5, 24.0, Some((0.0, 3.5))),
                p("lead", Car, 40.0, 0.0, 25.0, None),
                p("left-lead", Car, 28.0, 3.5, 23.0, None),
            ],
        ),
    ]
}

/// Ground-frame corners (x, y, z) of an object's 3-D box relative to the ego, `height` tall.
fn corners(o: &Object, ego: &Object, height: f64) -> Vec<[f64; 3]> {
    let (s, c) = o.heading.sin_cos();
    let mut out = Vec::new();
    for (a, b) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        let (dx, dy) = (a * o.length / 2.0, b * o.width / 2.0);
        let (x, y) = (o.x - ego.x + dx * c - dy * s, o.y - ego.y + dx * s + dy * c);
        out.push([x, y, 0.0]);
        out.push([x, y, height]);
    }
    out
}

/// The box the camera sees of `o`, rounded to whole pixels; `None` unless wholly in the image.
pub fn image_box(cam: &Pinhole, o: &Object, ego: &Object) -> Option<[f64; 4]> {
    let height = if o.class == ObjectClass::Truck { 3.5 } else { 1.5 };
    let pixels: Option<Vec<[f64; 2]>> = corners(o, ego, height).into_iter().map(|p| cam.project(p)).collect();
    let pixels = pixels?;
    let (u0, u1) = pixels
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[0]), b.max(p[0])));
    let (v0, v1) = pixels
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p[1]), b.max(p[1])));
    let inside = u0 >= 0.0 && v0 >= 0.0 && u1 <= IMAGE[0] && v1 <= IMAGE[1];
    inside.then(|| {
        let [u0, v0, u1, v1] = [u0, v0, u1, v1].map(f64::round);
        [u0, v0, u1 - u0, v1 - v0]
    })
}

/// COCO-style detections of every non-ego vehicle in view, with track ids if `with_ids`.
pub fn detections(clip: &Clip, cam: &Pinhole, with_ids: bool) -> Vec<Detection> {
    let mut out = Vec::new();
    for (f, frame) in clip.frames.iter().enumerate() {
        let ego = frame.object(&clip.ego_id).expect("ego in every frame");
        for o in frame.objects.iter().filter(|o| o.id != ego.id) {
            if let Some(bbox) = image_box(cam, o, ego) {
                out.push(Detection {
                    frame: f,
                    class: o.class.name().into(),
                    bbox,
                    score: 0.9,
                    track_id: with_ids.then(|| o.id.clone()),
                });
            }
        }
    }
    out
}
