//! Bird's-eye-view drawing of one frame on a canvas, mirroring `core::render` (ego-centred,
//! +y up, heading drawn as a rotation of −θ), plus the colour ramps. A [`View`] fixes the scale:
//! ±40 m at 10 px/m on a wide screen, zoomed to the ego's surroundings on a narrow one.

use scenerisk_core::{Clip, Object, ObjectClass};
use wasm_bindgen::JsCast;
use web_sys::{CanvasRenderingContext2d, HtmlCanvasElement};

use crate::infer::Prediction;

/// Metres shown either side of the ego along the road on a wide screen.
pub const HALF_SPAN_M: f64 = 40.0;
/// Canvas width in CSS pixels on a wide screen.
pub const WIDTH_PX: f64 = 800.0;
/// Padding above and below the road, CSS px.
const PAD: f64 = 14.0;
/// Below this width (CSS px) the view zooms in so the road stays [`MIN_HEIGHT_PX`] high.
pub const NARROW_PX: f64 = 600.0;
/// The smallest canvas height on a narrow screen, CSS px.
pub const MIN_HEIGHT_PX: f64 = 160.0;

/// The canvas's scale: its width and pixels per metre, both in CSS px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Canvas width, CSS px.
    pub width_px: f64,
    /// CSS pixels per metre.
    pub px_per_m: f64,
}

impl View {
    /// The wide-screen view: 800 px for ±40 m.
    pub const WIDE: View = View {
        width_px: WIDTH_PX,
        px_per_m: WIDTH_PX / (2.0 * HALF_SPAN_M),
    };

    /// The view for a canvas `width_px` wide showing `clip`: ±40 m when wide, else zoomed on the
    /// ego so the canvas is at least [`MIN_HEIGHT_PX`] high (`width_px` ≤ 0 gives [`View::WIDE`]).
    pub fn fit(clip: &Clip, width_px: f64) -> View {
        if width_px <= 0.0 {
            return View::WIDE;
        }
        let wide = width_px / (2.0 * HALF_SPAN_M);
        let (top, bottom) = y_extent(clip);
        let zoomed = (MIN_HEIGHT_PX - 2.0 * PAD) / (top - bottom).max(1.0);
        let px_per_m = if width_px >= NARROW_PX { wide } else { wide.max(zoomed) };
        View { width_px, px_per_m }
    }

    /// Metres shown either side of the ego.
    pub fn half_span_m(&self) -> f64 {
        self.width_px / (2.0 * self.px_per_m)
    }

    /// Canvas height in CSS px for `clip`.
    pub fn height_px(&self, clip: &Clip) -> f64 {
        let (top, bottom) = y_extent(clip);
        (top - bottom) * self.px_per_m + 2.0 * PAD
    }

    /// Road coordinates → canvas CSS pixels for frame `frame`.
    pub fn to_px(&self, clip: &Clip, frame: usize, x: f64, y: f64) -> (f64, f64) {
        let (top, _) = y_extent(clip);
        (
            self.width_px / 2.0 + (x - ego_x(clip, frame)) * self.px_per_m,
            PAD + (top - y) * self.px_per_m,
        )
    }

    /// Canvas CSS pixels → road coordinates for frame `frame`.
    pub fn from_px(&self, clip: &Clip, frame: usize, px: f64, py: f64) -> (f64, f64) {
        let (top, _) = y_extent(clip);
        (
            (px - self.width_px / 2.0) / self.px_per_m + ego_x(clip, frame),
            top - (py - PAD) / self.px_per_m,
        )
    }

    /// The object under a canvas point (rotated-rectangle hit test), the ego excluded.
    pub fn hit(&self, clip: &Clip, frame: usize, px: f64, py: f64) -> Option<String> {
        let (x, y) = self.from_px(clip, frame, px, py);
        clip.frames.get(frame)?.objects.iter().find_map(|o| {
            let (dx, dy) = (x - o.x, y - o.y);
            let (c, s) = (o.heading.cos(), o.heading.sin());
            let (along, across) = (dx * c + dy * s, -dx * s + dy * c);
            let inside = along.abs() <= o.length / 2.0 + 0.5 && across.abs() <= o.width / 2.0 + 0.5;
            (inside && o.id != clip.ego_id).then(|| o.id.clone())
        })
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

/// Fill of an object: the ego always [`EGO`]; class colours blind; after a reveal, the vehicle's
/// α·β relative to `max` ([`Prediction::weight_max`]) on [`attention_colour`], pooled out [`POOLED_OUT`].
pub fn fill(clip: &Clip, frame: usize, o: &Object, reveal: Option<&Prediction>, max: f32) -> String {
    if o.id == clip.ego_id {
        return EGO.into();
    }
    if let Some(r) = reveal.filter(|r| r.has_attention()) {
        return match r.weight(frame, &o.id) {
            Some(w) => attention_colour(f64::from(w / max.max(1e-9))),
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

/// The canvas's 2-D context with its transform set to CSS pixels (device pixel ratio applied).
pub fn context(canvas: &HtmlCanvasElement) -> Option<CanvasRenderingContext2d> {
    let ctx: CanvasRenderingContext2d = canvas.get_context("2d").ok()??.unchecked_into();
    let ratio = f64::from(canvas.width()) / canvas.get_attribute("data-css-width")?.parse::<f64>().ok()?;
    let _ = ctx.set_transform(ratio, 0.0, 0.0, ratio, 0.0, 0.0);
    Some(ctx)
}

/// Strokes a rectangle `pad` px around object `id` of frame `frame` in `colour`.
pub fn ring(ctx: &CanvasRenderingContext2d, view: &View, clip: &Clip, frame: usize, id: &str, colour: &str) {
    let Some(o) = clip.frames.get(frame).and_then(|f| f.object(id)) else {
        return;
    };
    let (cx, cy) = view.to_px(clip, frame, o.x, o.y);
    let (l, w) = (o.length * view.px_per_m + 8.0, o.width * view.px_per_m + 8.0);
    ctx.save();
    let _ = ctx.translate(cx, cy);
    let _ = ctx.rotate(-o.heading);
    ctx.set_stroke_style_str(colour);
    ctx.set_line_width(3.0);
    ctx.stroke_rect(-l / 2.0, -w / 2.0, l, w);
    ctx.restore();
}

/// Draws frame `frame` of `clip` on `canvas` at `view` (backing store at the device pixel ratio),
/// coloured by `reveal` if given, with the vehicle it asks about ringed in [`ASKED`].
pub fn draw(canvas: &HtmlCanvasElement, view: &View, clip: &Clip, frame: usize, reveal: Option<&Prediction>) {
    let ratio = web_sys::window().map_or(1.0, |w| w.device_pixel_ratio()).max(1.0);
    let (width, height) = (view.width_px, view.height_px(clip));
    canvas.set_width((width * ratio).round() as u32);
    canvas.set_height((height * ratio).round() as u32);
    let _ = canvas.set_attribute("data-css-width", &width.to_string());
    let Some(ctx) = context(canvas) else {
        return;
    };
    ctx.set_fill_style_str("#f5f5f5");
    ctx.fill_rect(0.0, 0.0, width, height);
    ctx.set_fill_style_str("#6b6b6b");
    ctx.fill_rect(0.0, PAD, width, height - 2.0 * PAD);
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
        let (_, py) = view.to_px(clip, frame, 0.0, y);
        ctx.begin_path();
        ctx.move_to(0.0, py);
        ctx.line_to(width, py);
        ctx.stroke();
    }
    let _ = ctx.set_line_dash(&js_sys::Array::new());
    let Some(data) = clip.frames.get(frame) else {
        return;
    };
    let max = reveal.map_or(1.0, |r| r.weight_max(clip));
    let font = view.px_per_m.clamp(10.0, 13.0);
    for o in &data.objects {
        let (cx, cy) = view.to_px(clip, frame, o.x, o.y);
        let (l, w) = (o.length * view.px_per_m, o.width * view.px_per_m);
        let is_ego = o.id == clip.ego_id;
        ctx.save();
        let _ = ctx.translate(cx, cy);
        let _ = ctx.rotate(-o.heading);
        let colour = fill(clip, frame, o, reveal, max);
        ctx.set_fill_style_str(&colour);
        ctx.fill_rect(-l / 2.0, -w / 2.0, l, w);
        ctx.set_stroke_style_str(if is_ego { "#000" } else { "#222" });
        ctx.set_line_width(if is_ego { 3.0 } else { 1.0 });
        ctx.stroke_rect(-l / 2.0, -w / 2.0, l, w);
        ctx.set_fill_style_str(if dark(&colour) { "#fff" } else { "#000" });
        ctx.set_font(&format!("bold {font:.0}px sans-serif"));
        ctx.set_text_align("center");
        let _ = ctx.fill_text(if is_ego { "EGO" } else { o.id.as_str() }, 0.0, font * 0.35);
        ctx.restore();
    }
    if let Some(id) = reveal.and_then(|r| r.top_vehicle(clip)) {
        ring(&ctx, view, clip, frame, &id, ASKED);
    }
}
