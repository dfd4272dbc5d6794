//! `GET /api/v1/next`: fair assignment with leases and interleaved gold clips.
//!
//! Rules (see `ledger::CampaignState::choose`), applied under the write lock so concurrent requests
//! cannot over-fill a clip:
//! 1. An annotator holds at most `ledger::MAX_OPEN_LEASES` open leases (current clip + prefetched
//!    one); an open lease not listed in `?skip=` is handed out again.
//! 2. Assignment number `seq` is a gold turn when `seq < 3`, or when the annotator's seeded hash of
//!    `seq` falls below the campaign's gold rate; gold clips are given in the annotator's order.
//! 3. Otherwise the candidates are non-gold clips the annotator never had whose completed blind
//!    ratings plus open leases are below the overlap k; the clip closest to completion wins, ties
//!    in the annotator's seeded random order.

use std::sync::Arc;

use axum::Json;
use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use serde_json::json;
use sqlx::Row;

use crate::AppState;
use crate::auth::Caller;
use crate::commit::{self, Job, Outcome};
use crate::db::now_ms;
use crate::error::{ApiError, ApiQuery, ApiResult};
use crate::ledger::{Assignment, Choice, Ledger};
use crate::writes::{Deferred, LeaseRow};

/// Query of `GET next`: clip ids the client already has (comma-separated).
#[derive(Deserialize, Default)]
pub struct NextQuery {
    #[serde(default)]
    skip: String,
}

/// A stable 64-bit mix of the annotator's seed and a key (FNV-1a then SplitMix64 finaliser).
pub fn seeded_rank(seed: i64, key: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325 ^ seed as u64;
    for b in key.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^ (h >> 31)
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
    let Outcome::Next(leased) = commit::run(
        &state,
        Job::Next {
            annotator,
            campaign_id,
            skip,
        },
    )
    .await?
    else {
        unreachable!("a Next job answers with Outcome::Next")
    };
    let Some((clip_id, expires_at)) = leased else {
        return Ok(
            Json(json!({"done": true, "message": "no clip needs your rating right now; thank you"})).into_response(),
        );
    };
    let view = clip_view(&state, campaign_id, clip_id).await?;
    // The stored annotator view is spliced in as is (it was written by `Clip::to_json_line`).
    let head =
        json!({"done": false, "clip_id": view.clip_id, "media_url": view.media_url, "lease_expires_at": expires_at})
            .to_string();
    let body = format!("{},\"clip\":{}}}", &head[..head.len() - 1], view.public_json);
    Ok(([(header::CONTENT_TYPE, "application/json")], body).into_response())
}

/// What `next` sends of a clip: the annotator view stored at import, and the media URL.
#[derive(Clone)]
pub struct ClipView {
    clip_id: Arc<str>,
    public_json: Arc<str>,
    media_url: Option<Arc<str>>,
}

/// The clip's annotator view, from [`AppState::clip_views`] or else the database.
async fn clip_view(state: &AppState, campaign_id: i64, clip_id: String) -> ApiResult<ClipView> {
    let key = (campaign_id, clip_id);
    if let Some(view) = state.clip_views().get(&key) {
        return Ok(view.clone());
    }
    let row = sqlx::query("SELECT public_json, media_url FROM clips WHERE campaign_id = $1 AND clip_id = $2")
        .bind(campaign_id)
        .bind(&key.1)
        .fetch_one(&state.db().pool)
        .await?;
    let view = ClipView {
        clip_id: key.1.as_str().into(),
        public_json: row.try_get::<String, _>(0)?.into(),
        media_url: row.try_get::<Option<String>, _>(1)?.map(Into::into),
    };
    state.clip_views().put(key, view.clone());
    Ok(view)
}

/// Chooses and (if new) records the annotator's next clip inside the group-commit transaction;
/// `None` when nothing is left to rate.
pub async fn lease(
    state: &AppState,
    deferred: &mut Deferred,
    ledger: &mut Ledger,
    annotator: i64,
    campaign_id: i64,
    skip: &[String],
) -> ApiResult<Option<(String, i64)>> {
    let campaign = ledger.campaign(&state.db().pool, campaign_id).await?;
    campaign.refuse_paused(annotator)?;
    let now = now_ms();
    let skip: Vec<&str> = skip.iter().map(String::as_str).collect();
    let (clip, expires_at) = match campaign.choose(annotator, now, &skip) {
        Choice::Existing(clip, expires) => (clip, expires),
        Choice::TooManyLeases => {
            return Err(ApiError::conflict(
                "rate or release the clips you hold before asking for more",
            ));
        }
        Choice::Done => return Ok(None),
        Choice::New(clip) => {
            let seq = campaign
                .annotators
                .get(&annotator)
                .map_or(0, |a| a.assigned.len() as i64);
            // Saturating: a lease can never wrap into the past (the bound on `lease_seconds` is checked at
            // creation, but rows may predate it).
            let expires_at = now.saturating_add(campaign.campaign.lease_seconds.saturating_mul(1000));
            deferred.lease(LeaseRow {
                annotator,
                campaign_id,
                clip_id: campaign.clips[clip].clip_id.clone(),
                seq,
                issued_at: now,
                expires_at,
            });
            campaign.record_assignment(
                annotator,
                clip,
                Assignment {
                    seq,
                    expires_at,
                    completed: false,
                },
            );
            (clip, expires_at)
        }
    };
    Ok(Some((campaign.clips[clip].clip_id.clone(), expires_at)))
}
