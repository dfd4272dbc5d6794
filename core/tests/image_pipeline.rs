//! The real-image pipeline: homography and pinhole geometry, and the round trip
//! ground-truth clip → dash-cam boxes → pipeline clip → scene graphs.

mod synthetic;

use std::collections::{BTreeSet, HashMap};

use scenerisk_core::image::pipeline::{ImageClipConfig, build_clip};
use scenerisk_core::image::{Camera, Homography, HomographyError, Projector};
use scenerisk_core::{Clip, GraphConfig, SceneGraph};

#[test]
fn homography_recovers_a_known_mapping() {
    let truth = [[0.02, -0.001, -5.0], [0.0005, 0.03, -8.0], [0.00001, 0.0004, 1.0]];
    let known = Homography { matrix: truth };
    let from = [[100.0, 600.0], [1100.0, 620.0], [700.0, 400.0], [500.0, 420.0]];
    let to = from.map(|p| known.apply(p).unwrap());
    let fitted = Homography::from_points(&from, &to).unwrap();
    for (row, want) in fitted.matrix.iter().zip(truth) {
        for (got, want) in row.iter().zip(want) {
            assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        }
    }
    let back = fitted.inverse().unwrap();
    for p in [[640.0, 500.0], [10.0, 700.0], [1270.0, 380.0]] {
        let q = back.apply(fitted.apply(p).unwrap()).unwrap();
        assert!(
            (q[0] - p[0]).abs() < 1e-6 && (q[1] - p[1]).abs() < 1e-6,
            "{p:?} -> {q:?}"
        );
    }
}

#[test]
fn degenerate_points_are_refused() {
    let collinear = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [5.0, 1.0]];
    let ground = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    assert_eq!(
        Homography::from_points(&collinear, &ground),
        Err(HomographyError::Degenerate)
    );
    let nan = [[f64::NAN, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    assert_eq!(Homography::from_points(&nan, &ground), Err(HomographyError::NotFinite));
}

#[test]
fn pinhole_projection_and_back_projection_round_trip() {
    let cam = synthetic::camera();
    for ground in [[5.0, 0.0], [20.0, 3.5], [60.0, -7.0], [8.0, -2.0]] {
        let pixel = cam.project([ground[0], ground[1], 0.0]).unwrap();
        let back = cam.ground_point(pixel).unwrap();
        assert!((back[0] - ground[0]).abs() < 1e-9 && (back[1] - ground[1]).abs() < 1e-9);
    }
    // A point to the left projects left of the centre; the horizon and behind are refused.
    assert!(cam.project([20.0, 3.5, 0.0]).unwrap()[0] < 640.0);
    assert_eq!(cam.ground_point([640.0, 300.0]), None);
    assert_eq!(cam.project([-5.0, 0.0, 0.0]), None);
}

#[test]
fn homography_camera_from_four_road_points_matches_the_pinhole() {
    let cam = synthetic::camera();
    let ground = [[8.0, -3.0], [8.0, 3.0], [40.0, 3.0], [40.0, -3.0]];
    let image = ground.map(|[x, y]| cam.project([x, y, 0.0]).unwrap());
    let camera = Camera::from_points(image, ground).unwrap();
    let reread = Camera::from_toml_str(&camera.to_toml_string()).unwrap();
    assert_eq!(reread, camera);
    let projector = reread.projector().unwrap();
    for p in [[15.0, 1.0], [60.0, -5.0], [6.0, 0.0]] {
        let pixel = cam.project([p[0], p[1], 0.0]).unwrap();
        let got = projector.ground_point(pixel).unwrap();
        assert!(
            (got[0] - p[0]).abs() < 1e-6 && (got[1] - p[1]).abs() < 1e-6,
            "{p:?} -> {got:?}"
        );
    }
    assert_eq!(projector.ground_point([640.0, 100.0]), None, "above the horizon");
}

/// The largest longitudinal and lateral errors (m) over every vehicle seen, and how many; also
/// prints the mean absolute errors.
fn position_errors(truth: &Clip, got: &Clip) -> (f64, f64, usize) {
    let (mut ex, mut ey, mut n, mut sx, mut sy) = (0.0_f64, 0.0_f64, 0, 0.0, 0.0);
    for (tf, gf) in truth.frames.iter().zip(&got.frames) {
        let ego = tf.object(&truth.ego_id).unwrap();
        for o in gf.objects.iter().filter(|o| o.id != "ego") {
            let t = tf.object(o.id.trim_start_matches("trk-")).unwrap();
            let (dx, dy) = ((o.x - (t.x - ego.x)).abs(), (o.y - (t.y - ego.y)).abs());
            (ex, ey, sx, sy, n) = (ex.max(dx), ey.max(dy), sx + dx, sy + dy, n + 1);
        }
    }
    println!(
        "{}: mean error {:.3} m along, {:.3} m across",
        truth.clip_id,
        sx / n as f64,
        sy / n as f64
    );
    (ex, ey, n)
}

/// Edge triples per frame, ignoring the constant lane → Road edges; pipeline ids mapped back.
fn triples(clip: &Clip, keep: &dyn Fn(usize, &str) -> bool) -> Vec<BTreeSet<(String, String, String)>> {
    let mut clip = clip.clone();
    for (f, frame) in clip.frames.iter_mut().enumerate() {
        frame.objects.retain(|o| keep(f, &o.id));
        for o in &mut frame.objects {
            o.id = o.id.trim_start_matches("trk-").to_owned();
        }
    }
    let graphs = SceneGraph::of_clip(&clip, &GraphConfig::paper()).unwrap();
    graphs
        .iter()
        .map(|g| {
            g.triples()
                .into_iter()
                .filter(|(_, _, o)| o != "Road")
                .map(|(s, r, o)| (s, r.to_owned(), o))
                .collect()
        })
        .collect()
}

/// Shared edges / all edges (Jaccard) of the truth graphs, restricted to the vehicles in view,
/// and the pipeline graphs, over every frame of every scene.
fn round_trip(with_ids: bool) -> (f64, f64, usize, f64) {
    let cam = synthetic::camera();
    let projector = Projector::Pinhole(cam);
    let (mut shared, mut union, mut max_x, mut max_y, mut seen) = (0usize, 0usize, 0.0_f64, 0.0_f64, 0);
    for truth in synthetic::scenes() {
        let detections = synthetic::detections(&truth, &cam, with_ids);
        let config = ImageClipConfig {
            clip_id: truth.clip_id.clone(),
            ego_speed_mps: truth.frames[0].objects[0].speed,
            ..ImageClipConfig::default()
        };
        let (mut got, stats) = build_clip(truth.frames.len(), &detections, &projector, &config).unwrap();
        assert_eq!(stats.kept, detections.len(), "{stats:?}");
        if !with_ids {
            rename_tracks(&truth, &mut got);
        }
        let (ex, ey, n) = position_errors(&truth, &got);
        (max_x, max_y, seen) = (max_x.max(ex), max_y.max(ey), seen + n);
        let in_view: HashMap<usize, Vec<String>> = (0..truth.frames.len())
            .map(|f| {
                (
                    f,
                    got.frames[f]
                        .objects
                        .iter()
                        .map(|o| o.id.trim_start_matches("trk-").to_owned())
                        .collect(),
                )
            })
            .collect();
        let want = triples(&truth, &|f, id| in_view[&f].iter().any(|v| v == id));
        let have = triples(&got, &|_, _| true);
        for (w, h) in want.iter().zip(&have) {
            shared += w.intersection(h).count();
            union += w.union(h).count();
        }
    }
    (max_x, max_y, seen, shared as f64 / union as f64)
}

/// Renames matched tracks after the truth vehicle nearest to their first point.
fn rename_tracks(truth: &Clip, got: &mut Clip) {
    let mut names: HashMap<String, String> = HashMap::new();
    for (tf, gf) in truth.frames.iter().zip(&mut got.frames) {
        let ego = tf.object(&truth.ego_id).unwrap();
        for o in gf.objects.iter_mut().filter(|o| o.id != "ego") {
            let name = names.entry(o.id.clone()).or_insert_with(|| {
                let nearest = tf.objects.iter().filter(|t| t.id != ego.id).min_by(|a, b| {
                    let d = |t: &scenerisk_core::Object| (t.x - ego.x - o.x).hypot(t.y - ego.y - o.y);
                    d(a).total_cmp(&d(b))
                });
                nearest.unwrap().id.clone()
            });
            o.id = name.clone();
        }
    }
}

/// Stated tolerances: centres within 1.0 m along the road and 0.35 m across, over every
/// vehicle in view up to 80 m; at least 85 % of the scene-graph edges shared (Jaccard).
#[test]
fn round_trip_with_detector_track_ids() {
    let (ex, ey, n, agreement) = round_trip(true);
    println!(
        "track ids: {n} boxes, max error {ex:.3} m along, {ey:.3} m across, edge agreement {:.1} %",
        agreement * 100.0
    );
    assert!(n > 300, "{n} boxes");
    assert!(ex < 1.0 && ey < 0.35, "{ex} {ey}");
    assert!(agreement >= 0.85, "{agreement}");
}

/// The same without track ids: the tracker must keep each vehicle on one track.
#[test]
fn round_trip_with_frame_to_frame_matching() {
    let (ex, ey, _, agreement) = round_trip(false);
    println!(
        "matching: max error {ex:.3} m along, {ey:.3} m across, edge agreement {:.1} %",
        agreement * 100.0
    );
    assert!(ex < 1.0 && ey < 0.35, "{ex} {ey}");
    assert!(agreement >= 0.85, "{agreement}");
}
