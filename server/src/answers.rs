//! Storing the reveal's answer ("does the ringed vehicle explain the risk?") inside a
//! group-commit batch: idempotent by client submission id, only after the clip's blind rating.

use axum::http::StatusCode;
use sqlx::{Any, Transaction};

use crate::db::now_ms;
use crate::error::{ApiError, ApiResult};
use crate::ratings::current_rating;
use crate::wire::{Answer, StoredAnswer};
use crate::writes::Deferred;
use scenerisk_core::wire::Phase;

/// Columns selected for a [`StoredAnswer`].
const ANSWER_COLUMNS: &str = "id, submission_id, annotator_id, clip_id, explains_risk, received_at";

/// Checks and stores one answer in the batch's transaction `tx` (after flushing the batch's
/// late writes, `deferred`): 201 with the new row, or 200 with the
/// stored one when the submission id was seen before.
pub async fn record(
    tx: &mut Transaction<'static, Any>,
    deferred: &mut Deferred,
    annotator: i64,
    campaign_id: i64,
    answer: Answer,
) -> ApiResult<(StatusCode, StoredAnswer)> {
    // The blind rating it follows may be a late write of this very batch.
    deferred.flush(tx).await?;
    let submission_id = answer.submission_id.hyphenated().to_string();
    let select = format!("SELECT {ANSWER_COLUMNS} FROM answers WHERE submission_id = $1");
    if let Some(stored) = sqlx::query_as::<_, StoredAnswer>(&select)
        .bind(&submission_id)
        .fetch_optional(&mut **tx)
        .await?
    {
        if stored.annotator_id != annotator {
            return Err(ApiError::conflict("submission_id: already used by another annotator"));
        }
        return Ok((StatusCode::OK, stored));
    }
    if current_rating(&mut **tx, annotator, campaign_id, &answer.clip_id, Phase::Blind)
        .await?
        .is_none()
    {
        return Err(ApiError::conflict(
            "rate the clip blind before answering the question of its reveal",
        ));
    }
    let stored = sqlx::query_as(&format!(
        "INSERT INTO answers (submission_id, annotator_id, campaign_id, clip_id, explains_risk, received_at) \
         VALUES ($1, $2, $3, $4, $5, $6) RETURNING {ANSWER_COLUMNS}"
    ))
    .bind(&submission_id)
    .bind(annotator)
    .bind(campaign_id)
    .bind(&answer.clip_id)
    .bind(i64::from(answer.explains_risk))
    .bind(now_ms())
    .fetch_one(&mut **tx)
    .await?;
    Ok((StatusCode::CREATED, stored))
}
