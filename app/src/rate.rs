//! The rating loop: player, blind rating (keys 1–5, Enter), reveal in plain words (details on
//! request), the question about the ringed vehicle (stored the moment it is answered), optional
//! second rating, next clip prefetched; everything goes through the outbox (pending → saved).

use std::sync::Arc;

use leptos::prelude::*;
use leptos::task::spawn_local;
use leptos_router::hooks::use_navigate;
use scenerisk_core::Clip;

use crate::draw::Shading;
use crate::infer::{self, Prediction};
use crate::player::{Player, Watch, from_text_field};
use crate::queue::{Answer, Outbox, Status, Submission};
use crate::widgets::{
    AttentionReadout, FrameChart, KeyHint, Legend, PlainLegend, RatingScale, plain_reading, rating_text, risk_text,
    value_of_key,
};
use crate::{api, sleep, store};
use scenerisk_core::wire::Phase;

/// A leased clip.
#[derive(Debug, Clone)]
pub struct Assigned {
    /// Clip id.
    pub clip_id: String,
    /// The clip (labels stripped by the server).
    pub clip: Arc<Clip>,
    /// Whether the server stores a prediction for it (else the reveal runs the model here).
    pub has_prediction: bool,
}

/// Asks the server for the next clip, skipping `skip`; `None` when nothing is left.
pub async fn fetch_next(token: &str, skip: &[String]) -> Result<Option<Assigned>, api::Fail> {
    let url = format!("/api/v1/next?skip={}", js_sys::encode_uri_component(&skip.join(",")));
    let v: serde_json::Value = api::get(&url, Some(token)).await?;
    if v["done"].as_bool().unwrap_or(true) {
        return Ok(None);
    }
    let clip: Clip =
        serde_json::from_value(v["clip"].clone()).map_err(|e| api::Fail::new(0, format!("bad clip: {e}")))?;
    Ok(Some(Assigned {
        clip_id: v["clip_id"].as_str().unwrap_or_default().to_owned(),
        clip: Arc::new(clip),
        has_prediction: v["has_prediction"].as_bool().unwrap_or(false),
    }))
}

/// Keeps `a` as the clip this browser holds.
fn hold(a: &Assigned) {
    store::set_json(
        store::HELD_KEY,
        &serde_json::json!({"clip_id": a.clip_id, "clip": &*a.clip, "has_prediction": a.has_prediction}),
    );
}

/// The clip this browser held when the page was left, unless its id is in `rated`.
fn held(rated: &[String]) -> Option<Assigned> {
    let v: serde_json::Value = store::get_json(store::HELD_KEY)?;
    let clip_id = v["clip_id"].as_str()?.to_owned();
    let clip: Clip = serde_json::from_value(v["clip"].clone()).ok()?;
    let has_prediction = v["has_prediction"].as_bool().unwrap_or(false);
    (!rated.contains(&clip_id)).then(|| Assigned {
        clip_id,
        clip: Arc::new(clip),
        has_prediction,
    })
}

/// Reads the campaign's model file URL, keeps it (page and localStorage) and returns it; notes
/// whether the campaign asks for a full play before the rating.
async fn learn_model(
    me: &store::Annotator,
    model: StoredValue<Option<String>>,
    full_play: RwSignal<bool>,
) -> Result<String, api::Fail> {
    let campaign = api::campaign(me).await?;
    full_play.set(campaign.require_full_play);
    let url = campaign
        .model_file
        .unwrap_or_else(|| infer::DEFAULT_MODEL_URL.to_owned());
    store::set(store::MODEL_KEY, &url);
    model.set_value(Some(url.clone()));
    Ok(url)
}

/// How long the reveal waits for the server to acknowledge the blind rating before it runs the
/// model in the browser instead, ms.
const ACK_WAIT_MS: i32 = 4000;

/// Waits until the outbox no longer holds submission `id` as pending (or `ACK_WAIT_MS` passed);
/// whether the server stored it.
async fn acknowledged(outbox: Outbox, id: &str) -> bool {
    for _ in 0..ACK_WAIT_MS / 100 {
        match outbox.status.with_untracked(|s| s.get(id).cloned()) {
            Some(Status::Pending) | None => sleep(100).await,
            Some(Status::Saved) => return true,
            Some(Status::Failed(_) | Status::GivenAway) => return false,
        }
    }
    false
}

/// The server's prediction if it has one, asked once after the blind rating `blind_id` is
/// stored (before, the server refuses), else the campaign's model run in the browser; with a
/// caption saying which.
async fn reveal_of(
    me: store::Annotator,
    a: Assigned,
    outbox: Outbox,
    blind_id: String,
    model: StoredValue<Option<String>>,
    full_play: RwSignal<bool>,
) -> Result<(Prediction, String), String> {
    if a.has_prediction && acknowledged(outbox, &blind_id).await {
        let url = format!("/api/v1/clips/{}/prediction", js_sys::encode_uri_component(&a.clip_id));
        if let Ok(r) = api::get::<Prediction>(&url, Some(&me.token)).await {
            return Ok((r, "prediction stored on the server".into()));
        }
    }
    let model_url = match model.get_value() {
        Some(known) => known,
        None => match learn_model(&me, model, full_play).await {
            Ok(url) => url,
            // Offline: the model file this browser last used (the service worker keeps it).
            Err(f) => store::get(store::MODEL_KEY).ok_or_else(|| format!("cannot read the campaign: {f}"))?,
        },
    };
    let engine = infer::engine_at(&model_url).await?;
    let t0 = infer::now_ms();
    let r = engine.explain(&a.clip)?;
    Ok((
        r,
        format!(
            "computed in your browser by {model_url}, {} in {:.0} ms",
            infer::BACKEND,
            infer::now_ms() - t0
        ),
    ))
}

/// The words the status list uses for an outbox item's phase.
fn item_name(phase: &str) -> &'static str {
    match phase {
        "blind" => "Your rating",
        "revealed" => "Your second rating",
        _ => "Your answer",
    }
}

/// `/rate`: the rating loop.
#[component]
pub fn Rate() -> impl IntoView {
    let Some(me) = store::annotator() else {
        return view! {
            <h1>"Rate clips"</h1>
            <p>"You have not joined a campaign in this browser yet: open the invite link you were given."</p>
        }
        .into_any();
    };
    let outbox = expect_context::<Outbox>();
    let navigate = StoredValue::new_local(use_navigate());
    let current = RwSignal::new(None::<Assigned>);
    let prefetched = RwSignal::new(None::<Assigned>);
    let revealed = RwSignal::new(false);
    let blind = RwSignal::new(None::<i64>);
    let after = RwSignal::new(None::<i64>);
    let explains = RwSignal::new(None::<bool>);
    let reveal = RwSignal::new(None::<Arc<Prediction>>);
    let caption = RwSignal::new(String::new());
    let message = RwSignal::new("Loading your next clip…".to_owned());
    let subs = RwSignal::new(Vec::<(String, &'static str)>::new());
    let seen = StoredValue::new(Vec::<String>::new());
    let started = StoredValue::new(0.0_f64);
    let frame = RwSignal::new(0_usize);
    let rated = RwSignal::new(0_usize);
    let token = StoredValue::new(me.token.clone());
    let model = StoredValue::new(None::<String>);
    let session = StoredValue::new(me.clone());
    let full_play = RwSignal::new(false);
    let watch = Watch::new();
    let hovered = RwSignal::new(None::<String>);
    // The campaign asks for one full play and this clip has not had it yet.
    let locked = move || full_play.get() && !watch.played_through.get();
    let locked_now = move || full_play.get_untracked() && !watch.played_through.get_untracked();

    let skip_list = move |extra: Option<&str>| {
        let mut s = seen.get_value();
        s.extend(crate::queue::load().iter().map(|q| q.clip_id().to_owned()));
        s.extend(extra.map(str::to_owned));
        s.sort();
        s.dedup();
        s
    };
    let prefetch = move || {
        let Some(cur) = current.get_untracked() else { return };
        spawn_local(async move {
            if let Ok(Some(n)) = fetch_next(&token.get_value(), &skip_list(Some(&cur.clip_id))).await {
                prefetched.set(Some(n));
            }
        });
    };
    let show = move |a: Option<Assigned>| {
        revealed.set(false);
        blind.set(None);
        after.set(None);
        explains.set(None);
        reveal.set(None);
        subs.set(Vec::new());
        frame.set(0);
        caption.set(String::new());
        started.set_value(infer::now_ms());
        match a {
            Some(a) => {
                hold(&a);
                message.set(String::new());
                current.set(Some(a));
                prefetch();
            }
            None => {
                current.set(None);
                message.set("No clip needs your rating right now — thank you!".into());
                // In a crowd study this may be its end: the end page says so, with the code.
                spawn_local(async move {
                    crate::study::leave_if_ended(&token.get_value(), navigate.get_value()).await;
                });
            }
        }
    };
    let load_next = move || {
        if let Some(n) = prefetched
            .get_untracked()
            .filter(|n| !seen.get_value().contains(&n.clip_id))
        {
            prefetched.set(None);
            return show(Some(n));
        }
        current.set(None);
        message.set("Loading your next clip…".into());
        spawn_local(async move {
            loop {
                match fetch_next(&token.get_value(), &skip_list(None)).await {
                    Ok(a) => return show(a),
                    // Offline: the clip held before the reload, unless it was rated meanwhile.
                    Err(f) if f.status == 0 && held(&skip_list(None)).is_some() => return show(held(&skip_list(None))),
                    Err(f) if f.status == 409 || f.transient() => {
                        message.set("Waiting for your saved ratings to reach the server…".into());
                        sleep(1500).await;
                    }
                    Err(f)
                        if f.status == 403
                            && crate::study::leave_if_ended(&token.get_value(), navigate.get_value()).await =>
                    {
                        return;
                    }
                    Err(f) => return message.set(format!("Cannot get a clip: {f}")),
                }
            }
        });
    };
    load_next();
    // Fetch the model file once now, so the service worker holds it for a reveal offline.
    spawn_local(async move {
        if let Ok(url) = learn_model(&session.get_value(), model, full_play).await {
            let _ = api::bytes(&url).await;
        }
    });

    let send = move |value: i64, phase: Phase| -> Option<String> {
        let cur = current.get_untracked()?;
        let uuid = store::uuid_v4();
        let id = uuid.to_string();
        outbox.submit(Submission {
            submission_id: uuid,
            clip_id: cur.clip_id,
            value,
            phase,
            prediction_visible: phase == Phase::Revealed,
            explains_risk: None,
            time_on_task_ms: Some((infer::now_ms() - started.get_value()) as i64),
            watched_ms: Some(watch.watched_ms.get_untracked().round() as i64),
            supersedes: None,
        });
        subs.update(|s| s.push((id.clone(), phase.as_str())));
        Some(id)
    };
    // The answer is kept the moment it is given (a changed answer is sent again; the latest counts).
    let answer = move |yes: bool| {
        let Some(cur) = current.get_untracked() else { return };
        if explains.get_untracked() == Some(yes) {
            return;
        }
        explains.set(Some(yes));
        let uuid = store::uuid_v4();
        outbox.answer(Answer {
            submission_id: uuid,
            clip_id: cur.clip_id,
            explains_risk: yes,
        });
        subs.update(|s| {
            s.retain(|(_, phase)| *phase != "answer");
            s.push((uuid.to_string(), "answer"));
        });
    };
    let submit_blind = move || {
        let (Some(v), Some(cur)) = (blind.get_untracked(), current.get_untracked()) else {
            return;
        };
        if revealed.get_untracked() || locked_now() {
            return;
        }
        let Some(blind_id) = send(v, Phase::Blind) else { return };
        seen.update_value(|s| s.push(cur.clip_id.clone()));
        rated.update(|n| *n += 1);
        revealed.set(true);
        caption.set("Computing the model's view…".into());
        spawn_local(async move {
            match reveal_of(session.get_value(), cur, outbox, blind_id, model, full_play).await {
                Ok((r, c)) => {
                    reveal.set(Some(Arc::new(r)));
                    caption.set(c);
                }
                Err(e) => caption.set(format!("The model is unavailable: {e}")),
            }
        });
    };
    let finish = move || {
        if let Some(v) = after.get_untracked() {
            send(v, Phase::Revealed);
        }
        load_next();
    };
    let question = move || {
        reveal
            .get()
            .zip(current.get())
            .and_then(|(r, c)| infer::explains_question(&r, &c.clip))
    };
    let asked_now = move || {
        revealed.get_untracked()
            && reveal
                .get_untracked()
                .zip(current.get_untracked())
                .is_some_and(|(r, c)| infer::explains_question(&r, &c.clip).is_some())
    };
    let keys = window_event_listener(leptos::ev::keydown, move |ev| {
        if from_text_field(&ev) || ev.ctrl_key() || ev.meta_key() || ev.alt_key() || current.get_untracked().is_none() {
            return;
        }
        let key = ev.key();
        let target = if revealed.get_untracked() { after } else { blind };
        match key.as_str() {
            k if value_of_key(k).is_some() && (revealed.get_untracked() || !locked_now()) => {
                target.set(value_of_key(k))
            }
            // y/n answer the question about the ringed vehicle, so only while it is asked.
            "y" if asked_now() => answer(true),
            "n" if asked_now() => answer(false),
            // Whatever has focus (a rating or answer button included): the page's Enter.
            "Enter" if revealed.get_untracked() => finish(),
            "Enter" => submit_blind(),
            _ => return,
        }
        ev.prevent_default();
    });
    on_cleanup(move || keys.remove());

    let clip = Signal::derive(move || current.get().map(|a| a.clip));
    let status_line = move || {
        let states = outbox.status.get();
        subs.get()
            .into_iter()
            .map(|(id, phase)| {
                let (class, text) = match states.get(&id) {
                    Some(Status::Saved) => ("saved", "saved ✓".to_owned()),
                    Some(Status::Failed(m)) => ("failed", format!("not accepted: {m}")),
                    Some(Status::GivenAway) => (
                        "given-away",
                        "this clip was given to someone else while you were away; thank you — no need to rate it"
                            .to_owned(),
                    ),
                    _ => (
                        "pending",
                        "pending… (kept in this browser until the server confirms)".to_owned(),
                    ),
                };
                view! { <li class=class data-phase=phase>{format!("{}: {text}", item_name(phase))}</li> }
            })
            .collect_view()
    };
    let frames = move || current.with(|c| c.as_ref().map_or(0, |c| c.clip.frames.len()));
    view! {
        <h1>"Rate the lane change"</h1>
        <p class="muted">{format!("Signed in as {} · ", me.name)}{move || format!("{} rated in this session", rated.get())}</p>
        <p class="message" role="status">{move || message.get()}</p>
        <Show when=move || current.with(Option::is_some)>
            <p class="clip-id">{move || current.get().map(|c| format!("Clip {}", c.clip_id))}</p>
            <Player clip=clip frame=frame reveal=reveal keys=true shading=Shading::WholeClip hide_readout=true hovered=hovered watch=watch />
            <Show when=move || !revealed.get()>
                <h2>"How risky is the ego's lane change?"</h2>
                <Show when=locked>
                    <p class="notice" data-testid="watch-first">
                        {move || format!("Watch the clip once to the end to unlock the rating (frame {} of {}).", frame.get() + 1, frames())}
                    </p>
                </Show>
                <RatingScale value=blind name="Blind risk rating" disabled=Signal::derive(locked) />
                <button class="primary" disabled=move || blind.get().is_none() || locked() on:click=move |_| submit_blind() aria-label="Submit rating (Enter)">"Submit"<KeyHint key="Enter" /></button>
            </Show>
            <Show when=move || revealed.get()>
                <section class="reveal" aria-live="polite">
                    <h2>"What the model thinks"</h2>
                    <p class="risk">
                        <span data-testid="model-risk">{move || reveal.get().map(|r| plain_reading(r.risk_f32()))}</span>
                        <span class="own" data-testid="own-rating">{move || blind.get().map(|v| format!("Your rating: {}", rating_text(v)))}</span>
                    </p>
                    {move || match reveal.get() {
                        Some(r) if !r.has_attention() => view! {
                            <p class="notice" data-testid="no-attention">"This prediction carries only the risk, no attention: there is no vehicle to highlight."</p>
                        }.into_any(),
                        Some(r) => view! {
                            <p data-testid="looked-at">{current.get().map(|c| infer::looked_at(&r, &c.clip))}</p>
                            <PlainLegend />
                        }.into_any(),
                        None => view! { <p class="muted">{move || caption.get()}</p> }.into_any(),
                    }}
                    <Show when=move || question().is_some()>
                    <p data-testid="explains">
                        {question}
                        <button class:selected=move || explains.get() == Some(true) aria-pressed=move || (explains.get() == Some(true)).to_string() on:click=move |_| answer(true) aria-label="Yes, it explains the risk (key y)">"Yes"<KeyHint key="y" /></button>
                        <button class:selected=move || explains.get() == Some(false) aria-pressed=move || (explains.get() == Some(false)).to_string() on:click=move |_| answer(false) aria-label="No, it does not explain the risk (key n)">"No"<KeyHint key="n" /></button>
                    </p>
                    </Show>
                    <h3>"Optional: your rating now that you have seen the model"</h3>
                    <RatingScale value=after name="Risk rating after seeing the model" />
                    <button class="primary" on:click=move |_| finish() aria-label="Next clip (Enter)">"Next clip"<KeyHint key="Enter" /></button>
                    <details class="details" data-testid="details">
                        <summary>"Details"</summary>
                        <p data-testid="risk-detail">{move || reveal.get().map(|r| format!("Model risk: {}", risk_text(r.risk_f32())))}</p>
                        <p class="muted" data-testid="engine">{move || caption.get()}</p>
                        {move || reveal.get().filter(|r| r.has_attention()).map(|_| view! {
                            <Legend shading=Shading::WholeClip />
                            <AttentionReadout clip=clip frame=frame reveal=reveal.into() hovered=hovered />
                        })}
                        <FrameChart reveal=reveal.into() frame=frame />
                    </details>
                </section>
            </Show>
            <ul class="submissions" aria-live="polite">{status_line}</ul>
        </Show>
    }
    .into_any()
}
