//! The demo (no login): sample clips or your own, the model in the browser, what-if dragging.

use std::sync::Arc;

use leptos::prelude::*;
use leptos::task::spawn_local;
use scenerisk_core::Clip;

use crate::infer::{self, Reveal};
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

/// `/demo`.
#[component]
pub fn Demo() -> impl IntoView {
    let clips = RwSignal::new(Vec::<Arc<Clip>>::new());
    let selected = RwSignal::new(0_usize);
    let clip = RwSignal::new(None::<Arc<Clip>>);
    let reveal = RwSignal::new(None::<Arc<Reveal>>);
    let frame = RwSignal::new(0_usize);
    let millis = RwSignal::new(None::<f64>);
    let backend = RwSignal::new(infer::BACKEND);
    let status = RwSignal::new("Loading the model and the sample clips…".to_owned());
    let whole = RwSignal::new(false);
    let last = StoredValue::new(0.0_f64);

    let score = move || {
        let Some(c) = clip.get_untracked() else { return };
        spawn_local(async move {
            let result = async {
                let engine = infer::engine().await?;
                let t0 = infer::now_ms();
                let r = engine.explain(&c)?;
                Ok::<_, String>((r, infer::now_ms() - t0))
            };
            match result.await {
                Ok((r, ms)) => {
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
        score();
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
            score();
        }
    });
    let file = NodeRef::<leptos::html::Input>::new();
    let load_file = move |_| {
        let Some(input) = file.get() else { return };
        spawn_local(async move {
            let Some((name, text)) = crate::read_file(&input).await else {
                return;
            };
            let (new, errors) = parse_lines(&name, &text);
            let first = clips.get_untracked().len();
            let count = new.len();
            clips.update(|c| c.extend(new.into_iter().map(Arc::new)));
            status.set(match (count, errors.first()) {
                (0, Some(e)) => format!("No clip loaded: {e}"),
                (_, Some(e)) => format!("Loaded {count} clip(s); {} bad line(s), first: {e}", errors.len()),
                _ => format!("Loaded {count} clip(s) from {name}"),
            });
            if count > 0 {
                pick(first);
            }
        });
    };
    let on_webgpu_run = Callback::new(move |(r, ms): (Arc<Reveal>, f64)| {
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
        <div class="toolbar">
            <label>"Clip " <select aria-label="Clip" on:change=move |ev| pick(event_target_value(&ev).parse().unwrap_or(0))>{options}</select></label>
            <label>"Load your own clips (JSONL) " <input type="file" accept=".jsonl,.json,application/x-ndjson" node_ref=file on:change=load_file aria-label="Load clips from a JSON Lines file" /></label>
            <button on:click=move |_| pick(selected.get_untracked()) aria-label="Reset the clip">"Reset"</button>
        </div>
        <dl class="stats">
            <dt>"Model risk"</dt><dd class="risk" data-testid="risk" data-risk=move || reveal.get().map(|r| r.risk.to_string())>{move || reveal.get().map_or("—".into(), |r| risk_text(r.risk))}</dd>
            <dt>"Backend"</dt><dd data-testid="backend">{move || backend.get()}</dd>
            <dt>"Inference time"</dt><dd data-testid="ms">{move || millis.get().map_or("—".into(), |m| format!("{m:.1} ms"))}</dd>
            <dt>"Frames"</dt><dd>{move || clip.get().map_or(0, |c| c.frames.len())}</dd>
        </dl>
        <WebGpuPanel clip=clip.into() on_run=on_webgpu_run />
        <Player clip=clip.into() frame=frame reveal=reveal keys=true on_drag=on_drag />
        <Legend />
        <FrameChart reveal=reveal.into() frame=frame />
        <p>
            "What-if: drag a vehicle on the canvas to move it in the current frame, or focus the view (Tab), press "<kbd>"n"</kbd>" to select a vehicle and move it with the arrow keys (0.5 m per press); the model re-scores live. "
            <label><input type="checkbox" prop:checked=move || whole.get() on:change=move |ev| whole.set(event_target_checked(&ev)) />" shift its whole trajectory"</label>
        </p>
    }
}
