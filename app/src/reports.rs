//! Dashboard reports: progress per clip, agreement, annotators, disagreement, the payment report
//! and exports.

use leptos::prelude::*;
use leptos::task::spawn_local;
use scenerisk_core::wire::{Aggregate, Agreement, AnnotatorReport, PaymentRow, Rating};

use crate::api;
use crate::payments::PaymentTable;
use crate::roc::RocChart;

fn num(v: Option<f64>) -> String {
    v.map_or("—".into(), |x| format!("{x:.2}"))
}

/// Downloads `url` with the bearer token as file `name`.
async fn download(url: String, token: String, name: String) -> Result<(), api::Fail> {
    let (_, text) = api::send("GET", &url, Some(&token), None).await?;
    crate::save_text(&text, &name).map_err(|message| api::Fail::new(0, message))
}

/// How often the open dashboard reloads its reports, ms.
const REFRESH_MS: u64 = 15_000;

/// Whether the page is in a hidden tab (`document.visibilityState`).
fn hidden() -> bool {
    web_sys::window()
        .and_then(|w| w.document())
        .and_then(|d| js_sys::Reflect::get(&d, &"visibilityState".into()).ok())
        .and_then(|v| v.as_string())
        .is_some_and(|v| v == "hidden")
}

/// An annotator as the dashboard names it: the name with its id, since names need not be unique.
pub fn annotator_label(name: &str, id: i64) -> String {
    format!("{name} (#{id})")
}

/// One export: the path under the campaign, the downloaded file's name, the button's label and
/// what the file holds and leaves out.
pub const EXPORTS: [(&str, &str, &str, &str); 7] = [
    (
        "ratings?format=csv",
        "ratings.csv",
        "Download ratings as CSV",
        "every stored rating row (blind and after the reveal, corrections included), gold clips' too",
    ),
    (
        "ratings",
        "ratings.json",
        "Download ratings as JSON",
        "the same rows as ratings.csv, as JSON",
    ),
    (
        "aggregates?format=csv",
        "aggregates.csv",
        "Download aggregates as CSV",
        "one row per clip, unrated and gold clips included (gold marked in its column)",
    ),
    (
        "export/clips.jsonl",
        "clips.jsonl",
        "Download labelled clips (JSONL)",
        "rated clips with their crowd ratings, mean and label, for training; leaves out gold clips and clips without ratings",
    ),
    (
        "participants?format=csv",
        "participants.csv",
        "Download the payment report as CSV",
        "one row per participant: platform ids, ratings, gold and attention results, times, consent, completion and the approve/review suggestion",
    ),
    (
        "participants",
        "participants.json",
        "Download the payment report as JSON",
        "the same rows as participants.csv, as JSON",
    ),
    (
        "export/labels.txt",
        "labels.txt",
        "Download labels.txt",
        "mean, count and label per rated clip, gold clips included (not marked); leaves out clips without ratings",
    ),
];

/// The reports of campaign `id`: loaded at once, whenever `changes` moves (an import), every
/// 15 s while the tab is visible, and on the Refresh button; one load at a time.
#[component]
pub fn Reports(id: i64, token: String, overlap: Signal<i64>, changes: Signal<u64>) -> impl IntoView {
    let token = StoredValue::new(token);
    let aggregates = RwSignal::new(Vec::<Aggregate>::new());
    let agreement = RwSignal::new(Agreement::default());
    let annotators = RwSignal::new(Vec::<AnnotatorReport>::new());
    let participants = RwSignal::new(Vec::<PaymentRow>::new());
    let ratings = RwSignal::new(0_usize);
    let error = RwSignal::new(String::new());
    // A load in flight, and whether another was asked for meanwhile (it runs right after).
    let loading = StoredValue::new(false);
    let again = StoredValue::new(false);
    let refresh = move || {
        if loading.get_value() {
            again.set_value(true);
            return;
        }
        loading.set_value(true);
        spawn_local(async move {
            loop {
                again.set_value(false);
                let Some(t) = token.try_get_value() else { return };
                let base = format!("/api/v1/campaigns/{id}");
                let result = async {
                    aggregates.try_set(api::get(&format!("{base}/aggregates"), Some(&t)).await?);
                    agreement.try_set(api::get(&format!("{base}/agreement"), Some(&t)).await?);
                    annotators.try_set(api::get(&format!("{base}/annotators"), Some(&t)).await?);
                    participants.try_set(api::get(&format!("{base}/participants"), Some(&t)).await?);
                    ratings.try_set(
                        api::get::<Vec<Rating>>(&format!("{base}/ratings"), Some(&t))
                            .await?
                            .len(),
                    );
                    Ok::<_, api::Fail>(())
                };
                error.try_set(
                    result
                        .await
                        .err()
                        .map(|e| format!("Cannot load the reports: {e}"))
                        .unwrap_or_default(),
                );
                if !again.try_get_value().unwrap_or(false) {
                    break;
                }
            }
            loading.try_set_value(false);
        });
    };
    Effect::new(move |_| {
        changes.track();
        refresh();
    });
    if let Ok(timer) = set_interval_with_handle(
        move || {
            if !hidden() && !loading.try_get_value().unwrap_or(true) {
                refresh();
            }
        },
        std::time::Duration::from_millis(REFRESH_MS),
    ) {
        on_cleanup(move || timer.clear());
    }
    let shown = window_event_listener_untyped("visibilitychange", move |_| {
        if !hidden() {
            refresh();
        }
    });
    on_cleanup(move || shown.remove());
    let export = move |path: &'static str, name: &'static str| {
        move |_: leptos::ev::MouseEvent| {
            let url = format!("/api/v1/campaigns/{id}/{path}");
            spawn_local(async move {
                if let Err(e) = download(url, token.get_value(), format!("campaign-{id}-{name}")).await {
                    error.set(format!("Export failed: {e}"));
                }
            });
        }
    };
    let exports = EXPORTS
        .into_iter()
        .map(|(path, name, label, note)| {
            view! { <li><button on:click=export(path, name) aria-label=label>{name}</button>" "<span class="muted">{note}</span></li> }
        })
        .collect_view();
    let progress = move || {
        aggregates.get().into_iter().map(|a| view! {
            <tr>
                <td>{a.clip_id.clone()}{if a.gold { " (gold)" } else { "" }}</td>
                <td><progress max=overlap.get().to_string() value=a.n.to_string() aria-label=format!("{} ratings", a.n)></progress>" "{a.n}</td>
                <td>{num(a.mean)}</td><td>{num(a.debiased_score)}</td><td>{num(a.sd)}</td><td>{a.open_leases}</td>
                <td>{match a.settled { Some(true) => "settled", Some(false) => "open", None => "—" }}</td>
            </tr>
        }).collect_view()
    };
    let disagreement = move || {
        let mut a: Vec<Aggregate> = aggregates.get().into_iter().filter(|a| a.sd.is_some()).collect();
        a.sort_by(|x, y| y.sd.unwrap_or(0.0).total_cmp(&x.sd.unwrap_or(0.0)));
        a.into_iter()
            .take(5)
            .map(|a| view! { <li>{format!("{}: sd {} (mean {}, n {})", a.clip_id, num(a.sd), num(a.mean), a.n)}</li> })
            .collect_view()
    };
    let revoke = move |annotator: i64| {
        spawn_local(async move {
            let url = format!("/api/v1/campaigns/{id}/annotators/{annotator}/revoke");
            match api::post::<serde::de::IgnoredAny>(&url, Some(&token.get_value()), &serde_json::json!({})).await {
                Ok(_) => refresh(),
                Err(e) => error.set(format!("Cannot revoke annotator {annotator}: {e}")),
            }
        });
    };
    let people = move || {
        let alphas = agreement.with(|a| a.annotators.clone());
        annotators.get().into_iter().map(|p| {
            let annotator = p.annotator_id;
            let label = annotator_label(&p.name, annotator);
            let alpha = alphas.iter().find(|a| a.annotator_id == annotator).and_then(|a| a.alpha_interval);
            let revoked = p.revoked;
            let state = match (revoked, p.paused) {
                (true, _) => "revoked",
                (false, true) => "paused",
                (false, false) => "active",
            };
            view! {
                <tr>
                    <td>{label.clone()}</td>
                    <td>{p.blind_ratings.to_string()}</td>
                    <td>{format!("{} / {}", p.gold_passed, p.gold_rated)}</td>
                    <td>{num(alpha)}</td>
                    <td>{num(p.bias)}</td>
                    <td>{p.median_time_on_task_ms.map_or("—".into(), |t| format!("{:.1} s", t as f64 / 1000.0))}</td>
                    <td>{state}" "<Show when=move || !revoked>
                        <button on:click=move |_| revoke(annotator) aria-label=format!("Revoke annotator {annotator} ({label})")>{format!("Revoke #{annotator}")}</button>
                    </Show></td>
                </tr>
            }
        }).collect_view()
    };
    view! {
        <section class="panel reports">
            <h2>"Progress " <button on:click=move |_| refresh() aria-label="Refresh the reports">"Refresh"</button></h2>
            <p class="error" role="alert">{move || error.get()}</p>
            <p data-testid="rating-count">{move || format!("{} ratings stored", ratings.get())}</p>
            <p data-testid="alpha">{move || {
                agreement.with(|a| format!("Krippendorff's α: interval {} · ordinal {} over {} clips",
                    num(a.alpha_interval), num(a.alpha_ordinal), a.clips))
            }}</p>
            <p data-testid="settling">{move || aggregates.with(|a| settling_line(a))}</p>
            <table data-testid="progress">
                <caption>"Blind ratings per clip"</caption>
                <thead><tr><th scope="col">"clip"</th><th scope="col">"ratings"</th><th scope="col">"mean"</th><th scope="col">"debiased"</th><th scope="col">"sd"</th><th scope="col">"open leases"</th><th scope="col">"settled"</th></tr></thead>
                <tbody>{progress}</tbody>
            </table>
            <h2>"Highest disagreement"</h2>
            <ol>{disagreement}</ol>
            <h2>"Model vs crowd"</h2>
            <RocChart aggregates=aggregates.into() />
            <h2>"Annotators"</h2>
            <table data-testid="annotators">
                <thead><tr><th scope="col">"name"</th><th scope="col">"blind ratings"</th><th scope="col">"gold passed"</th><th scope="col">"α vs others"</th><th scope="col">"bias"</th><th scope="col">"median time"</th><th scope="col">"state"</th></tr></thead>
                <tbody>{people}</tbody>
            </table>
            <h2>"Participants and payment"</h2>
            <PaymentTable rows=participants.into() />
            <h2>"Exports"</h2>
            <ul class="exports" data-testid="exports">{exports}</ul>
        </section>
    }
}

/// Under dynamic overlap: "S settled · U open · about E more ratings expected" (empty otherwise).
pub fn settling_line(aggregates: &[Aggregate]) -> String {
    let dynamic: Vec<&Aggregate> = aggregates.iter().filter(|a| a.settled.is_some()).collect();
    if dynamic.is_empty() {
        return String::new();
    }
    let settled = dynamic.iter().filter(|a| a.settled == Some(true)).count();
    let more: f64 = dynamic.iter().filter_map(|a| a.expected_more).sum();
    format!(
        "Dynamic overlap: {settled} clips settled · {} open · about {more:.0} more ratings expected",
        dynamic.len() - settled
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    #[wasm_bindgen_test]
    fn annotators_with_one_name_are_told_apart_by_id() {
        assert_ne!(annotator_label("kim", 3), annotator_label("kim", 4));
        assert_eq!(annotator_label("kim", 3), "kim (#3)");
    }

    #[wasm_bindgen_test]
    fn every_export_says_what_it_leaves_out_or_keeps() {
        let note = |file: &str| EXPORTS.iter().find(|e| e.1 == file).unwrap().3;
        assert!(note("clips.jsonl").contains("leaves out gold clips"));
        assert!(note("labels.txt").contains("gold clips included"));
    }
}
