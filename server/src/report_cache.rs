//! The campaign owner's heavy reads (aggregates, agreement, annotators, exports) computed off the
//! request threads, one at a time, and kept per campaign version: a dashboard refresh costs one
//! indexed read when nothing changed, and refreshes never compete with raters for both cores.
//!
//! A report is valid while the campaign's `ledger_version` (bumped by every transaction that
//! changes its clips, annotators, assignments or ratings) is unchanged and, for reports that count
//! open leases, until the next open lease expires.

use std::num::NonZeroUsize;
use std::sync::{Arc, Mutex};

use axum::body::Bytes;
use axum::http::{HeaderName, StatusCode, header};
use axum::response::{IntoResponse, Response};

use crate::AppState;
use crate::db::now_ms;
use crate::error::{ApiError, ApiResult};

/// Response header naming the campaign's label rule.
pub const LABEL_RULE_HEADER: HeaderName = HeaderName::from_static("x-scenerisk-label-rule");
/// Reports kept (an LRU over every campaign and kind).
const KEPT: NonZeroUsize = NonZeroUsize::new(32).unwrap();
/// Largest report body kept; a larger export is computed again on each call.
const MAX_KEPT_BYTES: usize = 64 * 1024 * 1024;

/// A computed report, ready to answer.
#[derive(Debug)]
pub struct Report {
    /// The `Content-Type`.
    pub content_type: &'static str,
    /// The campaign's label rule, sent as `x-scenerisk-label-rule` when set.
    pub label_rule: Option<String>,
    /// The body.
    pub body: Bytes,
    /// Time (ms since the epoch) from which the report is stale even at the same version.
    pub valid_until: i64,
}

impl Report {
    /// A report that stays valid until the campaign changes.
    pub fn new(content_type: &'static str, label_rule: Option<String>, body: impl Into<Bytes>) -> Self {
        Self {
            content_type,
            label_rule,
            body: body.into(),
            valid_until: i64::MAX,
        }
    }

    fn response(&self) -> Response {
        let mut response = ([(header::CONTENT_TYPE, self.content_type)], self.body.clone()).into_response();
        if let Some(rule) = self.label_rule.as_deref().and_then(|r| r.parse().ok()) {
            response.headers_mut().insert(LABEL_RULE_HEADER, rule);
        }
        response
    }
}

/// (campaign id, report kind): what a kept report answers.
type ReportKey = (i64, &'static str);

/// Kept reports by (campaign, kind), with the campaign version they were computed at.
pub struct ReportCache {
    kept: Mutex<lru::LruCache<ReportKey, (i64, Arc<Report>)>>,
    /// One report is computed at a time; the others wait (and usually find it kept).
    computing: tokio::sync::Semaphore,
}

impl Default for ReportCache {
    fn default() -> Self {
        Self {
            kept: Mutex::new(lru::LruCache::new(KEPT)),
            computing: tokio::sync::Semaphore::new(1),
        }
    }
}

impl ReportCache {
    fn get(&self, key: ReportKey, version: i64) -> Option<Arc<Report>> {
        let mut kept = self.kept.lock().unwrap_or_else(|p| p.into_inner());
        let now = now_ms();
        kept.get(&key)
            .filter(|(at, report)| *at == version && report.valid_until > now)
            .map(|(_, report)| Arc::clone(report))
    }

    fn put(&self, key: ReportKey, version: i64, report: &Arc<Report>) {
        if report.body.len() <= MAX_KEPT_BYTES {
            let mut kept = self.kept.lock().unwrap_or_else(|p| p.into_inner());
            kept.put(key, (version, Arc::clone(report)));
        }
    }
}

/// The campaign's current `ledger_version`, or 404.
async fn campaign_version(state: &AppState, id: i64) -> ApiResult<i64> {
    sqlx::query_scalar("SELECT ledger_version FROM campaigns WHERE id = $1")
        .bind(id)
        .fetch_optional(&state.db().pool)
        .await?
        .ok_or_else(|| ApiError::not_found(format!("no campaign {id}")))
}

/// Answers report `kind` of campaign `id` from the cache, or builds it (one build at a time) and
/// keeps it for this campaign version.
pub async fn cached(
    state: &AppState,
    id: i64,
    kind: &'static str,
    build: impl AsyncFnOnce() -> ApiResult<Report>,
) -> ApiResult<Response> {
    let cache = state.reports();
    let version = campaign_version(state, id).await?;
    if let Some(report) = cache.get((id, kind), version) {
        return Ok(report.response());
    }
    let _turn = cache.computing.acquire().await.map_err(|_| internal("closed"))?;
    let version = campaign_version(state, id).await?;
    if let Some(report) = cache.get((id, kind), version) {
        return Ok(report.response());
    }
    let report = Arc::new(build().await?);
    cache.put((id, kind), version, &report);
    Ok(report.response())
}

/// Runs CPU-heavy report work on a blocking thread, off the async workers that serve raters.
pub async fn blocking<T: Send + 'static>(work: impl FnOnce() -> ApiResult<T> + Send + 'static) -> ApiResult<T> {
    tokio::task::spawn_blocking(work)
        .await
        .map_err(|e| internal(&e.to_string()))?
}

fn internal(why: &str) -> ApiError {
    tracing::error!("report failed: {why}");
    ApiError::new(
        StatusCode::INTERNAL_SERVER_ERROR,
        "internal",
        "the report could not be computed",
    )
}
