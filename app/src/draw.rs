//! Bird's-eye-view drawing of one frame on a canvas, mirroring `core::render` (ego-centred,
//! +y left of the travel direction, heading drawn as a rotation of −θ), plus the colour ramps.
//! A [`View`] fixes the scale: every screen shows ±[`HALF_SPAN_M`] ahead of and behind the ego,
//! across the screen when it is wide and up the screen (portrait, ahead at the top) when it is
//! narrow, so a phone shows the same road as a desktop. Drawing happens in "road-across"
//! coordinates (x along the road, left to right); a portrait view turns them a quarter turn.

use std::collections::BTreeMap;

use scenerisk_core::{Clip, Object, ObjectClass};
use wasm_bindgen::JsCast;
use web_sys::{CanvasRenderingContext2d, HtmlCanvasElement};

use crate::infer::Prediction;

/// Metres shown ahead of and behind the ego, on every screen.
pub const HALF_SPAN_M: f64 = 40.0;
/// Canvas width in CSS pixels on a wide screen.
pub const WIDTH_PX: f64 = 800.0;
/// Padding beside the carriageway, CSS px.
const PAD: f64 = 14.0;
/// Below this width (CSS px) the road runs up the screen.
pub const NARROW_PX: f64 = 600.0;
/// The tallest portrait canvas, CSS px.
pub const MAX_PORTRAIT_PX: f64 = 720.0;
/// The shortest portrait canvas, CSS px (the page scrolls below that).
pub const MIN_PORTRAIT_PX: f64 = 320.0;
/// How far outside a vehicle's outline a tap or click still picks it, CSS px.
const TAP_SLOP_PX: f64 = 10.0;

/// The canvas's scale and orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Pixels along the road (the canvas width when wide, its height in portrait), CSS px.
    pub along_px: f64,
    /// CSS pixels per metre (the same along and across the road).
    pub px_per_m: f64,
    /// Whether the road runs up the screen (ahead at the top, left lanes on the left).
    pub portrait: bool,
}

impl View {
    /// The wide-screen view: 800 px for ±40 m.
    pub const WIDE: View = View {
        along_px: WIDTH_PX,
        px_per_m: WIDTH_PX / (2.0 * HALF_SPAN_M),
        portrait: false,
    };

    /// The view for a container `width_px` wide on a screen `screen_height_px` high showing
    /// `clip`: ±[`HALF_SPAN_M`] across the width when it is at least [`NARROW_PX`], else up
    /// the screen, as large as the width and the screen's height allow (`width_px` ≤ 0 gives
    /// [`View::WIDE`]).
    pub fn fit(clip: &Clip, width_px: f64, screen_height_px: f64) -> View {
        if width_px <= 0.0 {
            return View::WIDE;
        }
        if width_px >= NARROW_PX {
            return View {
                along_px: width_px,
                px_per_m: width_px / (2.0 * HALF_SPAN_M),
                portrait: false,
            };
        }
        let (top, bottom) = y_extent(clip);
        // Room for the rating buttons below the view on the same screen.
        let tall = (screen_height_px - 330.0).clamp(MIN_PORTRAIT_PX, MAX_PORTRAIT_PX);
        let px_per_m = (tall / (2.0 * HALF_SPAN_M)).min((width_px - 2.0 * PAD) / (top - bottom).max(1.0));
        View {
            along_px: 2.0 * HALF_SPAN_M * px_per_m,
            px_per_m,
            portrait: true,
        }
    }

    /// Metres shown ahead of and behind the ego.
    pub fn half_span_m(&self) -> f64 {
        self.along_px / (2.0 * self.px_per_m)
    }

    /// Pixels across the road, padding included.
    fn across_px(&self, clip: &Clip) -> f64 {
        let (top, bottom) = y_extent(clip);
        (top - bottom) * self.px_per_m + 2.0 * PAD
    }

    /// Canvas (width, height) in CSS px for `clip`.
    pub fn size_px(&self, clip: &Clip) -> (f64, f64) {
        let across = self.across_px(clip);
        if self.portrait {
            (across, self.along_px)
        } else {
            (self.along_px, across)
        }
    }

    /// Road coordinates → drawing coordinates (x along, before a portrait view's turn).
    fn road_px(&self, clip: &Clip, frame: usize, x: f64, y: f64) -> (f64, f64) {
        let (top, _) = y_extent(clip);
        (
            self.along_px / 2.0 + (x - ego_x(clip, frame)) * self.px_per_m,
            PAD + (top - y) * self.px_per_m,
        )
    }

    /// Road coordinates → canvas CSS pixels for frame `frame`.
    pub fn to_px(&self, clip: &Clip, frame: usize, x: f64, y: f64) -> (f64, f64) {
        let (u, v) = self.road_px(clip, frame, x, y);
        if self.portrait { (v, self.along_px - u) } else { (u, v) }
    }

    /// Canvas CSS pixels → road coordinates for frame `frame`.
    pub fn from_px(&self, clip: &Clip, frame: usize, px: f64, py: f64) -> (f64, f64) {
        let (u, v) = if self.portrait {
            (self.along_px - py, px)
        } else {
            (px, py)
        };
        let (top, _) = y_extent(clip);
        (
            (u - self.along_px / 2.0) / self.px_per_m + ego_x(clip, frame),
            top - (v - PAD) / self.px_per_m,
        )
    }

    /// Turns `ctx` (set to CSS pixels) into drawing coordinates: a quarter turn in portrait.
    fn orient(&self, ctx: &CanvasRenderingContext2d) {
        if self.portrait {
            let _ = ctx.transform(0.0, -1.0, 1.0, 0.0, 0.0, self.along_px);
        }
    }

    /// Whether `x` (road metres along) lies within the view in frame `frame`.
    pub fn shows(&self, clip: &Clip, frame: usize, x: f64) -> bool {
        (x - ego_x(clip, frame)).abs() <= self.half_span_m()
    }

    /// The object under a canvas point (rotated-rectangle hit test with a slop of
    /// [`TAP_SLOP_PX`], the nearest centre if several), the ego excluded.
    pub fn hit(&self, clip: &Clip, frame: usize, px: f64, py: f64) -> Option<String> {
        let (x, y) = self.from_px(clip, frame, px, py);
        let slop = (TAP_SLOP_PX / self.px_per_m).max(0.5);
        clip.frames
            .get(frame)?
            .objects
            .iter()
            .filter(|o| o.id != clip.ego_id)
            .filter_map(|o| {
                let (dx, dy) = (x - o.x, y - o.y);
                let (c, s) = (o.heading.cos(), o.heading.sin());
                let (along, across) = (dx * c + dy * s, -dx * s + dy * c);
                let inside = along.abs() <= o.length / 2.0 + slop && across.abs() <= o.width / 2.0 + slop;
                inside.then_some((dx.hypot(dy), &o.id))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, id)| id.clone())
    }
}

/// Lateral extent (top, bottom) of the carriageway in metres.
fn y_extent(clip: &Clip) -> (f64, f64) {
    let half = clip.lane_width_m / 2.0;
    let top = clip.lanes.iter().map(|l| l.y_center_m).fold(f64::MIN, f64::max) + half;
    let bottom = clip.lanes.iter().map(|l| l.y_center_m).fold(f64::MAX, f64::min) - half;
    (top, bottom)
}

fn ego_x(clip: &Clip, frame: usize) -> f64 {
    clip.frames
        .get(frame)
        .and_then(|f| f.object(&clip.ego_id))
        .map_or(0.0, |e| e.x)
}

/// Linear RGB blend of two colours, `t` in 0..=1, as `rgb(...)`.
pub fn blend(from: (u8, u8, u8), to: (u8, u8, u8), t: f64) -> String {
    let t = t.clamp(0.0, 1.0);
    let mix = |a: u8, b: u8| (f64::from(a) + (f64::from(b) - f64::from(a)) * t).round() as u8;
    format!(
        "rgb({}, {}, {})",
        mix(from.0, to.0),
        mix(from.1, to.1),
        mix(from.2, to.2)
    )
}

/// Node attention colour: pale grey (0, nothing to see) → orange (0.5) → dark red (1).
pub fn attention_colour(t: f64) -> String {
    const LOW: (u8, u8, u8) = (215, 215, 215);
    const MID: (u8, u8, u8) = (253, 141, 60);
    const HIGH: (u8, u8, u8) = (189, 0, 38);
    if t <= 0.5 {
        blend(LOW, MID, 2.0 * t)
    } else {
        blend(MID, HIGH, 2.0 * t - 1.0)
    }
}

/// Frame attention colour: white (0) → red (1).
pub fn frame_colour(t: f64) -> String {
    blend((255, 255, 255), (189, 0, 38), t)
}

/// Whether white text reads better than black on `colour` (`#rrggbb` or `rgb(r, g, b)`).
fn dark(colour: &str) -> bool {
    let rgb: Vec<f64> = if let Some(hex) = colour.strip_prefix('#') {
        (0..3)
            .filter_map(|i| u8::from_str_radix(hex.get(2 * i..2 * i + 2)?, 16).ok())
            .map(f64::from)
            .collect()
    } else {
        colour
            .trim_start_matches("rgb(")
            .trim_end_matches(')')
            .split(',')
            .filter_map(|c| c.trim().parse().ok())
            .collect()
    };
    rgb.len() == 3 && 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2] < 140.0
}

/// Colour of pooled-out vehicles (darker than the low end of the attention ramp).
pub const POOLED_OUT: &str = "#8a8a8a";
/// Colour of the ego, blind and revealed: outside the attention ramp.
pub const EGO: &str = "#5e3c99";
/// Colour of the ring around the vehicle the reveal asks about.
pub const ASKED: &str = "#00b4d8";

/// How a reveal colours the vehicles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Shading {
    /// Each frame's α·β relative to the clip's largest (the demo): the colour follows the
    /// frames the model weighs.
    #[default]
    PerFrame,
    /// Each vehicle's Σ α·β over the clip relative to the largest vehicle's (the rating page):
    /// the same colour in every frame, so the vehicle the model looked at stays marked.
    WholeClip,
}

/// A reveal's colour scale for one clip: per frame, or per vehicle over the whole clip.
pub struct Scale<'a> {
    reveal: &'a Prediction,
    shading: Shading,
    weights: BTreeMap<String, f32>,
    max: f32,
}

impl<'a> Scale<'a> {
    /// The scale of `reveal` for `clip` (`None` without attention: then class colours).
    pub fn new(reveal: &'a Prediction, clip: &Clip, shading: Shading) -> Option<Self> {
        if !reveal.has_attention() {
            return None;
        }
        let (weights, max) = match shading {
            Shading::PerFrame => (BTreeMap::new(), reveal.weight_max(clip)),
            Shading::WholeClip => {
                let weights = reveal.clip_weights(clip);
                let max = weights.values().copied().fold(0.0_f32, f32::max);
                (weights, if max > 0.0 { max } else { 1.0 })
            }
        };
        Some(Self {
            reveal,
            shading,
            weights,
            max,
        })
    }

    /// A vehicle's place on the ramp (0..=1) in frame `frame`, `None` when pooled out.
    pub fn of(&self, frame: usize, id: &str) -> Option<f32> {
        let w = match self.shading {
            Shading::PerFrame => self.reveal.weight(frame, id)?,
            Shading::WholeClip => *self.weights.get(id)?,
        };
        Some(w / self.max.max(1e-9))
    }
}

/// Fill of an object: the ego always [`EGO`]; class colours blind; after a reveal, its place on
/// `scale` on [`attention_colour`], pooled out [`POOLED_OUT`].
pub fn fill(clip: &Clip, frame: usize, o: &Object, scale: Option<&Scale>) -> String {
    if o.id == clip.ego_id {
        return EGO.into();
    }
    if let Some(scale) = scale {
        return match scale.of(frame, &o.id) {
            Some(t) => attention_colour(f64::from(t)),
            None => POOLED_OUT.into(),
        };
    }
    let colour = match o.class {
        ObjectClass::Truck => "#8c6d31",
        ObjectClass::Motorcycle => "#2ca02c",
        _ => "#1f77b4",
    };
    colour.into()
}

/// The canvas's 2-D context in `view`'s drawing coordinates (CSS pixels at the device pixel
/// ratio, a quarter turn in portrait).
pub fn context(canvas: &HtmlCanvasElement, view: &View) -> Option<CanvasRenderingContext2d> {
    let ctx: CanvasRenderingContext2d = canvas.get_context("2d").ok()??.unchecked_into();
    let ratio = f64::from(canvas.width()) / canvas.get_attribute("data-css-width")?.parse::<f64>().ok()?;
    let _ = ctx.set_transform(ratio, 0.0, 0.0, ratio, 0.0, 0.0);
    view.orient(&ctx);
    Some(ctx)
}

/// Strokes a rectangle around object `id` of frame `frame` in `colour` (on a [`context`]); an
/// object beyond the view's ends gets a marker at that end, with its id and distance.
pub fn ring(ctx: &CanvasRenderingContext2d, view: &View, clip: &Clip, frame: usize, id: &str, colour: &str) {
    let Some(o) = clip.frames.get(frame).and_then(|f| f.object(id)) else {
        return;
    };
    let (cx, cy) = view.road_px(clip, frame, o.x, o.y);
    ctx.save();
    ctx.set_stroke_style_str(colour);
    ctx.set_fill_style_str(colour);
    ctx.set_line_width(3.0);
    if view.shows(clip, frame, o.x) {
        let (l, w) = (o.length * view.px_per_m + 8.0, o.width * view.px_per_m + 8.0);
        let _ = ctx.translate(cx, cy);
        let _ = ctx.rotate(-o.heading);
        ctx.stroke_rect(-l / 2.0, -w / 2.0, l, w);
    } else {
        // Off the end: an arrow at that end pointing to it.
        let ahead = cx > view.along_px / 2.0;
        let (tip, back) = if ahead {
            (view.along_px - 2.0, view.along_px - 16.0)
        } else {
            (2.0, 16.0)
        };
        ctx.begin_path();
        ctx.move_to(tip, cy);
        ctx.line_to(back, cy - 8.0);
        ctx.line_to(back, cy + 8.0);
        ctx.close_path();
        ctx.fill();
        let distance = (o.x - ego_x(clip, frame)).abs();
        let _ = ctx.translate(back, cy);
        if view.portrait {
            let _ = ctx.rotate(std::f64::consts::FRAC_PI_2);
        }
        ctx.set_font("bold 11px sans-serif");
        ctx.set_text_align(if view.portrait {
            "center"
        } else if ahead {
            "right"
        } else {
            "left"
        });
        let dy = if view.portrait {
            if ahead { 14.0 } else { -6.0 }
        } else {
            -10.0
        };
        let _ = ctx.fill_text(&format!("{id} {distance:.0} m"), 0.0, dy);
    }
    ctx.restore();
}

/// Draws frame `frame` of `clip` on `canvas` at `view` (backing store at the device pixel ratio),
/// coloured by `reveal` if given (as `shading` says), with the vehicle it asks about ringed in
/// [`ASKED`]. The canvas says what it shows: `data-view-ahead-m`, `data-view-behind-m` and
/// `data-drawn` (the ids of the objects within the view).
pub fn draw(
    canvas: &HtmlCanvasElement,
    view: &View,
    clip: &Clip,
    frame: usize,
    reveal: Option<&Prediction>,
    shading: Shading,
) {
    let ratio = web_sys::window().map_or(1.0, |w| w.device_pixel_ratio()).max(1.0);
    let (width, height) = view.size_px(clip);
    canvas.set_width((width * ratio).round() as u32);
    canvas.set_height((height * ratio).round() as u32);
    let _ = canvas.set_attribute("data-css-width", &width.to_string());
    let _ = canvas.set_attribute("style", &format!("width:{width:.0}px;height:{height:.0}px"));
    let span = format!("{:.1}", view.half_span_m());
    let _ = canvas.set_attribute("data-view-ahead-m", &span);
    let _ = canvas.set_attribute("data-view-behind-m", &span);
    let Some(ctx) = context(canvas, view) else {
        return;
    };
    let (along, across) = (view.along_px, view.across_px(clip));
    ctx.set_fill_style_str("#f5f5f5");
    ctx.fill_rect(0.0, 0.0, along, across);
    ctx.set_fill_style_str("#6b6b6b");
    ctx.fill_rect(0.0, PAD, along, across - 2.0 * PAD);
    let (top, bottom) = y_extent(clip);
    let half = clip.lane_width_m / 2.0;
    let mut lines: Vec<f64> = clip
        .lanes
        .iter()
        .flat_map(|l| [l.y_center_m - half, l.y_center_m + half])
        .collect();
    lines.sort_by(f64::total_cmp);
    lines.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    ctx.set_stroke_style_str("white");
    ctx.set_line_width(2.0);
    let dash_m = 1.8 * view.px_per_m;
    let dash_offset = -(ego_x(clip, frame) * view.px_per_m) % (2.0 * dash_m);
    for y in lines {
        let edge = (y - top).abs() < 1e-6 || (y - bottom).abs() < 1e-6;
        let dash = js_sys::Array::new();
        if !edge {
            dash.push(&dash_m.into());
            dash.push(&dash_m.into());
        }
        let _ = ctx.set_line_dash(&dash);
        ctx.set_line_dash_offset(dash_offset);
        let (_, py) = view.road_px(clip, frame, 0.0, y);
        ctx.begin_path();
        ctx.move_to(0.0, py);
        ctx.line_to(along, py);
        ctx.stroke();
    }
    let _ = ctx.set_line_dash(&js_sys::Array::new());
    let Some(data) = clip.frames.get(frame) else {
        return;
    };
    let scale = reveal.and_then(|r| Scale::new(r, clip, shading));
    let font = view.px_per_m.clamp(9.0, 13.0);
    let mut drawn = Vec::new();
    for o in &data.objects {
        if view.shows(clip, frame, o.x) {
            drawn.push(o.id.as_str());
        }
        let (cx, cy) = view.road_px(clip, frame, o.x, o.y);
        let (l, w) = (o.length * view.px_per_m, o.width * view.px_per_m);
        let is_ego = o.id == clip.ego_id;
        ctx.save();
        let _ = ctx.translate(cx, cy);
        let _ = ctx.rotate(-o.heading);
        let colour = fill(clip, frame, o, scale.as_ref());
        ctx.set_fill_style_str(&colour);
        ctx.fill_rect(-l / 2.0, -w / 2.0, l, w);
        ctx.set_stroke_style_str(if is_ego { "#000" } else { "#222" });
        ctx.set_line_width(if is_ego { 3.0 } else { 1.0 });
        ctx.stroke_rect(-l / 2.0, -w / 2.0, l, w);
        ctx.set_fill_style_str(if dark(&colour) { "#fff" } else { "#000" });
        ctx.set_font(&format!("bold {font:.0}px sans-serif"));
        ctx.set_text_align("center");
        if view.portrait {
            // Upright on the turned screen.
            let _ = ctx.rotate(o.heading + std::f64::consts::FRAC_PI_2);
        }
        let _ = ctx.fill_text(if is_ego { "EGO" } else { o.id.as_str() }, 0.0, font * 0.35);
        ctx.restore();
    }
    let _ = canvas.set_attribute("data-drawn", &drawn.join(","));
    if let Some(id) = reveal.and_then(|r| r.top_vehicle(clip)) {
        ring(&ctx, view, clip, frame, &id, ASKED);
    }
}
