//! roadscene2vec / sg-risk-assessment CARLA raw clip folders → clips.
//!
//! CARLA is left-handed (x forward, y to the RIGHT, yaw clockwise seen from above); clips are
//! left-positive. So every y (location, velocity, lane waypoints) is negated and heading =
//! −yaw in radians. The frame is then moved so that the ego starts at the origin heading +x
//! (a rotation about the ego's first position; curved roads are not straightened). Times are
//! `(frame − first frame) / fps`. `label.txt` ("mean, n") gives `risk_score = mean`,
//! `label = 1` iff mean > 0 (the paper's rule), `metrics.n_ratings = n`; ratings stay unknown.

use std::collections::BTreeMap;

use serde::Deserialize;
use serde_json::value::RawValue;

use crate::clip::{Clip, Frame, Lane, Object, ObjectClass};
use crate::import::{RowError, Rows, decode, parse_json};

/// One CARLA raw clip folder, as read by the caller.
pub struct CarlaFolder<'a> {
    /// Folder name: becomes the clip id.
    pub name: &'a str,
    /// `(file name, text)` of every `scene_raw/*.json`.
    pub scene_raw: Vec<(String, &'a str)>,
    /// `(file name, text)` of `label.txt`, if present.
    pub label: Option<(String, &'a str)>,
    /// Text of `ignore.txt`, if present ("1" marks the clip as excluded).
    pub ignore: Option<&'a str>,
}

/// Settings of the CARLA import.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarlaConfig {
    /// Simulator frames per second (frame numbers are divided by it).
    pub fps: f64,
    /// Lane width when the recording has none.
    pub lane_width_m: f64,
}

impl Default for CarlaConfig {
    fn default() -> Self {
        Self {
            fps: 10.0,
            lane_width_m: 3.5,
        }
    }
}

/// An imported folder: its clip and whether `ignore.txt` excluded it.
#[derive(Debug, Clone, PartialEq)]
pub struct CarlaClip {
    /// The clip.
    pub clip: Clip,
    /// `ignore.txt` said "1".
    pub ignored: bool,
}

#[derive(Deserialize)]
struct Xyz {
    x: f64,
    y: f64,
}

#[derive(Deserialize, Default)]
struct Rotation {
    yaw: f64,
}

#[derive(Deserialize)]
struct Actor {
    location: Xyz,
    #[serde(default)]
    rotation: Rotation,
    #[serde(default)]
    velocity: Option<Xyz>,
    #[serde(default)]
    velocity_abs: Option<f64>,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    lane_id: Option<i64>,
}

#[derive(Deserialize)]
struct Waypoint {
    location_x: f64,
    location_y: f64,
    #[serde(default)]
    lane_id: Option<i64>,
    #[serde(default)]
    lane_width: Option<f64>,
}

#[derive(Deserialize)]
struct LaneEntry {
    #[serde(default)]
    curr: Vec<Waypoint>,
    #[serde(default)]
    next: Vec<Waypoint>,
    #[serde(default)]
    prev: Vec<Waypoint>,
}

#[derive(Deserialize, Default)]
struct LaneInfo {
    #[serde(default)]
    lanes: Vec<LaneEntry>,
}

#[derive(Deserialize)]
struct RawFrame {
    ego: Actor,
    #[serde(default)]
    actors: BTreeMap<String, Actor>,
    #[serde(default)]
    pedestrians: BTreeMap<String, Actor>,
    #[serde(default)]
    lane: LaneInfo,
}

/// The clip class of a CARLA vehicle display name.
pub fn class_of_name(name: &str) -> ObjectClass {
    let name = name.to_lowercase();
    let any = |words: &[&str]| words.iter().any(|w| name.contains(w));
    if any(&["truck", "bus", "carlacola", "ambulance", "sprinter", "van"]) {
        ObjectClass::Truck
    } else if any(&["harley", "ninja", "yamaha", "vespa", "kawasaki", "motorcycle"]) {
        ObjectClass::Motorcycle
    } else if any(&["bike", "gazelle", "diamondback", "bicycle"]) {
        ObjectClass::Bicycle
    } else {
        ObjectClass::Car
    }
}

/// CARLA (left-handed) → left-positive, then into the ego's starting frame.
struct Transform {
    origin: [f64; 2],
    heading: f64,
}

impl Transform {
    fn point(&self, x: f64, y: f64) -> [f64; 2] {
        let (dx, dy) = (x - self.origin[0], -y - self.origin[1]);
        let (s, c) = self.heading.sin_cos();
        [dx * c + dy * s, -dx * s + dy * c]
    }

    fn angle(&self, yaw_deg: f64) -> f64 {
        let a = -yaw_deg.to_radians() - self.heading;
        a.sin().atan2(a.cos())
    }
}

/// Imports one folder; bad frames and a bad label follow `rows`' policy.
pub fn import_folder(folder: &CarlaFolder, config: &CarlaConfig, rows: &mut Rows) -> Result<CarlaClip, RowError> {
    let mut frames: BTreeMap<u64, RawFrame> = BTreeMap::new();
    for (file, text) in &folder.scene_raw {
        let entries: BTreeMap<String, &RawValue> = parse_json(file, text)?;
        for (key, raw) in entries {
            let frame = decode::<RawFrame>(file, text, raw).and_then(|f| match key.parse::<u64>() {
                Ok(n) if frames.contains_key(&n) => Err(row(file, text, raw, format!("frame {key}: appears twice"))),
                Ok(n) => Ok((n, f)),
                Err(_) => Err(row(file, text, raw, format!("frame key {key:?} is not a frame number"))),
            });
            if let Some((n, f)) = rows.keep(frame.map_err(|e| prefix(e, &key)))? {
                frames.insert(n, f);
            }
        }
    }
    let Some((&first, start)) = frames.iter().next() else {
        return Err(RowError::new(folder.name, 0, "no usable frame in scene_raw/*.json"));
    };
    let ego0 = &start.ego;
    let transform = Transform {
        origin: [ego0.location.x, -ego0.location.y],
        heading: -ego0.rotation.yaw.to_radians(),
    };
    let (lanes, lane_width_m) = lanes_of(frames.values(), &transform, config.lane_width_m);
    let known = |id: Option<i64>| id.filter(|id| lanes.iter().any(|l| l.id == *id));
    let object = |id: &str, a: &Actor, class: ObjectClass| {
        let [x, y] = transform.point(a.location.x, a.location.y);
        let speed = match (&a.velocity, a.velocity_abs) {
            (Some(v), _) => v.x.hypot(v.y),
            (None, Some(kmh)) => kmh / 3.6,
            (None, None) => 0.0,
        };
        let (length, width) = class.typical_size();
        Object {
            id: id.to_owned(),
            class,
            x,
            y,
            heading: transform.angle(a.rotation.yaw),
            speed,
            length,
            width,
            lane_id: known(a.lane_id),
        }
    };
    let clip_frames = frames
        .iter()
        .map(|(&n, f)| {
            let mut objects = vec![object(
                "ego",
                &f.ego,
                class_of_name(f.ego.name.as_deref().unwrap_or("")),
            )];
            for (id, a) in &f.actors {
                objects.push(object(id, a, class_of_name(a.name.as_deref().unwrap_or(""))));
            }
            for (id, a) in &f.pedestrians {
                objects.push(object(&format!("ped-{id}"), a, ObjectClass::Pedestrian));
            }
            Frame {
                t: (n - first) as f64 / config.fps,
                objects,
                image: None,
            }
        })
        .collect();
    let (label, risk_score, metrics) = match &folder.label {
        Some((file, text)) => rows.keep(parse_label(file, text))?.unwrap_or_default(),
        None => Default::default(),
    };
    let clip = Clip {
        clip_id: folder.name.to_owned(),
        source: format!("CARLA raw clip folder {}", folder.name),
        fps: config.fps,
        lane_width_m,
        lanes,
        ego_id: "ego".into(),
        frames: clip_frames,
        label,
        risk_score,
        ratings: None,
        metrics,
    };
    let ignored = folder.ignore.is_some_and(|t| t.trim() == "1");
    Ok(CarlaClip { clip, ignored })
}

/// A row error at the line where `raw` starts.
fn row(file: &str, text: &str, raw: &RawValue, message: String) -> RowError {
    RowError::new(file, super::line_of(text, super::offset_in(text, raw)), message)
}

/// Names the frame in a decoding error.
fn prefix(mut err: RowError, key: &str) -> RowError {
    if !err.message.starts_with("frame") {
        err.message = format!("frame {key}: {}", err.message);
    }
    err
}

/// Lanes from the first frame's `lane.lanes` waypoints (mean lateral position per lane id), or
/// five lanes centred on the ego's start when the recording has none.
fn lanes_of<'a>(frames: impl Iterator<Item = &'a RawFrame>, t: &Transform, default_width: f64) -> (Vec<Lane>, f64) {
    let info = frames.map(|f| &f.lane).find(|l| !l.lanes.is_empty());
    let mut sums: BTreeMap<i64, (f64, usize)> = BTreeMap::new();
    let mut widths = Vec::new();
    for (i, entry) in info.map_or(&[][..], |l| &l.lanes[..]).iter().enumerate() {
        for w in entry.curr.iter().chain(&entry.next).chain(&entry.prev) {
            let id = w.lane_id.unwrap_or(i as i64);
            let slot = sums.entry(id).or_default();
            *slot = (slot.0 + t.point(w.location_x, w.location_y)[1], slot.1 + 1);
            widths.extend(w.lane_width.filter(|w| w.is_finite() && *w > 0.0));
        }
    }
    if sums.is_empty() {
        let lanes = (-2..=2).rev().map(|k| Lane {
            id: k,
            y_center_m: k as f64 * default_width,
        });
        return (lanes.collect(), default_width);
    }
    let width = if widths.is_empty() {
        default_width
    } else {
        widths.iter().sum::<f64>() / widths.len() as f64
    };
    let lanes = sums.into_iter().map(|(id, (sum, n))| Lane {
        id,
        y_center_m: sum / n as f64,
    });
    (lanes.collect(), width)
}

/// Label, risk score and metrics from `label.txt` ("mean, n").
type LabelParts = (
    Option<u8>,
    Option<f64>,
    Option<serde_json::Map<String, serde_json::Value>>,
);

/// Parses `label.txt`.
fn parse_label(file: &str, text: &str) -> Result<LabelParts, RowError> {
    let line = text.trim();
    let bad = || RowError::new(file, 1, format!("expected \"<mean>, <n>\", got {line:?}"));
    let (mean, n) = line.split_once(',').ok_or_else(bad)?;
    let mean: f64 = mean.trim().parse().map_err(|_| bad())?;
    let n: f64 = n.trim().parse().map_err(|_| bad())?;
    if !mean.is_finite() || !n.is_finite() || n < 0.0 || n.fract() != 0.0 {
        return Err(bad());
    }
    let mut metrics = serde_json::Map::new();
    metrics.insert("n_ratings".into(), serde_json::Value::from(n as u64));
    Ok((Some(u8::from(mean > 0.0)), Some(mean), Some(metrics)))
}
