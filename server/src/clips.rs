//! Importing clips, marking gold clips and attaching model predictions (admin routes).

use std::collections::HashSet;

use axum::Json;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::StatusCode;
use scenerisk_core::wire::{ImportMode, ImportReport, LineError, Prediction};
use scenerisk_core::{Clip, parse_clip_line};
use serde::Deserialize;
use serde_json::{Value, json};

use crate::AppState;
use crate::auth::Caller;
use crate::campaigns::{check_text, load};
use crate::db::now_ms;
use crate::error::{ApiBytes, ApiError, ApiJson, ApiPath, ApiQuery, ApiResult};

/// Query of an import.
#[derive(Deserialize)]
pub struct ImportQuery {
    #[serde(default)]
    mode: ImportMode,
}

/// UTF-8 text of a request body, or 400.
fn body_text(body: &Bytes) -> ApiResult<&str> {
    std::str::from_utf8(body).map_err(|e| ApiError::bad_request(format!("body is not UTF-8: {e}")))
}

/// Longest clip id, in characters.
pub const MAX_CLIP_ID_CHARS: usize = 256;
/// Longest `media_url`, in bytes.
const MAX_MEDIA_URL_BYTES: usize = 2048;

/// Largest clip line an import accepts (a 36-frame simulator clip is about 45 kB).
pub const MAX_CLIP_BYTES: usize = 4 * 1024 * 1024;
/// Most frames a clip may have (five minutes at 10 Hz).
pub const MAX_FRAMES: usize = 3_000;
/// Most objects a frame may have.
pub const MAX_OBJECTS_PER_FRAME: usize = 256;

/// A clip ready to insert: its stored line, the annotator view and the media URL.
struct ClipRow {
    clip_id: String,
    clip_json: String,
    public_json: String,
    media_url: Option<String>,
}

/// One line of an import as a row, or what is wrong with it, located as the parser locates its
/// errors (`body:LINE (clip ID): field: message`); size first, so an oversize line is never parsed.
fn clip_row(number: usize, line: &str) -> Result<ClipRow, String> {
    if line.len() > MAX_CLIP_BYTES {
        return Err(format!(
            "body:{number}: {} bytes; a clip may have at most {MAX_CLIP_BYTES} bytes",
            line.len()
        ));
    }
    let clip = parse_clip_line("body", number, line).map_err(|e| e.to_string())?;
    if clip.frames.len() > MAX_FRAMES {
        return Err(format!(
            "body:{number} (clip {}): frames: {} frames; at most {MAX_FRAMES} per clip",
            clip.clip_id,
            clip.frames.len()
        ));
    }
    if let Some((f, frame)) = clip
        .frames
        .iter()
        .enumerate()
        .find(|(_, frame)| frame.objects.len() > MAX_OBJECTS_PER_FRAME)
    {
        return Err(format!(
            "body:{number} (clip {}): frames[{f}].objects: {} objects; at most {MAX_OBJECTS_PER_FRAME} per frame",
            clip.clip_id,
            frame.objects.len()
        ));
    }
    if clip.clip_id.chars().count() > MAX_CLIP_ID_CHARS {
        return Err(format!(
            "body:{number} (clip {}…): clip_id: at most {MAX_CLIP_ID_CHARS} characters",
            clip.clip_id.chars().take(40).collect::<String>()
        ));
    }
    let media_url = serde_json::from_str::<Value>(line)
        .ok()
        .and_then(|v| v.get("media_url").and_then(Value::as_str).map(str::to_owned));
    if let Some(url) = &media_url
        && (url.len() > MAX_MEDIA_URL_BYTES || url.chars().any(char::is_control))
    {
        return Err(format!(
            "body:{number} (clip {}): media_url: expected at most {MAX_MEDIA_URL_BYTES} bytes without control characters",
            clip.clip_id
        ));
    }
    let public = Clip {
        label: None,
        risk_score: None,
        ratings: None,
        metrics: None,
        ..clip.clone()
    };
    Ok(ClipRow {
        public_json: public.to_json_line(),
        clip_json: clip.to_json_line(),
        clip_id: clip.clip_id,
        media_url,
    })
}

/// Every non-blank line of `text` as a row or a line error (CPU work, run off the async workers).
fn clip_rows(text: &str) -> (Vec<(usize, ClipRow)>, Vec<LineError>) {
    let (mut good, mut errors) = (Vec::new(), Vec::new());
    for (index, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        match clip_row(index + 1, line) {
            Ok(row) => good.push((index + 1, row)),
            Err(message) => errors.push(LineError {
                line: index + 1,
                message,
            }),
        }
    }
    (good, errors)
}

/// `POST /api/v1/campaigns/{id}/clips?mode=atomic|skip` (admin): body is clip-format JSON Lines.
/// Lines are parsed and checked before the write lock is taken, so an import never stalls `next`
/// and ratings for longer than its inserts.
pub async fn import(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(query): ApiQuery<ImportQuery>,
    ApiBytes(body): ApiBytes,
) -> ApiResult<(StatusCode, Json<ImportReport>)> {
    caller.require_admin()?;
    load(&state, id).await?;
    let (parsed, mut errors) = tokio::task::spawn_blocking(move || body_text(&body).map(clip_rows))
        .await
        .map_err(|e| {
            ApiError::new(
                StatusCode::INTERNAL_SERVER_ERROR,
                "internal",
                format!("import failed: {e}"),
            )
        })??;
    let mut ledger = state.write_lock().await;
    let existing: HashSet<String> = sqlx::query_scalar("SELECT clip_id FROM clips WHERE campaign_id = $1")
        .bind(id)
        .fetch_all(&state.db().pool)
        .await?
        .into_iter()
        .collect();
    let mut seen = HashSet::new();
    let mut good = Vec::with_capacity(parsed.len());
    for (line, row) in parsed {
        if existing.contains(&row.clip_id) || !seen.insert(row.clip_id.clone()) {
            errors.push(LineError {
                line,
                message: format!("clip {}: clip_id already imported in this campaign", row.clip_id),
            });
        } else {
            good.push(row);
        }
    }
    errors.sort_by_key(|e| e.line);
    if query.mode == ImportMode::Atomic && !errors.is_empty() {
        let body = ImportReport {
            mode: Some(query.mode),
            imported: 0,
            errors,
            message: Some(
                "nothing was imported because some lines are bad (use ?mode=skip to import the good ones)".into(),
            ),
        };
        return Ok((StatusCode::UNPROCESSABLE_ENTITY, Json(body)));
    }
    let mut tx = state.db().pool.begin().await?;
    ledger.changing(&mut tx, id).await?;
    let now = now_ms();
    for row in &good {
        sqlx::query(
            "INSERT INTO clips (campaign_id, clip_id, clip_json, public_json, media_url, imported_at) \
             VALUES ($1, $2, $3, $4, $5, $6)",
        )
        .bind(id)
        .bind(&row.clip_id)
        .bind(&row.clip_json)
        .bind(&row.public_json)
        .bind(row.media_url.as_deref())
        .bind(now)
        .execute(&mut *tx)
        .await?;
    }
    tx.commit().await?;
    ledger.forget(id);
    let body = ImportReport {
        mode: Some(query.mode),
        imported: good.len(),
        errors,
        message: None,
    };
    Ok((StatusCode::OK, Json(body)))
}

/// A gold answer for one clip.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gold {
    clip_id: String,
    value: i64,
    #[serde(default = "default_tolerance")]
    tolerance: i64,
    #[serde(default)]
    attention: bool,
}

fn default_tolerance() -> i64 {
    1
}

/// `POST /api/v1/campaigns/{id}/gold` (admin): body is a list of `{clip_id, value, tolerance,
/// attention}` (`attention`: an attention check, scored apart from gold accuracy).
pub async fn mark_gold(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
    ApiJson(golds): ApiJson<Vec<Gold>>,
) -> ApiResult<Json<Value>> {
    caller.require_admin()?;
    load(&state, id).await?;
    for (i, gold) in golds.iter().enumerate() {
        check_text(&format!("[{i}].clip_id"), &gold.clip_id, MAX_CLIP_ID_CHARS)?;
        if !(-2..=2).contains(&gold.value) {
            return Err(ApiError::invalid(format!(
                "[{i}].value: must be in -2..=2, got {}",
                gold.value
            )));
        }
        if !(0..=4).contains(&gold.tolerance) {
            return Err(ApiError::invalid(format!(
                "[{i}].tolerance: must be in 0..=4, got {}",
                gold.tolerance
            )));
        }
    }
    let mut ledger = state.write_lock().await;
    let mut tx = state.db().pool.begin().await?;
    ledger.changing(&mut tx, id).await?;
    for (i, gold) in golds.iter().enumerate() {
        let updated = sqlx::query(
            "UPDATE clips SET gold_value = $1, gold_tolerance = $2, attention = $5 WHERE campaign_id = $3 AND clip_id = $4",
        )
        .bind(gold.value)
        .bind(gold.tolerance)
        .bind(id)
        .bind(&gold.clip_id)
        .bind(i64::from(gold.attention))
        .execute(&mut *tx)
        .await?;
        if updated.rows_affected() == 0 {
            return Err(ApiError::not_found(format!(
                "[{i}].clip_id: no clip {:?} in campaign {id}",
                gold.clip_id
            )));
        }
    }
    tx.commit().await?;
    ledger.forget(id);
    Ok(Json(json!({"marked": golds.len()})))
}

/// What a prediction line must hold at least.
const EXPECTED_PREDICTION: &str =
    "expected `clip_id` (a string of at most 256 characters without control characters) and `risk` in [0, 1]";

/// `POST /api/v1/campaigns/{id}/predictions` (admin): JSON Lines from `scenerisk predict`, each with
/// at least `clip_id` and `risk` in [0, 1] (core's `Prediction`); stored whole, shown to an annotator only after its blind rating.
pub async fn import_predictions(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
    ApiBytes(body): ApiBytes,
) -> ApiResult<(StatusCode, Json<ImportReport>)> {
    caller.require_admin()?;
    load(&state, id).await?;
    let text = body_text(&body)?;
    let mut parsed = Vec::new();
    let mut errors = Vec::new();
    for (index, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        if let Err(e) = serde_json::from_str::<Value>(line) {
            errors.push(LineError {
                line: index + 1,
                message: format!("invalid JSON: {e}"),
            });
            continue;
        }
        match serde_json::from_str::<Prediction>(line) {
            Ok(Prediction {
                clip_id: Some(clip_id),
                risk,
                ..
            }) if (0.0..=1.0).contains(&risk) && check_text("clip_id", &clip_id, MAX_CLIP_ID_CHARS).is_ok() => {
                parsed.push((index + 1, clip_id, line.to_owned()))
            }
            Ok(_) => errors.push(LineError {
                line: index + 1,
                message: EXPECTED_PREDICTION.into(),
            }),
            // A wrong type anywhere, `frames` and `label` included: the web app could not read it.
            Err(e) => errors.push(LineError {
                line: index + 1,
                message: format!("{EXPECTED_PREDICTION}, in the shape `scenerisk predict` writes: {e}"),
            }),
        }
    }
    let mut ledger = state.write_lock().await;
    let mut tx = state.db().pool.begin().await?;
    ledger.changing(&mut tx, id).await?;
    for (line, clip_id, json) in &parsed {
        let updated = sqlx::query("UPDATE clips SET prediction_json = $1 WHERE campaign_id = $2 AND clip_id = $3")
            .bind(json)
            .bind(id)
            .bind(clip_id)
            .execute(&mut *tx)
            .await?;
        if updated.rows_affected() == 0 {
            errors.push(LineError {
                line: *line,
                message: format!("no clip {clip_id:?} in campaign {id}"),
            });
        }
    }
    if !errors.is_empty() {
        errors.sort_by_key(|e| e.line);
        let body = ImportReport {
            errors,
            message: Some("nothing was imported because some lines are bad".into()),
            ..ImportReport::default()
        };
        return Ok((StatusCode::UNPROCESSABLE_ENTITY, Json(body)));
    }
    tx.commit().await?;
    ledger.committed(id);
    // The kept annotator views say whether a prediction is stored. (Another server sharing the
    // database keeps its own until they leave its cache; its annotators then run the model in
    // the browser, as they would without a stored prediction.)
    state.clip_views().clear();
    let body = ImportReport {
        imported: parsed.len(),
        ..ImportReport::default()
    };
    Ok((StatusCode::OK, Json(body)))
}
