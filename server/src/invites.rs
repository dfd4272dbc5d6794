//! Checking an invite link before joining, so the join page can say at once that a link is
//! unknown or used up (joining itself is `campaigns::join`).

use axum::Json;
use axum::extract::State;
use axum::http::{Extensions, HeaderMap};
use serde::Deserialize;
use serde_json::{Value, json};
use sqlx::Row;

use crate::AppState;
use crate::auth::{hash_token, request_client};
use crate::error::{ApiError, ApiJson, ApiResult};

/// The body of `POST /api/v1/invites/check`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Check {
    invite_token: String,
}

/// `POST /api/v1/invites/check` (no bearer): 200 `{campaign, uses_left}` for a usable invite,
/// 401 for an unknown one, 403 for one used up. Changes nothing.
pub async fn check(
    State(state): State<AppState>,
    extensions: Extensions,
    headers: HeaderMap,
    ApiJson(check): ApiJson<Check>,
) -> ApiResult<Json<Value>> {
    // Limited like joins: an unknown token is a failed try, from the same budget.
    let client = request_client(&state, &extensions, &headers);
    state.join_limiter().check(&client)?;
    let row = sqlx::query(
        "SELECT c.name, i.uses, i.max_uses FROM invites i JOIN campaigns c ON c.id = i.campaign_id WHERE i.hash = $1",
    )
    .bind(hash_token(check.invite_token.trim()))
    .fetch_optional(&state.db().pool)
    .await?;
    let Some(row) = row else {
        return Err(state.join_limiter().failed_join(&client));
    };
    let (name, uses, max_uses): (String, i64, Option<i64>) = (row.try_get(0)?, row.try_get(1)?, row.try_get(2)?);
    if max_uses.is_some_and(|max| uses >= max) {
        return Err(ApiError::forbidden("this invite link has been used up"));
    }
    Ok(Json(
        json!({"campaign": name, "uses_left": max_uses.map(|max| max - uses)}),
    ))
}
