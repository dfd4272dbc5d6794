//! Dashboard reports: progress per clip, agreement, annotators, disagreement and exports.

use leptos::prelude::*;
use leptos::task::spawn_local;
pub use scenerisk_core::wire::Aggregate;
use serde_json::Value;

use crate::api;
use crate::roc::RocChart;

fn num(v: Option<f64>) -> String {
    v.map_or("—".into(), |x| format!("{x:.2}"))
}

/// Downloads `url` with the bearer token as file `name`.
async fn download(url: String, token: String, name: String) -> Result<(), api::Fail> {
    let (_, text) = api::send("GET", &url, Some(&token), None).await?;
    crate::save_text(&text, &name).map_err(|message| api::Fail::new(0, message))
}

/// The reports of campaign `id`, refreshed on demand.
#[component]
pub fn Reports(id: i64, token: String, overlap: i64) -> impl IntoView {
    let token = StoredValue::new(token);
    let aggregates = RwSignal::new(Vec::<Aggregate>::new());
    let agreement = RwSignal::new(Value::Null);
    let annotators = RwSignal::new(Vec::<Value>::new());
    let ratings = RwSignal::new(0_usize);
    let error = RwSignal::new(String::new());
    let refresh = move || {
        spawn_local(async move {
            let t = token.get_value();
            let base = format!("/api/v1/campaigns/{id}");
            let result = async {
                aggregates.set(api::get(&format!("{base}/aggregates"), Some(&t)).await?);
                agreement.set(api::get(&format!("{base}/agreement"), Some(&t)).await?);
                annotators.set(api::get(&format!("{base}/annotators"), Some(&t)).await?);
                ratings.set(
                    api::get::<Vec<Value>>(&format!("{base}/ratings"), Some(&t))
                        .await?
                        .len(),
                );
                Ok::<_, api::Fail>(())
            };
            error.set(
                result
                    .await
                    .err()
                    .map(|e| format!("Cannot load the reports: {e}"))
                    .unwrap_or_default(),
            );
        });
    };
    refresh();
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
    let progress = move || {
        aggregates.get().into_iter().map(|a| view! {
            <tr>
                <td>{a.clip_id.clone()}{if a.gold { " (gold)" } else { "" }}</td>
                <td><progress max=overlap.to_string() value=a.n.to_string() aria-label=format!("{} ratings", a.n)></progress>" "{a.n}</td>
                <td>{num(a.mean)}</td><td>{num(a.sd)}</td><td>{a.open_leases}</td>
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
            match api::post::<Value>(&url, Some(&token.get_value()), &serde_json::json!({})).await {
                Ok(_) => refresh(),
                Err(e) => error.set(format!("Cannot revoke annotator {annotator}: {e}")),
            }
        });
    };
    let people = move || {
        annotators.get().into_iter().map(|p| {
            let annotator = p["annotator_id"].as_i64().unwrap_or_default();
            let revoked = p["revoked"].as_bool().unwrap_or(false);
            let state = match (revoked, p["paused"].as_bool().unwrap_or(false)) {
                (true, _) => "revoked",
                (false, true) => "paused",
                (false, false) => "active",
            };
            view! {
                <tr>
                    <td>{format!("{} (#{annotator})", p["name"].as_str().unwrap_or_default())}</td>
                    <td>{p["blind_ratings"].to_string()}</td>
                    <td>{format!("{} / {}", p["gold_passed"], p["gold_rated"])}</td>
                    <td>{p["median_time_on_task_ms"].as_f64().map_or("—".into(), |t| format!("{:.1} s", t / 1000.0))}</td>
                    <td>{state}" "<Show when=move || !revoked>
                        <button on:click=move |_| revoke(annotator) aria-label=format!("Revoke annotator {annotator}")>"Revoke"</button>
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
                let a = agreement.get();
                format!("Krippendorff's α: interval {} · ordinal {} over {} clips",
                    num(a["alpha_interval"].as_f64()), num(a["alpha_ordinal"].as_f64()), a["clips"])
            }}</p>
            <table>
                <caption>"Blind ratings per clip"</caption>
                <thead><tr><th scope="col">"clip"</th><th scope="col">"ratings"</th><th scope="col">"mean"</th><th scope="col">"sd"</th><th scope="col">"open leases"</th></tr></thead>
                <tbody>{progress}</tbody>
            </table>
            <h2>"Highest disagreement"</h2>
            <ol>{disagreement}</ol>
            <h2>"Model vs crowd"</h2>
            <RocChart aggregates=aggregates.into() />
            <h2>"Annotators"</h2>
            <table>
                <thead><tr><th scope="col">"name"</th><th scope="col">"blind ratings"</th><th scope="col">"gold passed"</th><th scope="col">"median time"</th><th scope="col">"state"</th></tr></thead>
                <tbody>{people}</tbody>
            </table>
            <h2>"Exports"</h2>
            <div class="toolbar">
                <button on:click=export("ratings?format=csv", "ratings.csv") aria-label="Download ratings as CSV">"ratings.csv"</button>
                <button on:click=export("ratings", "ratings.json") aria-label="Download ratings as JSON">"ratings.json"</button>
                <button on:click=export("aggregates?format=csv", "aggregates.csv") aria-label="Download aggregates as CSV">"aggregates.csv"</button>
                <button on:click=export("export/clips.jsonl", "clips.jsonl") aria-label="Download labelled clips (JSONL)">"clips.jsonl"</button>
                <button on:click=export("export/labels.txt", "labels.txt") aria-label="Download labels.txt">"labels.txt"</button>
            </div>
        </section>
    }
}
