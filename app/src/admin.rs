//! The campaign owner's dashboard: admin token (kept in localStorage), campaigns, invites, import.

use leptos::prelude::*;
use leptos::task::spawn_local;

pub use crate::campaign::Campaign;
use crate::campaign::{NewCampaign, Settings};
use crate::import::ImportClips;
use crate::reports::Reports;
use scenerisk_core::wire::{CreatedInvite, Invite};

use crate::{api, store};

/// Whether a failed request means the admin token itself was refused.
fn rejected(fail: &api::Fail) -> bool {
    fail.status == 401 || fail.status == 403
}

/// The campaigns the token can see.
async fn list_campaigns(token: &str) -> Result<Vec<Campaign>, api::Fail> {
    api::get("/api/v1/campaigns", Some(token)).await
}

/// `/admin`: asks for the admin token, keeps it only once the server accepted it, and asks again
/// (forgetting it) whenever the server refuses it.
#[component]
pub fn Admin() -> impl IntoView {
    let token = RwSignal::new(store::admin_token());
    let draft = RwSignal::new(String::new());
    let error = RwSignal::new(String::new());
    let busy = RwSignal::new(false);
    let forget = Callback::new(move |message: String| {
        store::remove(store::ADMIN_KEY);
        token.set(None);
        error.set(message);
    });
    let sign_in = move || {
        let t = draft.get_untracked().trim().to_owned();
        if t.is_empty() {
            return error.set("Enter the admin token.".into());
        }
        busy.set(true);
        spawn_local(async move {
            match list_campaigns(&t).await {
                Ok(_) => {
                    store::set(store::ADMIN_KEY, &t);
                    error.set(String::new());
                    token.set(Some(t));
                }
                Err(e) if rejected(&e) => error.set(format!("The server refused this token ({e}); enter it again.")),
                Err(e) => error.set(format!("Cannot check the token: {e}")),
            }
            draft.set(String::new());
            busy.set(false);
        });
    };
    view! {
        <h1>"Campaign dashboard"</h1>
        {move || match token.get() {
            None => view! {
                <form on:submit=move |ev| { ev.prevent_default(); sign_in() }>
                    <label>"Admin token " <input type="password" bind:value=draft aria-label="Admin token" autofocus=true /></label>
                    " " <button type="submit" disabled=move || busy.get() aria-label="Sign in with the admin token">"Sign in"</button>
                    <p class="error" role="alert" data-testid="token-error">{move || error.get()}</p>
                    <p class="muted">"Printed by "<code>"scenerisk serve"</code>" on first start, or "<code>"SCENERISK_ADMIN_TOKEN"</code>"; kept in this browser once the server accepts it."</p>
                </form>
            }.into_any(),
            Some(t) => view! {
                <p><button on:click=move |_| { store::remove(store::ADMIN_KEY); token.set(None) } aria-label="Sign out">"Sign out"</button></p>
                <Campaigns token=t on_rejected=forget />
            }.into_any(),
        }}
    }
}

/// The campaign last opened in this browser, if it is among `list`.
fn last_used(list: &[Campaign]) -> Option<i64> {
    let id: i64 = store::get(store::ADMIN_CAMPAIGN_KEY)?.parse().ok()?;
    list.iter().any(|c| c.id == id).then_some(id)
}

#[component]
fn Campaigns(token: String, on_rejected: Callback<String>) -> impl IntoView {
    let token = StoredValue::new(token);
    let list = RwSignal::new(Vec::<Campaign>::new());
    let chosen = RwSignal::new(None::<i64>);
    let error = RwSignal::new(String::new());
    let choose = move |id: Option<i64>| {
        match id {
            Some(id) => store::set(store::ADMIN_CAMPAIGN_KEY, &id.to_string()),
            None => store::remove(store::ADMIN_CAMPAIGN_KEY),
        }
        chosen.set(id);
    };
    let fail = move |what: &str, e: api::Fail| {
        if rejected(&e) {
            on_rejected.run(format!("The server refused the stored token ({e}); enter it again."));
        } else {
            error.set(format!("{what}: {e}"));
        }
    };
    let reload = move || {
        spawn_local(async move {
            match list_campaigns(&token.get_value()).await {
                Ok(l) => {
                    if chosen.get_untracked().is_none() {
                        chosen.set(last_used(&l));
                    }
                    list.set(l);
                }
                Err(e) => fail("Cannot list campaigns", e),
            }
        });
    };
    reload();
    let created = Callback::new(move |c: Campaign| {
        choose(Some(c.id));
        reload();
    });
    let refused = Callback::new(move |e: api::Fail| {
        on_rejected.run(format!("The server refused the stored token ({e}); enter it again."))
    });
    // Bumped after every import that stored clips, so the reports reload at once.
    let changes = RwSignal::new(0_u64);
    let imported = Callback::new(move |()| changes.update(|n| *n += 1));
    let current = Memo::new(move |_| chosen.get().and_then(|id| list.get().into_iter().find(|c| c.id == id)));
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
            <label>"Campaign "
                <select aria-label="Campaign" on:change=move |ev| choose(event_target_value(&ev).parse().ok())>
                    <option value="" selected=move || chosen.get().is_none()>"— choose a campaign —"</option>
                    {options}
                </select>
            </label>
        </div>
        // Keyed on the chosen id alone: the list reloading (after a campaign is created) redraws the
        // settings, never the reports, so no second load of one campaign starts beside the first.
        {move || match chosen.get() {
            Some(id) => {
                let overlap = Signal::derive(move || current.get().map_or(5, |c| c.overlap));
                view! {
                    {move || current.get().map(|c| view! { <Settings campaign=c /> })}
                    <Manage id=id token=token.get_value() on_imported=imported on_rejected=refused />
                    <Reports id=id token=token.get_value() overlap=overlap changes=changes.into() />
                }.into_any()
            }
            None => view! {
                <p data-testid="choose-campaign">{move || format!("{} campaign(s) on this server: choose one above, or create one.", list.get().len())}</p>
            }.into_any(),
        }}
        <NewCampaign token=token.get_value() on_created=created on_rejected=refused />
    }
}

/// Invite links and clip import for campaign `id`.
#[component]
fn Manage(id: i64, token: String, on_imported: Callback<()>, on_rejected: Callback<api::Fail>) -> impl IntoView {
    let token = StoredValue::new(token);
    let invite = RwSignal::new(String::new());
    let url = format!("/api/v1/campaigns/{id}/invites");
    let invites = LocalResource::new(move || {
        let (url, token) = (url.clone(), token.get_value());
        async move { api::get::<Vec<Invite>>(&url, Some(&token)).await }
    });
    let new_invite = move |_| {
        spawn_local(async move {
            let url = format!("/api/v1/campaigns/{id}/invites");
            let created = api::post::<CreatedInvite>(&url, Some(&token.get_value()), &serde_json::json!({})).await;
            invite.set(match created {
                Ok(created) => created.url,
                Err(e) => format!("Cannot create an invite: {e}"),
            });
            invites.refetch();
        });
    };
    let revoke = move |invite_id: String| {
        spawn_local(async move {
            let url = format!("/api/v1/campaigns/{id}/invites/{invite_id}/revoke");
            if let Err(e) =
                api::post::<serde::de::IgnoredAny>(&url, Some(&token.get_value()), &serde_json::json!({})).await
            {
                invite.set(format!("Cannot revoke invite {invite_id}: {e}"));
            }
            invites.refetch();
        });
    };
    let invite_rows = move || {
        let list = match invites.get() {
            Some(Ok(list)) => list,
            Some(Err(e)) => {
                return view! { <tr><td colspan="3" class="error">{format!("Cannot list the invites: {e}")}</td></tr> }
                    .into_any();
            }
            None => Vec::new(),
        };
        list.into_iter()
            .map(|i| {
                let revoked = i.revoked_at.is_some();
                let limit = i.max_uses.map_or_else(|| "no limit".to_owned(), |m| format!("of {m}"));
                let invite_id = i.invite_id;
                let shown = invite_id.clone();
                view! {
                    <tr>
                        <td><code>{shown}</code></td>
                        <td>{format!("{} ({limit})", i.joins)}</td>
                        <td>{if revoked { "revoked" } else { "open" }}" "<Show when=move || !revoked>
                            <button on:click={let invite_id = invite_id.clone(); move |_| revoke(invite_id.clone())}
                                aria-label="Revoke this invite link">"Revoke"</button>
                        </Show></td>
                    </tr>
                }
            })
            .collect_view()
            .into_any()
    };
    view! {
        <section class="panel">
            <h2>"Invite annotators"</h2>
            <button on:click=new_invite aria-label="Create an invite link">"Create invite link"</button>
            " " <output class="invite" data-testid="invite">{move || invite.get()}</output>
            <table data-testid="invites">
                <caption>"Invite links (the link itself is shown only when created)"</caption>
                <thead><tr><th scope="col">"invite"</th><th scope="col">"joins"</th><th scope="col">"state"</th></tr></thead>
                <tbody>{invite_rows}</tbody>
            </table>
            <ImportClips id=id token=token.get_value() on_imported=on_imported on_rejected=on_rejected />
        </section>
    }
}
