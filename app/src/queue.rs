//! The outbox: every rating and every answer to the reveal's question is written to localStorage
//! first, then posted until the server acknowledges it (idempotent by submission id), so nothing
//! is lost offline or on reload.

use std::cell::Cell;
use std::collections::BTreeMap;
use std::time::Duration;

use leptos::prelude::*;
use leptos::task::spawn_local;
pub use scenerisk_core::wire::{Answer, Submission};
use serde::{Deserialize, Serialize};

use crate::{api, store};

/// The server's error code for a blind rating whose lease expired and went to others.
const LEASE_REASSIGNED: &str = "lease_reassigned";

/// What the outbox sends: a rating (`POST /ratings`) or an answer (`POST /answers`). Untagged,
/// so a queue stored before answers existed (ratings only) still loads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Outgoing {
    /// A blind or revealed rating.
    Rating(Submission),
    /// The reveal's yes/no.
    Answer(Answer),
}

impl Outgoing {
    /// The client-chosen id the server deduplicates by.
    pub fn submission_id(&self) -> scenerisk_core::wire::Uuid {
        match self {
            Self::Rating(s) => s.submission_id,
            Self::Answer(a) => a.submission_id,
        }
    }

    /// The clip it is about.
    pub fn clip_id(&self) -> &str {
        match self {
            Self::Rating(s) => &s.clip_id,
            Self::Answer(a) => &a.clip_id,
        }
    }

    /// The route it is posted to.
    fn route(&self) -> &'static str {
        match self {
            Self::Rating(_) => "/api/v1/ratings",
            Self::Answer(_) => "/api/v1/answers",
        }
    }

    fn body(&self) -> serde_json::Value {
        match self {
            Self::Rating(s) => serde_json::to_value(s),
            Self::Answer(a) => serde_json::to_value(a),
        }
        .expect("serialisable")
    }
}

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
pub fn load() -> Vec<Outgoing> {
    store::get_json(store::QUEUE_KEY).unwrap_or_default()
}

fn save(queue: &[Outgoing]) {
    store::set_json(store::QUEUE_KEY, &queue);
}

impl Outbox {
    /// The outbox over the stored queue; starts the retry timer (every 3 s and when back online).
    pub fn start() -> Self {
        let queue = load();
        let status = queue
            .iter()
            .map(|s| (s.submission_id().to_string(), Status::Pending))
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

    /// Stores the rating `sub` and tries to send it now.
    pub fn submit(&self, sub: Submission) {
        self.send(Outgoing::Rating(sub));
    }

    /// Stores the answer and tries to send it now.
    pub fn answer(&self, answer: Answer) {
        self.send(Outgoing::Answer(answer));
    }

    fn send(&self, item: Outgoing) {
        let mut queue = load();
        self.status
            .update(|m| _ = m.insert(item.submission_id().to_string(), Status::Pending));
        queue.push(item);
        save(&queue);
        self.pending.set(queue.len());
        self.flush();
    }

    /// Sends every stored item once, in order (a clip's answer after its blind rating); keeps the
    /// ones that fail transiently.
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
        for item in load() {
            let result: Result<serde_json::Value, api::Fail> =
                api::post(item.route(), Some(&me.token), &item.body()).await;
            let Some(outcome) = outcome(result) else { return };
            let id = item.submission_id();
            let mut queue = load();
            queue.retain(|s| s.submission_id() != id);
            save(&queue);
            self.pending.set(queue.len());
            self.status.update(|m| _ = m.insert(id.to_string(), outcome));
        }
    }
}
