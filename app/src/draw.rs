//! Bird's-eye-view drawing of one frame on a canvas, mirroring `core::sim::render` (ego-centred,
//! ±40 m along the road, +y up, heading drawn as a rotation of −θ), plus the colour ramps.

use scenerisk_core::{Clip, Object, ObjectClass};
use wasm_bindgen::JsCast;
use web_sys::{CanvasRenderingContext2d, HtmlCanvasElement};

use crate::infer::Reveal;

/// Metres shown either side of the ego along the road.
pub const HALF_SPAN_M: f64 = 40.0;
/// Canvas width in CSS pixels.
pub const WIDTH_PX: f64 = 800.0;
/// Padding above and below the road, px.
const PAD: f64 = 14.0;

/// Pixels per metre.
pub fn scale() -> f64 {
    WIDTH_PX / (2.0 * HALF_SPAN_M)
}

/// Lateral extent (top, bottom) of the carriageway in metres.
fn y_extent(clip: &Clip) -> (f64, f64) {
    let half = clip.lane_width_m / 2.0;
    let top = clip.lanes.iter().map(|l| l.y_center_m).fold(f64::MIN, f64::max) + half;
    let bottom = clip.lanes.iter().map(|l| l.y_center_m).fold(f64::MAX, f64::min) - half;
    (top, bottom)
}

/// Canvas height in px for `clip`.
pub fn height_px(clip: &Clip) -> f64 {
    let (top, bottom) = y_extent(clip);
    (top - bottom) * scale() + 2.0 * PAD
}

/// Road coordinates → canvas pixels for frame `frame`.
pub fn to_px(clip: &Clip, frame: usize, x: f64, y: f64) -> (f64, f64) {
    let ego_x = ego_x(clip, frame);
    let (top, _) = y_extent(clip);
    ((x - ego_x + HALF_SPAN_M) * scale(), PAD + (top - y) * scale())
}

/// Canvas pixels → road coordinates for frame `frame`.
pub fn from_px(clip: &Clip, frame: usize, px: f64, py: f64) -> (f64, f64) {
    let (top, _) = y_extent(clip);
    (
        px / scale() - HALF_SPAN_M + ego_x(clip, frame),
        top - (py - PAD) / scale(),
    )
}

fn ego_x(clip: &Clip, frame: usize) -> f64 {
    clip.frames
        .get(frame)
        .and_then(|f| f.object(&clip.ego_id))
        .map_or(0.0, |e| e.x)
}

/// The object under a canvas point (rotated-rectangle hit test), the ego excluded.
pub fn hit(clip: &Clip, frame: usize, px: f64, py: f64) -> Option<String> {
    let (x, y) = from_px(clip, frame, px, py);
    clip.frames.get(frame)?.objects.iter().find_map(|o| {
        let (dx, dy) = (x - o.x, y - o.y);
        let (c, s) = (o.heading.cos(), o.heading.sin());
        let (along, across) = (dx * c + dy * s, -dx * s + dy * c);
        let inside = along.abs() <= o.length / 2.0 + 0.5 && across.abs() <= o.width / 2.0 + 0.5;
        (inside && o.id != clip.ego_id).then(|| o.id.clone())
    })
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

/// Node attention colour: light yellow (0) → red (1).
pub fn attention_colour(t: f64) -> String {
    blend((255, 255, 178), (189, 0, 38), t)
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

/// Colour of pooled-out nodes.
pub const POOLED_OUT: &str = "#9e9e9e";

/// Fill of an object: class colours blind, attention colours when a reveal is given
/// (`range`: [`Reveal::alpha_range`]).
pub fn fill(clip: &Clip, frame: usize, o: &Object, reveal: Option<&Reveal>, range: (f32, f32)) -> String {
    if let Some(att) = reveal.and_then(|r| r.frames.get(frame)) {
        return match att.alpha.get(&o.id) {
            Some(&a) if att.kept.contains(&o.id) => {
                attention_colour(f64::from((a - range.0) / (range.1 - range.0).max(1e-6)))
            }
            _ => POOLED_OUT.into(),
        };
    }
    let colour = match o.class {
        _ if o.id == clip.ego_id => "#d62728",
        ObjectClass::Truck => "#8c6d31",
        ObjectClass::Motorcycle => "#2ca02c",
        _ => "#1f77b4",
    };
    colour.into()
}

/// Draws frame `frame` of `clip` on `canvas` (sized to the clip), coloured by `reveal` if given.
pub fn draw(canvas: &HtmlCanvasElement, clip: &Clip, frame: usize, reveal: Option<&Reveal>) {
    let height = height_px(clip);
    canvas.set_width(WIDTH_PX as u32);
    canvas.set_height(height as u32);
    let Ok(Some(ctx)) = canvas.get_context("2d") else {
        return;
    };
    let ctx: CanvasRenderingContext2d = ctx.unchecked_into();
    ctx.set_fill_style_str("#f5f5f5");
    ctx.fill_rect(0.0, 0.0, WIDTH_PX, height);
    ctx.set_fill_style_str("#6b6b6b");
    ctx.fill_rect(0.0, PAD, WIDTH_PX, height - 2.0 * PAD);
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
    let dash_offset = -(ego_x(clip, frame) * scale()) % 36.0;
    for y in lines {
        let edge = (y - top).abs() < 1e-6 || (y - bottom).abs() < 1e-6;
        let dash = js_sys::Array::new();
        if !edge {
            dash.push(&18.0.into());
            dash.push(&18.0.into());
        }
        let _ = ctx.set_line_dash(&dash);
        ctx.set_line_dash_offset(dash_offset);
        let (_, py) = to_px(clip, frame, 0.0, y);
        ctx.begin_path();
        ctx.move_to(0.0, py);
        ctx.line_to(WIDTH_PX, py);
        ctx.stroke();
    }
    let _ = ctx.set_line_dash(&js_sys::Array::new());
    let Some(data) = clip.frames.get(frame) else {
        return;
    };
    let range = reveal.map_or((0.0, 1.0), |r| r.alpha_range(clip));
    for o in &data.objects {
        let (cx, cy) = to_px(clip, frame, o.x, o.y);
        let (l, w) = (o.length * scale(), o.width * scale());
        let is_ego = o.id == clip.ego_id;
        ctx.save();
        let _ = ctx.translate(cx, cy);
        let _ = ctx.rotate(-o.heading);
        let colour = fill(clip, frame, o, reveal, range);
        ctx.set_fill_style_str(&colour);
        ctx.fill_rect(-l / 2.0, -w / 2.0, l, w);
        ctx.set_stroke_style_str(if is_ego { "#000" } else { "#222" });
        ctx.set_line_width(if is_ego { 3.0 } else { 1.0 });
        ctx.stroke_rect(-l / 2.0, -w / 2.0, l, w);
        ctx.set_fill_style_str(if dark(&colour) { "#fff" } else { "#000" });
        ctx.set_font("bold 10px sans-serif");
        ctx.set_text_align("center");
        let _ = ctx.fill_text(if is_ego { "EGO" } else { o.id.as_str() }, 0.0, 3.5);
        ctx.restore();
    }
}
