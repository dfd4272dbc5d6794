//! `GET /next`: the annotator's next clip, or why there is none.

use serde::{Deserialize, Serialize};

use super::StudyState;

/// `GET /next`'s answer; `C` is the clip (the app reads a `Clip`, the server sends the stored
/// annotator view as it is).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Next<C> {
    /// A clip to rate (`done` is false).
    Clip(NextClip<C>),
    /// Nothing to rate (`done` is true).
    Done(NothingLeft),
}

/// A leased clip to rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NextClip<C> {
    /// Always false: there is a clip.
    pub done: bool,
    /// The clip's id.
    pub clip_id: String,
    /// Its video or image sequence, if the import gave one.
    pub media_url: Option<String>,
    /// Whether a model prediction is stored (the reveal asks for it only then).
    pub has_prediction: bool,
    /// When the lease ends, ms since the epoch.
    pub lease_expires_at: i64,
    /// The clip's annotator view (no label, no metrics).
    pub clip: C,
}

/// No clip for the annotator now.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct NothingLeft {
    /// Always true: no clip.
    pub done: bool,
    /// Where the annotator stands in the study.
    pub state: StudyState,
    /// What to tell it.
    pub message: String,
}
