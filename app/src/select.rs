//! Keyboard what-if editing: choosing a vehicle (n / Shift+n), nudging it with the arrow keys and
//! drawing the selection ring on the bird's-eye canvas.

use scenerisk_core::Clip;
use wasm_bindgen::JsCast;
use web_sys::{CanvasRenderingContext2d, HtmlCanvasElement};

use crate::draw;

/// How far one arrow key press moves the selected vehicle, metres.
pub const STEP_M: f64 = 0.5;

/// Ids of the vehicles shown in frame `frame` (within the canvas span, the ego excluded), in frame order.
pub fn selectable(clip: &Clip, frame: usize) -> Vec<String> {
    let Some(f) = clip.frames.get(frame) else {
        return Vec::new();
    };
    let ego_x = f.object(&clip.ego_id).map_or(0.0, |e| e.x);
    f.objects
        .iter()
        .filter(|o| o.id != clip.ego_id && (o.x - ego_x).abs() <= draw::HALF_SPAN_M)
        .map(|o| o.id.clone())
        .collect()
}

/// The next (or, `back`, previous) id after `current` in `ids`, wrapping; the first (last) if none is selected.
pub fn cycle(ids: &[String], current: Option<&str>, back: bool) -> Option<String> {
    let n = ids.len();
    if n == 0 {
        return None;
    }
    let at = current.and_then(|c| ids.iter().position(|id| id == c));
    let i = match (at, back) {
        (None, false) => 0,
        (None, true) => n - 1,
        (Some(i), false) => (i + 1) % n,
        (Some(i), true) => (i + n - 1) % n,
    };
    Some(ids[i].clone())
}

/// The road-frame shift (dx along, dy across; left is +y, drawn up) of an arrow key.
pub fn nudge(key: &str) -> Option<(f64, f64)> {
    match key {
        "ArrowRight" => Some((STEP_M, 0.0)),
        "ArrowLeft" => Some((-STEP_M, 0.0)),
        "ArrowUp" => Some((0.0, STEP_M)),
        "ArrowDown" => Some((0.0, -STEP_M)),
        _ => None,
    }
}

/// Draws a ring around object `id` of frame `frame` (after [`draw::draw`]).
pub fn outline(canvas: &HtmlCanvasElement, clip: &Clip, frame: usize, id: &str) {
    let Some(o) = clip.frames.get(frame).and_then(|f| f.object(id)) else {
        return;
    };
    let Ok(Some(ctx)) = canvas.get_context("2d") else {
        return;
    };
    let ctx: CanvasRenderingContext2d = ctx.unchecked_into();
    let (cx, cy) = draw::to_px(clip, frame, o.x, o.y);
    let (l, w) = (o.length * draw::scale() + 8.0, o.width * draw::scale() + 8.0);
    ctx.save();
    let _ = ctx.translate(cx, cy);
    let _ = ctx.rotate(-o.heading);
    ctx.set_stroke_style_str(SELECTED);
    ctx.set_line_width(3.0);
    ctx.stroke_rect(-l / 2.0, -w / 2.0, l, w);
    ctx.restore();
}

/// Colour of the selection ring (the page's focus colour).
pub const SELECTED: &str = "#ff9800";
