//! Browser tests of the outbox: ratings and answers wait in localStorage until the server
//! acknowledges them, an older stored queue still loads, and what the server's answers mean.
//!
//! Run as `web.rs` says.

#![cfg(target_arch = "wasm32")]

use leptos::prelude::*;
use scenerisk_app::queue::{self, Answer, Outbox, Status, Submission};
use scenerisk_app::store;
use scenerisk_core::wire::Phase;
use wasm_bindgen::JsCast;
use wasm_bindgen_test::{wasm_bindgen_test, wasm_bindgen_test_configure};

wasm_bindgen_test_configure!(run_in_browser);

/// The outbox posts from tasks: mounting a view starts Leptos's executor.
fn executor() {
    let doc = web_sys::window().unwrap().document().unwrap();
    let host: web_sys::HtmlElement = doc.create_element("div").unwrap().unchecked_into();
    leptos::mount::mount_to(host, || ()).forget();
}

#[wasm_bindgen_test]
async fn submissions_stay_queued_in_local_storage_until_acknowledged() {
    executor();
    store::remove(store::ANNOTATOR_KEY);
    store::remove(store::QUEUE_KEY);
    let outbox = Outbox::start();
    let uuid = store::uuid_v4();
    let id = uuid.to_string();
    assert_eq!(id.len(), 36);
    assert_eq!(&id[14..15], "4", "UUID v4");
    outbox.submit(Submission {
        submission_id: uuid,
        clip_id: "c1".into(),
        value: 1,
        phase: Phase::Blind,
        prediction_visible: false,
        explains_risk: None,
        time_on_task_ms: Some(1200),
        watched_ms: Some(3600),
        supersedes: None,
    });
    scenerisk_app::sleep(50).await;
    let stored = queue::load();
    assert_eq!(stored.len(), 1, "kept: no session to send it with");
    assert_eq!(stored[0].submission_id(), uuid);
    assert_eq!(outbox.status.get_untracked().get(&id), Some(&Status::Pending));
    assert_eq!(outbox.pending.get_untracked(), 1);
    let again = Outbox::start();
    assert_eq!(again.pending.get_untracked(), 1, "a reload restores the queue");
    store::remove(store::QUEUE_KEY);
}

#[wasm_bindgen_test]
async fn an_answer_is_queued_after_the_rating_and_an_older_queue_still_loads() {
    executor();
    store::remove(store::ANNOTATOR_KEY);
    // A queue written before answers existed: ratings only.
    let old = r#"[{"submission_id":"8c1f0f5e-2b7a-4c3e-9a3d-1f2e3d4c5b6a","clip_id":"c1","value":1,"phase":"blind","prediction_visible":false}]"#;
    store::set(store::QUEUE_KEY, old);
    let outbox = Outbox::start();
    assert_eq!(outbox.pending.get_untracked(), 1, "the old rating is restored");
    outbox.answer(Answer {
        submission_id: store::uuid_v4(),
        clip_id: "c1".into(),
        explains_risk: true,
    });
    scenerisk_app::sleep(50).await;
    let stored = queue::load();
    assert!(
        matches!(&stored[0], queue::Outgoing::Rating(s) if s.value == 1),
        "{stored:?}"
    );
    assert!(
        matches!(&stored[1], queue::Outgoing::Answer(a) if a.explains_risk && a.clip_id == "c1"),
        "{stored:?}"
    );
    store::remove(store::QUEUE_KEY);
}

#[wasm_bindgen_test]
fn a_rating_whose_lease_went_to_others_is_dropped_as_given_away_not_failed() {
    let reassigned = scenerisk_app::api::Fail {
        status: 409,
        message: "your lease on this clip expired and the clip was given to someone else".into(),
        code: "lease_reassigned".into(),
    };
    assert_eq!(queue::outcome::<()>(Err(reassigned)), Some(Status::GivenAway));
    let conflict = scenerisk_app::api::Fail::new(409, "already rated");
    assert_eq!(
        queue::outcome::<()>(Err(conflict)),
        Some(Status::Failed("already rated".into()))
    );
    assert_eq!(
        queue::outcome::<()>(Err(scenerisk_app::api::Fail::new(503, "busy"))),
        None,
        "retried"
    );
    assert_eq!(queue::outcome(Ok(())), Some(Status::Saved));
}
