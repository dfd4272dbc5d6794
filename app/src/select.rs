//! Keyboard what-if editing: choosing a vehicle (n / Shift+n), nudging it with the arrow keys and
//! drawing the selection ring on the bird's-eye canvas.

use scenerisk_core::Clip;
use web_sys::HtmlCanvasElement;

use crate::draw::{self, View};

/// How far one arrow key press moves the selected vehicle, metres.
pub const STEP_M: f64 = 0.5;

/// Ids of the vehicles shown in frame `frame` (within `view`'s span, the ego excluded), in frame order.
pub fn selectable(view: &View, clip: &Clip, frame: usize) -> Vec<String> {
    let Some(f) = clip.frames.get(frame) else {
        return Vec::new();
    };
    f.objects
        .iter()
        .filter(|o| o.id != clip.ego_id && view.shows(clip, frame, o.x))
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

/// Draws the selection ring around object `id` of frame `frame` (after [`draw::draw`]).
pub fn outline(canvas: &HtmlCanvasElement, view: &View, clip: &Clip, frame: usize, id: &str) {
    if let Some(ctx) = draw::context(canvas, view) {
        draw::ring(&ctx, view, clip, frame, id, SELECTED);
    }
}

/// Colour of the selection ring (the page's focus colour).
pub const SELECTED: &str = "#ff9800";
