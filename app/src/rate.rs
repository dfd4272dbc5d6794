//! The rating loop: player, blind rating (keys 1–5, Enter), reveal in plain words (details on
//! request), the question about the ringed vehicle (stored the moment it is answered), optional
//! second rating, next clip prefetched; everything goes through the outbox (pending → saved).

use std::sync::Arc;

use leptos::prelude::*;
use leptos::task::spawn_local;
use leptos_router::hooks::use_navigate;
use scenerisk_core::Clip;
use scenerisk_core::wire::{Next, Phase};
use serde::{Deserialize, Serialize};

use crate::draw::Shading;
use crate::infer::{self, Prediction};
use crate::player::{Player, Watch, from_text_field};
use crate::queue::{Answer, Outbox, Status, Submission};
use crate::widgets::{
    AttentionReadout, FrameChart, KeyHint, Legend, PlainLegend, RatingScale, plain_reading, rating_text, risk_text,
    value_of_key,
};
use crate::{api, sleep, store};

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
    Ok(match api::get::<Next<Clip>>(&url, Some(token)).await? {
        Next::Clip(next) => Some(Assigned {
            clip_id: next.clip_id,
            clip: Arc::new(next.clip),
            has_prediction: next.has_prediction,
        }),
        Next::Done(_) => None,
    })
}

/// The clip this browser holds, as kept in localStorage (`C` is `&Clip` to write, `Clip` to read).
#[derive(Serialize, Deserialize)]
struct Held<C> {
    clip_id: String,
    clip: C,
    has_prediction: bool,
}

/// Keeps `a` as the clip this browser holds.
fn hold(a: &Assigned) {
    let held = Held {
        clip_id: a.clip_id.clone(),
        clip: &*a.clip,
        has_prediction: a.has_prediction,
    };
    store::set_json(store::HELD_KEY, &held);
}

/// The clip this browser held when the page was left, unless its id is in `rated`.
fn held(rated: &[String]) -> Option<Assigned> {
    let held: Held<Clip> = store::get_json(store::HELD_KEY)?;
    (!rated.contains(&held.clip_id)).then(|| Assigned {
        clip_id: held.clip_id,
        clip: Arc::new(held.clip),
        has_prediction: held.has_prediction,
    })
}

/// What the rating loop learns of the annotator's campaign, once per page: its model file and
/// whether it asks for a full play before the rating.
#[derive(Clone, Copy)]
struct CampaignModel {
    url: StoredValue<Option<String>>,
    full_play: RwSignal<bool>,
}

impl CampaignModel {
    fn new() -> Self {
        Self {
            url: StoredValue::new(None),
            full_play: RwSignal::new(false),
        }
    }

    /// Reads the campaign, keeps its model file URL (page and localStorage) and returns it.
    async fn learn(self, me: &store::Annotator) -> Result<String, api::Fail> {
        let campaign = api::campaign(me).await?;
        self.full_play.set(campaign.require_full_play);
        let url = campaign
            .model_file
            .unwrap_or_else(|| infer::DEFAULT_MODEL_URL.to_owned());
        store::set(store::MODEL_KEY, &url);
        self.url.set_value(Some(url.clone()));
        Ok(url)
    }

    /// The model file URL: known, learnt now, or (offline) the one this browser last used.
    async fn url(self, me: &store::Annotator) -> Result<String, String> {
        if let Some(known) = self.url.get_value() {
            return Ok(known);
        }
        match self.learn(me).await {
            Ok(url) => Ok(url),
            // Offline: the service worker keeps the model file this browser last used.
            Err(f) => store::get(store::MODEL_KEY).ok_or_else(|| format!("cannot read the campaign: {f}")),
        }
    }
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
    model: CampaignModel,
) -> Result<(Arc<Prediction>, String), String> {
    if a.has_prediction && acknowledged(outbox, &blind_id).await {
        let url = format!("/api/v1/clips/{}/prediction", js_sys::encode_uri_component(&a.clip_id));
        if let Ok(r) = api::get::<Prediction>(&url, Some(&me.token)).await {
            return Ok((Arc::new(r), "prediction stored on the server".into()));
        }
    }
    let model_url = model.url(&me).await?;
    let engine = infer::engine_at(&model_url).await?;
    let t0 = infer::now_ms();
    let r = engine.predict(&a.clip)?;
    Ok((
        Arc::new(r),
        format!(
            "computed in your browser by {model_url}, {} in {:.0} ms",
            infer::BACKEND,
            infer::now_ms() - t0
        ),
    ))
}

/// `/rate`: the rating loop. It leases clips (the next one prefetched, the held one shown again
/// after an offline reload) and shows each in a fresh [`RateClip`].
#[component]
pub fn Rate() -> impl IntoView {
    let Some(me) = store::annotator() else {
        return view! {
            <h1>"Rate clips"</h1>
            <p>"You have not joined a campaign in this browser yet: open the invite link you were given."</p>
        }
        .into_any();
    };
    let navigate = StoredValue::new_local(use_navigate());
    let current = RwSignal::new(None::<Assigned>);
    let prefetched = StoredValue::new(None::<Assigned>);
    let message = RwSignal::new("Loading your next clip…".to_owned());
    let seen = StoredValue::new(Vec::<String>::new());
    let rated = RwSignal::new(0_usize);
    let session = StoredValue::new(me.clone());
    let token = move || session.with_value(|s| s.token.clone());
    let model = CampaignModel::new();

    let skip_list = move |extra: Option<&str>| {
        let mut s = seen.get_value();
        s.extend(crate::queue::load().iter().map(|q| q.clip_id().to_owned()));
        s.extend(extra.map(str::to_owned));
        s.sort();
        s.dedup();
        s
    };
    let prefetch = move |after: String| {
        spawn_local(async move {
            if let Ok(Some(n)) = fetch_next(&token(), &skip_list(Some(&after))).await {
                prefetched.set_value(Some(n));
            }
        });
    };
    let show = move |a: Option<Assigned>| match a {
        Some(a) => {
            hold(&a);
            message.set(String::new());
            prefetch(a.clip_id.clone());
            current.set(Some(a));
        }
        None => {
            current.set(None);
            message.set("No clip needs your rating right now — thank you!".into());
            // In a crowd study this may be its end: the end page says so, with the code.
            spawn_local(async move {
                crate::study::leave_if_ended(&token(), navigate.get_value()).await;
            });
        }
    };
    let load_next = move || {
        let next = prefetched.write_value().take();
        if let Some(n) = next.filter(|n| !seen.with_value(|s| s.contains(&n.clip_id))) {
            return show(Some(n));
        }
        current.set(None);
        message.set("Loading your next clip…".into());
        spawn_local(async move {
            loop {
                match fetch_next(&token(), &skip_list(None)).await {
                    Ok(a) => return show(a),
                    // Offline: the clip held before the reload, unless it was rated meanwhile.
                    Err(f) if f.status == 0 && held(&skip_list(None)).is_some() => return show(held(&skip_list(None))),
                    Err(f) if f.status == 409 || f.transient() => {
                        message.set("Waiting for your saved ratings to reach the server…".into());
                        sleep(1500).await;
                    }
                    Err(f) if f.status == 403 && crate::study::leave_if_ended(&token(), navigate.get_value()).await => {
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
        if let Ok(url) = model.learn(&session.get_value()).await {
            let _ = api::bytes(&url).await;
        }
    });
    let on_rated = Callback::new(move |clip_id: String| {
        seen.update_value(|s| s.push(clip_id));
        rated.update(|n| *n += 1);
    });
    let on_next = Callback::new(move |()| load_next());
    view! {
        <h1>"Rate the lane change"</h1>
        <p class="muted">{format!("Signed in as {} · ", me.name)}{move || format!("{} rated in this session", rated.get())}</p>
        <p class="message" role="status">{move || message.get()}</p>
        {move || current.get().map(|assigned| view! {
            <RateClip assigned=assigned session=session model=model on_rated=on_rated on_next=on_next />
        })}
    }
    .into_any()
}

/// One leased clip: the blind rating, then the reveal and the optional second rating. Made anew
/// for every clip, so nothing of the last clip's rating carries over.
#[component]
fn RateClip(
    assigned: Assigned,
    session: StoredValue<store::Annotator>,
    model: CampaignModel,
    /// Called with the clip id once the blind rating is sent.
    on_rated: Callback<String>,
    /// Called when the annotator asks for the next clip.
    on_next: Callback<()>,
) -> impl IntoView {
    let outbox = expect_context::<Outbox>();
    let started = infer::now_ms();
    let assigned = StoredValue::new(assigned);
    let blind = RwSignal::new(None::<i64>);
    let after = RwSignal::new(None::<i64>);
    let revealed = RwSignal::new(false);
    let explains = RwSignal::new(None::<bool>);
    let subs = RwSignal::new(Vec::<(String, &'static str)>::new());
    let frame = RwSignal::new(0_usize);
    let hovered = RwSignal::new(None::<String>);
    let watch = Watch::new();
    let reveal = Action::new_local(move |blind_id: &String| {
        reveal_of(
            session.get_value(),
            assigned.get_value(),
            outbox,
            blind_id.clone(),
            model,
        )
    });
    let prediction = Signal::derive(move || {
        reveal
            .value()
            .with(|r| r.as_ref().and_then(|r| r.as_ref().ok()).map(|(p, _)| p.clone()))
    });
    let caption = Signal::derive(move || match reveal.value().get() {
        None => "Computing the model's view…".to_owned(),
        Some(Ok((_, caption))) => caption,
        Some(Err(e)) => format!("The model is unavailable: {e}"),
    });
    let clip = assigned.with_value(|a| a.clip.clone());
    let frames = clip.frames.len();
    // The campaign asks for one full play and this clip has not had it yet.
    let locked = Signal::derive(move || model.full_play.get() && !watch.played_through.get());

    let send = move |value: i64, phase: Phase| -> String {
        let uuid = store::uuid_v4();
        outbox.submit(Submission {
            submission_id: uuid,
            clip_id: assigned.with_value(|a| a.clip_id.clone()),
            value,
            phase,
            prediction_visible: phase == Phase::Revealed,
            explains_risk: None,
            time_on_task_ms: Some((infer::now_ms() - started) as i64),
            watched_ms: Some(watch.watched_ms.get_untracked().round() as i64),
            supersedes: None,
        });
        subs.update(|s| s.push((uuid.to_string(), phase.as_str())));
        uuid.to_string()
    };
    // The answer is kept the moment it is given (a changed answer is sent again; the latest counts).
    let answer = Callback::new(move |yes: bool| {
        if explains.get_untracked() == Some(yes) {
            return;
        }
        explains.set(Some(yes));
        let uuid = store::uuid_v4();
        outbox.answer(Answer {
            submission_id: uuid,
            clip_id: assigned.with_value(|a| a.clip_id.clone()),
            explains_risk: yes,
        });
        subs.update(|s| {
            s.retain(|(_, phase)| *phase != "answer");
            s.push((uuid.to_string(), "answer"));
        });
    });
    let submit_blind = Callback::new(move |()| {
        let Some(v) = blind.get_untracked() else { return };
        if revealed.get_untracked() || locked.get_untracked() {
            return;
        }
        let blind_id = send(v, Phase::Blind);
        on_rated.run(assigned.with_value(|a| a.clip_id.clone()));
        revealed.set(true);
        reveal.dispatch_local(blind_id);
    });
    let finish = Callback::new(move |()| {
        if let Some(v) = after.get_untracked() {
            send(v, Phase::Revealed);
        }
        on_next.run(());
    });
    let question_clip = clip.clone();
    let question = Signal::derive(move || {
        prediction
            .get()
            .and_then(|r| infer::explains_question(&r, &question_clip))
    });
    let keys = window_event_listener(leptos::ev::keydown, move |ev| {
        if from_text_field(&ev) || ev.ctrl_key() || ev.meta_key() || ev.alt_key() {
            return;
        }
        let is_revealed = revealed.get_untracked();
        let asked = is_revealed && question.with_untracked(Option::is_some);
        match ev.key().as_str() {
            k if value_of_key(k).is_some() && (is_revealed || !locked.get_untracked()) => {
                if is_revealed { after } else { blind }.set(value_of_key(k))
            }
            // y/n answer the question about the ringed vehicle, so only while it is asked.
            "y" if asked => answer.run(true),
            "n" if asked => answer.run(false),
            // Whatever has focus (a rating or answer button included): the page's Enter.
            "Enter" if is_revealed => finish.run(()),
            "Enter" => submit_blind.run(()),
            _ => return,
        }
        ev.prevent_default();
    });
    on_cleanup(move || keys.remove());

    let clip_signal = Signal::derive({
        let clip = clip.clone();
        move || Some(clip.clone())
    });
    view! {
        <p class="clip-id">{format!("Clip {}", assigned.with_value(|a| a.clip_id.clone()))}</p>
        <Player clip=clip_signal frame=frame reveal=prediction keys=true shading=Shading::WholeClip hide_readout=true hovered=hovered watch=watch />
        <Show when=move || !revealed.get()>
            <BlindRating blind=blind locked=locked frame=frame frames=frames on_submit=submit_blind />
        </Show>
        <Show when=move || revealed.get()>
            <Reveal clip=clip_signal prediction=prediction caption=caption question=question blind=blind after=after
                explains=explains frame=frame hovered=hovered on_answer=answer on_next=finish />
        </Show>
        <SubmissionList subs=subs />
    }
}

/// The blind rating: the scale (locked until a full play where the campaign asks for one) and Submit.
#[component]
fn BlindRating(
    blind: RwSignal<Option<i64>>,
    locked: Signal<bool>,
    frame: RwSignal<usize>,
    frames: usize,
    on_submit: Callback<()>,
) -> impl IntoView {
    view! {
        <h2>"How risky is the ego's lane change?"</h2>
        <Show when=move || locked.get()>
            <p class="notice" data-testid="watch-first">
                {move || format!("Watch the clip once to the end to unlock the rating (frame {} of {frames}).", frame.get() + 1)}
            </p>
        </Show>
        <RatingScale value=blind name="Blind risk rating" disabled=locked />
        <button class="primary" disabled=move || blind.get().is_none() || locked.get() on:click=move |_| on_submit.run(()) aria-label="Submit rating (Enter)">"Submit"<KeyHint key="Enter" /></button>
    }
}

/// The reveal: the model's risk in plain words beside the blind rating, what it looked at, the
/// question about the ringed vehicle, the optional second rating and the details.
#[component]
fn Reveal(
    clip: Signal<Option<Arc<Clip>>>,
    prediction: Signal<Option<Arc<Prediction>>>,
    caption: Signal<String>,
    question: Signal<Option<String>>,
    blind: RwSignal<Option<i64>>,
    after: RwSignal<Option<i64>>,
    explains: RwSignal<Option<bool>>,
    frame: RwSignal<usize>,
    hovered: RwSignal<Option<String>>,
    on_answer: Callback<bool>,
    on_next: Callback<()>,
) -> impl IntoView {
    let chosen = move |yes: bool| explains.get() == Some(yes);
    view! {
        <section class="reveal" aria-live="polite">
            <h2>"What the model thinks"</h2>
            <p class="risk">
                <span data-testid="model-risk">{move || prediction.get().map(|r| plain_reading(r.risk_f32()))}</span>
                <span class="own" data-testid="own-rating">{move || blind.get().map(|v| format!("Your rating: {}", rating_text(v)))}</span>
            </p>
            {move || match prediction.get() {
                Some(r) if !r.has_attention() => view! {
                    <p class="notice" data-testid="no-attention">"This prediction carries only the risk, no attention: there is no vehicle to highlight."</p>
                }.into_any(),
                Some(r) => view! {
                    <p data-testid="looked-at">{clip.get().map(|c| infer::looked_at(&r, &c))}</p>
                    <PlainLegend />
                }.into_any(),
                None => view! { <p class="muted">{move || caption.get()}</p> }.into_any(),
            }}
            <Show when=move || question.with(Option::is_some)>
            <p data-testid="explains">
                {move || question.get()}
                <button class:selected=move || chosen(true) aria-pressed=move || chosen(true).to_string() on:click=move |_| on_answer.run(true) aria-label="Yes, it explains the risk (key y)">"Yes"<KeyHint key="y" /></button>
                <button class:selected=move || chosen(false) aria-pressed=move || chosen(false).to_string() on:click=move |_| on_answer.run(false) aria-label="No, it does not explain the risk (key n)">"No"<KeyHint key="n" /></button>
            </p>
            </Show>
            <h3>"Optional: your rating now that you have seen the model"</h3>
            <RatingScale value=after name="Risk rating after seeing the model" />
            <button class="primary" on:click=move |_| on_next.run(()) aria-label="Next clip (Enter)">"Next clip"<KeyHint key="Enter" /></button>
            <details class="details" data-testid="details">
                <summary>"Details"</summary>
                <p data-testid="risk-detail">{move || prediction.get().map(|r| format!("Model risk: {}", risk_text(r.risk_f32())))}</p>
                <p class="muted" data-testid="engine">{move || caption.get()}</p>
                {move || prediction.get().filter(|r| r.has_attention()).map(|_| view! {
                    <Legend shading=Shading::WholeClip />
                    <AttentionReadout clip=clip frame=frame reveal=prediction hovered=hovered />
                })}
                <FrameChart reveal=prediction frame=frame />
            </details>
        </section>
    }
}

/// The words the status list uses for an outbox item's phase.
fn item_name(phase: &str) -> &'static str {
    match phase {
        "blind" => "Your rating",
        "revealed" => "Your second rating",
        _ => "Your answer",
    }
}

/// Where each of this clip's submissions stands in the outbox (pending, saved, refused).
#[component]
fn SubmissionList(subs: RwSignal<Vec<(String, &'static str)>>) -> impl IntoView {
    let outbox = expect_context::<Outbox>();
    let items = move || {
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
    view! { <ul class="submissions" aria-live="polite">{items}</ul> }
}
