//! Bird's-eye rasters of a clip's frames: the image input of the pixel baseline
//! (`baseline::pixel`, a DeepTL-style CNN + LSTM). Pure and deterministic; works on any clip.
//!
//! A raster is a grid of [`Paint`]s, `width` pixels along the road by `height` across, centred on
//! the ego: +x (the driving direction) points right, +y (left) points up, as in `render`'s SVG.
//! Every pixel takes one paint, the last one drawn over it, in this order:
//! 1. off-road ([`Paint::Off`]) everywhere;
//! 2. road ([`Paint::Road`]) where the pixel's centre lies between the outer edges of the
//!    clip's outermost lanes;
//! 3. lane markings ([`Paint::Marking`]): every lane edge (both road edges included) as one
//!    solid row of pixels, the row whose band holds the edge;
//! 4. every other object, in frame order, as its oriented footprint (length along its heading,
//!    width across): the pixels whose centres lie inside it, and always the pixel holding its
//!    centre, painted by class ([`Paint::Car`], [`Paint::Truck`], [`Paint::Small`] for
//!    motorcycles, bicycles and pedestrians);
//! 5. the ego ([`Paint::Ego`]) the same way, last.

use crate::clip::{Clip, Frame, Object, ObjectClass};

/// What a raster pixel shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Paint {
    /// Beyond the road.
    Off = 0,
    /// The carriageway.
    Road,
    /// A lane edge.
    Marking,
    /// A car.
    Car,
    /// A truck or bus.
    Truck,
    /// A motorcycle, bicycle or pedestrian.
    Small,
    /// The ego vehicle.
    Ego,
}

impl Paint {
    /// Every paint, in code order.
    pub const ALL: [Paint; 7] = [
        Paint::Off,
        Paint::Road,
        Paint::Marking,
        Paint::Car,
        Paint::Truck,
        Paint::Small,
        Paint::Ego,
    ];

    /// The paint's character in [`Raster::to_text`].
    pub fn symbol(self) -> char {
        ['.', '-', '=', 'c', 't', 's', 'E'][self as usize]
    }

    /// The paint of an object of `class`.
    fn of(class: ObjectClass) -> Self {
        match class {
            ObjectClass::Car => Self::Car,
            ObjectClass::Truck => Self::Truck,
            ObjectClass::Motorcycle | ObjectClass::Bicycle | ObjectClass::Pedestrian => Self::Small,
        }
    }
}

/// The size and reach of a raster.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RasterConfig {
    /// Pixels along the road.
    pub width: usize,
    /// Pixels across the road.
    pub height: usize,
    /// Metres shown ahead of and behind the ego.
    pub half_length_m: f64,
    /// Metres shown left and right of the ego.
    pub half_width_m: f64,
}

impl Default for RasterConfig {
    /// 64 × 64 pixels over ±24 m along the road (0.75 m a pixel; ±40 m, the app's view, gave
    /// the pixel baseline 0.818 AUC against 0.838 on one split of `1043-syn --seed 11`, data the
    /// evaluation does not use) and ±16 m across it (0.5 m a pixel: a four-lane road whole from
    /// any of its lanes).
    fn default() -> Self {
        Self {
            width: 64,
            height: 64,
            half_length_m: 24.0,
            half_width_m: 16.0,
        }
    }
}

/// One frame's raster: `height` rows of `width` paints, the top row first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Raster {
    /// Pixels along the road.
    pub width: usize,
    /// Pixels across the road.
    pub height: usize,
    /// Row by row from the top (the far left), each from the left (behind the ego).
    pub paint: Vec<Paint>,
}

impl Raster {
    /// The raster as text, one line a row and one [`Paint::symbol`] a pixel (the golden-file
    /// form).
    pub fn to_text(&self) -> String {
        let mut text = String::with_capacity((self.width + 1) * self.height);
        for row in self.paint.chunks(self.width) {
            text.extend(row.iter().map(|p| p.symbol()));
            text.push('\n');
        }
        text
    }

    /// The paint codes (`Paint as u8`), row by row.
    pub fn codes(&self) -> Vec<u8> {
        self.paint.iter().map(|&p| p as u8).collect()
    }
}

/// The raster of frame `frame` of `clip`, centred on the ego (an off-road raster if the ego is
/// missing, which a validated clip never is).
pub fn raster(clip: &Clip, frame: &Frame, config: &RasterConfig) -> Raster {
    let (w, h) = (config.width, config.height);
    let mut paint = vec![Paint::Off; w * h];
    let Some(ego) = frame.object(&clip.ego_id) else {
        return Raster {
            width: w,
            height: h,
            paint,
        };
    };
    let sx = 2.0 * config.half_length_m / w as f64;
    let sy = 2.0 * config.half_width_m / h as f64;
    // The centre of pixel (col, row) in road coordinates, and the pixel holding a point.
    let centre = |col: usize, row: usize| {
        (
            ego.x + (col as f64 + 0.5) * sx - config.half_length_m,
            ego.y + config.half_width_m - (row as f64 + 0.5) * sy,
        )
    };
    let col_of = |x: f64| ((x - ego.x + config.half_length_m) / sx).floor();
    let row_of = |y: f64| ((ego.y + config.half_width_m - y) / sy).floor();
    let half_lane = clip.lane_width_m / 2.0;
    let top = clip.lanes.iter().map(|l| l.y_center_m).fold(f64::MIN, f64::max) + half_lane;
    let bottom = clip.lanes.iter().map(|l| l.y_center_m).fold(f64::MAX, f64::min) - half_lane;
    for row in 0..h {
        let (_, y) = centre(0, row);
        if (bottom..=top).contains(&y) {
            paint[row * w..(row + 1) * w].fill(Paint::Road);
        }
    }
    for lane in &clip.lanes {
        for edge in [lane.y_center_m - half_lane, lane.y_center_m + half_lane] {
            let row = row_of(edge);
            if (0.0..h as f64).contains(&row) {
                let row = row as usize;
                paint[row * w..(row + 1) * w].fill(Paint::Marking);
            }
        }
    }
    let others = frame.objects.iter().filter(|o| o.id != ego.id);
    for (object, colour) in others
        .map(|o| (o, Paint::of(o.class)))
        .chain(std::iter::once((ego, Paint::Ego)))
    {
        let mut put = |col: f64, row: f64| {
            if (0.0..w as f64).contains(&col) && (0.0..h as f64).contains(&row) {
                paint[row as usize * w + col as usize] = colour;
            }
        };
        put(col_of(object.x), row_of(object.y));
        let reach = (object.length.hypot(object.width)) / 2.0;
        let (c0, c1) = (
            col_of(object.x - reach).max(0.0),
            col_of(object.x + reach).min(w as f64 - 1.0),
        );
        let (r0, r1) = (
            row_of(object.y + reach).max(0.0),
            row_of(object.y - reach).min(h as f64 - 1.0),
        );
        if c0 > c1 || r0 > r1 {
            continue;
        }
        for row in r0 as usize..=r1 as usize {
            for col in c0 as usize..=c1 as usize {
                let (x, y) = centre(col, row);
                if covers(object, x, y) {
                    put(col as f64, row as f64);
                }
            }
        }
    }
    Raster {
        width: w,
        height: h,
        paint,
    }
}

/// Whether the point (`x`, `y`) lies inside `object`'s oriented footprint.
fn covers(object: &Object, x: f64, y: f64) -> bool {
    let (dx, dy) = (x - object.x, y - object.y);
    let (sin, cos) = object.heading.sin_cos();
    let along = dx * cos + dy * sin;
    let across = -dx * sin + dy * cos;
    along.abs() <= object.length / 2.0 && across.abs() <= object.width / 2.0
}

/// The indices of `count` frames of a clip of `frames` frames, evenly spaced from the first to
/// the last (rounded to the nearest frame; every frame, repeated as needed, when there are
/// fewer).
pub fn frame_indices(frames: usize, count: usize) -> Vec<usize> {
    match (frames, count) {
        (0, _) | (_, 0) => Vec::new(),
        (_, 1) => vec![frames - 1],
        _ => (0..count)
            .map(|i| (i * (frames - 1) * 2 + (count - 1)) / (2 * (count - 1)))
            .collect(),
    }
}

/// The rasters of `count` evenly spaced frames of `clip` ([`frame_indices`]), their paint codes
/// one frame after the other.
pub fn clip_codes(clip: &Clip, count: usize, config: &RasterConfig) -> Vec<u8> {
    frame_indices(clip.frames.len(), count)
        .into_iter()
        .flat_map(|f| raster(clip, &clip.frames[f], config).codes())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_spread_from_the_first_to_the_last() {
        assert_eq!(frame_indices(36, 8), vec![0, 5, 10, 15, 20, 25, 30, 35]);
        assert_eq!(frame_indices(90, 8), vec![0, 13, 25, 38, 51, 64, 76, 89]);
        assert_eq!(frame_indices(3, 5), vec![0, 1, 1, 2, 2]);
        assert_eq!(frame_indices(10, 1), vec![9]);
        assert!(frame_indices(0, 4).is_empty());
    }
}
