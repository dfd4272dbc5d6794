//! The clip player: canvas bird's-eye view, play/pause (space), step (←/→), loop and speed.
//! Every new clip starts at frame 1 and plays; a [`Watch`] records how long it played and
//! whether it played through once.

use std::sync::Arc;
use std::time::Duration;

use leptos::prelude::*;
use scenerisk_core::Clip;
use wasm_bindgen::JsCast;

use crate::draw::{self, Shading, View};
use crate::image_view::ImageView;
use crate::infer::Prediction;
use crate::select;
use crate::widgets::AttentionReadout;

/// A drag on the canvas: object id and the pointer's road position; `done` on release.
#[derive(Debug, Clone, PartialEq)]
pub struct Drag {
    /// Dragged object.
    pub id: String,
    /// Pointer position along the road (m).
    pub x: f64,
    /// Pointer position across the road (m).
    pub y: f64,
    /// Whether the pointer was released.
    pub done: bool,
}

/// Playback tick, ms.
const TICK_MS: f64 = 40.0;

/// What the player records of the current clip's viewing (reset with every new clip).
#[derive(Debug, Clone, Copy)]
pub struct Watch {
    /// Milliseconds the clip was playing with the page visible.
    pub watched_ms: RwSignal<f64>,
    /// Whether playback went through every frame in order, from the first, at least once.
    pub played_through: RwSignal<bool>,
    /// Frame advances played in order since the first frame (`None` after a jump).
    run: StoredValue<Option<usize>>,
}

impl Watch {
    /// A fresh record.
    pub fn new() -> Self {
        Self {
            watched_ms: RwSignal::new(0.0),
            played_through: RwSignal::new(false),
            run: StoredValue::new(Some(0)),
        }
    }

    fn reset(&self) {
        self.watched_ms.set(0.0);
        self.played_through.set(false);
        self.run.set_value(Some(0));
    }

    /// Playback moved on one frame, to `to` (0 after the last: the loop) of `frames`.
    fn advanced(&self, to: usize, frames: usize) {
        let run = if to == 0 {
            Some(0)
        } else {
            self.run.get_value().map(|r| r + 1)
        };
        self.run.set_value(run);
        if run.is_some_and(|r| r + 1 >= frames) {
            self.played_through.set(true);
        }
    }

    /// The viewer jumped to frame `to` (a step or the slider): a full play starts again at frame 1.
    fn jumped(&self, to: usize) {
        self.run.set_value((to == 0).then_some(0));
    }
}

impl Default for Watch {
    fn default() -> Self {
        Self::new()
    }
}

/// Whether the page is visible (not a background tab).
fn page_visible() -> bool {
    web_sys::window().and_then(|w| w.document()).is_none_or(|d| !d.hidden())
}

/// The screen's height in CSS px (the window's inner height).
fn screen_height() -> f64 {
    web_sys::window()
        .and_then(|w| w.inner_height().ok())
        .and_then(|h| h.as_f64())
        .unwrap_or(800.0)
}

/// Whether a key event comes from a text field (then the player ignores it).
pub fn from_text_field(ev: &web_sys::KeyboardEvent) -> bool {
    ev.target()
        .and_then(|t| t.dyn_into::<web_sys::Element>().ok())
        .is_some_and(|e| matches!(e.tag_name().as_str(), "INPUT" | "TEXTAREA" | "SELECT"))
}

/// The player; `keys` binds space/←/→ on the window; `on_drag` makes vehicles draggable and, with
/// the canvas focused, selectable by keyboard (n / Shift+n, arrows move by [`select::STEP_M`]);
/// `selected` (optional) shares the selected vehicle. The view fits its container's width
/// ([`View::fit`]); after a reveal, `shading` colours the vehicles and hovering (or tapping) one
/// reads out its attention below the view, unless `hide_readout` (then `hovered` shares it);
/// `watch` records the viewing.
#[component]
pub fn Player(
    clip: Signal<Option<Arc<Clip>>>,
    frame: RwSignal<usize>,
    #[prop(into, optional)] reveal: Signal<Option<Arc<Prediction>>>,
    #[prop(optional)] keys: bool,
    #[prop(optional)] on_drag: Option<Callback<Drag>>,
    #[prop(optional)] selected: Option<RwSignal<Option<String>>>,
    #[prop(optional)] shading: Shading,
    #[prop(optional)] hide_readout: bool,
    #[prop(optional)] hovered: Option<RwSignal<Option<String>>>,
    #[prop(optional)] watch: Option<Watch>,
) -> impl IntoView {
    let playing = RwSignal::new(true);
    let watch = watch.unwrap_or_default();
    let looping = RwSignal::new(true);
    let speed = RwSignal::new(1.0_f64);
    let acc = StoredValue::new(0.0_f64);
    let dragging = StoredValue::new(None::<String>);
    let selected = selected.unwrap_or_else(|| RwSignal::new(None::<String>));
    let hovered = hovered.unwrap_or_else(|| RwSignal::new(None::<String>));
    let canvas = NodeRef::<leptos::html::Canvas>::new();
    let frame_box = NodeRef::<leptos::html::Div>::new();
    let view = StoredValue::new(View::WIDE);
    let resized = RwSignal::new(0_u32);
    let on_resize = window_event_listener(leptos::ev::resize, move |_| resized.update(|n| *n += 1));
    on_cleanup(move || on_resize.remove());
    let frames = move || clip.with(|c| c.as_ref().map_or(0, |c| c.frames.len()));

    // A new clip starts at frame 1, playing.
    Effect::new(move |before: Option<Option<String>>| {
        let now = clip.with(|c| c.as_ref().map(|c| c.clip_id.clone()));
        if before.as_ref() != Some(&now) {
            playing.set(true);
            acc.set_value(0.0);
            frame.set(0);
            watch.reset();
        }
        now
    });
    let step = move |by: i64| {
        let n = frames() as i64;
        if n > 0 {
            frame.update(|f| *f = (*f as i64 + by).rem_euclid(n) as usize);
        }
    };
    // A step or jump by the viewer: paused, and a full play starts over.
    let seek = move |to: usize| {
        playing.set(false);
        frame.set(to);
        watch.jumped(to);
    };
    let nudge = move |by: i64| {
        let n = frames() as i64;
        if n > 0 {
            seek((frame.get_untracked() as i64 + by).rem_euclid(n) as usize);
        }
    };
    if let Ok(h) = set_interval_with_handle(
        move || {
            if !playing.get_untracked() || dragging.with_value(Option::is_some) {
                return;
            }
            let Some(fps) = clip.with_untracked(|c| c.as_ref().map(|c| c.fps)) else {
                return;
            };
            if page_visible() {
                watch.watched_ms.update(|t| *t += TICK_MS);
            }
            let total = acc.get_value() + TICK_MS * speed.get_untracked();
            let per_frame = 1000.0 / fps.max(0.1);
            acc.set_value(total % per_frame);
            for _ in 0..(total / per_frame) as usize {
                if frame.get_untracked() + 1 >= frames() && !looping.get_untracked() {
                    playing.set(false);
                    return;
                }
                step(1);
                watch.advanced(frame.get_untracked(), frames());
            }
        },
        Duration::from_millis(TICK_MS as u64),
    ) {
        on_cleanup(move || h.clear());
    }
    if keys {
        let handle = window_event_listener(leptos::ev::keydown, move |ev| {
            if from_text_field(&ev) || ev.ctrl_key() || ev.meta_key() || ev.alt_key() {
                return;
            }
            match ev.key().as_str() {
                " " => playing.update(|p| *p = !*p),
                "ArrowLeft" => nudge(-1),
                "ArrowRight" => nudge(1),
                _ => return,
            }
            ev.prevent_default();
        });
        on_cleanup(move || handle.remove());
    }
    Effect::new(move |_| {
        let f = frame.get();
        let r = reveal.get();
        let chosen = selected.get();
        resized.track();
        let width = frame_box.get().map_or(0, |b| b.client_width());
        clip.with(|c| {
            if let (Some(c), Some(el)) = (c, canvas.get()) {
                let f = f.min(c.frames.len().saturating_sub(1));
                let v = View::fit(c, f64::from(width), screen_height());
                view.set_value(v);
                draw::draw(&el, &v, c, f, r.as_deref(), shading);
                if let Some(id) = chosen {
                    select::outline(&el, &v, c, f, &id);
                }
            }
        });
    });
    let pointer = move |ev: web_sys::PointerEvent, phase: u8| {
        let Some(c) = clip.get_untracked() else { return };
        let Some(el) = canvas.get_untracked() else { return };
        let v = view.get_value();
        // View pixels per displayed CSS pixel (the border takes a little of the box).
        let k = v.size_px(&c).0 / f64::from(el.client_width().max(1));
        let (px, py) = (f64::from(ev.offset_x()) * k, f64::from(ev.offset_y()) * k);
        let f = frame.get_untracked();
        // A tap (pointer down) reads out like a hover.
        if phase <= 1 && dragging.with_value(Option::is_none) {
            hovered.set(v.hit(&c, f, px, py));
        }
        let Some(cb) = on_drag else { return };
        if phase == 0 {
            dragging.set_value(v.hit(&c, f, px, py));
            if let Some(id) = dragging.get_value() {
                playing.set(false);
                selected.set(Some(id));
            }
        }
        let Some(id) = dragging.get_value() else { return };
        let (x, y) = v.from_px(&c, f, px, py);
        if phase == 2 {
            dragging.set_value(None);
        }
        cb.run(Drag {
            id,
            x,
            y,
            done: phase == 2,
        });
    };
    let on_key = move |ev: web_sys::KeyboardEvent| {
        let (Some(cb), Some(c)) = (on_drag, clip.get_untracked()) else {
            return;
        };
        if ev.ctrl_key() || ev.meta_key() || ev.alt_key() {
            return;
        }
        let f = frame.get_untracked();
        let key = ev.key();
        if key.eq_ignore_ascii_case("n") {
            playing.set(false);
            let ids = select::selectable(&view.get_value(), &c, f);
            selected.update(|s| *s = select::cycle(&ids, s.as_deref(), ev.shift_key()));
        } else if key == "Escape" && selected.with_untracked(Option::is_some) {
            selected.set(None);
        } else if let (Some((dx, dy)), Some(id)) = (select::nudge(&key), selected.get_untracked()) {
            let Some(o) = c.frames.get(f).and_then(|fr| fr.object(&id)) else {
                return;
            };
            playing.set(false);
            let (x, y) = (o.x + dx, o.y + dy);
            cb.run(Drag { id, x, y, done: true });
        } else {
            return;
        }
        ev.prevent_default();
        ev.stop_propagation();
    };
    let selection = move || {
        let id = selected.get()?;
        let f = frame.get();
        let text = clip.with(|c| {
            let o = c.as_ref()?.frames.get(f)?.object(&id)?;
            Some(format!(
                "Selected {id}: x {:.1} m, y {:.1} m (arrow keys move it by 0.5 m, Escape deselects)",
                o.x, o.y
            ))
        });
        Some(text.unwrap_or_else(|| format!("Selected {id}: not in this frame")))
    };
    let has_image = move || clip.with(|c| c.as_ref().is_some_and(|c| c.frames.iter().any(|f| f.image.is_some())));
    let label = move || {
        let keys = if on_drag.is_some() {
            "; press n (Shift+n back) to select a vehicle, then the arrow keys to move it"
        } else {
            ""
        };
        format!(
            "Bird's-eye view of the lane change, frame {} of {}{keys}",
            frame.get() + 1,
            frames()
        )
    };
    view! {
        <div class="player">
            <div class="views" class:with-image=has_image>
            <div class="bev" node_ref=frame_box>
            <canvas
                node_ref=canvas
                role=if on_drag.is_some() { "application" } else { "img" }
                aria-label=label
                class:draggable=on_drag.is_some()
                tabindex=on_drag.map(|_| "0")
                on:keydown=on_key
                on:pointerdown=move |ev| pointer(ev, 0)
                on:pointermove=move |ev| pointer(ev, 1)
                on:pointerup=move |ev| pointer(ev, 2)
                on:pointerleave=move |_| hovered.set(None)
            ></canvas>
            </div>
            <ImageView clip=clip frame=frame reveal=reveal shading=shading />
            </div>
            {(!hide_readout).then(|| view! { <AttentionReadout clip=clip frame=frame reveal=reveal hovered=hovered /> })}
            {on_drag.map(|_| view! {
                <p class="selection" role="status" aria-live="polite" data-testid="selection">
                    {move || selection().unwrap_or_else(|| "No vehicle selected: focus the view (Tab) and press n, or drag one.".into())}
                </p>
            })}
            <div class="controls">
                <button
                    on:click=move |_| playing.update(|p| *p = !*p)
                    aria-label=move || if playing.get() { "Pause (space)" } else { "Play (space)" }
                >
                    {move || if playing.get() { "❚❚ Pause" } else { "▶ Play" }}
                </button>
                <button on:click=move |_| nudge(-1) aria-label="Previous frame (left arrow)">"◀"</button>
                <button on:click=move |_| nudge(1) aria-label="Next frame (right arrow)">"▶"</button>
                <input
                    type="range"
                    min="0"
                    max=move || frames().saturating_sub(1).to_string()
                    prop:value=move || frame.get().to_string()
                    on:input=move |ev| seek(event_target_value(&ev).parse().unwrap_or(0))
                    aria-label="Frame"
                />
                <span class="frame-no">{move || format!("{}/{}", frame.get() + 1, frames())}</span>
                <span class="play-state" class:paused=move || !playing.get() role="status" data-testid="play-state">
                    {move || if playing.get() { "playing" } else { "❚❚ paused" }}
                </span>
                <label>
                    <input type="checkbox" prop:checked=move || looping.get() on:change=move |ev| looping.set(event_target_checked(&ev)) />
                    " loop"
                </label>
                <label>
                    "speed "
                    <select aria-label="Playback speed" on:change=move |ev| speed.set(event_target_value(&ev).parse().unwrap_or(1.0))>
                        <option value="0.25">"0.25×"</option>
                        <option value="0.5">"0.5×"</option>
                        <option value="1" selected=true>"1×"</option>
                        <option value="2">"2×"</option>
                    </select>
                </label>
            </div>
        </div>
    }
}
