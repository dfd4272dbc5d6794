//! Bearer tokens (random, stored as SHA-256), the caller extractor, admin-token rotation and
//! annotator revocation, and the join rate limiters.

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use axum::Json;
use axum::extract::{FromRequestParts, State};
use axum::http::request::Parts;
use axum::http::{StatusCode, header};
use serde_json::{Value, json};
use sha2::{Digest, Sha256};
use sqlx::Row;

use crate::AppState;
use crate::db::{Db, now_ms};
use crate::error::{ApiError, ApiPath, ApiResult};

/// A new random token: 32 bytes from the OS, hex-encoded.
pub fn new_token() -> String {
    let mut bytes = [0u8; 32];
    getrandom::fill(&mut bytes).expect("the OS random source is available");
    hex::encode(bytes)
}

/// The stored form of a token.
pub fn hash_token(token: &str) -> String {
    hex::encode(Sha256::digest(token.as_bytes()))
}

/// Who is calling.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Caller {
    /// The campaign owner.
    Admin,
    /// An annotator of one campaign.
    Annotator {
        /// Annotator id.
        id: i64,
        /// The campaign the annotator joined.
        campaign_id: i64,
    },
}

impl Caller {
    /// Fails with 403 unless the caller is the admin.
    pub fn require_admin(self) -> ApiResult<()> {
        match self {
            Self::Admin => Ok(()),
            Self::Annotator { .. } => Err(ApiError::forbidden("this route needs the admin token")),
        }
    }

    /// The annotator's (id, campaign), or 403 for the admin.
    pub fn annotator(self) -> ApiResult<(i64, i64)> {
        match self {
            Self::Annotator { id, campaign_id } => Ok((id, campaign_id)),
            Self::Admin => Err(ApiError::forbidden("this route is for annotators; join with an invite")),
        }
    }
}

impl FromRequestParts<AppState> for Caller {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, Self::Rejection> {
        let unauthorized = |m: &str| ApiError::new(StatusCode::UNAUTHORIZED, "unauthorized", m);
        let header = parts.headers.get(header::AUTHORIZATION).and_then(|v| v.to_str().ok());
        let token = header
            .and_then(|h| h.strip_prefix("Bearer "))
            .ok_or_else(|| unauthorized("send `Authorization: Bearer <token>`"))?;
        let hash = hash_token(token.trim());
        let now = Instant::now();
        let cached = state
            .token_cache()
            .read()
            .unwrap_or_else(|p| p.into_inner())
            .get(&hash)
            .copied();
        if let Some(known) = cached.filter(|k| k.valid_until.is_none_or(|until| until > now)) {
            return Ok(known.caller);
        }
        let row = sqlx::query("SELECT t.role, t.annotator_id, a.campaign_id FROM tokens t LEFT JOIN annotators a ON a.id = t.annotator_id WHERE t.hash = $1")
            .bind(&hash)
            .fetch_optional(&state.db().pool)
            .await?
            .ok_or_else(|| unauthorized("unknown token"))?;
        let role: String = row.try_get(0)?;
        let caller = if role == "admin" {
            Self::Admin
        } else {
            Self::Annotator {
                id: row.try_get(1)?,
                campaign_id: row.try_get(2)?,
            }
        };
        let known = KnownToken {
            caller,
            valid_until: Some(now + TOKEN_CACHE_TTL),
        };
        state
            .token_cache()
            .write()
            .unwrap_or_else(|p| p.into_inner())
            .insert(hash, known);
        Ok(caller)
    }
}

/// How long a token checked against the database is trusted from memory: a token revoked or
/// rotated through another server sharing the database stops working within this time (through
/// this one, at once).
pub const TOKEN_CACHE_TTL: Duration = Duration::from_secs(10);

/// A token's caller as kept in memory, until `valid_until` (`None`: for the process's life).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KnownToken {
    /// Who the token belongs to.
    pub caller: Caller,
    /// When to check the database again.
    pub valid_until: Option<Instant>,
}

/// Forgets the kept tokens that match `which` (after a revocation or rotation).
pub fn forget_tokens(state: &AppState, which: impl Fn(Caller) -> bool) {
    state
        .token_cache()
        .write()
        .unwrap_or_else(|p| p.into_inner())
        .retain(|_, known| known.valid_until.is_none() || !which(known.caller));
}

/// Where the server's admin token came from, for the start-up message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AdminToken {
    /// The database had none, so this one was generated and stored (hashed): show it once.
    Generated(String),
    /// The database already holds one (the token printed on the first start).
    Stored,
    /// The token given (from `SCENERISK_ADMIN_TOKEN`) is stored (hashed) if it was not already.
    Given,
}

/// Makes sure an admin token exists: with `given` (from `SCENERISK_ADMIN_TOKEN`), it becomes the
/// only stored admin token (a previous one stops working); else one is created on first start.
/// Says which, with the new token when one was created (to print once).
pub async fn ensure_admin_token(db: &Db, given: Option<&str>) -> Result<AdminToken, sqlx::Error> {
    if let Some(token) = given {
        replace_admin_token(db, token).await?;
        return Ok(AdminToken::Given);
    }
    let existing: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM tokens WHERE role = 'admin'")
        .fetch_one(&db.pool)
        .await?;
    if existing > 0 {
        return Ok(AdminToken::Stored);
    }
    let token = new_token();
    replace_admin_token(db, &token).await?;
    Ok(AdminToken::Generated(token))
}

/// Makes `token` the only stored admin token, in one transaction.
pub async fn replace_admin_token(db: &Db, token: &str) -> Result<(), sqlx::Error> {
    let hash = hash_token(token);
    let mut tx = db.pool.begin().await?;
    sqlx::query("DELETE FROM tokens WHERE role = 'admin' AND hash <> $1")
        .bind(&hash)
        .execute(&mut *tx)
        .await?;
    sqlx::query("INSERT INTO tokens (hash, role, created_at) VALUES ($1, 'admin', $2) ON CONFLICT (hash) DO NOTHING")
        .bind(&hash)
        .bind(now_ms())
        .execute(&mut *tx)
        .await?;
    tx.commit().await
}

/// `POST /api/v1/admin/rotate-token` (admin): a new admin token, shown once; every other stored
/// admin token stops working (through other servers on the database within [`TOKEN_CACHE_TTL`]).
pub async fn rotate_admin_token(State(state): State<AppState>, caller: Caller) -> ApiResult<Json<Value>> {
    caller.require_admin()?;
    let token = new_token();
    replace_admin_token(state.db(), &token).await?;
    forget_tokens(&state, |c| c == Caller::Admin);
    tracing::warn!("the admin token was rotated through the API");
    Ok(Json(json!({"admin_token": token})))
}

/// `POST /api/v1/campaigns/{id}/annotators/{annotator_id}/revoke` (admin): the annotator's tokens
/// stop working and its open leases return to the pool; its ratings stay and count.
pub async fn revoke_annotator(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath((campaign_id, annotator)): ApiPath<(i64, i64)>,
) -> ApiResult<Json<Value>> {
    caller.require_admin()?;
    let mut ledger = state.write_lock().await;
    let mut tx = state.db().pool.begin().await?;
    ledger.changing(&mut tx, campaign_id).await?;
    let now = now_ms();
    let marked =
        sqlx::query("UPDATE annotators SET revoked_at = COALESCE(revoked_at, $1) WHERE id = $2 AND campaign_id = $3")
            .bind(now)
            .bind(annotator)
            .bind(campaign_id)
            .execute(&mut *tx)
            .await?;
    if marked.rows_affected() == 0 {
        return Err(ApiError::not_found(format!(
            "no annotator {annotator} in campaign {campaign_id}"
        )));
    }
    let released = sqlx::query(
        "UPDATE assignments SET expires_at = $1 WHERE annotator_id = $2 AND completed_at IS NULL AND expires_at > $1",
    )
    .bind(now)
    .bind(annotator)
    .execute(&mut *tx)
    .await?
    .rows_affected();
    sqlx::query("DELETE FROM tokens WHERE annotator_id = $1")
        .bind(annotator)
        .execute(&mut *tx)
        .await?;
    tx.commit().await?;
    ledger.forget(campaign_id);
    drop(ledger);
    forget_tokens(&state, |c| matches!(c, Caller::Annotator { id, .. } if id == annotator));
    Ok(Json(
        json!({"annotator_id": annotator, "revoked": true, "released_leases": released}),
    ))
}

/// A new admin token valid only while this process runs: kept in the token cache, never stored.
/// For the server's own calls (e.g. seeding the demo on a later start, when only the stored
/// token's hash is known).
pub fn process_admin_token(state: &AppState) -> String {
    let token = new_token();
    let known = KnownToken {
        caller: Caller::Admin,
        valid_until: None,
    };
    state
        .token_cache()
        .write()
        .unwrap_or_else(|p| p.into_inner())
        .insert(hash_token(&token), known);
    token
}

/// A fixed-window limiter: at most `limit` events per `window` per key.
pub struct RateLimiter {
    limit: u32,
    window: Duration,
    /// What the 429 says.
    refusal: &'static str,
    seen: Mutex<HashMap<String, (u32, Instant)>>,
}

impl RateLimiter {
    /// A limiter allowing `limit` events per `window`, refusing with `refusal`.
    pub fn new(limit: u32, window: Duration, refusal: &'static str) -> Self {
        Self {
            limit,
            window,
            refusal,
            seen: Mutex::new(HashMap::new()),
        }
    }

    /// `Err` with 429 while `key` is over its limit (nothing is counted).
    pub fn check(&self, key: &str) -> ApiResult<()> {
        let mut seen = self.seen.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        let now = Instant::now();
        seen.retain(|_, (_, start)| now.duration_since(*start) < self.window);
        if seen.get(key).is_some_and(|(count, _)| *count >= self.limit) {
            return Err(ApiError::new(
                StatusCode::TOO_MANY_REQUESTS,
                "rate_limited",
                self.refusal,
            ));
        }
        Ok(())
    }

    /// Counts one event of `key`.
    pub fn count(&self, key: &str) {
        let mut seen = self.seen.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        seen.entry(key.to_owned()).or_insert((0, Instant::now())).0 += 1;
    }

    /// Counts a try with an unknown invite token from `key`; the 401 to answer it with.
    pub fn failed_join(&self, key: &str) -> ApiError {
        self.count(key);
        ApiError::new(StatusCode::UNAUTHORIZED, "unauthorized", "unknown invite token")
    }
}

/// The key this request's client is counted under (see [`client_key`]), as the access log worked it out.
pub fn request_client(
    state: &AppState,
    extensions: &axum::http::Extensions,
    headers: &axum::http::HeaderMap,
) -> String {
    if let Some(ClientKey(known)) = extensions.get::<ClientKey>() {
        return known.clone();
    }
    let peer = extensions
        .get::<axum::extract::ConnectInfo<std::net::SocketAddr>>()
        .map(|c| c.0.ip());
    let forwarded_for = headers.get("x-forwarded-for").and_then(|v| v.to_str().ok());
    client_key(peer, forwarded_for, state.trusts_forwarded_for())
}

/// A request's client key, worked out once by the access log for the layers and handlers after it.
#[derive(Debug, Clone)]
pub struct ClientKey(pub String);

/// The key the join limiter counts a client under: its IPv4 address or its IPv6 /64 (one
/// subscriber's usual allocation). Behind a trusted reverse proxy (`trust_forwarded_for`) the
/// client is the last `X-Forwarded-For` entry, the one that proxy appended.
pub fn client_key(peer: Option<IpAddr>, forwarded_for: Option<&str>, trust_forwarded_for: bool) -> String {
    let forwarded = forwarded_for
        .filter(|_| trust_forwarded_for)
        .and_then(|list| list.rsplit(',').next())
        .and_then(|last| last.trim().parse::<IpAddr>().ok());
    match forwarded.or(peer) {
        Some(IpAddr::V4(ip)) => ip.to_string(),
        Some(IpAddr::V6(ip)) => match ip.to_ipv4_mapped() {
            Some(v4) => v4.to_string(),
            None => {
                let s = ip.segments();
                format!("{:x}:{:x}:{:x}:{:x}::/64", s[0], s[1], s[2], s[3])
            }
        },
        None => "unknown client".to_owned(),
    }
}
