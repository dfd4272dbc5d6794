//! SceneRisk web app (Leptos, client-side rendering): annotator flow, demo and campaign dashboard.
#![cfg(target_arch = "wasm32")]

pub mod admin;
pub mod api;
pub mod budget;
pub mod calibrate;
pub mod campaign;
pub mod demo;
pub mod draw;
pub mod image_view;
pub mod import;
pub mod infer;
pub mod join;
pub mod payments;
pub mod player;
pub mod queue;
pub mod rate;
pub mod reports;
pub mod roc;
pub mod select;
pub mod store;
pub mod study;
pub mod webgpu;
pub mod widgets;

use leptos::prelude::*;
use leptos_router::components::{Route, Router, Routes};
use leptos_router::hooks::{use_location, use_params_map};
use leptos_router::path;
use scenerisk_core::wire::Page;

/// Mounts the app on the page body.
pub fn start() {
    console_error();
    register_service_worker();
    mount_to_body(App);
}

/// Registers `/sw.js`, the offline app shell (where the browser has service workers).
fn register_service_worker() {
    use wasm_bindgen::JsCast;
    let Some(navigator) = web_sys::window().map(|w| w.navigator()) else {
        return;
    };
    let Ok(workers) = js_sys::Reflect::get(&navigator, &"serviceWorker".into()) else {
        return;
    };
    let register = js_sys::Reflect::get(&workers, &"register".into())
        .ok()
        .and_then(|f| f.dyn_into::<js_sys::Function>().ok());
    if let Some(register) = register.filter(|_| !workers.is_undefined()) {
        let _ = register.call1(&workers, &"/sw.js".into());
    }
}

fn console_error() {
    std::panic::set_hook(Box::new(|info| {
        web_sys::console::error_1(&info.to_string().into());
    }));
}

/// The root: header, outbox and the pages (the paths of core's [`Page`], which the server
/// serves the app at; any other path is the not-found page).
#[component]
pub fn App() -> impl IntoView {
    let outbox = queue::Outbox::start();
    provide_context(outbox);
    view! {
        <Router>
            <DocumentTitle />
            <header class="top">
                <a href="/" class="brand">"SceneRisk"</a>
                <nav aria-label="Main">
                    <a href="/demo">"Demo"</a>
                    <a href="/rate">"Rate clips"</a>
                    <a href="/admin">"Dashboard"</a>
                    <a href="/calibrate">"Calibrate"</a>
                </nav>
                <span class="outbox" role="status" aria-live="polite">
                    {move || match outbox.pending.get() {
                        0 => String::new(),
                        n => format!("{n} rating(s) waiting to be saved…"),
                    }}
                </span>
            </header>
            <main id="main">
                <Routes fallback=NotFound>
                    <Route path=path!("/") view=Home />
                    <Route path=path!("/join/:token") view=JoinPage />
                    <Route path=path!("/instructions") view=join::Instructions />
                    <Route path=path!("/rate") view=rate::Rate />
                    <Route path=path!("/demo") view=demo::Demo />
                    <Route path=path!("/admin") view=admin::Admin />
                    <Route path=path!("/calibrate") view=calibrate::Calibrate />
                    <Route path=path!("/consent") view=study::Consent />
                    <Route path=path!("/done") view=study::Done />
                </Routes>
            </main>
        </Router>
    }
}

/// Keeps the document title on the current page's.
#[component]
fn DocumentTitle() -> impl IntoView {
    let location = use_location();
    Effect::new(move |_| {
        if let Some(doc) = web_sys::window().and_then(|w| w.document()) {
            doc.set_title(&title(&location.pathname.get()));
        }
    });
}

/// `/join/{token}`: the join page with the token from the path.
#[component]
fn JoinPage() -> impl IntoView {
    let token = use_params_map().with_untracked(|p| p.get("token").unwrap_or_default());
    view! { <join::Join token=token /> }
}

/// The document title of the page at `path` (core's [`Page`], which the server knows too).
pub fn title(path: &str) -> String {
    match Page::of(path) {
        Some(Page::Home) => "SceneRisk".into(),
        Some(page) => format!("{} · SceneRisk", page.title()),
        None => "Page not found · SceneRisk".into(),
    }
}

/// Any path the app does not know.
#[component]
fn NotFound() -> impl IntoView {
    view! {
        <h1>"Page not found"</h1>
        <p>"There is no page at "<code>{use_location().pathname.get_untracked()}</code>". "<a href="/">"Go to the start page"</a>"."</p>
    }
}

/// The landing page.
#[component]
fn Home() -> impl IntoView {
    let me = store::annotator();
    view! {
        <h1>"SceneRisk"</h1>
        <p>"Scene-graph risk assessment of lane changes: rate clips, see what the model thinks."</p>
        <ul class="cards">
            <li><a href="/demo">"Demo"</a>" — run the model in your browser on sample clips; drag vehicles and re-score."</li>
            <li>
                <a href="/rate">"Rate clips"</a>
                {match me {
                    Some(m) => format!(" — signed in as {} (campaign {})", m.name, m.campaign_id),
                    None => " — open the invite link you were given to join a campaign".into(),
                }}
            </li>
            <li><a href="/admin">"Campaign dashboard"</a>" — for the campaign owner (admin token)."</li>
            <li><a href="/calibrate">"Camera calibration"</a>" — click four road points on a frame, get the homography TOML for "<code>"scenerisk image-clip"</code>"."</li>
        </ul>
    }
}

/// Resolves after `ms` milliseconds.
pub async fn sleep(ms: i32) {
    let promise = js_sys::Promise::new(&mut |resolve, _| {
        if let Some(w) = web_sys::window() {
            let _ = w.set_timeout_with_callback_and_timeout_and_arguments_0(&resolve, ms);
        }
    });
    let _ = wasm_bindgen_futures::JsFuture::from(promise).await;
}

/// Reads a `<input type=file>`'s first file as text.
pub async fn read_file(input: &web_sys::HtmlInputElement) -> Option<(String, String)> {
    let file = input.files()?.get(0)?;
    let text = wasm_bindgen_futures::JsFuture::from(file.text()).await.ok()?;
    Some((file.name(), text.as_string()?))
}

/// Offers `text` to the user as a downloaded file `name`.
pub fn save_text(text: &str, name: &str) -> Result<(), String> {
    use wasm_bindgen::JsCast;
    let parts = js_sys::Array::of1(&text.into());
    let blob = web_sys::Blob::new_with_str_sequence(&parts).map_err(|_| "cannot create the file".to_owned())?;
    let href = web_sys::Url::create_object_url_with_blob(&blob).map_err(|_| "cannot create a file URL".to_owned())?;
    let doc = web_sys::window().and_then(|w| w.document()).ok_or("no document")?;
    let a: web_sys::HtmlAnchorElement = doc.create_element("a").map_err(|_| "no link")?.unchecked_into();
    a.set_href(&href);
    a.set_download(name);
    a.click();
    let _ = web_sys::Url::revoke_object_url(&href);
    Ok(())
}
