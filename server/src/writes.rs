//! Writes that a group-commit batch can send late: new leases and first blind ratings, which no
//! later read of the same batch needs unless it flushes them first. They go to the database as a
//! few multi-row statements per batch instead of two or three statements per request.

use sqlx::{Any, Transaction};

use crate::wire::{RATING_COLUMNS, Rating, rating_from_row};

/// Rows per multi-row statement (SQLite allows 32,766 bound values; 11 per rating).
const CHUNK: usize = 256;

/// A lease to insert into `assignments`.
pub struct LeaseRow {
    /// Annotator id.
    pub annotator: i64,
    /// Campaign id.
    pub campaign_id: i64,
    /// Clip id.
    pub clip_id: String,
    /// Position in the annotator's sequence.
    pub seq: i64,
    /// Issue time (ms since the epoch).
    pub issued_at: i64,
    /// Lease expiry (ms since the epoch).
    pub expires_at: i64,
}

/// A first blind rating to insert into `ratings`; it also completes its assignment.
pub struct RatingRow {
    /// Client submission id (hyphenated UUID).
    pub submission_id: String,
    /// Annotator id.
    pub annotator: i64,
    /// Campaign id.
    pub campaign_id: i64,
    /// Clip id.
    pub clip_id: String,
    /// -2 ..= 2.
    pub value: i64,
    /// Whether the model's prediction was on screen (0/1).
    pub prediction_visible: i64,
    /// Answer to "does the highlighted vehicle explain the risk?" (0/1).
    pub explains_risk: Option<i64>,
    /// Client-measured time on task.
    pub time_on_task_ms: Option<i64>,
    /// Client-measured time the clip played.
    pub watched_ms: Option<i64>,
    /// Server receive time (ms since the epoch).
    pub received_at: i64,
}

/// The late writes of one batch, and the ratings already flushed (with their job index).
#[derive(Default)]
pub struct Deferred {
    leases: Vec<LeaseRow>,
    ratings: Vec<(usize, RatingRow)>,
    /// Stored ratings of flushed jobs, by job index in the batch.
    pub stored: Vec<(usize, Rating)>,
}

impl Deferred {
    /// Queues a lease.
    pub fn lease(&mut self, row: LeaseRow) {
        self.leases.push(row);
    }

    /// Queues job `job`'s blind rating.
    pub fn rating(&mut self, job: usize, row: RatingRow) {
        self.ratings.push((job, row));
    }

    /// Sends every queued write inside `tx`: leases, then ratings, then the completions.
    pub async fn flush(&mut self, tx: &mut Transaction<'static, Any>) -> Result<(), sqlx::Error> {
        for chunk in std::mem::take(&mut self.leases).chunks(CHUNK) {
            let sql = format!(
                "INSERT INTO assignments (annotator_id, campaign_id, clip_id, seq, issued_at, expires_at) VALUES {}",
                placeholders(chunk.len(), 6)
            );
            let mut query = sqlx::query(&sql);
            for r in chunk {
                query = query
                    .bind(r.annotator)
                    .bind(r.campaign_id)
                    .bind(r.clip_id.clone())
                    .bind(r.seq)
                    .bind(r.issued_at)
                    .bind(r.expires_at);
            }
            query.execute(&mut **tx).await?;
        }
        for chunk in std::mem::take(&mut self.ratings).chunks(CHUNK) {
            self.stored.extend(insert_ratings(tx, chunk).await?);
            complete_assignments(tx, chunk).await?;
        }
        Ok(())
    }
}

/// Inserts `rows` and returns the stored ratings with their job indices.
async fn insert_ratings(
    tx: &mut Transaction<'static, Any>,
    rows: &[(usize, RatingRow)],
) -> Result<Vec<(usize, Rating)>, sqlx::Error> {
    let sql = format!(
        "INSERT INTO ratings (submission_id, annotator_id, campaign_id, clip_id, phase, value, prediction_visible, explains_risk, time_on_task_ms, watched_ms, received_at) \
         VALUES {} RETURNING {RATING_COLUMNS}",
        placeholders(rows.len(), 11)
    );
    let mut query = sqlx::query(&sql);
    for (_, r) in rows {
        query = query
            .bind(r.submission_id.clone())
            .bind(r.annotator)
            .bind(r.campaign_id)
            .bind(r.clip_id.clone())
            .bind("blind")
            .bind(r.value)
            .bind(r.prediction_visible)
            .bind(r.explains_risk)
            .bind(r.time_on_task_ms)
            .bind(r.watched_ms)
            .bind(r.received_at);
    }
    let stored = query.fetch_all(&mut **tx).await?;
    let mut by_submission = std::collections::HashMap::with_capacity(stored.len());
    for row in &stored {
        let rating = rating_from_row(row)?;
        by_submission.insert(rating.submission_id.clone(), rating);
    }
    rows.iter()
        .map(|(job, r)| {
            by_submission
                .remove(&r.submission_id)
                .map(|rating| (*job, rating))
                .ok_or_else(|| sqlx::Error::Protocol(format!("rating {} was not returned", r.submission_id)))
        })
        .collect()
}

/// Marks the assignments of `rows` completed at their blind ratings' receive times.
async fn complete_assignments(
    tx: &mut Transaction<'static, Any>,
    rows: &[(usize, RatingRow)],
) -> Result<(), sqlx::Error> {
    let sql = format!(
        "UPDATE assignments SET completed_at = (SELECT r.received_at FROM ratings r \
         WHERE r.annotator_id = assignments.annotator_id AND r.campaign_id = assignments.campaign_id \
         AND r.clip_id = assignments.clip_id AND r.phase = 'blind' AND r.supersedes IS NULL) \
         WHERE (annotator_id, campaign_id, clip_id) IN (VALUES {})",
        placeholders(rows.len(), 3)
    );
    let mut query = sqlx::query(&sql);
    for (_, r) in rows {
        query = query.bind(r.annotator).bind(r.campaign_id).bind(r.clip_id.clone());
    }
    query.execute(&mut **tx).await?;
    Ok(())
}

/// `($1, $2), ($3, $4)`-style placeholders for `rows` rows of `columns` values.
fn placeholders(rows: usize, columns: usize) -> String {
    (0..rows)
        .map(|r| {
            let row: Vec<String> = (1..=columns).map(|c| format!("${}", r * columns + c)).collect();
            format!("({})", row.join(", "))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placeholders_number_rows_then_columns() {
        assert_eq!(placeholders(2, 3), "($1, $2, $3), ($4, $5, $6)");
    }
}
