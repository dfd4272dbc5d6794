//! Shared widgets: the five-point rating scale, the temporal-attention chart and the risk readout.

use std::sync::Arc;

use leptos::prelude::*;

use crate::draw;
use crate::infer::Reveal;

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

/// Five labelled buttons (no default); `name` labels the group for screen readers.
#[component]
pub fn RatingScale(value: RwSignal<Option<i64>>, name: &'static str) -> impl IntoView {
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
                    on:click=move |_| value.set(Some(v))
                >
                    <span class="num">{text}</span>
                    <span class="anchor">{anchor}</span>
                    <kbd>{i + 1}</kbd>
                </button>
            }
        })
        .collect_view();
    view! { <div class="scale" role="group" aria-label=name>{buttons}</div> }
}

/// Bars of the temporal attention β, white → red, the player's frame outlined; click to seek.
#[component]
pub fn FrameChart(reveal: Signal<Option<Arc<Reveal>>>, frame: RwSignal<usize>) -> impl IntoView {
    move || {
        let r = reveal.get()?;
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

/// The model's risk as a percentage with a verbal reading.
pub fn risk_text(risk: f32) -> String {
    let word = match risk {
        r if r < 0.25 => "safe",
        r if r < 0.5 => "rather safe",
        r if r < 0.75 => "rather risky",
        _ => "risky",
    };
    format!("{:.0} % ({word})", risk * 100.0)
}

/// Legend of the node-attention colours.
#[component]
pub fn Legend() -> impl IntoView {
    view! {
        <p class="legend">
            <span class="swatch" style=format!("background:{}", draw::attention_colour(0.0))></span>" low attention "
            <span class="swatch" style=format!("background:{}", draw::attention_colour(1.0))></span>" high attention "
            <span class="swatch" style=format!("background:{}", draw::POOLED_OUT)></span>" pooled out "
            "· thick outline: ego"
        </p>
    }
}
