//! Storing one rating submission inside a group-commit batch (idempotent by client submission id,
//! blind before revealed, corrections by `supersedes`, gold auto-pause).

use axum::http::StatusCode;
use sqlx::{Any, Transaction};

use crate::AppState;
use crate::db::now_ms;
use crate::error::{ApiError, ApiResult};
use crate::ledger::Ledger;
use crate::wire::{RATING_COLUMNS, Rating, Submission, rating_from_row};
use crate::writes::{Deferred, RatingRow};
use scenerisk_core::wire::Phase;

/// Where a rating job writes: the batch's transaction and its late writes.
pub struct Writes<'a> {
    /// The group-commit transaction.
    pub tx: &'a mut Transaction<'static, Any>,
    /// The batch's late writes.
    pub deferred: &'a mut Deferred,
    /// The job's index among the batch's rating jobs (the late write answers it by this index).
    pub job: usize,
}

/// Checks and stores one submission inside the group-commit transaction: the stored rating, or
/// `None` when the rating (a first blind rating of a plain clip) was queued as a late write,
/// whose row the batch answers with after flushing.
pub async fn record(
    state: &AppState,
    writes: Writes<'_>,
    ledger: &mut Ledger,
    annotator: i64,
    campaign_id: i64,
    sub: Submission,
) -> ApiResult<Option<(StatusCode, Rating)>> {
    let Writes { tx, deferred, job } = writes;
    let submission_id = sub.submission_id.hyphenated().to_string();
    let replay = ledger.knows_submission(&state.db().pool, &sub.submission_id).await?;
    let late = !replay
        && sub.phase == Phase::Blind
        && sub.supersedes.is_none()
        && ledger
            .campaign(&state.db().pool, campaign_id)
            .await?
            .first_plain_rating(annotator, &sub.clip_id);
    if !late {
        // Everything below reads what the earlier jobs of the batch wrote.
        deferred.flush(tx).await?;
    }
    if replay {
        let select = format!("SELECT {RATING_COLUMNS} FROM ratings WHERE submission_id = $1");
        let row = sqlx::query(&select).bind(&submission_id).fetch_one(&mut **tx).await?;
        let stored = rating_from_row(&row)?;
        if stored.annotator_id != annotator {
            return Err(ApiError::conflict("submission_id: already used by another annotator"));
        }
        return Ok(Some((StatusCode::OK, stored)));
    }
    let campaign = ledger.campaign(&state.db().pool, campaign_id).await?;
    campaign.refuse_paused(annotator)?;
    let not_assigned = || ApiError::forbidden(format!("clip_id: clip {:?} was not assigned to you", sub.clip_id));
    let clip = *campaign.index.get(&sub.clip_id).ok_or_else(not_assigned)?;
    let assignment = *campaign
        .annotators
        .get(&annotator)
        .and_then(|a| a.assigned.get(&clip))
        .ok_or_else(not_assigned)?;
    // An uncompleted assignment has no blind rating yet (completion is stored with the first one).
    let current = if sub.phase == Phase::Blind && !assignment.completed {
        None
    } else {
        current_rating(&mut **tx, annotator, campaign_id, &sub.clip_id, sub.phase).await?
    };
    match (current, sub.supersedes) {
        (Some(id), Some(s)) if s == id => {}
        (Some(id), _) => {
            return Err(ApiError::conflict(format!(
                "already rated ({} rating {id}); to correct it send `supersedes: {id}`",
                sub.phase.as_str()
            )));
        }
        (None, Some(_)) => {
            return Err(ApiError::invalid(
                "supersedes: there is no earlier rating of this clip and phase to correct",
            ));
        }
        (None, None) => {}
    }
    let now = now_ms();
    if sub.phase == Phase::Revealed
        && current_rating(&mut **tx, annotator, campaign_id, &sub.clip_id, Phase::Blind)
            .await?
            .is_none()
    {
        return Err(ApiError::conflict(
            "rate the clip blind before rating it after the reveal",
        ));
    }
    if sub.phase == Phase::Blind && !assignment.completed && assignment.expires_at <= now {
        campaign.refuse_late_rating(annotator, clip, now)?;
    }
    if late {
        deferred.rating(
            job,
            RatingRow {
                submission_id,
                annotator,
                campaign_id,
                clip_id: sub.clip_id,
                value: sub.value,
                prediction_visible: i64::from(sub.prediction_visible),
                explains_risk: sub.explains_risk.map(i64::from),
                time_on_task_ms: sub.time_on_task_ms,
                watched_ms: sub.watched_ms,
                received_at: now,
            },
        );
        campaign.complete(annotator, clip, sub.value as i8);
        ledger.note_submission(sub.submission_id);
        return Ok(None);
    }
    let row = sqlx::query(&format!(
        "INSERT INTO ratings (submission_id, annotator_id, campaign_id, clip_id, phase, value, prediction_visible, explains_risk, time_on_task_ms, supersedes, received_at, watched_ms) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12) RETURNING {RATING_COLUMNS}"
    ))
    .bind(&submission_id)
    .bind(annotator)
    .bind(campaign_id)
    .bind(&sub.clip_id)
    .bind(sub.phase.as_str())
    .bind(sub.value)
    .bind(i64::from(sub.prediction_visible))
    .bind(sub.explains_risk.map(i64::from))
    .bind(sub.time_on_task_ms)
    .bind(sub.supersedes)
    .bind(now)
    .bind(sub.watched_ms)
    .fetch_one(&mut **tx)
    .await?;
    if sub.phase == Phase::Blind && !assignment.completed {
        sqlx::query(
            "UPDATE assignments SET completed_at = $1 WHERE annotator_id = $2 AND campaign_id = $3 AND clip_id = $4",
        )
        .bind(now)
        .bind(annotator)
        .bind(campaign_id)
        .bind(&sub.clip_id)
        .execute(&mut **tx)
        .await?;
        campaign.complete(annotator, clip, sub.value as i8);
    } else if sub.phase == Phase::Blind {
        campaign.correct(annotator, clip, sub.value as i8);
    }
    if campaign.clips[clip].gold && crate::gold::should_pause(tx, &campaign.campaign, annotator).await? {
        sqlx::query("UPDATE annotators SET paused = 1 WHERE id = $1")
            .bind(annotator)
            .execute(&mut **tx)
            .await?;
        if let Some(a) = campaign.annotators.get_mut(&annotator) {
            a.paused = true;
        }
    }
    ledger.note_submission(sub.submission_id);
    Ok(Some((StatusCode::CREATED, rating_from_row(&row)?)))
}

/// The id of the annotator's current (not superseded) rating of a clip in a phase.
pub(crate) async fn current_rating<'e>(
    exec: impl sqlx::Executor<'e, Database = Any>,

    annotator: i64,
    campaign_id: i64,
    clip_id: &str,
    phase: Phase,
) -> ApiResult<Option<i64>> {
    Ok(sqlx::query_scalar(
        "SELECT r.id FROM ratings r WHERE r.annotator_id = $1 AND r.campaign_id = $2 AND r.clip_id = $3 AND r.phase = $4 \
         AND NOT EXISTS (SELECT 1 FROM ratings s WHERE s.supersedes = r.id)",
    )
    .bind(annotator)
    .bind(campaign_id)
    .bind(clip_id)
    .bind(phase.as_str())
    .fetch_optional(exec)
    .await?)
}
