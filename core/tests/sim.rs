//! Simulator checks over a generated preset: physics sanity, validation, determinism, labels,
//! and that no trivial single-frame feature predicts the label.

use std::sync::OnceLock;

use scenerisk_core::render::render_svg;
use scenerisk_core::sim::{LabelRule, SimConfig, Target, simulate};
use scenerisk_core::stats::{ClipStats, sd};
use scenerisk_core::validate::validate_clip;
use scenerisk_core::{Clip, Object};

const SEED: u64 = 3;

/// The 96-syn preset (48 safe, 48 risky), generated once for all tests.
fn preset_96() -> &'static [Clip] {
    static CLIPS: OnceLock<Vec<Clip>> = OnceLock::new();
    CLIPS.get_or_init(|| simulate(&SimConfig::preset("96-syn").unwrap(), SEED).unwrap())
}

/// Exact oriented-rectangle overlap, bodies grown by `grow` metres on every side.
fn overlap(a: &Object, b: &Object, grow: f64) -> bool {
    let axes = |o: &Object| {
        let (s, c) = o.heading.sin_cos();
        [(c, s), (-s, c)]
    };
    let radius = |o: &Object, (ux, uy): (f64, f64)| {
        let (s, c) = o.heading.sin_cos();
        (o.length / 2.0 + grow) * (c * ux + s * uy).abs() + (o.width / 2.0 + grow) * (-s * ux + c * uy).abs()
    };
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    axes(a)
        .into_iter()
        .chain(axes(b))
        .all(|u| (dx * u.0 + dy * u.1).abs() < radius(a, u) + radius(b, u))
}

/// Ids of objects that touch another object in some frame (collisions and their aftermath).
fn touching(clip: &Clip) -> Vec<String> {
    let mut ids = Vec::new();
    for f in &clip.frames {
        for (i, a) in f.objects.iter().enumerate() {
            for b in &f.objects[i + 1..] {
                if overlap(a, b, 0.05) {
                    ids.push(a.id.clone());
                    ids.push(b.id.clone());
                }
            }
        }
    }
    ids
}

#[test]
fn every_clip_is_valid_and_has_the_configured_shape() {
    for clip in preset_96() {
        assert!(
            validate_clip(clip).is_empty(),
            "{}: {:?}",
            clip.clip_id,
            validate_clip(clip)
        );
        assert_eq!(clip.frames.len(), 36);
        assert_eq!(clip.fps, 10.0);
        assert!((2..=5).contains(&clip.lanes.len()));
        assert!((3.0..=3.75).contains(&clip.lane_width_m));
        assert_eq!(clip.ratings.as_ref().unwrap().len(), 5);
        let m = clip.metrics.as_ref().unwrap();
        for key in ["min_ttc_s", "min_gap_m", "max_follower_decel_mps2", "collision"] {
            assert!(m.contains_key(key), "{}: no {key}", clip.clip_id);
        }
    }
}

#[test]
fn no_overlap_at_start_small_headings_bounded_accelerations() {
    let mut exempt_clips = 0;
    for clip in preset_96() {
        let first = &clip.frames[0].objects;
        for (i, a) in first.iter().enumerate() {
            for b in &first[i + 1..] {
                // 2 mm of slack for the 1 mm rounding of positions and sizes.
                assert!(
                    !overlap(a, b, -0.002),
                    "{}: {} overlaps {} at t=0",
                    clip.clip_id,
                    a.id,
                    b.id
                );
            }
        }
        let exempt = touching(clip);
        exempt_clips += usize::from(!exempt.is_empty());
        for (f, pair) in clip.frames.windows(2).enumerate() {
            for o in &pair[1].objects {
                assert!(
                    o.heading.abs() < 0.3,
                    "{} frame {f}: {} heading {}",
                    clip.clip_id,
                    o.id,
                    o.heading
                );
                assert!(o.speed >= 0.0);
                let Some(prev) = pair[0].object(&o.id) else {
                    continue;
                };
                let accel = (o.speed - prev.speed) * clip.fps;
                if !exempt.contains(&o.id) {
                    assert!(
                        accel.abs() <= 10.0,
                        "{} frame {f}: {} accel {accel}",
                        clip.clip_id,
                        o.id
                    );
                }
                assert!(o.x >= prev.x - 1e-6, "{}: {} drives backwards", clip.clip_id, o.id);
            }
        }
    }
    assert!(
        exempt_clips * 4 < preset_96().len(),
        "{exempt_clips} clips with contacts"
    );
}

#[test]
fn lane_changes_cross_lane_lines_and_objects_stay_in_radius() {
    for clip in preset_96() {
        let lane_y = |id: i64| clip.lanes.iter().find(|l| l.id == id).unwrap().y_center_m;
        for pair in clip.frames.windows(2) {
            let ego = pair[1].object("ego").unwrap();
            for o in &pair[1].objects {
                assert!(((o.x - ego.x).powi(2) + (o.y - ego.y).powi(2)).sqrt() <= 60.0 + 1e-3);
                let Some(prev) = pair[0].object(&o.id) else {
                    continue;
                };
                let (a, b) = (prev.lane_id.unwrap(), o.lane_id.unwrap());
                if a != b {
                    let line = (lane_y(a) + lane_y(b)) / 2.0;
                    assert!(
                        (prev.y - line) * (o.y - line) <= 0.0,
                        "{}: {} did not cross",
                        clip.clip_id,
                        o.id
                    );
                }
            }
        }
        let m = clip.metrics.as_ref().unwrap();
        let ego_lanes: Vec<i64> = clip
            .frames
            .iter()
            .map(|f| f.object("ego").unwrap().lane_id.unwrap())
            .collect();
        let ys: Vec<f64> = clip.frames.iter().map(|f| f.object("ego").unwrap().y).collect();
        let moved = ys.iter().map(|y| (y - ys[0]).abs()).fold(0.0, f64::max);
        if m["aborted"] == false && m["collision"] == false {
            assert!(
                ego_lanes.windows(2).any(|w| w[0] != w[1]),
                "{}: ego never changed lane",
                clip.clip_id
            );
        } else {
            assert!(
                moved > 0.2 || m["collision"] == true,
                "{}: no lateral motion",
                clip.clip_id
            );
        }
    }
}

#[test]
fn presets_have_exact_counts_and_ratios() {
    let clips = preset_96();
    assert_eq!(clips.iter().filter(|c| c.label == Some(1)).count(), 48);
    assert_eq!(clips.iter().filter(|c| c.label == Some(0)).count(), 48);
    let quota = |name: &str| SimConfig::preset(name).unwrap().target;
    assert_eq!(quota("271-syn"), Target::Quota { safe: 189, risky: 82 });
    assert_eq!(quota("1043-syn"), Target::Quota { safe: 727, risky: 316 });
    assert_eq!(quota("306-syn"), Target::Quota { safe: 153, risky: 153 });
    assert!(SimConfig::preset("nope").is_err());
    for clip in clips {
        let mean = clip
            .ratings
            .as_ref()
            .unwrap()
            .iter()
            .map(|&r| f64::from(r))
            .sum::<f64>()
            / 5.0;
        assert_eq!(clip.risk_score, Some(mean));
        assert_eq!(clip.label, Some(u8::from(mean > 0.0)));
    }
}

#[test]
fn same_seed_same_bytes_and_candidates_are_independent() {
    let mut config = SimConfig::new("det", Target::Count(12));
    config.label_rule = LabelRule::TopPercent(25.0);
    let bytes = |c: &SimConfig, seed| {
        simulate(c, seed)
            .unwrap()
            .iter()
            .map(Clip::to_json_line)
            .collect::<Vec<_>>()
            .join("\n")
    };
    let a = bytes(&config, 11);
    assert_eq!(a, bytes(&config, 11));
    assert_ne!(a, bytes(&config, 12));
    let clips = simulate(&config, 11).unwrap();
    assert_eq!(clips.iter().filter(|c| c.label == Some(1)).count(), 3);
    // Candidates of the 96-syn run are the same clips, whatever the preset.
    let first = &preset_96()[0];
    let alone = simulate(&SimConfig::new("96-syn", Target::Count(40)), SEED).unwrap();
    let same = alone
        .iter()
        .find(|c| c.clip_id == first.clip_id)
        .expect("candidate present");
    assert_eq!(same.frames, first.frames);
    assert_eq!(same.ratings, first.ratings);
}

/// Area under the ROC curve of `score` for `labels` (ties count half), folded to >= 0.5.
fn auc(score: &[f64], labels: &[u8]) -> f64 {
    let (mut wins, mut pairs) = (0.0f64, 0.0f64);
    for (s1, _) in score.iter().zip(labels).filter(|(_, l)| **l == 1) {
        for (s0, _) in score.iter().zip(labels).filter(|(_, l)| **l == 0) {
            pairs += 1.0;
            wins += if s1 > s0 {
                1.0
            } else if s1 == s0 {
                0.5
            } else {
                0.0
            };
        }
    }
    let a = wins / pairs;
    a.max(1.0 - a)
}

#[test]
fn no_single_frame_feature_predicts_the_label() {
    let clips = preset_96();
    let labels: Vec<u8> = clips.iter().map(|c| c.label.unwrap()).collect();
    let ego = |c: &Clip, f: usize| c.frames[f].object("ego").unwrap().clone();
    let nearest = |c: &Clip, f: usize| {
        let e = ego(c, f);
        c.frames[f]
            .objects
            .iter()
            .filter(|o| o.id != "ego")
            .map(|o| ((o.x - e.x).powi(2) + (o.y - e.y).powi(2)).sqrt())
            .fold(1e3, f64::min)
    };
    let in_path_gap = |c: &Clip, f: usize| {
        let e = ego(c, f);
        c.frames[f]
            .objects
            .iter()
            .filter(|o| o.id != "ego" && (o.y - e.y).abs() < (o.width + e.width) / 2.0 + 0.3)
            .map(|o| (o.x - e.x).abs() - (o.length + e.length) / 2.0)
            .fold(1e3, f64::min)
    };
    let last = 35;
    let features: Vec<(&str, Vec<f64>)> = vec![
        (
            "objects in frame 0",
            clips.iter().map(|c| c.frames[0].objects.len() as f64).collect(),
        ),
        ("ego speed frame 0", clips.iter().map(|c| ego(c, 0).speed).collect()),
        (
            "ego speed last frame",
            clips.iter().map(|c| ego(c, last).speed).collect(),
        ),
        ("nearest object frame 0", clips.iter().map(|c| nearest(c, 0)).collect()),
        (
            "nearest object last frame",
            clips.iter().map(|c| nearest(c, last)).collect(),
        ),
        (
            "in-path gap last frame",
            clips.iter().map(|c| in_path_gap(c, last)).collect(),
        ),
        ("lanes", clips.iter().map(|c| c.lanes.len() as f64).collect()),
    ];
    for (name, values) in &features {
        let a = auc(values, &labels);
        println!("{name}: AUC {a:.3}");
        assert!(a < 0.85, "{name} alone predicts the label: AUC {a:.3}");
    }
}

#[test]
fn raters_disagree_on_borderline_clips() {
    let borderline: Vec<f64> = preset_96()
        .iter()
        .filter(|c| c.risk_score.unwrap().abs() <= 0.6)
        .map(|c| sd(c.ratings.as_ref().unwrap()))
        .collect();
    assert!(borderline.len() >= 5, "only {} borderline clips", borderline.len());
    let mean = borderline.iter().sum::<f64>() / borderline.len() as f64;
    assert!(mean > 0.4, "borderline rating sd {mean}");
}

#[test]
fn render_and_stats_describe_the_clips() {
    let clip = &preset_96()[0];
    let svg = render_svg(clip, 6, 60.0);
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    let mut shown: Vec<usize> = (0..clip.frames.len()).step_by(6).collect();
    shown.push(clip.frames.len() - 1);
    let panels = shown.len();
    let drawn: usize = shown.iter().map(|&f| clip.frames[f].objects.len()).sum();
    assert_eq!(
        svg.matches("<g transform").count(),
        drawn,
        "one body per object and panel"
    );
    assert_eq!(svg.matches("frame ").count(), panels);
    let mut stats = ClipStats::default();
    preset_96().iter().for_each(|c| stats.add(c));
    let report = stats.report();
    assert!(
        report.contains("clips: 96") && report.contains("safe 48, risky 48"),
        "{report}"
    );
    assert!(report.contains("min_ttc_s") && report.contains("collision: true"));
}
