//! The pixel baseline's raster of a hand-made frame, pixel for pixel against the golden file
//! `tests/fixtures/raster.txt` (one character a pixel: `.` off-road, `-` road, `=` lane edge,
//! `c` car, `t` truck, `s` motorcycle, bicycle or pedestrian, `E` the ego). After an intended
//! change of the drawing, regenerate it with
//! `UPDATE_GOLDEN=1 cargo test -p scenerisk-core --test raster` and look at the diff.

use scenerisk_core::raster::{Paint, RasterConfig, clip_codes, raster};
use scenerisk_core::{Clip, Frame, Lane, Object, ObjectClass};

const GOLDEN: &str = include_str!("fixtures/raster.txt");

/// An object of `class` at (`x`, `y`) with `heading`, of the class's usual size.
fn object(id: &str, class: ObjectClass, (x, y): (f64, f64), heading: f64, (length, width): (f64, f64)) -> Object {
    Object {
        id: id.into(),
        class,
        x,
        y,
        heading,
        speed: 20.0,
        length,
        width,
        lane_id: None,
    }
}

/// Three lanes of 3.5 m (centres at 0, 3.5 and 7 m); the ego in the middle lane, moving left
/// (heading 0.1 rad); a car 9 m ahead in the ego's lane, a truck 20 m behind in the left lane, a
/// motorcycle ahead in the right lane at an angle, a pedestrian beside the road and a car beyond
/// the raster's reach.
fn hand_made() -> Clip {
    let frame = Frame {
        t: 0.0,
        objects: vec![
            object("ego", ObjectClass::Car, (100.0, 3.6), 0.1, (4.6, 1.9)),
            object("lead", ObjectClass::Car, (109.0, 3.4), 0.0, (4.6, 1.9)),
            object("truck", ObjectClass::Truck, (80.0, 7.0), 0.0, (12.0, 2.5)),
            object("moto", ObjectClass::Motorcycle, (120.0, 0.3), 0.5, (2.2, 0.8)),
            object("walker", ObjectClass::Pedestrian, (95.0, -4.0), 0.0, (0.5, 0.5)),
            object("far", ObjectClass::Car, (160.0, 0.0), 0.0, (4.6, 1.9)),
        ],
        image: None,
    };
    Clip {
        clip_id: "hand-made".into(),
        source: "test".into(),
        fps: 10.0,
        lane_width_m: 3.5,
        lanes: (0..3)
            .map(|i| Lane {
                id: i,
                y_center_m: 3.5 * i as f64,
            })
            .collect(),
        ego_id: "ego".into(),
        frames: vec![frame],
        label: None,
        risk_score: None,
        ratings: None,
        metrics: None,
    }
}

#[test]
fn the_raster_of_a_hand_made_frame_matches_the_golden_file() {
    let clip = hand_made();
    let text = raster(&clip, &clip.frames[0], &RasterConfig::default()).to_text();
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::write(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/raster.txt"), &text).unwrap();
    }
    assert_eq!(text.lines().count(), 64);
    for (row, (got, want)) in text.lines().zip(GOLDEN.lines()).enumerate() {
        assert_eq!(
            got, want,
            "row {row} differs; rerun with UPDATE_GOLDEN=1 if the change is intended"
        );
    }
    assert_eq!(text, GOLDEN);
}

#[test]
fn every_road_user_is_drawn_and_the_ego_sits_in_the_centre() {
    let clip = hand_made();
    let r = raster(&clip, &clip.frames[0], &RasterConfig::default());
    let at = |col: usize, row: usize| r.paint[row * r.width + col];
    // The ego's centre is the corner of the four middle pixels.
    for (col, row) in [(31, 31), (32, 31), (31, 32), (32, 32)] {
        assert_eq!(at(col, row), Paint::Ego);
    }
    for paint in [
        Paint::Car,
        Paint::Truck,
        Paint::Small,
        Paint::Marking,
        Paint::Road,
        Paint::Off,
    ] {
        assert!(r.paint.contains(&paint), "{paint:?} missing");
    }
    // The pedestrian (0.5 m square) still covers the pixel at its centre.
    assert_eq!(at(25, 47), Paint::Small);
}

#[test]
fn a_clip_gives_the_codes_of_its_chosen_frames() {
    let mut clip = hand_made();
    let mut later = clip.frames[0].clone();
    later.t = 0.1;
    later.objects[1].x = 104.0;
    clip.frames.push(later);
    let config = RasterConfig {
        width: 16,
        height: 8,
        half_length_m: 20.0,
        half_width_m: 8.0,
    };
    let codes = clip_codes(&clip, 3, &config);
    let frame = |f: usize| raster(&clip, &clip.frames[f], &config).codes();
    assert_eq!(codes, [frame(0), frame(1), frame(1)].concat());
    assert_ne!(frame(0), frame(1), "the lead car moved");
}
