//! Per-frame detections from any detector: COCO results JSON or YOLO txt.
//!
//! COCO results: a JSON array of `{"image_id" | "file_name", "category" | "category_id", "bbox":
//! [x, y, w, h], "score", "track_id"?}` in pixels (top-left corner and size). `image_id` matches a
//! frame whose file stem equals it (as text, or as a number: `12` matches `000012.jpg`).
//! YOLO: one text file per frame, lines `class cx cy w h [score [track_id]]`, normalised to 0..1 by
//! the image size; a missing score counts as 1.

use std::collections::HashMap;

use serde::Deserialize;
use serde_json::Value;
use serde_json::value::RawValue;

use crate::import::{RowError, Rows, decode, finite, line_of, offset_in, parse_json};

/// One detected box in one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Index of the frame in the frame list.
    pub frame: usize,
    /// The detector's class name or id, as text (mapped by the class map later).
    pub class: String,
    /// `[x, y, w, h]` in pixels: top-left corner, width and height.
    pub bbox: [f64; 4],
    /// Detector confidence, 0..1.
    pub score: f64,
    /// Track id, when the detector tracks.
    pub track_id: Option<String>,
}

/// Maps frame file names, stems and numeric stems to frame indices.
pub struct FrameIndex {
    by_name: HashMap<String, usize>,
    by_number: HashMap<u64, usize>,
}

impl FrameIndex {
    /// Indexes the frame file names (in frame order).
    pub fn new(names: &[String]) -> Self {
        let mut by_name = HashMap::new();
        let mut by_number = HashMap::new();
        for (i, name) in names.iter().enumerate() {
            let base = name.rsplit(['/', '\\']).next().unwrap_or(name);
            let stem = base.rsplit_once('.').map_or(base, |(s, _)| s);
            for key in [name.as_str(), base, stem] {
                by_name.entry(key.to_owned()).or_insert(i);
            }
            if let Ok(n) = stem.parse::<u64>() {
                by_number.entry(n).or_insert(i);
            }
        }
        Self { by_name, by_number }
    }

    /// The frame a COCO `image_id` or `file_name` value names.
    pub fn find(&self, key: &Value) -> Option<usize> {
        match key {
            Value::Number(n) => n.as_u64().and_then(|n| self.by_number.get(&n).copied()),
            Value::String(s) => self
                .by_name
                .get(s.as_str())
                .copied()
                .or_else(|| s.parse::<u64>().ok().and_then(|n| self.by_number.get(&n).copied())),
            _ => None,
        }
    }
}

/// One COCO result entry as written by detectors.
#[derive(Deserialize)]
struct CocoEntry {
    #[serde(default)]
    image_id: Option<Value>,
    #[serde(default)]
    file_name: Option<Value>,
    #[serde(default)]
    category: Option<Value>,
    #[serde(default)]
    category_id: Option<Value>,
    bbox: [f64; 4],
    #[serde(default = "one")]
    score: f64,
    #[serde(default)]
    track_id: Option<Value>,
}

fn one() -> f64 {
    1.0
}

/// A JSON scalar as text (`"car"` → `car`, `3` → `3`).
fn text_of(value: &Value) -> String {
    match value {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Parses COCO results JSON against the frame list; bad entries follow `rows`' policy.
pub fn parse_coco(file: &str, text: &str, frames: &FrameIndex, rows: &mut Rows) -> Result<Vec<Detection>, RowError> {
    let entries: Vec<&RawValue> = parse_json(file, text)?;
    let mut out = Vec::with_capacity(entries.len());
    for raw in entries {
        let line = line_of(text, offset_in(text, raw));
        let entry = decode::<CocoEntry>(file, text, raw)
            .and_then(|e| coco_detection(e, frames).map_err(|m| RowError::new(file, line, m)));
        if let Some(det) = rows.keep(entry)? {
            out.push(det);
        }
    }
    Ok(out)
}

/// Checks one COCO entry and resolves its frame.
fn coco_detection(e: CocoEntry, frames: &FrameIndex) -> Result<Detection, String> {
    let key = e.file_name.or(e.image_id).ok_or("needs `image_id` or `file_name`")?;
    let frame = frames.find(&key).ok_or_else(|| format!("image {key}: no such frame"))?;
    let class = e
        .category
        .or(e.category_id)
        .ok_or("needs `category` or `category_id`")?;
    Ok(Detection {
        frame,
        class: text_of(&class),
        bbox: checked_box(e.bbox)?,
        score: finite("score", e.score)?,
        track_id: e.track_id.as_ref().map(text_of),
    })
}

/// A finite box with positive size.
fn checked_box(bbox: [f64; 4]) -> Result<[f64; 4], String> {
    for (name, v) in ["bbox[0]", "bbox[1]", "bbox[2]", "bbox[3]"].iter().zip(bbox) {
        finite(name, v)?;
    }
    if bbox[2] <= 0.0 || bbox[3] <= 0.0 {
        return Err(format!(
            "bbox: width and height must be > 0, got {} × {}",
            bbox[2], bbox[3]
        ));
    }
    Ok(bbox)
}

/// Parses one YOLO txt file of frame `frame`, whose image is `width` × `height` pixels.
pub fn parse_yolo(
    file: &str,
    text: &str,
    frame: usize,
    [width, height]: [f64; 2],
    rows: &mut Rows,
) -> Result<Vec<Detection>, RowError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let det = yolo_line(line, frame, [width, height]).map_err(|m| RowError::new(file, i + 1, m));
        if let Some(det) = rows.keep(det)? {
            out.push(det);
        }
    }
    Ok(out)
}

/// One YOLO line: `class cx cy w h [score [track_id]]`.
fn yolo_line(line: &str, frame: usize, [width, height]: [f64; 2]) -> Result<Detection, String> {
    let fields: Vec<&str> = line.split_whitespace().collect();
    if !(5..=7).contains(&fields.len()) {
        return Err(format!(
            "expected `class cx cy w h [score [track_id]]`, got {} fields",
            fields.len()
        ));
    }
    const NAMES: [&str; 6] = ["class", "cx", "cy", "w", "h", "score"];
    let number = |i: usize| -> Result<f64, String> {
        let v: f64 = fields[i]
            .parse()
            .map_err(|_| format!("{}: not a number: {:?}", NAMES[i], fields[i]))?;
        finite(NAMES[i], v)
    };
    let [cx, cy, w, h] = [number(1)?, number(2)?, number(3)?, number(4)?];
    let score = if fields.len() >= 6 { number(5)? } else { 1.0 };
    let bbox = [(cx - w / 2.0) * width, (cy - h / 2.0) * height, w * width, h * height];
    Ok(Detection {
        frame,
        class: fields[0].to_owned(),
        bbox: checked_box(bbox)?,
        score,
        track_id: fields.get(6).map(|s| (*s).to_owned()),
    })
}
