//! highD-style tracks → lane-change clips: windows, resampling, axes, directions and bad rows.

use scenerisk_core::import::highd::{HighdConfig, HighdInput, import};
use scenerisk_core::import::{OnError, Rows};
use scenerisk_core::validate::validate_clip;
use scenerisk_core::{Clip, ObjectClass};

const TRACKS: &str = include_str!("fixtures/highd/tracks.csv");
const META: &str = include_str!("fixtures/highd/tracksMeta.csv");
const RECORDING: &str = include_str!("fixtures/highd/recordingMeta.csv");

fn run(tracks: &str, recording: Option<&str>, rows: &mut Rows) -> Result<Vec<Clip>, scenerisk_core::import::RowError> {
    let input = HighdInput {
        tracks: ("tracks.csv", tracks),
        meta: ("tracksMeta.csv", META),
        recording_meta: recording.map(|r| ("recordingMeta.csv", r)),
    };
    import(&input, &HighdConfig::default(), rows).map(|out| out.clips)
}

#[test]
fn every_lane_change_becomes_a_clip_with_the_ego_driving_towards_plus_x() {
    let clips = run(TRACKS, Some(RECORDING), &mut Rows::default()).unwrap();
    let ids: Vec<&str> = clips.iter().map(|c| c.clip_id.as_str()).collect();
    assert_eq!(ids, ["highd-1-1-60", "highd-1-3-61"]);
    for clip in &clips {
        assert_eq!(validate_clip(clip), vec![], "{}", clip.clip_id);
        assert_eq!((clip.frames.len(), clip.fps), (36, 10.0));
        let first = clip.ego_in(0).unwrap();
        let last = clip.ego_in(35).unwrap();
        assert_eq!(first.x, 0.0);
        assert!(last.x > 90.0, "drives towards +x: {}", last.x);
        assert!(
            last.y - first.y > 3.0,
            "both are left changes: {} -> {}",
            first.y,
            last.y
        );
        assert!(clip.ego_in(18).unwrap().heading > 0.0);
        assert_eq!(clip.lane_width_m, 3.5);
    }
    // Lower carriageway: image y 27.25 / 23.75 → y = -27.25 / -23.75; the crossing of the
    // marking at 25.5 falls on frame 18 (the clip's centre), source frames 17.5 apart are mixed.
    let lower = &clips[0];
    let lanes: Vec<(i64, f64)> = lower.lanes.iter().map(|l| (l.id, l.y_center_m)).collect();
    assert_eq!(lanes, vec![(6, -23.75), (7, -27.25), (8, -30.75)]);
    let ego = lower.ego_in(18).unwrap();
    assert!((ego.y + 25.5).abs() < 1e-3 && (ego.speed - 30.0).abs() < 2.0, "{ego:?}");
    assert_eq!(
        (lower.ego_in(0).unwrap().lane_id, lower.ego_in(35).unwrap().lane_id),
        (Some(7), Some(6))
    );
    // The window starts 1.8 s (45 source frames) before the crossing: source frame 15, t = 0.6 s.
    let lead = lower.frames[0].object("2").unwrap();
    assert!(
        (lead.x - (130.0 + 28.0 * 0.6 - 100.0 - 30.0 * 0.6)).abs() < 1e-3,
        "{lead:?}"
    );
    assert_eq!((lead.length, lead.width, lead.heading), (4.6, 1.8, 0.0));
    assert!(
        lower.frames.iter().all(|f| f.objects.len() == 2),
        "the other carriageway is left out"
    );
    // Upper carriageway (towards -x in highD): turned by 180°, the truck is the ego.
    let upper = &clips[1];
    let ego = upper.ego_in(0).unwrap();
    assert_eq!(ego.class, ObjectClass::Truck);
    assert!(
        (ego.y - 13.75).abs() < 1e-3 && (ego.speed - 32.0).abs() < 1e-9,
        "{ego:?}"
    );
    let ahead = upper.frames[0].object("4").unwrap();
    assert!(ahead.x > 10.0 && (ahead.y - 17.25).abs() < 1e-3, "{ahead:?}");
}

#[test]
fn lane_markings_can_come_from_the_data() {
    let clips = run(TRACKS, None, &mut Rows::default()).unwrap();
    assert_eq!(clips[0].clip_id, "highd-highd-1-60");
    let y = |id| clips[0].lanes.iter().find(|l| l.id == id).unwrap().y_center_m;
    assert!(y(6) > y(7), "lane 6 is left of lane 7");
    assert!((clips[0].lane_width_m - 3.5).abs() < 0.5, "{}", clips[0].lane_width_m);
}

#[test]
fn bad_rows_are_reported_with_file_and_line() {
    let mut lines: Vec<String> = TRACKS.lines().map(str::to_owned).collect();
    lines[1] = lines[1].replacen("0,1,", "0,99,", 1);
    lines[5] = lines[5].replacen("30.00", "fast", 1);
    lines[7] = lines[7].replacen("-32.00", "NaN", 1);
    lines[9] = "0,1,2".into();
    let text = lines.join("\n") + "\n";
    let err = run(&text, Some(RECORDING), &mut Rows::new(OnError::Stop)).unwrap_err();
    assert_eq!(err.to_string(), "tracks.csv:2: id: vehicle 99 is not in tracksMeta.csv");
    let mut rows = Rows::new(OnError::Skip);
    let clips = run(&text, Some(RECORDING), &mut rows).unwrap();
    let messages: Vec<String> = rows.skipped.iter().map(ToString::to_string).collect();
    assert_eq!(
        messages,
        [
            "tracks.csv:2: id: vehicle 99 is not in tracksMeta.csv",
            "tracks.csv:6: xVelocity: invalid float literal",
            "tracks.csv:8: xVelocity: not a finite number",
            "tracks.csv:10: expected 25 fields like the header, got 3",
        ]
    );
    assert_eq!(clips.len(), 2, "frames 0-3 are far from the lane changes");
}
