//! Test harness: a fresh database per test (SQLite in a temp dir, or a new PostgreSQL database
//! when `SCENERISK_TEST_POSTGRES_URL` is set) and JSON requests through `tower::ServiceExt::oneshot`.

#![allow(dead_code)]

use axum::Router;
use axum::body::{Body, to_bytes};
use axum::http::{Request, StatusCode, header};
use scenerisk_server::{AppState, auth, db, router};
use serde_json::{Value, json};
use sqlx::Executor;
use tower::ServiceExt;

/// The admin token every test app is created with.
pub const ADMIN: &str = "test-admin-token";

/// An app over a fresh database.
pub struct TestApp {
    /// The router under test.
    pub router: Router,
    /// Its state (for direct DB checks).
    pub state: AppState,
    /// The database URL (for a second server on the same database).
    pub url: String,
    _dir: tempfile::TempDir,
}

/// A fresh database URL: a new PostgreSQL database, or SQLite in `dir`.
async fn fresh_database(dir: &std::path::Path) -> String {
    match std::env::var("SCENERISK_TEST_POSTGRES_URL") {
        Ok(base) => {
            sqlx::any::install_default_drivers();
            let name = format!("scenerisk_test_{}", &auth::new_token()[..16]);
            let admin = sqlx::AnyPool::connect(&base).await.expect("PostgreSQL reachable");
            admin
                .execute(format!("CREATE DATABASE {name}").as_str())
                .await
                .expect("create test database");
            let (prefix, _) = base.rsplit_once('/').expect("URL ends in /database");
            format!("{prefix}/{name}")
        }
        Err(_) => db::sqlite_url(dir),
    }
}

impl TestApp {
    /// A new app with the admin token [`ADMIN`].
    pub async fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let url = fresh_database(dir.path()).await;
        Self::over(url, dir).await
    }

    /// Another server (its own state and caches) on this app's database, as a second process would be.
    pub async fn sibling(&self) -> Self {
        Self::over(self.url.clone(), tempfile::tempdir().unwrap()).await
    }

    async fn over(url: String, dir: tempfile::TempDir) -> Self {
        let db = db::connect(&url).await.expect("database opens");
        auth::ensure_admin_token(&db, Some(ADMIN)).await.unwrap();
        let state = AppState::new(db, "http://scenerisk.test", scenerisk_server::JOINS_PER_MINUTE);
        Self {
            router: router(state.clone(), None),
            state,
            url,
            _dir: dir,
        }
    }

    /// Sends a request and decodes the answer as JSON (or, failing that, as a JSON string of the text).
    pub async fn send(
        &self,
        method: &str,
        path: &str,
        token: Option<&str>,
        body: Option<Body>,
        content_type: &str,
    ) -> (StatusCode, Value) {
        let mut req = Request::builder().method(method).uri(path);
        if let Some(t) = token {
            req = req.header(header::AUTHORIZATION, format!("Bearer {t}"));
        }
        let req = req
            .header(header::CONTENT_TYPE, content_type)
            .body(body.unwrap_or_else(Body::empty))
            .unwrap();
        let resp = self.router.clone().oneshot(req).await.unwrap();
        let status = resp.status();
        let bytes = to_bytes(resp.into_body(), usize::MAX).await.unwrap();
        let value = serde_json::from_slice(&bytes)
            .unwrap_or_else(|_| Value::String(String::from_utf8_lossy(&bytes).into_owned()));
        (status, value)
    }

    /// GET with a token.
    pub async fn get(&self, path: &str, token: &str) -> (StatusCode, Value) {
        self.send("GET", path, Some(token), None, "application/json").await
    }

    /// POST JSON with a token.
    pub async fn post(&self, path: &str, token: &str, body: Value) -> (StatusCode, Value) {
        self.send(
            "POST",
            path,
            Some(token),
            Some(Body::from(body.to_string())),
            "application/json",
        )
        .await
    }

    /// POST text (JSON Lines) with a token.
    pub async fn post_text(&self, path: &str, token: &str, text: String) -> (StatusCode, Value) {
        self.send(
            "POST",
            path,
            Some(token),
            Some(Body::from(text)),
            "application/x-ndjson",
        )
        .await
    }

    /// Creates a campaign with the given extra settings; returns its id.
    pub async fn campaign(&self, settings: Value) -> i64 {
        let mut body = json!({"name": "test campaign", "instructions": "rate the lane change"});
        body.as_object_mut()
            .unwrap()
            .extend(settings.as_object().unwrap().clone());
        let (status, c) = self.post("/api/v1/campaigns", ADMIN, body).await;
        assert_eq!(status, StatusCode::CREATED, "{c}");
        c["id"].as_i64().unwrap()
    }

    /// Imports `n` copies of the sample clip with ids `clip-000`…; returns the ids.
    pub async fn import_clips(&self, campaign: i64, n: usize) -> Vec<String> {
        let ids: Vec<String> = (0..n).map(|i| format!("clip-{i:03}")).collect();
        let text: String = ids.iter().map(|id| sample_clip(id) + "\n").collect();
        let (status, body) = self
            .post_text(&format!("/api/v1/campaigns/{campaign}/clips"), ADMIN, text)
            .await;
        assert_eq!(status, StatusCode::OK, "{body}");
        assert_eq!(body["imported"], n);
        ids
    }

    /// Creates an invite and joins with it; returns the annotator token.
    pub async fn annotator(&self, campaign: i64, name: &str) -> String {
        let (status, invite) = self
            .post(&format!("/api/v1/campaigns/{campaign}/invites"), ADMIN, json!({}))
            .await;
        assert_eq!(status, StatusCode::CREATED, "{invite}");
        let (status, joined) = self.post_join(invite["invite_token"].as_str().unwrap(), name).await;
        assert_eq!(status, StatusCode::CREATED, "{joined}");
        joined["token"].as_str().unwrap().to_owned()
    }

    /// POST /join (no bearer token needed).
    pub async fn post_join(&self, invite: &str, name: &str) -> (StatusCode, Value) {
        let body = json!({"invite_token": invite, "name": name}).to_string();
        self.send("POST", "/api/v1/join", None, Some(Body::from(body)), "application/json")
            .await
    }

    /// POST /join with `ids` (`external_id`, `study_id`, `session_id`, `name`) beside the invite.
    pub async fn join_with(&self, invite: &str, ids: Value) -> (StatusCode, Value) {
        let mut body = json!({"invite_token": invite});
        body.as_object_mut().unwrap().extend(ids.as_object().unwrap().clone());
        self.send(
            "POST",
            "/api/v1/join",
            None,
            Some(Body::from(body.to_string())),
            "application/json",
        )
        .await
    }

    /// A new invite token of `campaign` (`query`: e.g. `?max_uses=1`, or empty).
    pub async fn invite(&self, campaign: i64, query: &str) -> String {
        let (status, invite) = self
            .post(
                &format!("/api/v1/campaigns/{campaign}/invites{query}"),
                ADMIN,
                json!({}),
            )
            .await;
        assert_eq!(status, StatusCode::CREATED, "{invite}");
        invite["invite_token"].as_str().unwrap().to_owned()
    }

    /// The clip id `next` hands to `token`.
    pub async fn next(&self, token: &str) -> Option<String> {
        let (status, body) = self.get("/api/v1/next", token).await;
        assert_eq!(status, StatusCode::OK, "{body}");
        body["clip_id"].as_str().map(str::to_owned)
    }

    /// Submits a blind rating with a fresh submission id; returns (status, body).
    pub async fn rate(&self, token: &str, clip: &str, value: i64) -> (StatusCode, Value) {
        self.post("/api/v1/ratings", token, blind_rating(clip, value)).await
    }

    /// Number of rating rows in the database.
    pub async fn rating_rows(&self) -> i64 {
        use sqlx::Row;
        sqlx::query("SELECT COUNT(*) FROM ratings")
            .fetch_one(&self.state.db().pool)
            .await
            .unwrap()
            .try_get(0)
            .unwrap()
    }
}

/// A blind rating body of `clip` with a fresh submission id.
pub fn blind_rating(clip: &str, value: i64) -> Value {
    json!({"submission_id": uuid(), "clip_id": clip, "value": value, "phase": "blind", "time_on_task_ms": 4200})
}

/// A random UUID v4 string.
pub fn uuid() -> String {
    uuid::Uuid::new_v4().hyphenated().to_string()
}

/// The bundled sample clip as one JSON line, with `clip_id` replaced.
pub fn sample_clip(id: &str) -> String {
    let text = include_str!("../../../core/samples/lane-change.jsonl");
    let mut clip: Value = serde_json::from_str(text.trim()).unwrap();
    clip["clip_id"] = json!(id);
    clip.to_string()
}
