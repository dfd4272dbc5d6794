//! The app's routes against core's `Page`, the list the server serves the app at: every page's
//! path shows its page, any other path the not-found page.

#![cfg(target_arch = "wasm32")]

use scenerisk_core::wire::Page;
use wasm_bindgen::JsCast;
use wasm_bindgen_test::{wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

/// What the app shows at `path`, mounted afresh there.
async fn shown_at(path: &str) -> String {
    let window = web_sys::window().unwrap();
    window
        .history()
        .unwrap()
        .replace_state_with_url(&wasm_bindgen::JsValue::NULL, "", Some(path))
        .unwrap();
    let doc = window.document().unwrap();
    let host: web_sys::HtmlElement = doc.create_element("div").unwrap().unchecked_into();
    doc.body().unwrap().append_child(&host).unwrap();
    let mounted = leptos::mount::mount_to(host.clone(), scenerisk_app::App);
    scenerisk_app::sleep(50).await;
    let text = host.text_content().unwrap_or_default();
    drop(mounted);
    host.remove();
    text
}

#[wasm_bindgen_test]
async fn every_page_of_core_is_routed_and_no_other_path() {
    let paths = [
        "/",
        "/join/abc",
        "/instructions",
        "/rate",
        "/demo",
        "/admin",
        "/calibrate",
        "/consent",
        "/done",
        "/rate/",
        "/join",
        "/join/a/b",
        "/nowhere",
        "/models/missing.srm",
    ];
    for path in paths {
        let not_found = shown_at(path).await.contains("Page not found");
        assert_eq!(not_found, Page::of(path).is_none(), "{path}");
    }
    assert_eq!(scenerisk_app::title("/rate"), "Rate clips · SceneRisk");
    assert_eq!(scenerisk_app::title("/nowhere"), "Page not found · SceneRisk");
}
