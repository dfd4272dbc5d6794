//! Checking an invite link before joining, so the join page can say at once that a link is
//! unknown, used up or revoked (joining itself is `join::join`), and the owner's list of a
//! campaign's invites with their joins, and revoking one.

use axum::Json;
use axum::extract::State;
use axum::http::{Extensions, HeaderMap};
use scenerisk_core::wire::{Invite, InviteCheck, InviteCheckRequest};
use serde_json::{Value, json};

use crate::AppState;
use crate::auth::{Caller, hash_token, request_client};
use crate::db::now_ms;
use crate::error::{ApiError, ApiJson, ApiPath, ApiResult};

/// An invite's public id: the first 16 hex digits of its token's hash (never the token).
pub fn invite_id(hash: &str) -> &str {
    &hash[..hash.len().min(16)]
}

/// A 403 for an invite that is revoked or used up.
pub fn refuse_unusable(uses: i64, max_uses: Option<i64>, revoked_at: Option<i64>) -> ApiResult<()> {
    if revoked_at.is_some() {
        return Err(ApiError::forbidden(
            "this invite link was revoked by the campaign owner",
        ));
    }
    if max_uses.is_some_and(|max| uses >= max) {
        return Err(ApiError::forbidden("this invite link has been used up"));
    }
    Ok(())
}

/// `POST /api/v1/invites/check` (no bearer): 200 `{campaign, uses_left}` for a usable invite,
/// 401 for an unknown one, 403 for one used up. Changes nothing.
pub async fn check(
    State(state): State<AppState>,
    extensions: Extensions,
    headers: HeaderMap,
    ApiJson(check): ApiJson<InviteCheckRequest>,
) -> ApiResult<Json<InviteCheck>> {
    // Limited like joins: an unknown token is a failed try, from the same budget.
    let client = request_client(&state, &extensions, &headers);
    state.join_limiter().check(&client)?;
    let row: Option<(String, i64, Option<i64>, Option<i64>)> = sqlx::query_as(
        "SELECT c.name, i.uses, i.max_uses, i.revoked_at FROM invites i JOIN campaigns c ON c.id = i.campaign_id \
         WHERE i.hash = $1",
    )
    .bind(hash_token(check.invite_token.trim()))
    .fetch_optional(&state.db().pool)
    .await?;
    let Some((name, uses, max_uses, revoked_at)) = row else {
        return Err(state.join_limiter().failed_join(&client));
    };
    refuse_unusable(uses, max_uses, revoked_at)?;
    Ok(Json(InviteCheck {
        campaign: name,
        uses_left: max_uses.map(|max| max - uses),
    }))
}

/// An invite as [`list`] reads it.
#[derive(sqlx::FromRow)]
struct InviteRow {
    hash: String,
    uses: i64,
    max_uses: Option<i64>,
    created_at: i64,
    revoked_at: Option<i64>,
}

/// `GET /api/v1/campaigns/{id}/invites` (admin): every invite of the campaign with its joins.
pub async fn list(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Json<Vec<Invite>>> {
    caller.require_admin()?;
    crate::campaigns::load(&state, id).await?;
    let rows: Vec<InviteRow> = sqlx::query_as(
        "SELECT hash, uses, max_uses, created_at, revoked_at FROM invites WHERE campaign_id = $1 ORDER BY created_at, hash",
    )
    .bind(id)
    .fetch_all(&state.db().pool)
    .await?;
    let mut invites = Vec::with_capacity(rows.len());
    for InviteRow {
        hash,
        uses: joins,
        max_uses,
        created_at,
        revoked_at,
    } in rows
    {
        invites.push(Invite {
            invite_id: invite_id(&hash).to_owned(),
            joins,
            max_uses,
            created_at,
            revoked_at,
        });
    }
    Ok(Json(invites))
}

/// `POST /api/v1/campaigns/{id}/invites/{invite_id}/revoke` (admin): the link admits nobody from
/// now on; those who joined through it keep their access.
pub async fn revoke(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath((id, invite)): ApiPath<(i64, String)>,
) -> ApiResult<Json<Value>> {
    caller.require_admin()?;
    if invite.len() != 16 || !invite.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(ApiError::invalid(
            "invite_id: expected the 16 hex digits the invite list gives",
        ));
    }
    let now = now_ms();
    let updated = sqlx::query(
        "UPDATE invites SET revoked_at = COALESCE(revoked_at, $1) WHERE campaign_id = $2 AND substr(hash, 1, 16) = $3",
    )
    .bind(now)
    .bind(id)
    .bind(&invite)
    .execute(&state.db().pool)
    .await?;
    if updated.rows_affected() == 0 {
        return Err(ApiError::not_found(format!("no invite {invite} in campaign {id}")));
    }
    Ok(Json(json!({"invite_id": invite, "revoked": true})))
}
