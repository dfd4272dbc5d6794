//! Joining by invite link, and the instructions with the scale anchors and two example clips.

use std::sync::Arc;

use leptos::prelude::*;
use scenerisk_core::wire::{InviteCheck, InviteCheckRequest, JoinRequest, Joined};
use scenerisk_core::{Clip, parse_clip_line};

use crate::player::Player;
use crate::widgets::ANCHORS;
use leptos_router::NavigateOptions;
use leptos_router::hooks::use_navigate;

use crate::{api, store};

/// Where the bundled sample clips live.
pub const SAMPLES_URL: &str = "/clips/samples.jsonl";

/// Parses JSON Lines text into clips, with a message per bad line.
pub fn parse_lines(name: &str, text: &str) -> (Vec<Clip>, Vec<String>) {
    let (mut clips, mut errors) = (Vec::new(), Vec::new());
    for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        match parse_clip_line(name, i + 1, line) {
            Ok(c) => clips.push(c),
            Err(e) => errors.push(e.to_string()),
        }
    }
    (clips, errors)
}

/// The bundled sample clips.
pub async fn samples() -> Result<Vec<Clip>, String> {
    let bytes = api::bytes(SAMPLES_URL).await.map_err(|e| e.to_string())?;
    Ok(parse_lines("samples.jsonl", &String::from_utf8_lossy(&bytes)).0)
}

/// What the server says of an invite link before anyone joins with it.
#[derive(Debug, Clone, PartialEq)]
pub enum InviteState {
    /// Not answered yet.
    Checking,
    /// Usable: the campaign's name.
    Valid(String),
    /// Unknown, used up, or the server unreachable: why.
    Refused(String),
}

/// Asks the server whether `token` is a usable invite (`POST /api/v1/invites/check`).
pub async fn check_invite(token: &str) -> InviteState {
    let body = InviteCheckRequest {
        invite_token: token.to_owned(),
    };
    match api::post::<InviteCheck>("/api/v1/invites/check", None, &body).await {
        Ok(check) => InviteState::Valid(check.campaign),
        Err(e) if e.status == 401 => InviteState::Refused(
            "This invite link is not known to the server: check that you opened the whole link, or ask the campaign owner for a new one.".into(),
        ),
        Err(e) if e.status == 403 => {
            InviteState::Refused(format!("This invite link cannot be used: {}. Ask the campaign owner for a new one.", e.message))
        }
        Err(e) => InviteState::Refused(format!("Cannot check the invite link: {e}")),
    }
}

/// The platform ids in this page's query string (`?PROLIFIC_PID=…`, `?workerId=…`, `?pid=…`).
fn platform_join(token: &str) -> JoinRequest {
    let search = web_sys::window()
        .and_then(|w| w.location().search().ok())
        .unwrap_or_default();
    JoinRequest::from_query(token, search.trim_start_matches('?'))
}

/// `/join/{token}`: checks the invite on load, then trades it for an annotator token (kept in
/// localStorage). When a crowd platform put the participant's id in the link, the name field is
/// left out and the join carries the ids (the server resumes a participant that joined before);
/// the page then goes where the study stands (consent, instructions, or its end).
#[component]
pub fn Join(token: String) -> impl IntoView {
    let platform = StoredValue::new(platform_join(&token));
    let from_platform = platform.with_value(|p| p.external_id.is_some());
    let preview = platform.with_value(|p| p.session_id.as_deref() == Some(crate::study::MTURK_PREVIEW));
    let name = RwSignal::new(String::new());
    let checked = token.clone();
    let invite = LocalResource::new(move || {
        let token = checked.clone();
        async move { check_invite(&token).await }
    });
    let navigate = use_navigate();
    let join = Action::new_local(move |request: &JoinRequest| {
        let (request, navigate) = (request.clone(), navigate.clone());
        async move {
            let me: store::Annotator = api::post::<Joined>("/api/v1/join", None, &request)
                .await
                .map_err(|e| format!("Could not join: {e}"))?
                .into();
            store::set_json(store::ANNOTATOR_KEY, &me);
            let state = crate::study::me(&me.token).await.map(|m| m.state);
            navigate(
                state.map_or("/instructions", crate::study::page_for),
                NavigateOptions::default(),
            );
            Ok::<(), String>(())
        }
    });
    let busy = join.pending();
    let submit = move || {
        let mut request = platform.get_value();
        request.invite_token = token.clone();
        if !from_platform {
            request.name = Some(name.get_untracked());
        }
        join.dispatch_local(request);
    };
    view! {
        <h1>"Join the rating campaign"</h1>
        {move || match invite.get().unwrap_or(InviteState::Checking) {
            InviteState::Checking => view! { <p class="muted" role="status">"Checking your invite link…"</p> }.into_any(),
            InviteState::Refused(why) => view! { <p class="error" role="alert" data-testid="invite-refused">{why}</p> }.into_any(),
            InviteState::Valid(_) if preview => view! {
                <p class="notice" data-testid="mturk-preview">"This is a preview: accept the HIT to start the study."</p>
            }.into_any(),
            InviteState::Valid(campaign) if from_platform => {
                let submit = submit.clone();
                view! {
                    <p data-testid="invite-valid">{format!("You are invited to rate clips for “{campaign}”.")}</p>
                    <form on:submit=move |ev| { ev.prevent_default(); submit() }>
                        <button type="submit" class="primary" disabled=move || busy.get() aria-label="Start the study" data-testid="start-study">"Start"</button>
                    </form>
                }.into_any()
            }
            InviteState::Valid(campaign) => {
                let submit = submit.clone();
                view! {
                    <p data-testid="invite-valid">{format!("You are invited to rate clips for “{campaign}”.")}</p>
                    <form on:submit=move |ev| { ev.prevent_default(); submit() }>
                        <label>"Your name (optional) " <input type="text" bind:value=name aria-label="Your name" autofocus=true /></label>
                        " "
                        <button type="submit" disabled=move || busy.get() aria-label="Join the campaign">"Join"</button>
                    </form>
                }.into_any()
            }
        }}
        <p class="error" role="alert">{move || join.value().get().and_then(Result::err)}</p>
    }
}

/// The short instructions: the scale's anchors and two example clips.
#[component]
pub fn Instructions() -> impl IntoView {
    let examples = LocalResource::new(samples);
    let owner_notes = LocalResource::new(|| async {
        let me = store::annotator()?;
        api::campaign(&me)
            .await
            .ok()
            .map(|c| c.instructions)
            .filter(|t| !t.trim().is_empty())
    });
    let anchors = ANCHORS
        .iter()
        .enumerate()
        .map(|(i, (v, a))| view! { <li><kbd>{i + 1}</kbd>" "<b>{format!("{v:+}").replace("+0", "0")}</b>" "{*a}</li> })
        .collect_view();
    view! {
        <h1>"How to rate"</h1>
        <p>
            "You will see short bird's-eye clips of a lane change by the "<b>"ego"</b>
            " vehicle (purple, thick outline). Rate how risky the manoeuvre is, on this scale:"
        </p>
        <ol class="anchors">{anchors}</ol>
        {move || owner_notes.get().flatten().map(|text| view! {
            <section class="owner-notes">
                <h2>"From the campaign owner"</h2>
                <p style="white-space: pre-wrap">{text}</p>
            </section>
        })}
        <p>
            "Keys: "<kbd>"space"</kbd>" play/pause, "<kbd>"←"</kbd>" "<kbd>"→"</kbd>" step, "<kbd>"1"</kbd>"–"<kbd>"5"</kbd>
            " choose, "<kbd>"Enter"</kbd>" submit. Rate first on your own; the model's view is shown afterwards."
        </p>
        <p><a class="button primary" href="/rate">"Start rating"</a></p>
        <h2>"Two examples"</h2>
        <div class="examples">
            {move || examples.get().map(|r| match r {
                Ok(clips) => {
                    let safe = clips.iter().find(|c| c.label == Some(0)).cloned();
                    let risky = clips.iter().find(|c| c.label == Some(1)).cloned();
                    view! {
                        <Example title="Example: a lane change labelled safe" clip=safe />
                        <Example title="Example: a lane change labelled risky" clip=risky />
                    }.into_any()
                }
                Err(e) => view! { <p class="error">{e}</p> }.into_any(),
            })}
        </div>
    }
}

#[component]
fn Example(title: &'static str, clip: Option<Clip>) -> impl IntoView {
    let clip = Signal::stored(clip.map(Arc::new));
    let frame = RwSignal::new(0);
    view! {
        <section class="example">
            <h3>{title}</h3>
            <Player clip=clip frame=frame />
        </section>
    }
}
