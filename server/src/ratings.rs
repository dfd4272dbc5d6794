//! Rating submissions (idempotent by client submission id) and the post-rating reveal.

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use sqlx::Row;
use sqlx::any::AnyRow;

use sqlx::{Any, Transaction};

use crate::AppState;
use crate::auth::Caller;
use crate::commit::{self, Job, Outcome};
use crate::db::now_ms;
use crate::error::{ApiError, ApiJson, ApiPath, ApiResult};
use crate::ledger::Ledger;
use crate::writes::{Deferred, RatingRow};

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
    fn as_str(self) -> &'static str {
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
    submission_id: uuid::Uuid,
    clip_id: String,
    value: i64,
    phase: Phase,
    #[serde(default)]
    prediction_visible: bool,
    #[serde(default)]
    explains_risk: Option<bool>,
    #[serde(default)]
    time_on_task_ms: Option<i64>,
    #[serde(default)]
    supersedes: Option<i64>,
}

impl Submission {
    /// The client's submission id.
    pub fn submission_id(&self) -> uuid::Uuid {
        self.submission_id
    }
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

/// `POST /api/v1/ratings` (annotator): 201 with the new row, or 200 with the stored row when the
/// submission id was seen before (safe to retry). Acknowledged only once committed.
pub async fn submit(
    State(state): State<AppState>,
    caller: Caller,
    ApiJson(sub): ApiJson<Submission>,
) -> ApiResult<(StatusCode, Json<Rating>)> {
    let (annotator, campaign_id) = caller.annotator()?;
    if !(-2..=2).contains(&sub.value) {
        return Err(ApiError::invalid(format!(
            "value: must be an integer in -2..=2, got {}",
            sub.value
        )));
    }
    if sub.submission_id.is_nil() {
        return Err(ApiError::invalid(
            "submission_id: the nil UUID is not a submission id; send a random (v4) UUID",
        ));
    }
    if sub.time_on_task_ms.is_some_and(|t| t < 0) {
        return Err(ApiError::invalid("time_on_task_ms: must be >= 0"));
    }
    let job = Job::Rate {
        annotator,
        campaign_id,
        submission: Box::new(sub),
    };
    let Outcome::Rate(status, rating) = commit::run(&state, job).await? else {
        unreachable!("a Rate job answers with Outcome::Rate")
    };
    Ok((status, Json(*rating)))
}

/// Where a rating job writes: the batch's transaction and its late writes.
pub struct Writes<'a> {
    /// The group-commit transaction.
    pub tx: &'a mut Transaction<'static, Any>,
    /// The batch's late writes.
    pub deferred: &'a mut Deferred,
    /// The job's index in the batch.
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
        let stored = Rating::from_row(&row)?;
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
    if sub.phase == Phase::Blind
        && !assignment.completed
        && assignment.expires_at <= now
        && campaign.clips[clip].done >= campaign.campaign.overlap
    {
        return Err(ApiError::conflict(
            "your lease on this clip expired and it already has enough ratings; please take the next clip",
        ));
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
                received_at: now,
            },
        );
        campaign.complete(annotator, clip);
        ledger.note_submission(sub.submission_id);
        return Ok(None);
    }
    let row = sqlx::query(&format!(
        "INSERT INTO ratings (submission_id, annotator_id, campaign_id, clip_id, phase, value, prediction_visible, explains_risk, time_on_task_ms, supersedes, received_at) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11) RETURNING {RATING_COLUMNS}"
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
        campaign.complete(annotator, clip);
    }
    if campaign.clips[clip].gold && crate::gold::should_pause(&mut **tx, &campaign.campaign, annotator).await? {
        sqlx::query("UPDATE annotators SET paused = 1 WHERE id = $1")
            .bind(annotator)
            .execute(&mut **tx)
            .await?;
        if let Some(a) = campaign.annotators.get_mut(&annotator) {
            a.paused = true;
        }
    }
    ledger.note_submission(sub.submission_id);
    Ok(Some((StatusCode::CREATED, Rating::from_row(&row)?)))
}

/// The id of the annotator's current (not superseded) rating of a clip in a phase.
async fn current_rating<'e>(
    exec: impl sqlx::Executor<'e, Database = Any>,

    annotator: i64,
    campaign_id: i64,
    clip_id: &str,
    phase: Phase,
) -> ApiResult<Option<i64>> {
    let row = sqlx::query(
        "SELECT r.id FROM ratings r WHERE r.annotator_id = $1 AND r.campaign_id = $2 AND r.clip_id = $3 AND r.phase = $4 \
         AND NOT EXISTS (SELECT 1 FROM ratings s WHERE s.supersedes = r.id)",
    )
    .bind(annotator)
    .bind(campaign_id)
    .bind(clip_id)
    .bind(phase.as_str())
    .fetch_optional(exec)
    .await?;
    Ok(row.map(|r| r.try_get(0)).transpose()?)
}

/// `GET /api/v1/clips/{clip_id}/prediction`: the model's prediction and attention; for an
/// annotator only once its blind rating of the clip is stored.
pub async fn prediction(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(clip_id): ApiPath<String>,
) -> ApiResult<Json<Value>> {
    let (annotator, campaign_id) = caller.annotator()?;
    if current_rating(&state.db().pool, annotator, campaign_id, &clip_id, Phase::Blind)
        .await?
        .is_none()
    {
        return Err(ApiError::forbidden(
            "rate the clip first: the prediction is revealed after your blind rating",
        ));
    }
    let row = sqlx::query("SELECT prediction_json FROM clips WHERE campaign_id = $1 AND clip_id = $2")
        .bind(campaign_id)
        .bind(&clip_id)
        .fetch_optional(&state.db().pool)
        .await?
        .ok_or_else(|| ApiError::not_found(format!("no clip {clip_id:?}")))?;
    let json: Option<String> = row.try_get(0)?;
    let json = json.ok_or_else(|| ApiError::not_found("no model prediction for this clip yet"))?;
    Ok(Json(serde_json::from_str(&json).unwrap_or(Value::Null)))
}
