//! The annotator's routes: `GET next`, `POST ratings` and `POST answers` (all through the group
//! commit) and `GET clips/{id}/prediction` (the reveal, once the blind rating is stored).

use std::sync::Arc;

use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use serde_json::Value;
use serde_json::value::RawValue;

use crate::auth::Caller;
use crate::campaigns::check_text;
use crate::clips::MAX_CLIP_ID_CHARS;
use crate::error::{ApiError, ApiJson, ApiPath, ApiQuery, ApiResult};
use crate::wire::{Answer, Rating, StoredAnswer, Submission};
use crate::{AppState, commit, ratings};
use scenerisk_core::wire::{Next, NextClip, NothingLeft, Phase};

/// Query of `GET next`: clip ids the client already has (comma-separated).
#[derive(Deserialize, Default)]
pub struct NextQuery {
    #[serde(default)]
    skip: String,
}

/// `GET /api/v1/next?skip=a,b` (annotator).
pub async fn next(
    State(state): State<AppState>,
    caller: Caller,
    ApiQuery(query): ApiQuery<NextQuery>,
) -> ApiResult<Response> {
    let (annotator, campaign_id) = caller.annotator()?;
    let skip = query
        .skip
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::to_owned)
        .collect();
    let Some((clip_id, expires_at)) = commit::next(&state, annotator, campaign_id, skip).await? else {
        let (study, message) = crate::participant::nothing_left(&state, annotator, campaign_id).await?;
        let message = message.unwrap_or_else(|| "no clip needs your rating right now; thank you".into());
        let nothing = NothingLeft {
            done: true,
            state: study,
            message,
        };
        return Ok(Json(Next::<&RawValue>::Done(nothing)).into_response());
    };
    let view = clip_view(&state, campaign_id, clip_id).await?;
    // The stored annotator view goes out as `Clip::to_json_line` wrote it at import (checked as
    // JSON once, when it entered the cache).
    let body = Next::Clip(NextClip {
        done: false,
        clip_id: view.clip_id.to_string(),
        media_url: view.media_url.as_deref().map(str::to_owned),
        has_prediction: view.has_prediction,
        lease_expires_at: expires_at,
        clip: &*view.public_json,
    });
    Ok(Json(body).into_response())
}

/// What `next` sends of a clip: the annotator view stored at import, the media URL and whether
/// a prediction is stored (so the reveal asks for it only then).
#[derive(Clone)]
pub struct ClipView {
    clip_id: Arc<str>,
    public_json: Arc<RawValue>,
    media_url: Option<Arc<str>>,
    has_prediction: bool,
}

/// The clip's annotator view, from [`AppState::clip_views`] or else the database.
async fn clip_view(state: &AppState, campaign_id: i64, clip_id: String) -> ApiResult<ClipView> {
    let key = (campaign_id, clip_id);
    if let Some(view) = state.clip_views().get(&key) {
        return Ok(view.clone());
    }
    let (public_json, media_url, has_prediction): (String, Option<String>, i64) = sqlx::query_as(
        "SELECT public_json, media_url, CASE WHEN prediction_json IS NULL THEN 0 ELSE 1 END \
         FROM clips WHERE campaign_id = $1 AND clip_id = $2",
    )
    .bind(campaign_id)
    .bind(&key.1)
    .fetch_one(&state.db().pool)
    .await?;
    let view = ClipView {
        clip_id: key.1.as_str().into(),
        public_json: RawValue::from_string(public_json)
            .map_err(|e| sqlx::Error::Decode(format!("clips.public_json of {:?}: {e}", key.1).into()))?
            .into(),
        media_url: media_url.map(Into::into),
        has_prediction: has_prediction != 0,
    };
    state.clip_views().put(key, view.clone());
    Ok(view)
}

/// Longest time on task a rating may report: a day (an annotator may leave a clip open for lunch).
pub const MAX_TIME_ON_TASK_MS: i64 = 24 * 3600 * 1000;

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
    for (field, value) in [("time_on_task_ms", sub.time_on_task_ms), ("watched_ms", sub.watched_ms)] {
        if let Some(t) = value.filter(|t| !(0..=MAX_TIME_ON_TASK_MS).contains(t)) {
            return Err(ApiError::invalid(format!(
                "{field}: must be in 0..={MAX_TIME_ON_TASK_MS} (a day), got {t}"
            )));
        }
    }
    let (status, rating) = commit::rate(&state, annotator, campaign_id, sub).await?;
    Ok((status, Json(rating)))
}

/// `POST /api/v1/answers` (annotator): the reveal's yes/no, stored the moment it is given; 201
/// with the new row, or 200 with the stored row when the submission id was seen before.
pub async fn answer(
    State(state): State<AppState>,
    caller: Caller,
    ApiJson(answer): ApiJson<Answer>,
) -> ApiResult<(StatusCode, Json<StoredAnswer>)> {
    let (annotator, campaign_id) = caller.annotator()?;
    if answer.submission_id.is_nil() {
        return Err(ApiError::invalid(
            "submission_id: the nil UUID is not a submission id; send a random (v4) UUID",
        ));
    }
    check_text("clip_id", &answer.clip_id, MAX_CLIP_ID_CHARS)?;
    let (status, stored) = commit::answer(&state, annotator, campaign_id, answer).await?;
    Ok((status, Json(stored)))
}

/// `GET /api/v1/clips/{clip_id}/prediction`: the model's prediction and attention; for an
/// annotator only once its blind rating of the clip is stored.
pub async fn prediction(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(clip_id): ApiPath<String>,
) -> ApiResult<Json<Value>> {
    let (annotator, campaign_id) = caller.annotator()?;
    check_text("clip_id", &clip_id, MAX_CLIP_ID_CHARS)?;
    if ratings::current_rating(&state.db().pool, annotator, campaign_id, &clip_id, Phase::Blind)
        .await?
        .is_none()
    {
        return Err(ApiError::forbidden(
            "rate the clip first: the prediction is revealed after your blind rating",
        ));
    }
    let json: Option<String> =
        sqlx::query_scalar("SELECT prediction_json FROM clips WHERE campaign_id = $1 AND clip_id = $2")
            .bind(campaign_id)
            .bind(&clip_id)
            .fetch_optional(&state.db().pool)
            .await?
            .ok_or_else(|| ApiError::not_found(format!("no clip {clip_id:?}")))?;
    let json = json.ok_or_else(|| ApiError::not_found("no model prediction for this clip yet"))?;
    Ok(Json(serde_json::from_str(&json).unwrap_or(Value::Null)))
}
