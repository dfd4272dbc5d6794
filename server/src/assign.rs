//! `GET /api/v1/next`: fair assignment with leases and interleaved gold clips.
//!
//! Rules, applied under the server's write lock so concurrent requests cannot over-fill a clip:
//! 1. An annotator holds at most [`MAX_OPEN_LEASES`] open leases (current clip + prefetched one);
//!    an open lease not listed in `?skip=` is handed out again.
//! 2. Assignment number `seq` is a gold turn when `seq < 3`, or when the annotator's seeded hash of
//!    `seq` falls below the campaign's gold rate; gold clips are given in the annotator's order.
//! 3. Otherwise the candidates are non-gold clips the annotator never had whose completed blind
//!    ratings plus other annotators' open leases are below the overlap k; the clip closest to
//!    completion wins, ties in the annotator's seeded random order.

use axum::Json;
use axum::extract::State;
use serde::Deserialize;
use serde_json::{Value, json};
use sqlx::Row;

use crate::AppState;
use crate::auth::Caller;
use crate::campaigns::load;
use crate::db::now_ms;
use crate::error::{ApiError, ApiQuery, ApiResult};

/// Leases an annotator may hold at once.
pub const MAX_OPEN_LEASES: i64 = 2;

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

/// The clip as an annotator sees it: no labels, ratings, scores or metrics.
pub fn annotator_view(clip_json: &str) -> Value {
    let mut clip: Value = serde_json::from_str(clip_json).unwrap_or(Value::Null);
    if let Some(obj) = clip.as_object_mut() {
        for key in ["label", "risk_score", "ratings", "metrics"] {
            obj.remove(key);
        }
    }
    clip
}

/// `GET /api/v1/next?skip=a,b` (annotator).
pub async fn next(
    State(state): State<AppState>,
    caller: Caller,
    ApiQuery(query): ApiQuery<NextQuery>,
) -> ApiResult<Json<Value>> {
    let (annotator, campaign_id) = caller.annotator()?;
    let campaign = load(&state, campaign_id).await?;
    let skip: Vec<&str> = query.skip.split(',').map(str::trim).filter(|s| !s.is_empty()).collect();
    let _write = state.write_lock().await;
    let pool = &state.db().pool;
    let now = now_ms();
    let who = sqlx::query("SELECT seed, paused FROM annotators WHERE id = $1")
        .bind(annotator)
        .fetch_one(pool)
        .await?;
    let (seed, paused): (i64, i64) = (who.try_get(0)?, who.try_get(1)?);
    if paused != 0 {
        return Err(ApiError::forbidden(
            "paused: your gold score is below the campaign's threshold; contact the campaign owner",
        ));
    }
    let open = sqlx::query(
        "SELECT clip_id, expires_at FROM assignments WHERE annotator_id = $1 AND completed_at IS NULL AND expires_at > $2 ORDER BY seq",
    )
    .bind(annotator)
    .bind(now)
    .fetch_all(pool)
    .await?;
    for row in &open {
        let clip_id: String = row.try_get(0)?;
        if !skip.contains(&clip_id.as_str()) {
            return respond(&state, campaign_id, &clip_id, row.try_get(1)?).await;
        }
    }
    if open.len() as i64 >= MAX_OPEN_LEASES {
        return Err(ApiError::conflict(
            "rate or release the clips you hold before asking for more",
        ));
    }
    let seq: i64 = sqlx::query("SELECT COUNT(*) FROM assignments WHERE annotator_id = $1")
        .bind(annotator)
        .fetch_one(pool)
        .await?
        .try_get(0)?;
    let gold_turn =
        seq < 3 || (seeded_rank(seed, &format!("gold-turn-{seq}")) % 10_000) < (campaign.gold_rate * 10_000.0) as u64;
    let unseen = "NOT EXISTS (SELECT 1 FROM assignments a WHERE a.annotator_id = $2 AND a.campaign_id = c.campaign_id AND a.clip_id = c.clip_id)";
    let mut choice = None;
    if gold_turn {
        let golds = sqlx::query(&format!(
            "SELECT c.clip_id FROM clips c WHERE c.campaign_id = $1 AND c.gold_value IS NOT NULL AND {unseen}"
        ))
        .bind(campaign_id)
        .bind(annotator)
        .fetch_all(pool)
        .await?;
        let ids: Vec<String> = golds.iter().map(|r| r.try_get(0)).collect::<Result<_, _>>()?;
        choice = ids.into_iter().min_by_key(|id| seeded_rank(seed, id));
    }
    if choice.is_none() {
        let rows = sqlx::query(&format!(
            "SELECT c.clip_id, \
               (SELECT COUNT(*) FROM assignments a WHERE a.campaign_id = c.campaign_id AND a.clip_id = c.clip_id AND a.completed_at IS NOT NULL), \
               (SELECT COUNT(*) FROM assignments a WHERE a.campaign_id = c.campaign_id AND a.clip_id = c.clip_id AND a.completed_at IS NULL AND a.expires_at > $3) \
             FROM clips c WHERE c.campaign_id = $1 AND c.gold_value IS NULL AND {unseen}"
        ))
        .bind(campaign_id)
        .bind(annotator)
        .bind(now)
        .fetch_all(pool)
        .await?;
        let mut best: Option<(i64, u64, String)> = None;
        for row in rows {
            let (clip_id, done, leased): (String, i64, i64) = (row.try_get(0)?, row.try_get(1)?, row.try_get(2)?);
            if done + leased >= campaign.overlap {
                continue;
            }
            let key = (-done, seeded_rank(seed, &clip_id), clip_id);
            if best.as_ref().is_none_or(|b| key < *b) {
                best = Some(key);
            }
        }
        choice = best.map(|(_, _, id)| id);
    }
    let Some(clip_id) = choice else {
        return Ok(Json(
            json!({"done": true, "message": "no clip needs your rating right now; thank you"}),
        ));
    };
    let expires = now + campaign.lease_seconds * 1000;
    sqlx::query("INSERT INTO assignments (annotator_id, campaign_id, clip_id, seq, issued_at, expires_at) VALUES ($1, $2, $3, $4, $5, $6)")
        .bind(annotator)
        .bind(campaign_id)
        .bind(&clip_id)
        .bind(seq)
        .bind(now)
        .bind(expires)
        .execute(pool)
        .await?;
    respond(&state, campaign_id, &clip_id, expires).await
}

/// The `next` response for a leased clip.
async fn respond(state: &AppState, campaign_id: i64, clip_id: &str, expires_at: i64) -> ApiResult<Json<Value>> {
    let row = sqlx::query("SELECT clip_json, media_url FROM clips WHERE campaign_id = $1 AND clip_id = $2")
        .bind(campaign_id)
        .bind(clip_id)
        .fetch_one(&state.db().pool)
        .await?;
    let (clip_json, media_url): (String, Option<String>) = (row.try_get(0)?, row.try_get(1)?);
    Ok(Json(json!({
        "done": false, "clip_id": clip_id, "clip": annotator_view(&clip_json),
        "media_url": media_url, "lease_expires_at": expires_at,
    })))
}
