//! The rating routes' types (core's `wire`, shared with the web app) and the stored rating's row.

use scenerisk_core::wire::Phase;
pub use scenerisk_core::wire::{Rating, Submission};
use sqlx::Row;
use sqlx::any::AnyRow;

/// Columns selected for [`rating_from_row`].
pub const RATING_COLUMNS: &str = "id, submission_id, annotator_id, clip_id, phase, value, prediction_visible, explains_risk, time_on_task_ms, supersedes, received_at";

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
    })
}
