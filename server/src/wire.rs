//! The rating routes' types (core's `wire`, shared with the web app) and the stored rating's row.

use scenerisk_core::wire::Phase;
pub use scenerisk_core::wire::{Answer, Rating, Submission};
use sqlx::Row;
use sqlx::any::AnyRow;

/// Columns selected for [`rating_from_row`].
pub const RATING_COLUMNS: &str = "id, submission_id, annotator_id, clip_id, phase, value, prediction_visible, explains_risk, time_on_task_ms, supersedes, received_at, watched_ms";

/// [`RATING_COLUMNS`] of `ratings r` as the exports select them: a blind row's `explains_risk`
/// is the latest answer its annotator gave for the clip (`answers`) when the row has none.
pub const EXPORTED_RATING_COLUMNS: &str = "r.id, r.submission_id, r.annotator_id, r.clip_id, r.phase, r.value, \
     r.prediction_visible, COALESCE(r.explains_risk, CASE WHEN r.phase = 'blind' THEN (SELECT a.explains_risk \
     FROM answers a WHERE a.campaign_id = r.campaign_id AND a.clip_id = r.clip_id AND a.annotator_id = r.annotator_id \
     ORDER BY a.id DESC LIMIT 1) END), r.time_on_task_ms, r.supersedes, r.received_at, r.watched_ms";

/// Decodes a row selected with [`RATING_COLUMNS`].
pub fn rating_from_row(row: &AnyRow) -> Result<Rating, sqlx::Error> {
    let phase: String = row.try_get(4)?;
    Ok(Rating {
        id: row.try_get(0)?,
        submission_id: row.try_get(1)?,
        annotator_id: row.try_get(2)?,
        clip_id: row.try_get(3)?,
        phase: Phase::from_name(&phase)
            .ok_or_else(|| sqlx::Error::Decode(format!("unknown phase {phase:?}").into()))?,
        value: row.try_get(5)?,
        prediction_visible: row.try_get::<i64, _>(6)? != 0,
        explains_risk: row.try_get::<Option<i64>, _>(7)?.map(|v| v != 0),
        time_on_task_ms: row.try_get(8)?,
        supersedes: row.try_get(9)?,
        received_at: row.try_get(10)?,
        watched_ms: row.try_get(11)?,
    })
}

/// A stored answer, as `POST /api/v1/answers` returns it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, sqlx::FromRow)]
pub struct StoredAnswer {
    /// Server id.
    pub id: i64,
    /// Client submission id (UUID).
    pub submission_id: String,
    /// Annotator id.
    pub annotator_id: i64,
    /// Clip id.
    pub clip_id: String,
    /// The answer.
    #[sqlx(try_from = "crate::db::IntFlag")]
    pub explains_risk: bool,
    /// Server receive time (ms since the epoch).
    pub received_at: i64,
}
