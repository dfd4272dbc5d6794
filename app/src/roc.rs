//! Model vs crowd on the dashboard: the ROC curve of the stored model risks against the crowd
//! labels (campaign rule), its AUC and the accuracy at 0.5, drawn as an SVG.

use leptos::prelude::*;
use scenerisk_core::metrics::{Metrics, roc_auc, roc_curve};

use scenerisk_core::wire::Aggregate;

/// The model-vs-crowd comparison over the clips that have both a crowd label and a model risk.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelVsCrowd {
    /// Clips compared.
    pub clips: usize,
    /// Of which the crowd calls risky.
    pub risky: usize,
    /// ROC points (false-positive rate, true-positive rate).
    pub curve: Vec<(f64, f64)>,
    /// Area under the curve.
    pub auc: f64,
    /// Accuracy of `risk >= 0.5` against the crowd label.
    pub accuracy: f64,
}

/// Compares the aggregates' model risks with their crowd labels; why not, when it cannot.
pub fn compare(aggregates: &[Aggregate]) -> Result<ModelVsCrowd, String> {
    let (labels, scores): (Vec<u8>, Vec<f32>) = aggregates
        .iter()
        .filter_map(|a| Some((a.label?, a.model_risk? as f32)))
        .unzip();
    let risky = labels.iter().filter(|&&l| l == 1).count();
    if labels.is_empty() {
        return Err("No clip has both a crowd label and a stored model prediction yet \
                    (import `scenerisk predict` output with POST /campaigns/{id}/predictions)."
            .into());
    }
    if risky == 0 || risky == labels.len() {
        return Err(format!(
            "All {} compared clips have the same crowd label: a ROC curve needs risky and safe clips.",
            labels.len()
        ));
    }
    Ok(ModelVsCrowd {
        clips: labels.len(),
        risky,
        curve: roc_curve(&labels, &scores),
        auc: roc_auc(&labels, &scores),
        accuracy: Metrics::of(&labels, &scores).accuracy,
    })
}

/// Plot size and margins, px.
const SIZE: f64 = 220.0;
const LEFT: f64 = 48.0;
const TOP: f64 = 10.0;

/// A point of the unit square in SVG coordinates.
fn at((x, y): (f64, f64)) -> (f64, f64) {
    (LEFT + x * SIZE, TOP + (1.0 - y) * SIZE)
}

/// The ROC chart (or the reason there is none) for the dashboard's aggregates.
#[component]
pub fn RocChart(aggregates: Signal<Vec<Aggregate>>) -> impl IntoView {
    move || match aggregates.with(|a| compare(a)) {
        Err(why) => view! { <p class="muted" data-testid="roc-none">{why}</p> }.into_any(),
        Ok(m) => {
            let points: String = m
                .curve
                .iter()
                .map(|&p| {
                    let (x, y) = at(p);
                    format!("{x:.1},{y:.1} ")
                })
                .collect();
            let ticks = [0.0, 0.5, 1.0].map(|t| {
                let (x, y0) = at((t, 0.0));
                let (x0, y) = at((0.0, t));
                view! {
                    <text x=x y=y0 + 16.0 text-anchor="middle">{format!("{t}")}</text>
                    <text x=x0 - 6.0 y=y + 4.0 text-anchor="end">{format!("{t}")}</text>
                }
            });
            let summary = format!(
                "ROC AUC {:.3} · accuracy at 0.5: {:.3} · {} clips ({} risky by the crowd, rule {})",
                m.auc,
                m.accuracy,
                m.clips,
                m.risky,
                aggregates.with(|a| a.first().map(|a| a.label_rule.clone()).unwrap_or_default())
            );
            let (x0, y0) = at((0.0, 0.0));
            let (x1, y1) = at((1.0, 1.0));
            view! {
                <figure class="roc">
                    <svg viewBox="0 0 290 280" width="290" height="280" role="img" aria-label=format!("ROC curve of the model against the crowd labels: {summary}")>
                        <rect x=x0 y=y1 width=SIZE height=SIZE fill="#fff" stroke="#333" />
                        <line x1=x0 y1=y0 x2=x1 y2=y1 stroke="#999" stroke-dasharray="4 4" />
                        <polyline points=points fill="none" stroke="#bd0026" stroke-width="2.5" data-testid="roc-curve" />
                        {ticks}
                        <text x=LEFT + SIZE / 2.0 y=TOP + SIZE + 34.0 text-anchor="middle">"false-positive rate"</text>
                        <text x=14 y=TOP + SIZE / 2.0 text-anchor="middle" transform=format!("rotate(-90 14 {})", TOP + SIZE / 2.0)>"true-positive rate"</text>
                    </svg>
                    <figcaption data-testid="roc-auc">{summary}</figcaption>
                </figure>
            }
            .into_any()
        }
    }
}
