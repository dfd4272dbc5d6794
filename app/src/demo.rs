//! The demo (no login): sample clips or your own, the model in the browser, what-if dragging.

use std::sync::Arc;

use leptos::prelude::*;
use leptos::task::spawn_local;
use scenerisk_core::Clip;

use crate::infer::{self, Prediction};
use crate::join::{parse_lines, samples};
use crate::player::{Drag, Player};
use crate::webgpu::{self, WebGpuPanel};
use crate::widgets::{FrameChart, Legend, risk_text};

/// Moves object `id` of frame `frame` to (x, y); with `whole` its whole trajectory by the same shift.
pub fn move_object(clip: &mut Clip, frame: usize, id: &str, x: f64, y: f64, whole: bool) {
    let Some(o) = clip
        .frames
        .get(frame)
        .and_then(|f| f.objects.iter().find(|o| o.id == id))
    else {
        return;
    };
    let (dx, dy) = (x - o.x, y - o.y);
    for (i, f) in clip.frames.iter_mut().enumerate() {
        if whole || i == frame {
            for o in f.objects.iter_mut().filter(|o| o.id == id) {
                (o.x, o.y) = (o.x + dx, o.y + dy);
                o.lane_id = None;
            }
        }
    }
}

/// Sets object `id`'s speed in frame `frame` to `speed` (m/s, at least 0); with `whole` every
/// frame's speed changes by the same amount (each kept at least 0).
pub fn set_speed(clip: &mut Clip, frame: usize, id: &str, speed: f64, whole: bool) {
    let Some(now) = clip.frames.get(frame).and_then(|f| f.object(id)).map(|o| o.speed) else {
        return;
    };
    let change = speed.max(0.0) - now;
    for (i, f) in clip.frames.iter_mut().enumerate() {
        if whole || i == frame {
            for o in f.objects.iter_mut().filter(|o| o.id == id) {
                o.speed = (o.speed + change).max(0.0);
            }
        }
    }
}

/// The change of the risk against the unedited clip, in percentage points ("+2.1 points").
pub fn risk_change(risk: f32, unedited: f32) -> String {
    let points = (risk - unedited) * 100.0;
    if points.abs() < 0.05 {
        "no change".into()
    } else {
        format!("{points:+.1} points")
    }
}

/// Adds `new` to `clips`: a clip whose id is already listed replaces that entry in place, the
/// others are appended. Returns the ids added and the ids replaced, in file order.
pub fn merge_clips(clips: &mut Vec<Arc<Clip>>, new: Vec<Clip>) -> (Vec<String>, Vec<String>) {
    let (mut added, mut replaced) = (Vec::new(), Vec::new());
    for clip in new {
        let id = clip.clip_id.clone();
        match clips.iter().position(|c| c.clip_id == id) {
            Some(i) => {
                clips[i] = Arc::new(clip);
                replaced.push(id);
            }
            None => {
                clips.push(Arc::new(clip));
                added.push(id);
            }
        }
    }
    (added, replaced)
}

/// The outcome of loading a clip file, as the page shows it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadReport {
    /// What was loaded (or that nothing was).
    pub summary: String,
    /// Every rejected line's problem, `file:line: field: message` as the CLI prints them.
    pub rejected: Vec<String>,
}

impl LoadReport {
    /// The report for file `name` given the ids added and replaced and the parse errors.
    pub fn new(name: &str, added: &[String], replaced: &[String], errors: &[String]) -> Self {
        let mut parts = Vec::new();
        if !added.is_empty() {
            parts.push(format!("added {} clip(s) ({})", added.len(), added.join(", ")));
        }
        if !replaced.is_empty() {
            parts.push(format!(
                "replaced {} listed clip(s) with the same id ({})",
                replaced.len(),
                replaced.join(", ")
            ));
        }
        let rejected: Vec<String> = errors.iter().flat_map(|e| e.lines()).map(str::to_owned).collect();
        let summary = match (parts.is_empty(), rejected.len()) {
            (true, 0) => format!("{name}: no clip in the file"),
            (true, n) => format!("{name}: no clip loaded, {n} problem(s):"),
            (false, 0) => format!("{name}: {}", parts.join("; ")),
            (false, n) => format!("{name}: {}; {n} problem(s) in rejected lines:", parts.join("; ")),
        };
        Self { summary, rejected }
    }

    /// Whether anything was rejected.
    pub fn has_errors(&self) -> bool {
        !self.rejected.is_empty()
    }
}

/// `/demo`.
#[component]
pub fn Demo() -> impl IntoView {
    let clips = RwSignal::new(Vec::<Arc<Clip>>::new());
    let selected = RwSignal::new(0_usize);
    let clip = RwSignal::new(None::<Arc<Clip>>);
    let reveal = RwSignal::new(None::<Arc<Prediction>>);
    let frame = RwSignal::new(0_usize);
    let millis = RwSignal::new(None::<f64>);
    let backend = RwSignal::new(infer::BACKEND);
    let status = RwSignal::new("Loading the model and the sample clips…".to_owned());
    let whole = RwSignal::new(false);
    let last = StoredValue::new(0.0_f64);
    let load = RwSignal::new(None::<LoadReport>);

    // The risk of the clip as picked, before any what-if edit.
    let unedited = RwSignal::new(None::<f32>);
    let chosen = RwSignal::new(None::<String>);
    let score = move |fresh: bool| {
        let Some(c) = clip.get_untracked() else { return };
        spawn_local(async move {
            let result = async {
                let engine = infer::engine().await?;
                let t0 = infer::now_ms();
                let r = engine.predict(&c)?;
                Ok::<_, String>((r, infer::now_ms() - t0))
            };
            match result.await {
                Ok((r, ms)) => {
                    if fresh {
                        unedited.set(Some(r.risk_f32()));
                    }
                    reveal.set(Some(Arc::new(r)));
                    millis.set(Some(ms));
                    backend.set(infer::BACKEND);
                    status.set(String::new());
                }
                Err(e) => status.set(format!("Cannot run the model: {e}")),
            }
        });
    };
    let pick = move |i: usize| {
        selected.set(i);
        clip.set(clips.get_untracked().get(i).cloned());
        frame.set(0);
        chosen.set(None);
        unedited.set(None);
        score(true);
    };
    spawn_local(async move {
        match samples().await {
            Ok(s) => {
                clips.set(s.into_iter().map(Arc::new).collect());
                pick(0);
            }
            Err(e) => status.set(format!("Cannot load the sample clips: {e}")),
        }
    });
    let on_drag = Callback::new(move |d: Drag| {
        let Some(c) = clip.get_untracked() else { return };
        let mut edited = (*c).clone();
        move_object(
            &mut edited,
            frame.get_untracked(),
            &d.id,
            d.x,
            d.y,
            whole.get_untracked(),
        );
        clip.set(Some(Arc::new(edited)));
        let now = infer::now_ms();
        if d.done || now - last.get_value() > 120.0 {
            last.set_value(now);
            score(false);
        }
    });
    let file = NodeRef::<leptos::html::Input>::new();
    let load_file = move |_| {
        let Some(input) = file.get() else { return };
        spawn_local(async move {
            let Some((name, text)) = crate::read_file(&input).await else {
                return;
            };
            // Cleared, so choosing the same file again loads it again.
            input.set_value("");
            let (new, errors) = parse_lines(&name, &text);
            let first = new.first().map(|c| c.clip_id.clone());
            let (added, replaced) = clips.try_update(|c| merge_clips(c, new)).unwrap_or_default();
            load.set(Some(LoadReport::new(&name, &added, &replaced, &errors)));
            if let Some(i) = first.and_then(|id| clips.get_untracked().iter().position(|c| c.clip_id == id)) {
                pick(i);
            }
        });
    };
    let speed_of = move || {
        let id = chosen.get()?;
        let f = frame.get();
        clip.with(|c| c.as_ref()?.frames.get(f)?.object(&id).map(|o| (id.clone(), o.speed)))
    };
    let edit_speed = move |value: String| {
        let (Some(id), Some(c), Ok(v)) = (
            chosen.get_untracked(),
            clip.get_untracked(),
            value.trim().parse::<f64>(),
        ) else {
            return;
        };
        if !v.is_finite() {
            return;
        }
        let mut edited = (*c).clone();
        set_speed(&mut edited, frame.get_untracked(), &id, v, whole.get_untracked());
        clip.set(Some(Arc::new(edited)));
        score(false);
    };
    let on_webgpu_run = Callback::new(move |(r, ms): (Arc<Prediction>, f64)| {
        reveal.set(Some(r));
        millis.set(Some(ms));
        backend.set(webgpu::BACKEND);
    });
    let options = move || {
        clips.get()
            .iter()
            .enumerate()
            .map(|(i, c)| view! { <option value=i.to_string() selected=move || selected.get() == i>{c.clip_id.clone()}</option> })
            .collect_view()
    };
    view! {
        <h1>"Demo: the risk model in your browser"</h1>
        <p class="message" role="status">{move || status.get()}</p>
        {move || load.get().map(|r| {
            let rejected = r.rejected.iter().map(|e| view! { <li><code>{e.clone()}</code></li> }).collect_view();
            view! {
                <div class="load-report" class:error-box=r.has_errors() role=if r.has_errors() { "alert" } else { "status" } data-testid="load-report">
                    <p>{r.summary.clone()}</p>
                    <ul class="rejected">{rejected}</ul>
                </div>
            }
        })}
        <div class="toolbar">
            <label>"Clip " <select aria-label="Clip" on:change=move |ev| pick(event_target_value(&ev).parse().unwrap_or(0))>{options}</select></label>
            <label>"Load your own clips (JSONL) " <input type="file" accept=".jsonl,.json,application/x-ndjson" node_ref=file on:change=load_file aria-label="Load clips from a JSON Lines file" /></label>
            <button on:click=move |_| pick(selected.get_untracked()) aria-label="Reset the clip">"Reset"</button>
        </div>
        <dl class="stats">
            <dt>"Model risk"</dt><dd class="risk" data-testid="risk" data-risk=move || reveal.get().map(|r| r.risk_f32().to_string())>{move || reveal.get().map_or("—".into(), |r| risk_text(r.risk_f32()))}</dd>
            <dt>"Change"</dt><dd data-testid="risk-change">{move || match (reveal.get(), unedited.get()) {
                (Some(r), Some(u)) => format!("{} against the unedited clip ({})", risk_change(r.risk_f32(), u), risk_text(u)),
                _ => "—".into(),
            }}</dd>
            <dt>"Backend"</dt><dd data-testid="backend">{move || backend.get()}</dd>
            <dt>"Inference time"</dt><dd data-testid="ms">{move || millis.get().map_or("—".into(), |m| format!("{m:.1} ms"))}</dd>
            <dt>"Frames"</dt><dd>{move || clip.get().map_or(0, |c| c.frames.len())}</dd>
        </dl>
        <WebGpuPanel clip=clip.into() on_run=on_webgpu_run />
        <Player clip=clip.into() frame=frame reveal=reveal keys=true on_drag=on_drag selected=chosen />
        <Show when=move || speed_of().is_some()>
            <p class="speed-edit">
                <label>{move || speed_of().map(|(id, _)| format!("Speed of {id} in this frame (m/s) "))}
                    <input type="number" step="0.5" min="0" prop:value=move || speed_of().map(|(_, v)| format!("{v:.1}")) on:change=move |ev| edit_speed(event_target_value(&ev)) aria-label="Speed of the selected vehicle (m/s)" />
                </label>
                " (the model reads speeds; with “shift its whole trajectory” every frame's speed changes by as much)"
            </p>
        </Show>
        <Legend />
        <FrameChart reveal=reveal.into() frame=frame />
        <p>
            "What-if: drag a vehicle on the canvas to move it in the current frame, or focus the view (Tab), press "<kbd>"n"</kbd>" to select a vehicle and move it with the arrow keys (0.5 m per press); a selected vehicle's speed can be typed in below the view. The model re-scores live. "
            <label><input type="checkbox" prop:checked=move || whole.get() on:change=move |ev| whole.set(event_target_checked(&ev)) />" shift its whole trajectory"</label>
        </p>
    }
}
