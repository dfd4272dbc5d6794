//! Shared widgets: the five-point rating scale, the temporal-attention chart and the risk readout.

use std::sync::Arc;

use leptos::prelude::*;

use scenerisk_core::Clip;

use crate::draw::{self, Shading};
use crate::infer::Prediction;

/// The scale's values with their verbal anchors, in key order 1..=5.
pub const ANCHORS: [(i64, &str); 5] = [
    (-2, "very safe"),
    (-1, "safe"),
    (0, "neutral"),
    (1, "risky"),
    (2, "very risky"),
];

/// The rating value of key `1`..`5`.
pub fn value_of_key(key: &str) -> Option<i64> {
    let k: usize = key.parse().ok()?;
    ANCHORS.get(k.checked_sub(1)?).map(|a| a.0)
}

/// A rating value in words: "+1 risky".
pub fn rating_text(value: i64) -> String {
    let anchor = ANCHORS.iter().find(|a| a.0 == value).map_or("", |a| a.1);
    match value {
        0 => format!("0 {anchor}"),
        v => format!("{v:+} {anchor}"),
    }
}

/// A key's hint beside a button's text, hidden on touch screens (no keyboard there).
#[component]
pub fn KeyHint(key: &'static str) -> impl IntoView {
    view! { <kbd class="key-hint">{key}</kbd> }
}

/// Five labelled buttons (no default); `name` labels the group for screen readers; `disabled`
/// locks them (a campaign that asks for a full play first).
#[component]
pub fn RatingScale(
    value: RwSignal<Option<i64>>,
    name: &'static str,
    #[prop(into, optional)] disabled: Signal<bool>,
) -> impl IntoView {
    let buttons = ANCHORS
        .iter()
        .enumerate()
        .map(|(i, &(v, anchor))| {
            let text = format!("{v:+}");
            let text = if v == 0 { "0".to_owned() } else { text };
            let aria = format!("{text} {anchor} (key {})", i + 1);
            view! {
                <button
                    class="rate"
                    class:selected=move || value.get() == Some(v)
                    aria-pressed=move || (value.get() == Some(v)).to_string()
                    aria-label=aria
                    data-value=v.to_string()
                    disabled=move || disabled.get()
                    on:click=move |_| value.set(Some(v))
                >
                    <span class="num">{text}</span>
                    <span class="anchor">{anchor}</span>
                    <kbd class="key-hint">{i + 1}</kbd>
                </button>
            }
        })
        .collect_view();
    view! { <div class="scale" role="group" aria-label=name>{buttons}</div> }
}

/// Bars of the temporal attention β, white → red, the player's frame outlined; click to seek.
#[component]
pub fn FrameChart(reveal: Signal<Option<Arc<Prediction>>>, frame: RwSignal<usize>) -> impl IntoView {
    move || {
        let r = reveal.get().filter(|r| !r.frames.is_empty())?;
        let n = r.frames.len().max(1);
        let max = r.frames.iter().map(|f| f.beta).fold(1e-6_f32, f32::max);
        let w = 800.0 / n as f64;
        let bars = r
            .frames
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let t = f64::from(f.beta / max);
                let h = 8.0 + 52.0 * t;
                let label = format!("frame {}: attention {:.3}", i + 1, f.beta);
                view! {
                    <rect
                        x=format!("{:.1}", i as f64 * w + 1.0)
                        y=format!("{:.1}", 62.0 - h)
                        width=format!("{:.1}", (w - 2.0).max(1.0))
                        height=format!("{h:.1}")
                        fill=draw::frame_colour(t)
                        stroke=move || if frame.get() == i { "#000" } else { "#888" }
                        stroke-width=move || if frame.get() == i { "3" } else { "1" }
                        on:click=move |_| frame.set(i)
                    >
                        <title>{label}</title>
                    </rect>
                }
            })
            .collect_view();
        Some(view! {
            <figure class="chart">
                <svg viewBox="0 0 800 64" width="800" height="64" role="img" aria-label="Temporal attention per frame (white low, red high); the outlined bar is the current frame">
                    {bars}
                </svg>
                <figcaption>"Temporal attention β per frame (white → red); outlined: current frame"</figcaption>
            </figure>
        })
    }
}

/// The model's risk in plain words: "The model thinks this lane change was risky: 83 % risk."
pub fn plain_reading(risk: f32) -> String {
    let word = if risk >= 0.5 { "risky" } else { "safe" };
    format!(
        "The model thinks this lane change was {word}: {:.0} % risk.",
        100.0 * risk
    )
}

/// The model's risk as a percentage to one decimal with a verbal reading.
pub fn risk_text(risk: f32) -> String {
    let word = match risk {
        r if r < 0.25 => "safe",
        r if r < 0.5 => "rather safe",
        r if r < 0.75 => "rather risky",
        _ => "risky",
    };
    format!("{:.1} % ({word})", risk * 100.0)
}

/// Legend of the bird's-eye colours after a reveal, saying how they are normalised (`shading`).
#[component]
pub fn Legend(#[prop(optional)] shading: Shading) -> impl IntoView {
    let swatch = |colour: String| view! { <span class="swatch" style=format!("background:{colour}")></span> };
    let scale = match shading {
        Shading::PerFrame => {
            " a vehicle's attention α × its frame's weight β, relative to the largest of the clip (the ego left out) · "
        }
        Shading::WholeClip => {
            " a vehicle's Σ α·β over the clip, relative to the largest vehicle's (the ego left out), the same in every frame · "
        }
    };
    view! {
        <p class="legend" data-testid="legend">
            {swatch(draw::attention_colour(0.0))}" → "{swatch(draw::attention_colour(0.5))}" → "{swatch(draw::attention_colour(1.0))}
            {scale}
            {swatch(draw::POOLED_OUT.into())}" pooled out · "
            {swatch(draw::EGO.into())}" ego · "
            <span class="swatch ring" style=format!("border-color:{}", draw::ASKED)></span>" ringed: the vehicle the model attends to most over the clip"
        </p>
    }
}

/// The rating page's legend in plain words.
#[component]
pub fn PlainLegend() -> impl IntoView {
    let swatch = |colour: String| view! { <span class="swatch" style=format!("background:{colour}")></span> };
    view! {
        <p class="legend" data-testid="plain-legend">
            "How much the model looked at each vehicle over the clip: "
            {swatch(draw::attention_colour(0.05))}" little → "{swatch(draw::attention_colour(0.5))}" → "{swatch(draw::attention_colour(1.0))}" most · "
            {swatch(draw::POOLED_OUT.into())}" not looked at · "
            {swatch(draw::EGO.into())}" the car changing lanes · "
            <span class="swatch ring" style=format!("border-color:{}", draw::ASKED)></span>" the car it looked at most"
        </p>
    }
}

/// The current frame's attention in words: the hovered vehicle's α and α·β, else the frame's
/// three largest (so the numbers are readable without a pointer, frame by frame).
#[component]
pub fn AttentionReadout(
    clip: Signal<Option<Arc<Clip>>>,
    frame: RwSignal<usize>,
    reveal: Signal<Option<Arc<Prediction>>>,
    hovered: RwSignal<Option<String>>,
) -> impl IntoView {
    move || {
        let r = reveal.get().filter(|r| r.has_attention())?;
        let c = clip.get()?;
        let f = frame.get().min(c.frames.len().saturating_sub(1));
        let beta = r.frames.get(f)?.beta;
        let max = r.weight_max(&c);
        let rows = r.ranked(&c, f);
        let share = |w: f32| format!("{:.0} %", 100.0 * w / max);
        let text = match hovered.get() {
            Some(id) => match rows.iter().find(|row| row.0 == id) {
                Some((_, a, w)) => format!(
                    "{id} in frame {}: α {a:.3} × β {beta:.3} = {} of the clip's largest",
                    f + 1,
                    share(*w)
                ),
                None => format!("{id} in frame {}: pooled out", f + 1),
            },
            None if rows.is_empty() => format!("Frame {} (β {beta:.3}): no vehicle kept", f + 1),
            None => {
                let top: Vec<String> = rows
                    .iter()
                    .take(3)
                    .map(|(id, a, w)| format!("{id} α {a:.3} ({})", share(*w)))
                    .collect();
                format!(
                    "Frame {} (β {beta:.3}): {} · hover a vehicle for its values",
                    f + 1,
                    top.join(", ")
                )
            }
        };
        Some(view! { <p class="readout" data-testid="attention-readout">{text}</p> })
    }
}
