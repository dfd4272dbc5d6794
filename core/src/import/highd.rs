//! highD-style `tracks.csv` + `tracksMeta.csv` (+ optional `recordingMeta.csv`) → lane-change clips.
//!
//! highD gives the top-left corner (`x`, `y`) of each box, its size along x (`width`) and across
//! (`height`), in an image-style frame (y points down), at 25 fps. Every `laneId` change of a
//! vehicle becomes one clip centred on the crossing with that vehicle as ego, resampled (linear
//! interpolation) to `fps`. Vehicles of driving direction 1 (upper lanes, towards −x) are
//! turned by 180° so that every ego drives towards +x; y becomes left-positive in both cases.
//! Only vehicles of the ego's driving direction are kept; x is shifted so the ego starts at 0.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::clip::{Clip, Frame, Lane, Object, ObjectClass};
use crate::import::table::{Checked, read};
use crate::import::{RowError, Rows};

mod lanes;
use lanes::lanes_by_direction;

/// Settings of the highD import.
#[derive(Debug, Clone, PartialEq)]
pub struct HighdConfig {
    /// Frame rate of the produced clips.
    pub fps: f64,
    /// Frames per clip.
    pub frames: usize,
    /// Frame rate of the recording when no `recordingMeta.csv` says it.
    pub source_fps: f64,
    /// Lane markings (image y, metres) of the upper and lower carriageway, overriding the meta.
    pub markings: Option<(Vec<f64>, Vec<f64>)>,
    /// Recording name for clip ids when no `recordingMeta.csv` gives one.
    pub recording: String,
}

impl Default for HighdConfig {
    fn default() -> Self {
        Self {
            fps: 10.0,
            frames: 36,
            source_fps: 25.0,
            markings: None,
            recording: "highd".into(),
        }
    }
}

/// The texts of one recording, each with its file name.
pub struct HighdInput<'a> {
    /// `tracks.csv`.
    pub tracks: (&'a str, &'a str),
    /// `tracksMeta.csv`.
    pub meta: (&'a str, &'a str),
    /// `recordingMeta.csv`, if given.
    pub recording_meta: Option<(&'a str, &'a str)>,
}

/// What an import produced.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HighdImport {
    /// One clip per usable lane change.
    pub clips: Vec<Clip>,
    /// Lane changes too close to the start or end of their vehicle's track for a whole clip.
    pub too_short: usize,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "camelCase")]
struct Row {
    frame: u64,
    id: u64,
    x: f64,
    y: f64,
    width: f64,
    height: f64,
    x_velocity: f64,
    y_velocity: f64,
    lane_id: i64,
}

impl Checked for Row {
    fn non_finite(&self) -> Option<&'static str> {
        let v = [
            self.x,
            self.y,
            self.width,
            self.height,
            self.x_velocity,
            self.y_velocity,
        ];
        let names = ["x", "y", "width", "height", "xVelocity", "yVelocity"];
        names.into_iter().zip(v).find(|(_, v)| !v.is_finite()).map(|(n, _)| n)
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "camelCase")]
struct Meta {
    id: u64,
    class: String,
    driving_direction: u8,
}

impl Checked for Meta {
    fn non_finite(&self) -> Option<&'static str> {
        None
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(rename_all = "camelCase")]
struct Recording {
    id: String,
    frame_rate: f64,
    upper_lane_markings: String,
    lower_lane_markings: String,
}

impl Checked for Recording {
    fn non_finite(&self) -> Option<&'static str> {
        (!self.frame_rate.is_finite()).then_some("frameRate")
    }
}

/// Parses `8.51;12.59;16.43` lane markings.
pub fn parse_markings(text: &str) -> Result<Vec<f64>, String> {
    text.split(';')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("lane markings: not a number: {s:?}"))
        })
        .collect()
}

/// A vehicle's state in the clip frame: driving direction `dir` (1 upper, 2 lower).
fn state(r: &Row, dir: u8) -> [f64; 4] {
    let (xc, yc) = (r.x + r.width / 2.0, r.y + r.height / 2.0);
    match dir {
        1 => [-xc, yc, -r.x_velocity, r.y_velocity],
        _ => [xc, -yc, r.x_velocity, -r.y_velocity],
    }
}

/// Imports a recording; bad rows follow `rows`' policy.
pub fn import(input: &HighdInput, config: &HighdConfig, rows: &mut Rows) -> Result<HighdImport, RowError> {
    let (meta_file, meta_text) = input.meta;
    let mut meta: BTreeMap<u64, (ObjectClass, u8)> = BTreeMap::new();
    let direction = |m: &Meta| match m.driving_direction {
        1 | 2 => Ok(()),
        other => Err(format!("drivingDirection: must be 1 or 2, got {other}")),
    };
    for (_, m) in read::<Meta>(meta_file, meta_text, rows, direction)? {
        let class = if m.class.eq_ignore_ascii_case("truck") {
            ObjectClass::Truck
        } else {
            ObjectClass::Car
        };
        meta.insert(m.id, (class, m.driving_direction));
    }
    let (mut recording, mut source_fps, mut markings) =
        (config.recording.clone(), config.source_fps, config.markings.clone());
    let positive_rate = |r: &Recording| match r.frame_rate > 0.0 {
        true => Ok(()),
        false => Err(format!("frameRate: must be > 0, got {}", r.frame_rate)),
    };
    if let Some((file, text)) = input.recording_meta
        && let Some((line, r)) = read::<Recording>(file, text, rows, positive_rate)?.into_iter().next()
    {
        recording = r.id.clone();
        source_fps = r.frame_rate;
        if markings.is_none() {
            let both =
                parse_markings(&r.upper_lane_markings).and_then(|u| Ok((u, parse_markings(&r.lower_lane_markings)?)));
            markings = rows.keep(both.map_err(|m| RowError::new(file, line, m)))?;
        }
    }
    let (tracks_file, tracks_text) = input.tracks;
    let mut tracks: BTreeMap<u64, BTreeMap<u64, Row>> = BTreeMap::new();
    let known = |r: &Row| {
        if !meta.contains_key(&r.id) {
            Err(format!("id: vehicle {} is not in {meta_file}", r.id))
        } else if r.width <= 0.0 || r.height <= 0.0 {
            Err("width, height: must be > 0".to_owned())
        } else {
            Ok(())
        }
    };
    for (_, r) in read::<Row>(tracks_file, tracks_text, rows, known)? {
        tracks.entry(r.id).or_default().insert(r.frame, r);
    }
    let lanes = lanes_by_direction(markings.as_ref(), &tracks, &meta);
    let mut by_frame: BTreeMap<u64, Vec<u64>> = BTreeMap::new();
    for (&id, track) in &tracks {
        for &f in track.keys() {
            by_frame.entry(f).or_default().push(id);
        }
    }
    let scene = Scene {
        tracks: &tracks,
        meta: &meta,
        by_frame: &by_frame,
        source_fps,
        config,
    };
    let mut out = HighdImport::default();
    for (&id, track) in &tracks {
        let frames: Vec<&Row> = track.values().collect();
        for pair in frames.windows(2).filter(|p| p[0].lane_id != p[1].lane_id) {
            let (dir, (lane_list, width)) = (meta[&id].1, &lanes[&meta[&id].1]);
            match scene.clip(id, pair[1].frame, lane_list, *width) {
                Some(mut clip) => {
                    clip.clip_id = format!("highd-{recording}-{id}-{}", pair[1].frame);
                    clip.source = format!(
                        "highD recording {recording}: vehicle {id} (direction {dir}) lane {} -> {} at frame {}",
                        pair[0].lane_id, pair[1].lane_id, pair[1].frame
                    );
                    out.clips.push(clip);
                }
                None => out.too_short += 1,
            }
        }
    }
    Ok(out)
}

/// Everything a clip is cut from.
struct Scene<'a> {
    tracks: &'a BTreeMap<u64, BTreeMap<u64, Row>>,
    meta: &'a BTreeMap<u64, (ObjectClass, u8)>,
    by_frame: &'a BTreeMap<u64, Vec<u64>>,
    source_fps: f64,
    config: &'a HighdConfig,
}

impl Scene<'_> {
    /// Vehicle `id`'s state at source time `s` (frames, fractional), interpolated; `None` if absent.
    fn at(&self, id: u64, s: f64) -> Option<([f64; 4], &Row)> {
        let track = &self.tracks[&id];
        let (f0, a) = (s.floor() as u64, s - s.floor());
        let r0 = track.get(&f0)?;
        let r1 = if a > 1e-9 { track.get(&(f0 + 1))? } else { r0 };
        let dir = self.meta[&id].1;
        let (p, q) = (state(r0, dir), state(r1, dir));
        Some((
            std::array::from_fn(|i| p[i] + a * (q[i] - p[i])),
            if a < 0.5 { r0 } else { r1 },
        ))
    }

    /// The clip of `ego` centred on source frame `crossing`; `None` if the track is too short.
    fn clip(&self, ego: u64, crossing: u64, lanes: &[Lane], lane_width_m: f64) -> Option<Clip> {
        let (n, fps) = (self.config.frames, self.config.fps);
        let dir = self.meta[&ego].1;
        let times: Vec<f64> = (0..n).map(|k| (k as f64 - (n / 2) as f64) / fps).collect();
        let source = |t: f64| crossing as f64 + t * self.source_fps;
        let x0 = self.at(ego, source(times[0]))?.0[0];
        let mut frames = Vec::with_capacity(n);
        for (k, &t) in times.iter().enumerate() {
            let s = source(t);
            self.at(ego, s)?;
            let candidates = self.by_frame.get(&(s.floor() as u64)).into_iter().flatten();
            let mut objects = Vec::new();
            for &id in candidates.filter(|&&id| self.meta[&id].1 == dir) {
                let Some(([x, y, vx, vy], row)) = self.at(id, s) else {
                    continue;
                };
                let moving = vx.hypot(vy) > 0.1;
                let object = Object {
                    id: id.to_string(),
                    class: self.meta[&id].0,
                    x: x - x0,
                    y,
                    heading: if moving { vy.atan2(vx) } else { 0.0 },
                    speed: vx.hypot(vy),
                    length: row.width,
                    width: row.height,
                    lane_id: lanes.iter().any(|l| l.id == row.lane_id).then_some(row.lane_id),
                };
                if id == ego {
                    objects.insert(0, object)
                } else {
                    objects.push(object)
                }
            }
            frames.push(Frame {
                t: k as f64 / fps,
                objects,
                image: None,
            });
        }
        Some(Clip {
            clip_id: String::new(),
            source: String::new(),
            fps,
            lane_width_m,
            lanes: lanes.to_vec(),
            ego_id: ego.to_string(),
            frames,
            label: None,
            risk_score: None,
            ratings: None,
            metrics: None,
        })
    }
}
