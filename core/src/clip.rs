//! The clip data model: one lane-change clip, as stored one per line in a JSON Lines file.
//!
//! Units: metres, seconds, m/s, radians. Road frame: `x` along the road, `y` lateral (left
//! positive), `heading` counter-clockwise from +x. Unknown keys are ignored on read so that newer
//! writers stay readable; fields documented as optional may be `null` or absent.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// One lane-change clip: road geometry, per-frame objects and optional labels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clip {
    /// Unique, non-empty identifier of the clip within its file.
    pub clip_id: String,
    /// Where the clip came from (simulator name and seed, dataset, camera ...).
    pub source: String,
    /// Frames per second of the recording; must be > 0.
    pub fps: f64,
    /// Width of every lane in metres; must be > 0.
    pub lane_width_m: f64,
    /// The lanes of the carriageway; at least one, ids unique.
    pub lanes: Vec<Lane>,
    /// Id of the ego vehicle; it must appear in every frame.
    pub ego_id: String,
    /// The frames in strictly increasing time order; at least one.
    pub frames: Vec<Frame>,
    /// Binary risk label: 0 safe, 1 risky.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<u8>,
    /// Mean of the ratings, or any continuous risk score.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub risk_score: Option<f64>,
    /// Individual ratings on the -2 (very safe) ..= +2 (very risky) scale.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ratings: Option<Vec<i8>>,
    /// Free-form objective measures (simulator metrics and the like).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metrics: Option<serde_json::Map<String, serde_json::Value>>,
}

/// One lane of the carriageway, identified by `id`, centred at `y_center_m`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Lane {
    /// Lane identifier referenced by `Object::lane_id`.
    pub id: i64,
    /// Lateral position of the lane centre in metres (left positive).
    pub y_center_m: f64,
}

/// The objects seen at one instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Time stamp in seconds.
    pub t: f64,
    /// Every object in the frame, the ego included; ids unique within the frame.
    pub objects: Vec<Object>,
    /// The camera image of this frame with the detector's boxes, for clips from real video.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image: Option<FrameImage>,
}

/// A frame's camera image and the pixel box of each object the detector saw in it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameImage {
    /// Where a browser loads the image: an absolute URL, a path on the serving host or a `data:` URL.
    pub url: String,
    /// Object id → box `[x, y, w, h]` in image pixels (top-left corner, width, height).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub boxes: BTreeMap<String, [f64; 4]>,
}

/// A road user at one instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Object {
    /// Identifier, stable across the frames of a clip.
    pub id: String,
    /// What kind of road user this is.
    pub class: ObjectClass,
    /// Longitudinal position of the centre in metres.
    pub x: f64,
    /// Lateral position of the centre in metres (left positive).
    pub y: f64,
    /// Heading in radians, counter-clockwise from +x.
    pub heading: f64,
    /// Speed along the heading in m/s; must be >= 0.
    pub speed: f64,
    /// Length of the footprint in metres; must be > 0.
    pub length: f64,
    /// Width of the footprint in metres; must be > 0.
    pub width: f64,
    /// The lane the source assigned, if any; must name one of the clip's lanes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane_id: Option<i64>,
}

/// The classes of road user a clip may contain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectClass {
    /// Passenger car.
    Car,
    /// Truck or bus.
    Truck,
    /// Motorcycle.
    Motorcycle,
    /// Bicycle.
    Bicycle,
    /// Pedestrian.
    Pedestrian,
}

impl ObjectClass {
    /// The class name as written in clip files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Car => "car",
            Self::Truck => "truck",
            Self::Motorcycle => "motorcycle",
            Self::Bicycle => "bicycle",
            Self::Pedestrian => "pedestrian",
        }
    }

    /// Typical footprint (length, width) in metres, for sources that give no size.
    pub fn typical_size(self) -> (f64, f64) {
        match self {
            Self::Car => (4.5, 1.8),
            Self::Truck => (10.0, 2.5),
            Self::Motorcycle => (2.2, 0.8),
            Self::Bicycle => (1.8, 0.6),
            Self::Pedestrian => (0.5, 0.5),
        }
    }
}

impl Clip {
    /// The ego object of frame `index`, if that frame exists and contains it.
    pub fn ego_in(&self, index: usize) -> Option<&Object> {
        self.frames.get(index)?.object(&self.ego_id)
    }

    /// The clip seen in a mirror: left and right swap (every lateral position and heading changes
    /// sign, lanes keep their ids and are listed in reverse, a simulated `lane_change_direction`
    /// turns to the other side). Camera frames are dropped, since their boxes would no longer match.
    pub fn mirrored(&self) -> Clip {
        let mut clip = self.clone();
        clip.lanes.reverse();
        for lane in &mut clip.lanes {
            lane.y_center_m = -lane.y_center_m;
        }
        for frame in &mut clip.frames {
            frame.image = None;
            for object in &mut frame.objects {
                object.y = -object.y;
                object.heading = -object.heading;
            }
        }
        if let Some(direction) = clip.metrics.as_mut().and_then(|m| m.get_mut("lane_change_direction")) {
            let other = match direction.as_str() {
                Some("left") => Some("right"),
                Some("right") => Some("left"),
                _ => None,
            };
            if let Some(other) = other {
                *direction = other.into();
            }
        }
        clip
    }

    /// The clip with the object `id` taken out of every frame (and out of the frames' camera boxes).
    pub fn without_object(&self, id: &str) -> Clip {
        let mut clip = self.clone();
        for frame in &mut clip.frames {
            frame.objects.retain(|o| o.id != id);
            if let Some(image) = frame.image.as_mut() {
                image.boxes.remove(id);
            }
        }
        clip
    }

    /// Writes the clip as one compact JSON line (no trailing newline).
    pub fn to_json_line(&self) -> String {
        serde_json::to_string(self).expect("a clip always serialises: keys are strings")
    }
}

impl Frame {
    /// The object with the given id, if present.
    pub fn object(&self, id: &str) -> Option<&Object> {
        self.objects.iter().find(|o| o.id == id)
    }
}
