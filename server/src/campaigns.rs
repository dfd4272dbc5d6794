//! Campaigns, invite links and joining.

use axum::Json;
use axum::extract::State;

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use scenerisk_core::consensus::DynamicOverlap;
use scenerisk_core::labels::LabelRule;
pub use scenerisk_core::wire::Campaign;
use scenerisk_core::wire::{AdminMe, CreatedInvite};
use serde::Deserialize;
use sqlx::Row;
use sqlx::any::AnyRow;

use crate::AppState;
use crate::auth::{Caller, hash_token, new_token};
use crate::db::now_ms;
use crate::error::{ApiError, ApiJson, ApiPath, ApiQuery, ApiResult};

/// A new campaign as posted by the admin.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewCampaign {
    name: String,
    #[serde(default)]
    instructions: String,
    #[serde(default)]
    overlap: Option<i64>,
    #[serde(default)]
    dynamic_overlap: Option<DynamicOverlap>,
    #[serde(default)]
    model_aware_order: bool,
    #[serde(default = "default_gold_rate")]
    gold_rate: f64,
    #[serde(default)]
    gold_pause_below: Option<f64>,
    #[serde(default)]
    label_rule: LabelRule,
    #[serde(default = "default_lease_seconds")]
    lease_seconds: i64,
    #[serde(default)]
    model_file: Option<String>,
    #[serde(default)]
    require_full_play: bool,
    #[serde(default)]
    quota: Option<i64>,
    #[serde(default)]
    time_limit_minutes: Option<i64>,
    #[serde(default)]
    completion_code: Option<String>,
    #[serde(default)]
    completion_url: Option<String>,
    #[serde(default)]
    screened_out_message: Option<String>,
    #[serde(default)]
    consent_text: Option<String>,
    #[serde(default)]
    returned_url: Option<String>,
    #[serde(default)]
    attention_fail_limit: Option<i64>,
    #[serde(default)]
    completion_redirect_seconds: Option<i64>,
}

fn default_overlap() -> i64 {
    5
}

fn default_gold_rate() -> f64 {
    0.1
}

fn default_lease_seconds() -> i64 {
    600
}

/// Longest lease a campaign may set: a week (a lease is how long a clip waits for its annotator).
pub const MAX_LEASE_SECONDS: i64 = 7 * 24 * 3600;
/// Most uses an invite link may allow.
pub const MAX_INVITE_USES: i64 = 1_000_000;
/// Longest campaign name, in characters.
const MAX_NAME_CHARS: usize = 200;
/// Longest instructions, in characters.
const MAX_INSTRUCTIONS_CHARS: usize = 20_000;
/// Largest quota of blind ratings per participant.
pub const MAX_QUOTA: i64 = 100_000;
/// Longest time limit: a week, in minutes.
pub const MAX_TIME_LIMIT_MINUTES: i64 = 7 * 24 * 60;
/// Longest message to participants (screened out, declined), in characters.
pub const MAX_MESSAGE_CHARS: usize = 2_000;

/// A 422 naming `field` unless `value` lies in `range`.
fn check_range<T: PartialOrd + std::fmt::Display>(
    field: &str,
    value: T,
    range: std::ops::RangeInclusive<T>,
) -> ApiResult<()> {
    if range.contains(&value) {
        return Ok(());
    }
    Err(ApiError::invalid(format!(
        "{field}: must be in {}..={}, got {value}",
        range.start(),
        range.end()
    )))
}

impl NewCampaign {
    /// Every field within its bounds, or a 422 naming the first one that is not.
    fn check(&self) -> ApiResult<()> {
        let name = self.name.trim();
        if name.is_empty() || name.chars().count() > MAX_NAME_CHARS || name.chars().any(char::is_control) {
            return Err(ApiError::invalid(format!(
                "name: expected 1 to {MAX_NAME_CHARS} characters without control characters"
            )));
        }
        let odd = |c: char| c.is_control() && !matches!(c, '\n' | '\r' | '\t');
        if self.instructions.chars().count() > MAX_INSTRUCTIONS_CHARS || self.instructions.chars().any(odd) {
            return Err(ApiError::invalid(format!(
                "instructions: expected at most {MAX_INSTRUCTIONS_CHARS} characters without control characters \
                 (newlines and tabs are fine)"
            )));
        }
        if let Some(overlap) = self.overlap {
            check_range("overlap", overlap, 1..=MAX_OVERLAP)?;
        }
        if let Some(rule) = &self.dynamic_overlap {
            self.check_dynamic(rule)?;
        }
        check_range("gold_rate", self.gold_rate, 0.0..=1.0)?;
        if let Some(threshold) = self.gold_pause_below {
            check_range("gold_pause_below", threshold, 0.0..=1.0)?;
        }
        check_range("lease_seconds", self.lease_seconds, 1..=MAX_LEASE_SECONDS)?;
        if let Some(url) = &self.model_file {
            check_model_file(url)?;
        }
        if let Some(quota) = self.quota {
            check_range("quota", quota, 1..=MAX_QUOTA)?;
        }
        if let Some(minutes) = self.time_limit_minutes {
            check_range("time_limit_minutes", minutes, 1..=MAX_TIME_LIMIT_MINUTES)?;
        }
        if let Some(code) = &self.completion_code {
            let allowed = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
            if code.is_empty() || code.len() > 64 || !code.chars().all(allowed) {
                return Err(ApiError::invalid(
                    "completion_code: expected 1 to 64 ASCII letters, digits, - and _",
                ));
            }
        }
        if let Some(url) = &self.completion_url {
            check_platform_url("completion_url", url)?;
        }
        if let Some(message) = &self.screened_out_message {
            check_text("screened_out_message", message, MAX_MESSAGE_CHARS)?;
        }
        if let Some(text) = &self.consent_text
            && (text.trim().is_empty() || text.chars().count() > MAX_INSTRUCTIONS_CHARS || text.chars().any(odd))
        {
            return Err(ApiError::invalid(format!(
                "consent_text: expected 1 to {MAX_INSTRUCTIONS_CHARS} characters without control characters \
                 (newlines and tabs are fine)"
            )));
        }
        if let Some(url) = &self.returned_url {
            check_platform_url("returned_url", url)?;
        }
        if let Some(limit) = self.attention_fail_limit {
            check_range("attention_fail_limit", limit, 1..=100)?;
        }
        if let Some(seconds) = self.completion_redirect_seconds {
            check_range("completion_redirect_seconds", seconds, 1..=60)?;
            if self.completion_url.is_none() {
                return Err(ApiError::invalid(
                    "completion_redirect_seconds: needs a completion_url to redirect to",
                ));
            }
        }
        Ok(())
    }
}

impl NewCampaign {
    /// Dynamic overlap's bounds, and a rule whose label is a side of 0.
    fn check_dynamic(&self, rule: &DynamicOverlap) -> ApiResult<()> {
        if self.overlap.is_some() {
            return Err(ApiError::invalid(
                "overlap: leave it out with dynamic_overlap (its max is the campaign's overlap k)",
            ));
        }
        check_range("dynamic_overlap.min", rule.min, 1..=MAX_OVERLAP as usize)?;
        check_range("dynamic_overlap.max", rule.max, rule.min..=MAX_OVERLAP as usize)?;
        check_range("dynamic_overlap.confidence", rule.confidence, 0.5..=0.999)?;
        if matches!(self.label_rule, LabelRule::TopPercent(_)) {
            return Err(ApiError::invalid(
                "label_rule: dynamic_overlap settles a clip on a side of 0, so it needs gt0, ge0 or gt0-debiased",
            ));
        }
        Ok(())
    }

    /// The overlap k stored: dynamic overlap's max, the given overlap, or the default.
    fn k(&self) -> i64 {
        self.dynamic_overlap
            .map_or(self.overlap.unwrap_or_else(default_overlap), |rule| rule.max as i64)
    }
}

/// Most blind ratings a campaign may ask per clip.
const MAX_OVERLAP: i64 = 50;

/// The campaign as `caller` may see it: an annotator never gets the completion code here
/// (only `GET /me`, once finished).
fn seen_by(campaign: Campaign, caller: Caller) -> Campaign {
    match caller {
        Caller::Admin => campaign,
        Caller::Annotator { .. } => campaign.without_completion_code(),
    }
}

/// Decodes a campaign row selected with [`CAMPAIGN_COLUMNS`].
fn campaign_from_row(row: &AnyRow) -> Result<Campaign, sqlx::Error> {
    Ok(Campaign {
        id: row.try_get("id")?,
        name: row.try_get("name")?,
        instructions: row.try_get("instructions")?,
        overlap: row.try_get("overlap")?,
        dynamic_overlap: match row.try_get::<Option<i64>, _>("dynamic_min")? {
            Some(min) => Some(DynamicOverlap {
                min: min as usize,
                max: row.try_get::<i64, _>("overlap")? as usize,
                confidence: row
                    .try_get::<Option<f64>, _>("dynamic_confidence")?
                    .unwrap_or(scenerisk_core::consensus::DEFAULT_CONFIDENCE),
            }),
            None => None,
        },
        model_aware_order: row.try_get::<i64, _>("model_aware_order")? != 0,
        gold_rate: row.try_get("gold_rate")?,
        gold_pause_below: row.try_get("gold_pause_below")?,
        label_rule: row.try_get("label_rule")?,
        lease_seconds: row.try_get("lease_seconds")?,
        model_file: row.try_get("model_file")?,
        require_full_play: row.try_get::<i64, _>("require_full_play")? != 0,
        quota: row.try_get("quota")?,
        time_limit_minutes: row.try_get("time_limit_minutes")?,
        completion_code: row.try_get("completion_code")?,
        completion_url: row.try_get("completion_url")?,
        screened_out_message: row.try_get("screened_out_message")?,
        consent_text: row.try_get("consent_text")?,
        returned_url: row.try_get("returned_url")?,
        attention_fail_limit: row.try_get("attention_fail_limit")?,
        completion_redirect_seconds: row.try_get("completion_redirect_seconds")?,
    })
}

const CAMPAIGN_COLUMNS: &str = "id, name, instructions, overlap, gold_rate, gold_pause_below, label_rule, lease_seconds, \
     model_file, require_full_play, quota, time_limit_minutes, completion_code, completion_url, screened_out_message, \
     consent_text, returned_url, attention_fail_limit, completion_redirect_seconds, dynamic_min, dynamic_confidence, \
     model_aware_order";

/// Loads campaign `id`, or 404.
pub async fn load(state: &AppState, id: i64) -> ApiResult<Campaign> {
    load_from(&state.db().pool, id).await
}

/// Loads campaign `id` from `pool`, or 404.
pub async fn load_from(pool: &sqlx::AnyPool, id: i64) -> ApiResult<Campaign> {
    let row = sqlx::query(&format!("SELECT {CAMPAIGN_COLUMNS} FROM campaigns WHERE id = $1"))
        .bind(id)
        .fetch_optional(pool)
        .await?
        .ok_or_else(|| ApiError::not_found(format!("no campaign {id}")))?;
    Ok(campaign_from_row(&row)?)
}

/// Loads campaign `id` if the caller may see it (admin: any; annotator: its own).
pub async fn load_for(state: &AppState, caller: Caller, id: i64) -> ApiResult<Campaign> {
    if let Caller::Annotator { campaign_id, .. } = caller
        && campaign_id != id
    {
        return Err(ApiError::forbidden("annotators can only see their own campaign"));
    }
    Ok(seen_by(load(state, id).await?, caller))
}

/// A campaign's `model_file` is the URL the annotators' browsers load it from: a path on this
/// server (such as `/models/default.srm`) or an `http(s)://` URL.
fn check_model_file(url: &str) -> ApiResult<()> {
    let well_formed =
        (url.starts_with('/') && !url.starts_with("//")) || url.starts_with("https://") || url.starts_with("http://");
    // A backslash is refused anywhere: browsers read `/\host/…` as `//host/…`, another origin.
    let odd = |c: char| c.is_whitespace() || c.is_control() || c == '\\';
    if !well_formed || url.len() > 2048 || url.chars().any(odd) {
        return Err(ApiError::invalid(format!(
            "model_file: expected a URL path such as \"/models/default.srm\" or an http(s):// URL, got {url:?}"
        )));
    }
    Ok(())
}

/// A 422 naming `field` unless `url` is an `http(s)://` URL of at most 2,048 bytes without
/// whitespace, control characters or backslashes (a crowd platform's completion or return URL).
fn check_platform_url(field: &str, url: &str) -> ApiResult<()> {
    let odd = |c: char| c.is_whitespace() || c.is_control() || c == '\\';
    let scheme = url.starts_with("https://") || url.starts_with("http://");
    if !scheme || url.len() > 2048 || url.chars().any(odd) {
        return Err(ApiError::invalid(format!(
            "{field}: expected an http(s):// URL of at most 2048 bytes without spaces, got {url:?}"
        )));
    }
    Ok(())
}

/// `POST /api/v1/campaigns` (admin).
pub async fn create(
    State(state): State<AppState>,
    caller: Caller,
    ApiJson(new): ApiJson<NewCampaign>,
) -> ApiResult<(StatusCode, Json<Campaign>)> {
    caller.require_admin()?;
    new.check()?;
    let row = sqlx::query(&format!(
        "INSERT INTO campaigns (name, instructions, overlap, gold_rate, gold_pause_below, label_rule, lease_seconds, model_file, require_full_play, created_at, \
         quota, time_limit_minutes, completion_code, completion_url, screened_out_message, consent_text, returned_url, \
         attention_fail_limit, completion_redirect_seconds, dynamic_min, dynamic_confidence, model_aware_order) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17, $18, $19, $20, $21, $22) \
         RETURNING {CAMPAIGN_COLUMNS}"
    ))
    .bind(new.name.trim().to_owned())
    .bind(new.instructions.clone())
    .bind(new.k())
    .bind(new.gold_rate)
    .bind(new.gold_pause_below)
    .bind(new.label_rule.to_string())
    .bind(new.lease_seconds)
    .bind(new.model_file)
    .bind(i64::from(new.require_full_play))
    .bind(now_ms())
    .bind(new.quota)
    .bind(new.time_limit_minutes)
    .bind(new.completion_code)
    .bind(new.completion_url)
    .bind(new.screened_out_message)
    .bind(new.consent_text)
    .bind(new.returned_url)
    .bind(new.attention_fail_limit)
    .bind(new.completion_redirect_seconds)
    .bind(new.dynamic_overlap.map(|rule| rule.min as i64))
    .bind(new.dynamic_overlap.map(|rule| rule.confidence))
    .bind(i64::from(new.model_aware_order))
    .fetch_one(&state.db().pool)
    .await?;
    Ok((StatusCode::CREATED, Json(campaign_from_row(&row)?)))
}

/// `GET /api/v1/campaigns`: all campaigns for the admin, its own for an annotator.
pub async fn list(State(state): State<AppState>, caller: Caller) -> ApiResult<Json<Vec<Campaign>>> {
    let rows = match caller {
        Caller::Admin => {
            sqlx::query(&format!("SELECT {CAMPAIGN_COLUMNS} FROM campaigns ORDER BY id"))
                .fetch_all(&state.db().pool)
                .await?
        }
        Caller::Annotator { campaign_id, .. } => {
            sqlx::query(&format!("SELECT {CAMPAIGN_COLUMNS} FROM campaigns WHERE id = $1"))
                .bind(campaign_id)
                .fetch_all(&state.db().pool)
                .await?
        }
    };
    let campaigns: Vec<Campaign> = rows.iter().map(campaign_from_row).collect::<Result<_, _>>()?;
    Ok(Json(campaigns.into_iter().map(|c| seen_by(c, caller)).collect()))
}

/// `GET /api/v1/campaigns/{id}`.
pub async fn get(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Json<Campaign>> {
    Ok(Json(load_for(&state, caller, id).await?))
}

/// What `PATCH /campaigns/{id}` may change: the model file the next annotators' browsers load.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignChange {
    model_file: Option<String>,
}

/// `PATCH /api/v1/campaigns/{id}` (admin): `{"model_file": "/models/new.srm"}` (or `null` for
/// none); clips already handed out keep the reveal they were shown.
pub async fn update(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
    ApiJson(change): ApiJson<CampaignChange>,
) -> ApiResult<Json<Campaign>> {
    caller.require_admin()?;
    load(&state, id).await?;
    if let Some(url) = &change.model_file {
        check_model_file(url)?;
    }
    let mut ledger = state.write_lock().await;
    let mut tx = state.db().pool.begin().await?;
    ledger.changing(&mut tx, id).await?;
    sqlx::query("UPDATE campaigns SET model_file = $1 WHERE id = $2")
        .bind(change.model_file)
        .bind(id)
        .execute(&mut *tx)
        .await?;
    tx.commit().await?;
    ledger.forget(id);
    drop(ledger);
    Ok(Json(load(&state, id).await?))
}

/// Options of a new invite link (`?max_uses=N`).
#[derive(Deserialize, Default)]
pub struct NewInvite {
    #[serde(default)]
    max_uses: Option<i64>,
}

/// `POST /api/v1/campaigns/{id}/invites[?max_uses=N]` (admin): a new invite token and link.
pub async fn create_invite(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(options): ApiQuery<NewInvite>,
) -> ApiResult<(StatusCode, Json<CreatedInvite>)> {
    caller.require_admin()?;
    load(&state, id).await?;
    let max_uses = options.max_uses;
    if let Some(uses) = max_uses {
        check_range("max_uses", uses, 1..=MAX_INVITE_USES)?;
    }
    let token = new_token();
    sqlx::query("INSERT INTO invites (hash, campaign_id, max_uses, created_at) VALUES ($1, $2, $3, $4)")
        .bind(hash_token(&token))
        .bind(id)
        .bind(max_uses)
        .bind(now_ms())
        .execute(&state.db().pool)
        .await?;
    let url = format!("{}/join/{token}", state.public_url());
    let invite_id = crate::invites::invite_id(&hash_token(&token)).to_owned();
    let invite = CreatedInvite {
        invite_token: token,
        invite_id,
        url,
        max_uses,
    };
    Ok((StatusCode::CREATED, Json(invite)))
}

/// Longest annotator name, in characters.
pub const MAX_ANNOTATOR_NAME_CHARS: usize = 100;

/// `value` unless it is longer than `max_chars` characters or holds a control character (NUL
/// included, which PostgreSQL cannot store): then a 422 naming `field`.
pub fn check_text<'a>(field: &str, value: &'a str, max_chars: usize) -> ApiResult<&'a str> {
    if value.chars().count() > max_chars || value.chars().any(char::is_control) {
        return Err(ApiError::invalid(format!(
            "{field}: expected at most {max_chars} characters without control characters"
        )));
    }
    Ok(value)
}

/// `GET /api/v1/me`: who the token belongs to; for an annotator, where it stands in the study
/// (`scenerisk_core::wire::Me`, see `participant`).
pub async fn me(State(state): State<AppState>, caller: Caller) -> ApiResult<Response> {
    match caller {
        Caller::Admin => Ok(Json(AdminMe::default()).into_response()),
        Caller::Annotator { id, campaign_id } => {
            Ok(Json(crate::participant::me(&state, id, campaign_id).await?).into_response())
        }
    }
}
