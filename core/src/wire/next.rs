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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clip_and_nothing_left_read_back_as_their_variants() {
        let text = r#"{"done":false,"clip_id":"c1","media_url":null,"has_prediction":true,"lease_expires_at":5,"clip":{"id":"c1"}}"#;
        let Next::Clip(next) = serde_json::from_str::<Next<serde_json::Value>>(text).unwrap() else {
            panic!("a clip reads as Next::Clip");
        };
        assert_eq!(
            (next.clip_id.as_str(), next.has_prediction, next.clip["id"].as_str()),
            ("c1", true, Some("c1"))
        );
        let text = r#"{"done":true,"state":"finished","message":"thank you"}"#;
        let done: Next<serde_json::Value> = serde_json::from_str(text).unwrap();
        let nothing = NothingLeft {
            done: true,
            state: StudyState::Finished,
            message: "thank you".into(),
        };
        assert_eq!(done, Next::Done(nothing));
        assert_eq!(
            serde_json::to_string(&done).unwrap(),
            text,
            "the server writes the same keys"
        );
    }
}
