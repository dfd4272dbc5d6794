//! The campaign owner's dashboard: admin token (kept in localStorage), campaigns, invites, import.

use leptos::prelude::*;
use leptos::task::spawn_local;
use serde::Deserialize;

use crate::reports::Reports;
use crate::{api, store};

/// A campaign as listed by the server.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Campaign {
    /// Id.
    pub id: i64,
    /// Name.
    pub name: String,
    /// Ratings wanted per clip.
    pub overlap: i64,
}

/// `/admin`.
#[component]
pub fn Admin() -> impl IntoView {
    let token = RwSignal::new(store::admin_token());
    let draft = RwSignal::new(String::new());
    let save = move || {
        let t = draft.get_untracked().trim().to_owned();
        store::set(store::ADMIN_KEY, &t);
        token.set(Some(t).filter(|t| !t.is_empty()));
    };
    view! {
        <h1>"Campaign dashboard"</h1>
        {move || match token.get() {
            None => view! {
                <form on:submit=move |ev| { ev.prevent_default(); save() }>
                    <label>"Admin token " <input type="password" bind:value=draft aria-label="Admin token" autofocus=true /></label>
                    " " <button type="submit" aria-label="Save the admin token">"Sign in"</button>
                    <p class="muted">"Printed by "<code>"scenerisk serve"</code>" on first start, or "<code>"SCENERISK_ADMIN_TOKEN"</code>"; kept in this browser."</p>
                </form>
            }.into_any(),
            Some(t) => view! {
                <p><button on:click=move |_| { store::remove(store::ADMIN_KEY); token.set(None) } aria-label="Sign out">"Sign out"</button></p>
                <Campaigns token=t />
            }.into_any(),
        }}
    }
}

#[component]
fn Campaigns(token: String) -> impl IntoView {
    let token = StoredValue::new(token);
    let list = RwSignal::new(Vec::<Campaign>::new());
    let chosen = RwSignal::new(None::<i64>);
    let error = RwSignal::new(String::new());
    let name = RwSignal::new(String::new());
    let reload = move || {
        spawn_local(async move {
            match api::get::<Vec<Campaign>>("/api/v1/campaigns", Some(&token.get_value())).await {
                Ok(l) => {
                    if chosen.get_untracked().is_none() {
                        chosen.set(l.last().map(|c| c.id));
                    }
                    list.set(l);
                }
                Err(e) => error.set(format!("Cannot list campaigns: {e}")),
            }
        });
    };
    reload();
    let create = move || {
        let body = serde_json::json!({"name": name.get_untracked()});
        spawn_local(async move {
            match api::post::<Campaign>("/api/v1/campaigns", Some(&token.get_value()), &body).await {
                Ok(c) => {
                    chosen.set(Some(c.id));
                    reload();
                }
                Err(e) => error.set(format!("Cannot create the campaign: {e}")),
            }
        });
    };
    let options = move || {
        list.get()
            .into_iter()
            .map(|c| {
                let id = c.id;
                view! { <option value=id.to_string() selected=move || chosen.get() == Some(id)>{format!("#{} {} (overlap {})", c.id, c.name, c.overlap)}</option> }
            })
            .collect_view()
    };
    view! {
        <p class="error" role="alert">{move || error.get()}</p>
        <div class="toolbar">
            <label>"Campaign " <select aria-label="Campaign" on:change=move |ev| chosen.set(event_target_value(&ev).parse().ok())>{options}</select></label>
            <form on:submit=move |ev| { ev.prevent_default(); create() }>
                <input type="text" bind:value=name placeholder="new campaign name" aria-label="New campaign name" />
                <button type="submit" aria-label="Create campaign">"Create"</button>
            </form>
        </div>
        {move || chosen.get().map(|id| view! {
            <Manage id=id token=token.get_value() />
            <Reports id=id token=token.get_value() overlap=list.get().iter().find(|c| c.id == id).map_or(5, |c| c.overlap) />
        })}
    }
}

/// Invite links and clip import for campaign `id`.
#[component]
fn Manage(id: i64, token: String) -> impl IntoView {
    let token = StoredValue::new(token);
    let invite = RwSignal::new(String::new());
    let imported = RwSignal::new(String::new());
    let file = NodeRef::<leptos::html::Input>::new();
    let new_invite = move |_| {
        spawn_local(async move {
            let url = format!("/api/v1/campaigns/{id}/invites");
            let r = api::post::<serde_json::Value>(&url, Some(&token.get_value()), &serde_json::json!({})).await;
            invite.set(match r {
                Ok(v) => v["url"].as_str().unwrap_or_default().to_owned(),
                Err(e) => format!("Cannot create an invite: {e}"),
            });
        });
    };
    let import = move |_| {
        let Some(input) = file.get() else { return };
        spawn_local(async move {
            let Some((name, text)) = crate::read_file(&input).await else {
                return;
            };
            let url = format!("/api/v1/campaigns/{id}/clips?mode=skip");
            let r = api::send(
                "POST",
                &url,
                Some(&token.get_value()),
                Some(("application/x-ndjson", text)),
            )
            .await;
            imported.set(match r.and_then(|(_, t)| api::decode::<serde_json::Value>(&t)) {
                Ok(v) => format!(
                    "{name}: imported {} clip(s), {} rejected line(s){}",
                    v["imported"],
                    v["errors"].as_array().map_or(0, Vec::len),
                    v["errors"][0]["message"]
                        .as_str()
                        .map(|m| format!(" (first: {m})"))
                        .unwrap_or_default()
                ),
                Err(e) => format!("Import failed: {e}"),
            });
        });
    };
    view! {
        <section class="panel">
            <h2>"Invite annotators"</h2>
            <button on:click=new_invite aria-label="Create an invite link">"Create invite link"</button>
            " " <output class="invite" data-testid="invite">{move || invite.get()}</output>
            <h2>"Import clips"</h2>
            <input type="file" accept=".jsonl,application/x-ndjson" node_ref=file on:change=import aria-label="Import clips (JSON Lines)" />
            " " <output data-testid="imported">{move || imported.get()}</output>
        </section>
    }
}
