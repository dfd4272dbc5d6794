//! The bodies and rows of the rating routes: the submission a client posts, the phase, and the
//! stored rating the server answers with (and reports list).

use serde::{Deserialize, Serialize};
use sqlx::Row;
use sqlx::any::AnyRow;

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
}

/// A rating as submitted by the client.
#[derive(Debug, Deserialize)]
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
    #[serde(default)]
    pub explains_risk: Option<bool>,
    /// Client-measured time on task.
    #[serde(default)]
    pub time_on_task_ms: Option<i64>,
    /// The rating this one corrects.
    #[serde(default)]
    pub supersedes: Option<i64>,
}

/// A stored rating.
#[derive(Debug, Clone, Serialize)]
pub struct Rating {
    /// Server id.
    pub id: i64,
    /// Client submission id (UUID).
    pub submission_id: String,
    /// Annotator id.
    pub annotator_id: i64,
    /// Clip id.
    pub clip_id: String,
    /// `blind` or `revealed`.
    pub phase: String,
    /// -2 ..= 2.
    pub value: i64,
    /// Whether the model's prediction was on screen.
    pub prediction_visible: bool,
    /// Answer to "does the highlighted vehicle explain the risk?".
    pub explains_risk: Option<bool>,
    /// Time on task in milliseconds, as measured by the client.
    pub time_on_task_ms: Option<i64>,
    /// The rating this one corrects.
    pub supersedes: Option<i64>,
    /// Server receive time (ms since the epoch).
    pub received_at: i64,
}

/// Columns selected for [`Rating::from_row`].
pub const RATING_COLUMNS: &str = "id, submission_id, annotator_id, clip_id, phase, value, prediction_visible, explains_risk, time_on_task_ms, supersedes, received_at";

impl Rating {
    /// Decodes a row selected with [`RATING_COLUMNS`].
    pub fn from_row(row: &AnyRow) -> Result<Self, sqlx::Error> {
        Ok(Self {
            id: row.try_get(0)?,
            submission_id: row.try_get(1)?,
            annotator_id: row.try_get(2)?,
            clip_id: row.try_get(3)?,
            phase: row.try_get(4)?,
            value: row.try_get(5)?,
            prediction_visible: row.try_get::<i64, _>(6)? != 0,
            explains_risk: row.try_get::<Option<i64>, _>(7)?.map(|v| v != 0),
            time_on_task_ms: row.try_get(8)?,
            supersedes: row.try_get(9)?,
            received_at: row.try_get(10)?,
        })
    }
}
