//! SceneRisk annotation server: campaigns, invite-only annotators, fair assignment with leases,
//! durable idempotent ratings, gold clips, agreement and exports. The JSON API lives under
//! `/api/v1/` (see `docs/api.md`); the built web app is served from `dist/` with SPA fallback,
//! precompressed and with cache headers ([`web`], [`precompress`]).

pub mod access;
pub mod annotate;
pub mod answers;
pub mod assign;
pub mod auth;
pub mod campaigns;
pub mod clips;
pub mod commit;
pub mod db;
pub mod error;
pub mod gold;
pub mod invites;
pub mod join;
pub mod ledger;
pub mod participant;
pub mod payments;
pub mod precompress;
pub mod ratings;
pub mod report_cache;
pub mod reports;
pub mod serve;
pub mod settle;
pub mod web;
pub mod wire;
pub mod writes;

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::http::StatusCode;
use axum::middleware;
use axum::response::IntoResponse;
use axum::routing::{get, post};
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::compression::CompressionLayer;
use tower_http::set_header::SetResponseHeaderLayer;
use tower_http::timeout::{RequestBodyTimeoutLayer, TimeoutLayer};

use crate::auth::RateLimiter;
use crate::commit::Job;
use crate::db::Db;
use crate::error::ApiError;
use crate::ledger::Ledger;

/// Largest JSON body accepted by ordinary routes.
pub const BODY_LIMIT: usize = 64 * 1024;
/// Largest body of the routes anyone may call without a token (`join`, `invites/check`).
pub const PUBLIC_BODY_LIMIT: usize = 4 * 1024;
/// Largest clip or prediction import.
pub const IMPORT_LIMIT: usize = 256 * 1024 * 1024;
/// Default number of failed joins allowed per client network per minute.
pub const JOINS_PER_MINUTE: u32 = 20;
/// Successful joins allowed per client network per minute (a class behind one address can join
/// together; a leaked unlimited invite cannot flood the campaign).
pub const SUCCESSFUL_JOINS_PER_MINUTE: u32 = 60;
/// Annotator views of clips kept in memory for `next` (the clips in progress: assignment prefers
/// clips closest to completion, so annotators work on few clips at a time).
pub const CLIP_VIEW_CACHE: std::num::NonZeroUsize = std::num::NonZeroUsize::new(512).unwrap();

/// Shared state of the handlers.
#[derive(Clone)]
pub struct AppState(Arc<Inner>);

struct Inner {
    db: Db,
    write_lock: tokio::sync::Mutex<Ledger>,
    queue: std::sync::Mutex<Vec<Job>>,
    tokens: std::sync::RwLock<HashMap<String, auth::KnownToken>>,
    clip_views: std::sync::Mutex<lru::LruCache<(i64, String), annotate::ClipView>>,
    joins: RateLimiter,
    successful_joins: RateLimiter,
    limits: serve::ConnectionLimits,
    in_flight: access::ClientCounts,
    import_budget: Arc<tokio::sync::Semaphore>,
    hsts: bool,
    reports: report_cache::ReportCache,
    trust_forwarded_for: bool,
    public_url: String,
}

impl AppState {
    /// State over `db`; `public_url` prefixes invite links (e.g. `http://127.0.0.1:8080`); at most
    /// `joins_per_minute` joins per client IP.
    pub fn new(db: Db, public_url: impl Into<String>, joins_per_minute: u32) -> Self {
        Self(Arc::new(Inner {
            // Several servers may share a PostgreSQL database (see `ledger`).
            write_lock: tokio::sync::Mutex::new(Ledger::new(db.kind == db::DbKind::Postgres)),
            db,
            queue: std::sync::Mutex::new(Vec::new()),
            tokens: std::sync::RwLock::new(HashMap::new()),
            clip_views: std::sync::Mutex::new(lru::LruCache::new(CLIP_VIEW_CACHE)),
            joins: RateLimiter::new(
                joins_per_minute,
                Duration::from_secs(60),
                "too many failed joins from your network; wait a minute",
            ),
            successful_joins: RateLimiter::new(
                SUCCESSFUL_JOINS_PER_MINUTE.max(joins_per_minute),
                Duration::from_secs(60),
                "too many joins from your network; wait a minute",
            ),
            limits: serve::ConnectionLimits::default(),
            in_flight: access::ClientCounts::default(),
            import_budget: Arc::new(tokio::sync::Semaphore::new(access::IMPORT_BUDGET_KIB as usize)),
            hsts: false,
            reports: report_cache::ReportCache::default(),
            trust_forwarded_for: false,
            public_url: public_url.into(),
        }))
    }

    /// The state behind a trusted reverse proxy: the join limiter reads the client address from
    /// the last `X-Forwarded-For` entry. Call before the state is shared.
    pub fn behind_trusted_proxy(mut self) -> Self {
        Arc::get_mut(&mut self.0)
            .expect("behind_trusted_proxy is called before the state is shared")
            .trust_forwarded_for = true;
        self
    }

    /// The state with these timeouts and caps (default [`serve::ConnectionLimits::default`]).
    /// Call before the state is shared.
    pub fn with_limits(mut self, limits: serve::ConnectionLimits) -> Self {
        Arc::get_mut(&mut self.0)
            .expect("with_limits is called before the state is shared")
            .limits = limits;
        self
    }

    /// The state of a server that TLS is in front of: answers carry `Strict-Transport-Security`.
    /// Call before the state is shared.
    pub fn behind_tls(mut self) -> Self {
        Arc::get_mut(&mut self.0)
            .expect("behind_tls is called before the state is shared")
            .hsts = true;
        self
    }

    /// The timeouts and caps.
    pub fn limits(&self) -> &serve::ConnectionLimits {
        &self.0.limits
    }

    /// Requests in flight per client.
    pub fn in_flight(&self) -> &access::ClientCounts {
        &self.0.in_flight
    }

    /// The server-wide budget of import bodies, in KiB.
    pub fn import_budget(&self) -> &Arc<tokio::sync::Semaphore> {
        &self.0.import_budget
    }

    /// The limiter of successful joins per client.
    pub fn successful_join_limiter(&self) -> &RateLimiter {
        &self.0.successful_joins
    }

    /// Whether the join limiter trusts `X-Forwarded-For` (see [`Self::behind_trusted_proxy`]).
    pub fn trusts_forwarded_for(&self) -> bool {
        self.0.trust_forwarded_for
    }

    /// The database.
    pub fn db(&self) -> &Db {
        &self.0.db
    }

    /// Serialises writes that check-then-insert (assignment, ratings, imports); guards the ledger.
    pub async fn write_lock(&self) -> tokio::sync::MutexGuard<'_, Ledger> {
        self.0.write_lock.lock().await
    }

    /// Jobs waiting for the next group commit.
    pub fn queue(&self) -> &std::sync::Mutex<Vec<Job>> {
        &self.0.queue
    }

    /// Callers by token hash, filled on first use and trusted for [`auth::TOKEN_CACHE_TTL`].
    pub fn token_cache(&self) -> &std::sync::RwLock<HashMap<String, auth::KnownToken>> {
        &self.0.tokens
    }

    /// Recently sent annotator views by (campaign, clip id); cleared when predictions are imported.
    pub fn clip_views(&self) -> std::sync::MutexGuard<'_, lru::LruCache<(i64, String), annotate::ClipView>> {
        self.0.clip_views.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The join rate limiter.
    pub fn join_limiter(&self) -> &RateLimiter {
        &self.0.joins
    }

    /// The kept reports.
    pub fn reports(&self) -> &report_cache::ReportCache {
        &self.0.reports
    }

    /// Base URL for links.
    pub fn public_url(&self) -> &str {
        &self.0.public_url
    }
}

/// The API router (and, when `dist` is given, the web app with SPA fallback; see [`web`]), inside
/// the layers every request passes: the access log, the security headers, the panic catcher, the
/// per-client cap, the request timeout and the body timeout (see [`access`]).
pub fn router(state: AppState, dist: Option<PathBuf>) -> Router {
    // A route's own limit, checked against the announced length before any of the body is read.
    let limited = |limit: usize| {
        tower::ServiceBuilder::new()
            .layer(middleware::from_fn_with_state(limit, access::early_413))
            .layer(DefaultBodyLimit::max(limit))
    };
    // Too large is answered before the import takes any of the budget.
    let import = tower::ServiceBuilder::new()
        .layer(limited(IMPORT_LIMIT))
        .layer(middleware::from_fn_with_state(state.clone(), access::import_budget));
    let api = Router::new()
        .route("/campaigns", get(campaigns::list).post(campaigns::create))
        .route("/campaigns/{id}", get(campaigns::get).patch(campaigns::update))
        .route(
            "/campaigns/{id}/invites",
            get(invites::list).post(campaigns::create_invite),
        )
        .route("/campaigns/{id}/invites/{invite_id}/revoke", post(invites::revoke))
        .route("/campaigns/{id}/clips", post(clips::import).layer(import.clone()))
        .route("/campaigns/{id}/gold", post(clips::mark_gold))
        .route(
            "/campaigns/{id}/predictions",
            post(clips::import_predictions).layer(import),
        )
        .route("/campaigns/{id}/aggregates", get(reports::get_aggregates))
        .route("/campaigns/{id}/ratings", get(reports::get_ratings))
        .route("/campaigns/{id}/agreement", get(reports::get_agreement))
        .route("/campaigns/{id}/annotators", get(reports::get_annotators))
        .route("/campaigns/{id}/participants", get(payments::get_participants))
        .route(
            "/campaigns/{id}/annotators/{annotator_id}/revoke",
            post(auth::revoke_annotator),
        )
        .route("/campaigns/{id}/export/clips.jsonl", get(reports::export_clips))
        .route("/campaigns/{id}/export/labels.txt", get(reports::export_label_txt))
        .route("/admin/rotate-token", post(auth::rotate_admin_token))
        .route("/join", post(join::join).layer(limited(PUBLIC_BODY_LIMIT)))
        .route("/invites/check", post(invites::check).layer(limited(PUBLIC_BODY_LIMIT)))
        .route("/me", get(campaigns::me))
        .route("/consent", post(participant::consent))
        .route("/next", get(annotate::next))
        .route("/ratings", post(annotate::submit))
        .route("/answers", post(annotate::answer))
        .route("/clips/{clip_id}/prediction", get(annotate::prediction))
        .fallback(|| async { ApiError::not_found("no such API route") })
        .method_not_allowed_fallback(|| async {
            ApiError::new(
                StatusCode::METHOD_NOT_ALLOWED,
                "method_not_allowed",
                "this route does not take that method (see docs/api.md)",
            )
        })
        .layer(DefaultBodyLimit::max(BODY_LIMIT))
        .layer(CompressionLayer::new())
        .layer(middleware::from_fn(compress_reads_only));
    let limits = *state.limits();
    let inline = dist
        .as_ref()
        .and_then(|dir| std::fs::read_to_string(dir.join("index.html")).ok())
        .map(|html| access::inline_scripts(&html))
        .unwrap_or_default();
    let csp = access::content_security_policy(&inline);
    let app = Router::new().nest("/api/v1", api).with_state(state.clone());
    let app = match dist {
        Some(dir) => app.fallback_service(web::service(&dir)),
        None => app,
    };
    let app = app
        .layer(RequestBodyTimeoutLayer::new(limits.body_read_timeout))
        .layer(TimeoutLayer::with_status_code(
            StatusCode::REQUEST_TIMEOUT,
            limits.request_timeout,
        ))
        .layer(middleware::from_fn_with_state(state.clone(), access::per_client))
        .layer(CatchPanicLayer::custom(panic_response));
    let app = access::security_headers(&csp, state.0.hsts)
        .into_iter()
        .fold(app, |app, (name, value)| {
            app.layer(SetResponseHeaderLayer::if_not_present(name, value))
        });
    app.layer(middleware::from_fn_with_state(state, access::access_log))
}

/// Lets the compression layer see `Accept-Encoding` only on `GET`s: reads (clips, reports,
/// exports) are what is large, and the answers to writes, which carry fresh tokens beside
/// client-chosen text, stay uncompressed (no compression side channel on a secret).
async fn compress_reads_only(mut request: axum::extract::Request, next: middleware::Next) -> axum::response::Response {
    if request.method() != axum::http::Method::GET {
        request.headers_mut().remove(axum::http::header::ACCEPT_ENCODING);
    }
    next.run(request).await
}

/// The JSON 500 of a handler that panicked, logged with the panic's message.
fn panic_response(panic: Box<dyn std::any::Any + Send + 'static>) -> axum::response::Response {
    let message = panic
        .downcast_ref::<String>()
        .map(String::as_str)
        .or_else(|| panic.downcast_ref::<&str>().copied())
        .unwrap_or("a handler panicked");
    tracing::error!("handler panicked: {message}");
    ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", "internal error").into_response()
}
