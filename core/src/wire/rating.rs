//! The rating routes' bodies: the submission a client posts and the stored rating the server
//! answers with (and lists in exports).

use serde::{Deserialize, Serialize};

/// The rating phase: before or after the model's prediction was shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    /// Before seeing the model.
    Blind,
    /// After seeing the model.
    Revealed,
}

impl Phase {
    /// The stored name, `blind` or `revealed`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Blind => "blind",
            Self::Revealed => "revealed",
        }
    }

    /// The phase stored as `name`, if it is one.
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::Blind, Self::Revealed].into_iter().find(|p| p.as_str() == name)
    }
}

/// A rating as `POST /api/v1/ratings` takes it (and the web app's outbox stores it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Submission {
    /// Client-chosen id (UUID v4); a resend with the same id is answered with the stored row.
    pub submission_id: uuid::Uuid,
    /// The rated clip.
    pub clip_id: String,
    /// -2 ..= 2.
    pub value: i64,
    /// Blind or revealed.
    pub phase: Phase,
    /// Whether the model's prediction was on screen.
    #[serde(default)]
    pub prediction_visible: bool,
    /// Answer to "does the ringed vehicle explain the risk?".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub explains_risk: Option<bool>,
    /// Client-measured time on task.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time_on_task_ms: Option<i64>,
    /// How long the clip played on screen before this rating, ms (client-measured).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub watched_ms: Option<i64>,
    /// The rating this one corrects.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supersedes: Option<i64>,
}

/// The reveal's answer to "does the ringed vehicle explain the risk?", as `POST /api/v1/answers`
/// takes it: stored the moment it is given, idempotent by submission id; a changed answer is a
/// new submission and the latest one counts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Answer {
    /// Client-chosen id (UUID v4); a resend with the same id is answered with the stored answer.
    pub submission_id: uuid::Uuid,
    /// The clip the answer is about (its blind rating must be stored).
    pub clip_id: String,
    /// Yes (`true`) or no.
    pub explains_risk: bool,
}

/// A stored rating.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rating {
    /// Server id.
    pub id: i64,
    /// Client submission id (UUID).
    pub submission_id: String,
    /// Annotator id.
    pub annotator_id: i64,
    /// Clip id.
    pub clip_id: String,
    /// Blind or revealed.
    pub phase: Phase,
    /// -2 ..= 2.
    pub value: i64,
    /// Whether the model's prediction was on screen.
    pub prediction_visible: bool,
    /// Answer to "does the highlighted vehicle explain the risk?" (in exports, a blind row carries
    /// the latest [`Answer`] its annotator gave for the clip).
    pub explains_risk: Option<bool>,
    /// Time on task in milliseconds, as measured by the client.
    pub time_on_task_ms: Option<i64>,
    /// The rating this one corrects.
    pub supersedes: Option<i64>,
    /// Server receive time (ms since the epoch).
    pub received_at: i64,
    /// How long the clip played on screen before the rating, ms, as measured by the client.
    #[serde(default)]
    pub watched_ms: Option<i64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_submission_writes_what_the_outbox_always_posted() {
        let sub = Submission {
            submission_id: uuid::Uuid::parse_str("8c1f0f5e-2b7a-4c3e-9a3d-1f2e3d4c5b6a").unwrap(),
            clip_id: "c1".into(),
            value: -1,
            phase: Phase::Revealed,
            prediction_visible: true,
            explains_risk: None,
            time_on_task_ms: Some(4200),
            watched_ms: None,
            supersedes: None,
        };
        let text = serde_json::to_string(&sub).unwrap();
        assert_eq!(
            text,
            r#"{"submission_id":"8c1f0f5e-2b7a-4c3e-9a3d-1f2e3d4c5b6a","clip_id":"c1","value":-1,"phase":"revealed","prediction_visible":true,"time_on_task_ms":4200}"#
        );
        assert_eq!(serde_json::from_str::<Submission>(&text).unwrap(), sub);
    }

    #[test]
    fn a_submission_refuses_unknown_fields_and_phases() {
        let body = |extra: &str| {
            format!(r#"{{"submission_id":"8c1f0f5e-2b7a-4c3e-9a3d-1f2e3d4c5b6a","clip_id":"c","value":1,{extra}}}"#)
        };
        assert!(serde_json::from_str::<Submission>(&body(r#""phase":"blind""#)).is_ok());
        assert!(serde_json::from_str::<Submission>(&body(r#""phase":"later""#)).is_err());
        assert!(serde_json::from_str::<Submission>(&body(r#""phase":"blind","colour":1"#)).is_err());
    }

    #[test]
    fn an_answer_needs_its_three_fields_and_nothing_else() {
        let id = r#""submission_id":"8c1f0f5e-2b7a-4c3e-9a3d-1f2e3d4c5b6a""#;
        let answer: Answer = serde_json::from_str(&format!(r#"{{{id},"clip_id":"c","explains_risk":true}}"#)).unwrap();
        assert!(answer.explains_risk);
        assert!(serde_json::from_str::<Answer>(&format!(r#"{{{id},"clip_id":"c"}}"#)).is_err());
        assert!(
            serde_json::from_str::<Answer>(&format!(r#"{{{id},"clip_id":"c","explains_risk":true,"value":1}}"#))
                .is_err()
        );
    }

    #[test]
    fn phases_round_trip_through_their_stored_names() {
        for p in [Phase::Blind, Phase::Revealed] {
            assert_eq!(Phase::from_name(p.as_str()), Some(p));
            assert_eq!(serde_json::to_string(&p).unwrap(), format!("\"{}\"", p.as_str()));
        }
        assert_eq!(Phase::from_name("Blind"), None);
    }
}
