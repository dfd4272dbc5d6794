//! Detections + camera → an ego-centred clip (then the usual scene-graph code applies).
//!
//! Each kept box's bottom edge is projected onto the road (see [`box_center`]): it is where the
//! vehicle's near end touches the road, so the centre lies half a class length further ahead. Lanes come from the lateral offset to the ego: lane `k` is centred at `k × lane_width`
//! (0 = the ego's lane, positive = left). Speed and heading come from central differences along
//! each track, plus the ego's own speed when known.

use std::collections::BTreeMap;

use crate::clip::{Clip, Frame, FrameImage, Lane, Object, ObjectClass};
use crate::image::Projector;
use crate::image::detections::Detection;
use crate::image::tracking::{TrackerConfig, assign_tracks};
use crate::validate::validate_clip;

/// Id of the ego (the camera's vehicle) in produced clips.
pub const EGO_ID: &str = "ego";

/// Detector class names or ids → clip classes; unmapped classes are dropped.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassMap(pub Vec<(String, ObjectClass)>);

impl Default for ClassMap {
    /// COCO class names: car, truck, bus, motorcycle, bicycle, person.
    fn default() -> Self {
        Self::parse("car=car,truck=truck,bus=truck,motorcycle=motorcycle,bicycle=bicycle,person=pedestrian")
            .expect("valid")
    }
}

impl ClassMap {
    /// Parses `key=class,...`; `coco-ids` and `yolo-ids` name the COCO category ids / YOLO indices.
    pub fn parse(text: &str) -> Result<Self, String> {
        let text = match text {
            "coco-ids" => "1=pedestrian,2=bicycle,3=car,4=motorcycle,6=truck,8=truck",
            "yolo-ids" => "0=pedestrian,1=bicycle,2=car,3=motorcycle,5=truck,7=truck",
            other => other,
        };
        let mut pairs = Vec::new();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (key, class) = item
                .split_once('=')
                .ok_or_else(|| format!("class map: expected key=class, got {item:?}"))?;
            let class: ObjectClass = serde_json::from_value(serde_json::Value::String(class.trim().to_owned()))
                .map_err(|_| {
                    format!("class map: unknown class {class:?} (car, truck, motorcycle, bicycle, pedestrian)")
                })?;
            pairs.push((key.trim().to_owned(), class));
        }
        Ok(Self(pairs))
    }

    /// The clip class of a detector class, if mapped.
    pub fn get(&self, key: &str) -> Option<ObjectClass> {
        self.0.iter().find(|(k, _)| k == key).map(|&(_, c)| c)
    }
}

/// Settings of [`build_clip`].
#[derive(Debug, Clone, PartialEq)]
pub struct ImageClipConfig {
    /// Id of the produced clip.
    pub clip_id: String,
    /// Its `source` text.
    pub source: String,
    /// Frame rate of the frames.
    pub fps: f64,
    /// Lane width in metres.
    pub lane_width_m: f64,
    /// Boxes scoring below this are dropped.
    pub score_threshold: f64,
    /// Detector class → clip class.
    pub class_map: ClassMap,
    /// The ego's speed in m/s if known (0: unknown; speeds are then relative to the ego).
    pub ego_speed_mps: f64,
    /// Road points further than this from the ego are dropped (metres).
    pub max_range_m: f64,
    /// Association settings when the detector gives no track ids.
    pub tracker: TrackerConfig,
    /// Image URL of each frame: when given, frame `i` carries `image` with this URL and the box of
    /// every object kept in it (empty: no images).
    pub frame_urls: Vec<String>,
}

impl Default for ImageClipConfig {
    fn default() -> Self {
        Self {
            clip_id: "image-clip".into(),
            source: "real-image pipeline".into(),
            fps: 10.0,
            lane_width_m: 3.5,
            score_threshold: 0.5,
            class_map: ClassMap::default(),
            ego_speed_mps: 0.0,
            max_range_m: 80.0,
            tracker: TrackerConfig::default(),
            frame_urls: Vec::new(),
        }
    }
}

/// How many detections each step kept or dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PipelineStats {
    /// Detections given.
    pub detections: usize,
    /// Dropped: score below the threshold.
    pub low_score: usize,
    /// Dropped: class not in the class map.
    pub unmapped_class: usize,
    /// Dropped: bottom-centre at or above the horizon, behind the camera or beyond the range.
    pub off_road: usize,
    /// Dropped: a second box of the same track in one frame.
    pub duplicate: usize,
    /// Boxes that became objects.
    pub kept: usize,
    /// Distinct tracks.
    pub tracks: usize,
}

/// A kept detection on the road.
struct Point {
    frame: usize,
    class: ObjectClass,
    center: [f64; 2],
    bbox: [f64; 4],
    score: f64,
    track_id: Option<String>,
}

/// Builds the ego-centred clip of `frame_count` frames from `detections`.
pub fn build_clip(
    frame_count: usize,
    detections: &[Detection],
    projector: &Projector,
    config: &ImageClipConfig,
) -> Result<(Clip, PipelineStats), String> {
    let mut stats = PipelineStats {
        detections: detections.len(),
        ..PipelineStats::default()
    };
    let mut points = Vec::new();
    for d in detections.iter().filter(|d| d.frame < frame_count) {
        if d.score < config.score_threshold {
            stats.low_score += 1;
            continue;
        }
        let Some(class) = config.class_map.get(&d.class) else {
            stats.unmapped_class += 1;
            continue;
        };
        let (length, width) = class.typical_size();
        let Some(center) = box_center(d.bbox, projector, length, width)
            .filter(|&[gx, gy]| gx > length / 2.0 && gx.hypot(gy) <= config.max_range_m)
        else {
            stats.off_road += 1;
            continue;
        };
        points.push(Point {
            frame: d.frame,
            class,
            center,
            bbox: d.bbox,
            score: d.score,
            track_id: d.track_id.clone(),
        });
    }
    let tracks = track_names(&points, frame_count, &config.tracker);
    // (track, frame) → best point; BTreeMap keeps the output deterministic.
    let mut by_track: BTreeMap<&str, BTreeMap<usize, &Point>> = BTreeMap::new();
    for (p, name) in points.iter().zip(&tracks) {
        let slot = by_track.entry(name.as_str()).or_default();
        match slot.get(&p.frame) {
            Some(old) if old.score >= p.score => stats.duplicate += 1,
            Some(_) => {
                stats.duplicate += 1;
                slot.insert(p.frame, p);
            }
            None => {
                slot.insert(p.frame, p);
            }
        }
    }
    stats.tracks = by_track.len();
    let clip = assemble(frame_count, &by_track, config, &mut stats);
    let problems = validate_clip(&clip);
    match problems.first() {
        None => Ok((clip, stats)),
        Some(p) => Err(format!("the produced clip is invalid: {p}")),
    }
}

/// The road-frame centre of the vehicle in box `[x, y, w, h]`, `length` × `width` metres.
///
/// The bottom edge is the vehicle's near end. A box wholly left (right) of the ego's line shows
/// the vehicle's inner side too, so its outer bottom corner is the near outer corner of the
/// footprint and the centre lies half a width inwards; a box across the ego's line shows only
/// the near end, whose middle is the bottom-centre pixel.
pub fn box_center([x, y, w, h]: [f64; 4], projector: &Projector, length: f64, width: f64) -> Option<[f64; 2]> {
    let bottom = y + h;
    let [lx, ly] = projector.ground_point([x, bottom])?;
    let [_, ry] = projector.ground_point([x + w, bottom])?;
    let [cx, cy] = projector.ground_point([x + w / 2.0, bottom])?;
    let lateral = if ly > 0.0 && ry > 0.0 {
        ly.max(ry) - width / 2.0
    } else if ly < 0.0 && ry < 0.0 {
        ly.min(ry) + width / 2.0
    } else {
        cy
    };
    Some([lx.min(cx) + length / 2.0, lateral])
}

/// The track name of every point: the detector's ids when all points have one, else matched.
fn track_names(points: &[Point], frame_count: usize, tracker: &TrackerConfig) -> Vec<String> {
    if points.iter().all(|p| p.track_id.is_some()) {
        return points
            .iter()
            .map(|p| format!("trk-{}", p.track_id.as_deref().unwrap_or_default()))
            .collect();
    }
    let mut per_frame = vec![Vec::new(); frame_count];
    let mut slot = Vec::with_capacity(points.len());
    for p in points {
        slot.push((p.frame, per_frame[p.frame].len()));
        per_frame[p.frame].push((p.center, p.class));
    }
    let ids = assign_tracks(&per_frame, tracker);
    slot.into_iter().map(|(f, i)| format!("trk-{}", ids[f][i])).collect()
}

/// Lays the tracks out as clip frames with the ego at the origin.
fn assemble(
    frame_count: usize,
    by_track: &BTreeMap<&str, BTreeMap<usize, &Point>>,
    config: &ImageClipConfig,
    stats: &mut PipelineStats,
) -> Clip {
    let dt = 1.0 / config.fps;
    let w = config.lane_width_m;
    let (ego_length, ego_width) = ObjectClass::Car.typical_size();
    let ego = Object {
        id: EGO_ID.into(),
        class: ObjectClass::Car,
        x: 0.0,
        y: 0.0,
        heading: 0.0,
        speed: config.ego_speed_mps,
        length: ego_length,
        width: ego_width,
        lane_id: Some(0),
    };
    let mut frames: Vec<Frame> = (0..frame_count)
        .map(|f| Frame {
            t: f as f64 * dt,
            objects: vec![ego.clone()],
            image: config.frame_urls.get(f).map(|url| FrameImage {
                url: url.clone(),
                boxes: BTreeMap::new(),
            }),
        })
        .collect();
    let mut max_lane = 1;
    for (name, track) in by_track {
        let seen: Vec<(usize, &Point)> = track.iter().map(|(&f, &p)| (f, p)).collect();
        for (i, &(f, p)) in seen.iter().enumerate() {
            let (a, b) = (seen[i.saturating_sub(1)], seen[(i + 1).min(seen.len() - 1)]);
            let span = (b.0 - a.0) as f64 * dt;
            let (vx, vy) = if span > 0.0 {
                (
                    (b.1.center[0] - a.1.center[0]) / span,
                    (b.1.center[1] - a.1.center[1]) / span,
                )
            } else {
                (0.0, 0.0)
            };
            let vx_world = vx + config.ego_speed_mps;
            let heading = if vx_world > 1.0 { vy.atan2(vx_world) } else { 0.0 };
            let lane = (p.center[1] / w).round() as i64;
            max_lane = max_lane.max(lane.abs());
            let (length, width) = p.class.typical_size();
            frames[f].objects.push(Object {
                id: (*name).to_owned(),
                class: p.class,
                x: p.center[0],
                y: p.center[1],
                heading,
                speed: vx_world.hypot(vy),
                length,
                width,
                lane_id: Some(lane),
            });
            if let Some(image) = &mut frames[f].image {
                image.boxes.insert((*name).to_owned(), p.bbox);
            }
            stats.kept += 1;
        }
    }
    Clip {
        clip_id: config.clip_id.clone(),
        source: config.source.clone(),
        fps: config.fps,
        lane_width_m: w,
        lanes: (-max_lane..=max_lane)
            .rev()
            .map(|k| Lane {
                id: k,
                y_center_m: k as f64 * w,
            })
            .collect(),
        ego_id: EGO_ID.into(),
        frames,
        label: None,
        risk_score: None,
        ratings: None,
        metrics: None,
    }
}
