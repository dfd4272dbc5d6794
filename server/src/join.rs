//! `POST /api/v1/join`: trading an invite token for an annotator token, with the participant ids
//! a crowd platform put in the study link. One annotator per external id per campaign: joining
//! again with the same id resumes that annotator (same id, a fresh token; earlier tokens stay
//! valid, so a second tab or device keeps working) and uses no invite slot.

use axum::Json;
use axum::extract::State;
use axum::http::{Extensions, HeaderMap, StatusCode};
use scenerisk_core::wire::{self, JoinRequest};

use crate::AppState;
use crate::auth::{hash_token, new_token, request_client};
use crate::campaigns::{MAX_ANNOTATOR_NAME_CHARS, check_text};
use crate::db::now_ms;
use crate::error::{ApiError, ApiJson, ApiResult};
use crate::ledger::Ledger;

/// The seed of annotator `id`'s random clip order in campaign `campaign_id` (63 bits).
pub fn order_seed(campaign_id: i64, id: i64) -> i64 {
    (crate::ledger::seeded_rank(campaign_id, &format!("annotator-{id}")) >> 1) as i64
}

/// Longest platform id (external, study or session id), in characters.
pub const MAX_PLATFORM_ID_CHARS: usize = 128;

/// The checked ids of a join.
#[derive(Debug, Default)]
struct PlatformIds {
    external_id: Option<String>,
    study_id: Option<String>,
    session_id: Option<String>,
}

/// `value` trimmed, `None` when empty, or a 422 naming `field` unless it has at most
/// [`MAX_PLATFORM_ID_CHARS`] ASCII letters, digits and `-_.:@` (so a link whose placeholders the
/// platform did not fill in, such as `{{%PROLIFIC_PID%}}`, is refused by name).
fn platform_id(field: &str, value: Option<&str>) -> ApiResult<Option<String>> {
    let Some(value) = value.map(str::trim).filter(|v| !v.is_empty()) else {
        return Ok(None);
    };
    let allowed = |c: char| c.is_ascii_alphanumeric() || "-_.:@".contains(c);
    if value.chars().count() > MAX_PLATFORM_ID_CHARS || !value.chars().all(allowed) {
        return Err(ApiError::invalid(format!(
            "{field}: expected at most {MAX_PLATFORM_ID_CHARS} ASCII letters, digits and - _ . : @"
        )));
    }
    Ok(Some(value.to_owned()))
}

impl PlatformIds {
    fn check(join: &JoinRequest) -> ApiResult<Self> {
        Ok(Self {
            external_id: platform_id("external_id", join.external_id.as_deref())?,
            study_id: platform_id("study_id", join.study_id.as_deref())?,
            session_id: platform_id("session_id", join.session_id.as_deref())?,
        })
    }
}

/// `POST /api/v1/join`: 201 with a new annotator's token, or 200 with a fresh token of the
/// annotator that joined before with the same `external_id` (rate-limited per client).
pub async fn join(
    State(state): State<AppState>,
    extensions: Extensions,
    headers: HeaderMap,
    ApiJson(join): ApiJson<JoinRequest>,
) -> ApiResult<(StatusCode, Json<wire::Joined>)> {
    let client = request_client(&state, &extensions, &headers);
    // Failed tries have a small budget; successful ones a larger one, so a class behind one
    // address can all join with a good link while a leaked link cannot flood the campaign.
    state.join_limiter().check(&client)?;
    state.successful_join_limiter().check(&client)?;
    let name = match join.name.as_deref().map(str::trim).filter(|n| !n.is_empty()) {
        Some(name) => Some(check_text("name", name, MAX_ANNOTATOR_NAME_CHARS)?.to_owned()),
        None => None,
    };
    let ids = PlatformIds::check(&join)?;
    let invite_hash = hash_token(join.invite_token.trim());
    let mut ledger = state.write_lock().await;
    // A second try only after an insert lost a race on the unique (campaign, external id) index
    // (which the campaign lock makes impossible on one database; the index is the backstop): the
    // retry finds the winner's row and resumes it.
    let mut tries = 0;
    let joined = loop {
        tries += 1;
        match join_once(&state, &mut ledger, &invite_hash, name.as_deref(), &ids).await {
            Err(Attempt::Lost) if tries < 2 => continue,
            Err(Attempt::Lost) => break Err(ApiError::conflict("external_id: joined twice at once; retry")),
            Err(Attempt::UnknownInvite) => break Err(state.join_limiter().failed_join(&client)),
            Err(Attempt::Failed(err)) => break Err(err),
            Ok(joined) => break Ok(joined),
        }
    }?;
    drop(ledger);
    state.successful_join_limiter().count(&client);
    let status = if joined.resumed {
        StatusCode::OK
    } else {
        StatusCode::CREATED
    };
    Ok((
        status,
        Json(wire::Joined {
            token: joined.token,
            annotator_id: joined.id,
            campaign_id: joined.campaign_id,
            name: joined.name,
            resumed: joined.resumed,
            external_id: ids.external_id,
        }),
    ))
}

/// A join that went through.
struct Joined {
    token: String,
    id: i64,
    campaign_id: i64,
    name: String,
    resumed: bool,
}

/// Why one try of a join did not go through.
enum Attempt {
    /// No such invite.
    UnknownInvite,
    /// The insert lost a race on the external id: try again.
    Lost,
    /// Any other refusal or fault.
    Failed(ApiError),
}

impl<E: Into<ApiError>> From<E> for Attempt {
    fn from(err: E) -> Self {
        Self::Failed(err.into())
    }
}

/// One transaction of a join, under the write lock and the campaign's lock (see `ledger`).
async fn join_once(
    state: &AppState,
    ledger: &mut Ledger,
    invite_hash: &str,
    name: Option<&str>,
    ids: &PlatformIds,
) -> Result<Joined, Attempt> {
    let mut tx = state.db().pool.begin().await?;
    let (campaign_id, uses, max_uses, revoked): (i64, i64, Option<i64>, Option<i64>) =
        sqlx::query_as("SELECT campaign_id, uses, max_uses, revoked_at FROM invites WHERE hash = $1")
            .bind(invite_hash)
            .fetch_optional(&mut *tx)
            .await?
            .ok_or(Attempt::UnknownInvite)?;
    crate::invites::refuse_unusable(0, None, revoked)?;
    ledger.changing(&mut tx, campaign_id).await?;
    let token = new_token();
    let now = now_ms();
    if let Some(external_id) = &ids.external_id {
        let known: Option<(i64, String, Option<i64>)> =
            sqlx::query_as("SELECT id, name, revoked_at FROM annotators WHERE campaign_id = $1 AND external_id = $2")
                .bind(campaign_id)
                .bind(external_id)
                .fetch_optional(&mut *tx)
                .await?;
        if let Some((id, name, revoked_at)) = known {
            if revoked_at.is_some() {
                return Err(Attempt::Failed(ApiError::forbidden(
                    "your access to this campaign was revoked by its owner",
                )));
            }
            insert_token(&mut tx, &token, id, now).await?;
            sqlx::query(
                "UPDATE annotators SET study_id = COALESCE($1, study_id), session_id = COALESCE($2, session_id) WHERE id = $3",
            )
            .bind(&ids.study_id)
            .bind(&ids.session_id)
            .bind(id)
            .execute(&mut *tx)
            .await
            ?;
            tx.commit().await?;
            ledger.committed(campaign_id);
            return Ok(Joined {
                token,
                id,
                campaign_id,
                name,
                resumed: true,
            });
        }
    }
    crate::invites::refuse_unusable(uses, max_uses, None)?;
    let name = name
        .map(str::to_owned)
        .or_else(|| ids.external_id.clone())
        .unwrap_or_else(|| format!("annotator-{}", &token[..6]));
    let inserted = sqlx::query_scalar(
        "INSERT INTO annotators (campaign_id, name, seed, created_at, external_id, study_id, session_id) \
         VALUES ($1, $2, $3, $4, $5, $6, $7) RETURNING id",
    )
    .bind(campaign_id)
    .bind(&name)
    .bind(0_i64)
    .bind(now)
    .bind(&ids.external_id)
    .bind(&ids.study_id)
    .bind(&ids.session_id)
    .fetch_one(&mut *tx)
    .await;
    let id: i64 = match inserted {
        Ok(id) => id,
        Err(sqlx::Error::Database(err)) if err.is_unique_violation() => return Err(Attempt::Lost),
        Err(err) => return Err(Attempt::Failed(err.into())),
    };
    // The seed of its clip order follows from its id, so the same requests give the same
    // assignments (a simulated crowd is reproducible); the order is no secret, the token is.
    let seed = order_seed(campaign_id, id);
    sqlx::query("UPDATE annotators SET seed = $1 WHERE id = $2")
        .bind(seed)
        .bind(id)
        .execute(&mut *tx)
        .await?;
    insert_token(&mut tx, &token, id, now).await?;
    // Conditional, so servers sharing the database can never use an invite beyond max_uses.
    let counted = sqlx::query(
        "UPDATE invites SET uses = uses + 1 WHERE hash = $1 AND revoked_at IS NULL \
         AND (max_uses IS NULL OR uses < max_uses)",
    )
    .bind(invite_hash)
    .execute(&mut *tx)
    .await?;
    if counted.rows_affected() == 0 {
        return Err(Attempt::Failed(ApiError::forbidden(
            "this invite link has been used up",
        )));
    }
    tx.commit().await?;
    // No reload: the loaded ledger gains the annotator (the version it bumped is its own).
    ledger.committed(campaign_id);
    ledger.add_annotator(campaign_id, id, seed, now);
    Ok(Joined {
        token,
        id,
        campaign_id,
        name,
        resumed: false,
    })
}

/// Stores an annotator token's hash.
async fn insert_token(
    tx: &mut sqlx::Transaction<'static, sqlx::Any>,
    token: &str,
    annotator: i64,
    now: i64,
) -> Result<(), Attempt> {
    sqlx::query("INSERT INTO tokens (hash, role, annotator_id, created_at) VALUES ($1, 'annotator', $2, $3)")
        .bind(hash_token(token))
        .bind(annotator)
        .bind(now)
        .execute(&mut **tx)
        .await?;
    Ok(())
}
