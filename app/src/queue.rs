//! The rating outbox: every submission is written to localStorage first, then posted until the
//! server acknowledges it (idempotent by submission id), so nothing is lost offline or on reload.

use std::cell::Cell;
use std::collections::BTreeMap;
use std::time::Duration;

use leptos::prelude::*;
use leptos::task::spawn_local;
pub use scenerisk_core::wire::Submission;

use crate::{api, store};

/// The server's error code for a blind rating whose lease expired and went to others.
const LEASE_REASSIGNED: &str = "lease_reassigned";

/// Where a submission stands.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    /// Stored locally, not yet acknowledged.
    Pending,
    /// Acknowledged by the server.
    Saved,
    /// Rejected by the server (not retried).
    Failed(String),
    /// Not needed: its lease expired and the clip went to other raters (dropped, not retried).
    GivenAway,
}

/// Reactive view of the outbox, shared through context.
#[derive(Clone, Copy)]
pub struct Outbox {
    /// Status by submission id (this page's submissions and restored ones).
    pub status: RwSignal<BTreeMap<String, Status>>,
    /// Number of submissions still waiting for the server.
    pub pending: RwSignal<usize>,
}

thread_local! {
    static FLUSHING: Cell<bool> = const { Cell::new(false) };
}

/// What the server's answer to a submission means for it: `None` to keep it and retry later
/// (offline, 5xx, 408, 429), else its final status.
pub fn outcome<T>(answer: Result<T, api::Fail>) -> Option<Status> {
    match answer {
        Ok(_) => Some(Status::Saved),
        Err(fail) if fail.transient() => None,
        Err(fail) if fail.code == LEASE_REASSIGNED => Some(Status::GivenAway),
        Err(fail) => Some(Status::Failed(fail.message)),
    }
}

/// The stored queue.
pub fn load() -> Vec<Submission> {
    store::get_json(store::QUEUE_KEY).unwrap_or_default()
}

fn save(queue: &[Submission]) {
    store::set_json(store::QUEUE_KEY, &queue);
}

impl Outbox {
    /// The outbox over the stored queue; starts the retry timer (every 3 s and when back online).
    pub fn start() -> Self {
        let queue = load();
        let status = queue
            .iter()
            .map(|s| (s.submission_id.to_string(), Status::Pending))
            .collect();
        let outbox = Self {
            status: RwSignal::new(status),
            pending: RwSignal::new(queue.len()),
        };
        let _ = set_interval_with_handle(move || outbox.flush(), Duration::from_secs(3));
        let online = window_event_listener(leptos::ev::online, move |_| outbox.flush());
        std::mem::forget(online);
        outbox.flush();
        outbox
    }

    /// Stores `sub` and tries to send it now.
    pub fn submit(&self, sub: Submission) {
        let mut queue = load();
        self.status
            .update(|m| _ = m.insert(sub.submission_id.to_string(), Status::Pending));
        queue.push(sub);
        save(&queue);
        self.pending.set(queue.len());
        self.flush();
    }

    /// Sends every stored submission once, in order; keeps the ones that fail transiently.
    pub fn flush(&self) {
        if FLUSHING.with(|f| f.replace(true)) {
            return;
        }
        let this = *self;
        spawn_local(async move {
            this.flush_now().await;
            FLUSHING.with(|f| f.set(false));
        });
    }

    async fn flush_now(&self) {
        let Some(me) = store::annotator() else {
            return;
        };
        for sub in load() {
            let body = serde_json::to_value(&sub).expect("serialisable");
            let result: Result<serde_json::Value, api::Fail> =
                api::post("/api/v1/ratings", Some(&me.token), &body).await;
            let Some(outcome) = outcome(result) else { return };
            let mut queue = load();
            queue.retain(|s| s.submission_id != sub.submission_id);
            save(&queue);
            self.pending.set(queue.len());
            self.status
                .update(|m| _ = m.insert(sub.submission_id.to_string(), outcome));
        }
    }
}
