//! Bearer tokens (random, stored as SHA-256), the caller extractor, and the join rate limiter.

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use axum::extract::FromRequestParts;
use axum::http::request::Parts;
use axum::http::{StatusCode, header};
use sha2::{Digest, Sha256};
use sqlx::Row;

use crate::AppState;
use crate::db::{Db, now_ms};
use crate::error::{ApiError, ApiResult};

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
        if let Some(&caller) = state.token_cache().read().unwrap_or_else(|p| p.into_inner()).get(&hash) {
            return Ok(caller);
        }
        let row = sqlx::query("SELECT t.role, t.annotator_id, a.campaign_id FROM tokens t LEFT JOIN annotators a ON a.id = t.annotator_id WHERE t.hash = $1")
            .bind(&hash)
            .fetch_optional(&state.db().pool)
            .await?
            .ok_or_else(|| unauthorized("unknown token"))?;
        let role: String = row.try_get(0)?;
        if role == "admin" {
            return Ok(Self::Admin);
        }
        Ok(Self::Annotator {
            id: row.try_get(1)?,
            campaign_id: row.try_get(2)?,
        })
    }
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

/// Makes sure an admin token exists: stores `given` (from `SCENERISK_ADMIN_TOKEN`) if set, else
/// creates one on first start. Says which, with the new token when one was created (to print once).
pub async fn ensure_admin_token(db: &Db, given: Option<&str>) -> Result<AdminToken, sqlx::Error> {
    if let Some(token) = given {
        sqlx::query(
            "INSERT INTO tokens (hash, role, created_at) VALUES ($1, 'admin', $2) ON CONFLICT (hash) DO NOTHING",
        )
        .bind(hash_token(token))
        .bind(now_ms())
        .execute(&db.pool)
        .await?;
        return Ok(AdminToken::Given);
    }
    let existing: i64 = sqlx::query("SELECT COUNT(*) FROM tokens WHERE role = 'admin'")
        .fetch_one(&db.pool)
        .await?
        .try_get(0)?;
    if existing > 0 {
        return Ok(AdminToken::Stored);
    }
    let token = new_token();
    sqlx::query("INSERT INTO tokens (hash, role, created_at) VALUES ($1, 'admin', $2)")
        .bind(hash_token(&token))
        .bind(now_ms())
        .execute(&db.pool)
        .await?;
    Ok(AdminToken::Generated(token))
}

/// A new admin token valid only while this process runs: kept in the token cache, never stored.
/// For the server's own calls (e.g. seeding the demo on a later start, when only the stored
/// token's hash is known).
pub fn process_admin_token(state: &AppState) -> String {
    let token = new_token();
    state
        .token_cache()
        .write()
        .unwrap_or_else(|p| p.into_inner())
        .insert(hash_token(&token), Caller::Admin);
    token
}

/// A fixed-window limiter: at most `limit` events per `window` per key.
pub struct RateLimiter {
    limit: u32,
    window: Duration,
    seen: Mutex<HashMap<String, (u32, Instant)>>,
}

impl RateLimiter {
    /// A limiter allowing `limit` events per `window`.
    pub fn new(limit: u32, window: Duration) -> Self {
        Self {
            limit,
            window,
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
                "too many failed joins from your network; wait a minute",
            ));
        }
        Ok(())
    }

    /// Counts a try with an unknown invite token from `key`; the 401 to answer it with.
    pub fn failed_join(&self, key: &str) -> ApiError {
        let mut seen = self.seen.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        seen.entry(key.to_owned()).or_insert((0, Instant::now())).0 += 1;
        ApiError::new(StatusCode::UNAUTHORIZED, "unauthorized", "unknown invite token")
    }
}

/// The join limiter's key for this request's client (see [`client_key`]).
pub fn request_client(
    state: &AppState,
    extensions: &axum::http::Extensions,
    headers: &axum::http::HeaderMap,
) -> String {
    let peer = extensions
        .get::<axum::extract::ConnectInfo<std::net::SocketAddr>>()
        .map(|c| c.0.ip());
    let forwarded_for = headers.get("x-forwarded-for").and_then(|v| v.to_str().ok());
    client_key(peer, forwarded_for, state.trusts_forwarded_for())
}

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
