//! A crowd study's pages: the consent before the instructions, and the end of the study (the
//! completion code with a button to the platform's completion URL, or why the study ended).

use leptos::prelude::*;
use scenerisk_core::wire::{ConsentAnswer, Me, StudyState};

use leptos_router::NavigateOptions;
use leptos_router::hooks::use_navigate;

use crate::{api, store};

/// MTurk's assignment id while a worker only previews the HIT (nothing may be recorded then).
pub const MTURK_PREVIEW: &str = "ASSIGNMENT_ID_NOT_AVAILABLE";

/// Where the annotator stands (`GET /api/v1/me`).
pub async fn me(token: &str) -> Result<Me, api::Fail> {
    api::get("/api/v1/me", Some(token)).await
}

/// The page for an annotator in `state`.
pub fn page_for(state: StudyState) -> &'static str {
    match state {
        StudyState::Consent => "/consent",
        StudyState::Rating => "/instructions",
        StudyState::Finished | StudyState::ScreenedOut | StudyState::TimeUp | StudyState::Declined => "/done",
    }
}

/// After `next` gave no clip or refused one: when the study has ended for the annotator (or
/// needs its consent), goes to that page and says so. While the outbox still holds ratings the
/// server has not acknowledged, asks again for a while (the last one may finish the quota).
pub async fn leave_if_ended(token: &str, navigate: impl Fn(&str, NavigateOptions)) -> bool {
    for _ in 0..20 {
        match me(token).await {
            Ok(me) if me.state != StudyState::Rating => {
                navigate(page_for(me.state), NavigateOptions::default());
                return true;
            }
            Ok(_) if !crate::queue::load().is_empty() => crate::sleep(500).await,
            _ => return false,
        }
    }
    false
}

/// The countdown line of the automatic redirect.
pub fn redirect_text(seconds: i64) -> String {
    format!("Taking you to the platform in {seconds} s.")
}

/// The seconds left before the page goes to `url` by itself (`None`: no redirect, or the
/// participant chose to stay), counting down once a second.
fn redirect_after(seconds: Option<i64>, url: Option<String>) -> RwSignal<Option<i64>> {
    let countdown = RwSignal::new(seconds.filter(|_| url.is_some()));
    let (Some(_), Some(url)) = (seconds, url) else {
        return countdown;
    };
    let tick = move || match countdown.get_untracked() {
        Some(n) if n <= 1 => {
            countdown.set(None);
            if let Some(window) = web_sys::window() {
                let _ = window.location().set_href(&url);
            }
        }
        Some(n) => countdown.set(Some(n - 1)),
        None => {}
    };
    if let Ok(timer) = set_interval_with_handle(tick, std::time::Duration::from_secs(1)) {
        on_cleanup(move || timer.clear());
    }
    countdown
}

/// What an annotator without a session in this browser is told.
fn not_joined() -> AnyView {
    view! { <p>"You have not joined a study in this browser yet: open the link you were given."</p> }.into_any()
}

/// `/consent`: the campaign's consent text with "I agree" and "I do not agree".
#[component]
pub fn Consent() -> impl IntoView {
    let Some(session) = store::annotator() else {
        return view! { <h1>"Consent"</h1>{not_joined()} }.into_any();
    };
    let token = StoredValue::new(session.token.clone());
    let info = LocalResource::new(move || {
        let session = session.clone();
        async move { api::campaign(&session).await }
    });
    let navigate = use_navigate();
    let answer = Action::new_local(move |&accept: &bool| {
        let (navigate, token) = (navigate.clone(), token.get_value());
        async move {
            let me: Me = api::post("/api/v1/consent", Some(&token), &ConsentAnswer { accept })
                .await
                .map_err(|e| format!("Could not record your answer: {e}"))?;
            navigate(page_for(me.state), NavigateOptions::default());
            Ok::<(), String>(())
        }
    });
    let busy = answer.pending();
    view! {
        <h1>"Consent"</h1>
        {move || info.get().map(|r| match r {
            Ok(c) => view! {
                <p class="consent" data-testid="consent-text" style="white-space: pre-wrap">{c.consent_text.unwrap_or_default()}</p>
            }.into_any(),
            Err(e) => view! { <p class="error">{format!("Cannot load the consent text: {e}")}</p> }.into_any(),
        })}
        <p>
            <button class="primary" disabled=move || busy.get() on:click=move |_| { answer.dispatch_local(true); } data-testid="consent-accept">"I agree"</button>
            " "
            <button disabled=move || busy.get() on:click=move |_| { answer.dispatch_local(false); } data-testid="consent-decline">"I do not agree"</button>
        </p>
        <p class="error" role="alert">{move || answer.value().get().and_then(Result::err)}</p>
    }
    .into_any()
}

/// `/done`: the completion code and the button to the platform, or why the study ended.
#[component]
pub fn Done() -> impl IntoView {
    let Some(session) = store::annotator() else {
        return view! { <h1>"End of the study"</h1>{not_joined()} }.into_any();
    };
    let standing = LocalResource::new(move || {
        let token = session.token.clone();
        async move { me(&token).await }
    });
    view! {
        <h1>"End of the study"</h1>
        {move || standing.get().map(|r| match r {
            Ok(me) => standing_view(me),
            Err(e) => view! { <p class="error" role="alert">{format!("Cannot reach the server: {e}")}</p> }.into_any(),
        })}
    }
    .into_any()
}

/// The end page's body for `me`.
fn standing_view(me: Me) -> AnyView {
    let message = me.message.clone().unwrap_or_default();
    match me.state {
        StudyState::Finished => {
            let countdown = redirect_after(me.redirect_seconds, me.completion_url.clone());
            view! {
                <p data-testid="done-message" role="status">{message}</p>
                {me.completion_code.map(|code| view! {
                    <p class="completion">"Your completion code: "<b data-testid="completion-code">{code}</b></p>
                })}
                {me.completion_url.map(|url| view! {
                    <p><a class="button primary" href=url data-testid="completion-link" rel="noreferrer">"Complete the study on the platform"</a></p>
                })}
                {move || countdown.get().map(|n| view! {
                    <p data-testid="redirect-countdown">{redirect_text(n)}" "
                        <button on:click=move |_| countdown.set(None) data-testid="stay">"Stay on this page"</button>
                    </p>
                })}
            }
            .into_any()
        }
        StudyState::Rating => view! {
            <p data-testid="done-message">{format!("You have rated {} clips so far; the study goes on.", me.rated)}</p>
            <p><a class="button primary" href="/rate">"Go on rating"</a></p>
        }
        .into_any(),
        StudyState::Consent => view! {
            <p data-testid="done-message">"The study has not started: please answer the consent first."</p>
            <p><a class="button primary" href="/consent">"Consent"</a></p>
        }
        .into_any(),
        StudyState::ScreenedOut | StudyState::TimeUp | StudyState::Declined => view! {
            <p data-testid="done-message" role="status">{message}</p>
            {me.returned_url.map(|url| view! {
                <p><a class="button" href=url data-testid="returned-link" rel="noreferrer">"Back to the platform"</a></p>
            })}
        }
        .into_any(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wasm_bindgen_test::wasm_bindgen_test;

    #[wasm_bindgen_test]
    fn a_redirect_needs_a_url_and_says_when() {
        assert_eq!(redirect_after(Some(5), None).get_untracked(), None);
        assert_eq!(
            redirect_after(None, Some("https://x.test/".into())).get_untracked(),
            None
        );
        assert_eq!(redirect_text(3), "Taking you to the platform in 3 s.");
    }

    #[wasm_bindgen_test]
    fn each_study_state_has_its_page() {
        assert_eq!(page_for(StudyState::Consent), "/consent");
        assert_eq!(page_for(StudyState::Rating), "/instructions");
        for ended in [
            StudyState::Finished,
            StudyState::ScreenedOut,
            StudyState::TimeUp,
            StudyState::Declined,
        ] {
            assert_eq!(page_for(ended), "/done");
        }
    }
}
