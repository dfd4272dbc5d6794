//! Semantic checks on a decoded clip: everything the type system cannot express.

use std::collections::HashSet;
use std::fmt;

use crate::clip::{Clip, Frame, Object};

/// At most this many problems are reported per clip; the rest are summarised.
const MAX_PROBLEMS: usize = 20;

/// One thing wrong with a clip, at a field path such as `frames[3].objects[2].x`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// Field path from the clip's root; empty for the whole line.
    pub path: String,
    /// What was expected, in words.
    pub message: String,
}

impl Problem {
    /// A problem at `path`.
    pub fn new(path: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            message: message.into(),
        }
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.path.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "{}: {}", self.path, self.message)
        }
    }
}

/// Collects problems, capped at [`MAX_PROBLEMS`].
#[derive(Default)]
pub(crate) struct Problems {
    list: Vec<Problem>,
    dropped: usize,
}

impl Problems {
    /// Records a problem, or only counts it once [`MAX_PROBLEMS`] are recorded.
    pub(crate) fn push(&mut self, path: impl Into<String>, message: impl Into<String>) {
        if self.list.len() < MAX_PROBLEMS {
            self.list.push(Problem::new(path, message));
        } else {
            self.dropped += 1;
        }
    }

    fn finite(&mut self, path: impl FnOnce() -> String, value: f64) -> bool {
        let ok = value.is_finite();
        if !ok {
            self.push(path(), "not a finite number");
        }
        ok
    }

    fn text(&mut self, path: &str, value: &str) {
        if value.is_empty() {
            self.push(path, "must not be empty");
        } else if value.chars().any(char::is_control) {
            // A newline in an id would forge lines in exports such as labels.txt.
            self.push(path, "must not contain control characters (newlines, tabs, ...)");
        }
    }

    /// The recorded problems, and a line saying how many more there were.
    pub(crate) fn finish(mut self) -> Vec<Problem> {
        if self.dropped > 0 {
            let more = format!("... and {} more problems in this clip", self.dropped);
            self.list.push(Problem::new("", more));
        }
        self.list
    }
}

/// Every semantic problem of `clip`; empty when the clip is valid.
pub fn validate_clip(clip: &Clip) -> Vec<Problem> {
    let mut p = Problems::default();
    p.text("clip_id", &clip.clip_id);
    p.text("ego_id", &clip.ego_id);
    if p.finite(|| "fps".into(), clip.fps) && clip.fps <= 0.0 {
        p.push("fps", format!("must be > 0, got {}", clip.fps));
    }
    if p.finite(|| "lane_width_m".into(), clip.lane_width_m) && clip.lane_width_m <= 0.0 {
        p.push("lane_width_m", format!("must be > 0, got {}", clip.lane_width_m));
    }
    let mut lane_ids = HashSet::new();
    if clip.lanes.is_empty() {
        p.push("lanes", "must list at least one lane");
    }
    for (i, lane) in clip.lanes.iter().enumerate() {
        p.finite(|| format!("lanes[{i}].y_center_m"), lane.y_center_m);
        if !lane_ids.insert(lane.id) {
            p.push(format!("lanes[{i}].id"), format!("duplicate lane id {}", lane.id));
        }
    }
    if clip.frames.is_empty() {
        p.push("frames", "must hold at least one frame");
    }
    let mut previous_t: Option<f64> = None;
    for (f, frame) in clip.frames.iter().enumerate() {
        if p.finite(|| format!("frames[{f}].t"), frame.t) {
            if let Some(prev) = previous_t.filter(|&prev| frame.t <= prev) {
                p.push(
                    format!("frames[{f}].t"),
                    format!("must be greater than the previous frame's t ({prev}), got {}", frame.t),
                );
            }
            previous_t = Some(frame.t);
        }
        let mut seen = HashSet::new();
        for (o, object) in frame.objects.iter().enumerate() {
            let at = |field: &str| format!("frames[{f}].objects[{o}].{field}");
            if !seen.insert(object.id.as_str()) {
                p.push(at("id"), format!("duplicate object id {:?} in this frame", object.id));
            }
            validate_object(&mut p, object, &lane_ids, at);
        }
        validate_image(&mut p, frame, f);
        if !seen.contains(clip.ego_id.as_str()) {
            p.push(
                format!("frames[{f}].objects"),
                format!("ego {:?} is missing from this frame", clip.ego_id),
            );
        }
    }
    if let Some(label) = clip.label.filter(|&l| l > 1) {
        p.push("label", format!("must be 0 (safe) or 1 (risky), got {label}"));
    }
    if let Some(score) = clip.risk_score {
        p.finite(|| "risk_score".into(), score);
    }
    for (i, &rating) in clip.ratings.iter().flatten().enumerate() {
        if !(-2..=2).contains(&rating) {
            p.push(
                format!("ratings[{i}]"),
                format!("must be an integer in -2..=2, got {rating}"),
            );
        }
    }
    p.finish()
}

/// Checks a frame's image: a URL, and boxes of objects in the frame with finite sizes > 0.
fn validate_image(p: &mut Problems, frame: &Frame, f: usize) {
    let Some(image) = &frame.image else { return };
    p.text(&format!("frames[{f}].image.url"), image.url.trim());
    for (id, &[x, y, w, h]) in &image.boxes {
        let at = format!("frames[{f}].image.boxes.{id}");
        if frame.object(id).is_none() {
            p.push(at, format!("no object {id:?} in this frame"));
        } else if ![x, y, w, h].iter().all(|v| v.is_finite()) {
            p.push(at, "box [x, y, w, h] must be finite numbers");
        } else if w <= 0.0 || h <= 0.0 {
            p.push(at, format!("box width and height must be > 0, got {w} × {h}"));
        }
    }
}

/// Checks one object's numbers, sizes and lane reference.
fn validate_object(p: &mut Problems, object: &Object, lane_ids: &HashSet<i64>, at: impl Fn(&str) -> String) {
    p.text(&at("id"), &object.id);
    for (field, value) in [("x", object.x), ("y", object.y), ("heading", object.heading)] {
        p.finite(|| at(field), value);
    }
    if p.finite(|| at("speed"), object.speed) && object.speed < 0.0 {
        p.push(at("speed"), format!("must be >= 0, got {}", object.speed));
    }
    for (field, value) in [("length", object.length), ("width", object.width)] {
        if p.finite(|| at(field), value) && value <= 0.0 {
            p.push(at(field), format!("must be > 0, got {value}"));
        }
    }
    if let Some(lane) = object.lane_id.filter(|id| !lane_ids.contains(id)) {
        let mut known: Vec<_> = lane_ids.iter().copied().collect();
        known.sort_unstable();
        p.push(
            at("lane_id"),
            format!("lane {lane} is not in `lanes` (known: {known:?})"),
        );
    }
}
