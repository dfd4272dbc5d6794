//! Starting the server: open the database, make sure an admin token exists, bind and serve.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::extract::ConnectInfo;
use axum::http::Request;
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tower::ServiceExt;

use crate::access::ClientCounts;
use crate::{AppState, auth, db, router};

/// Where and how to run the server.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// Data directory for the embedded SQLite database.
    pub data_dir: PathBuf,
    /// A `postgres://…` or `sqlite://…` URL instead of the data dir's SQLite file.
    pub database_url: Option<String>,
    /// Address to listen on.
    pub addr: SocketAddr,
    /// Built web app to serve (with SPA fallback), if present.
    pub dist: Option<PathBuf>,
    /// Admin token to install (from `SCENERISK_ADMIN_TOKEN`).
    pub admin_token: Option<String>,
    /// Failed joins allowed per client network per minute.
    pub joins_per_minute: u32,
    /// Behind a trusted reverse proxy: the join limiter keys on its `X-Forwarded-For` entry.
    pub trust_forwarded_for: bool,
    /// TLS is in front (a proxy terminates it): answers carry `Strict-Transport-Security`.
    pub hsts: bool,
    /// Timeouts and the connection cap.
    pub limits: ConnectionLimits,
}

/// What slow, idle or too many clients are allowed: none of them can stall the server.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConnectionLimits {
    /// Time a client has to send a request's headers; also how long an idle keep-alive
    /// connection stays open (hyper starts this timer whenever it waits for a request).
    pub header_read_timeout: Duration,
    /// Longest wait for the next piece of a request body (then 408): a body must keep arriving.
    pub body_read_timeout: Duration,
    /// Longest a request may take, its body included (then 408).
    pub request_timeout: Duration,
    /// Most connections served at once; further clients wait in the listen backlog.
    pub max_connections: usize,
    /// Most connections one client (IPv4 address, IPv6 /64) may hold; beyond, a 429 and the
    /// connection is closed. Not applied behind a trusted proxy (every connection is the proxy's).
    pub max_connections_per_client: usize,
    /// Most requests one client (the `X-Forwarded-For` entry behind a trusted proxy) may have in
    /// flight; beyond, a 429.
    pub max_requests_per_client: usize,
}

impl Default for ConnectionLimits {
    fn default() -> Self {
        Self {
            header_read_timeout: Duration::from_secs(10),
            body_read_timeout: Duration::from_secs(5),
            request_timeout: Duration::from_secs(120),
            max_connections: 512,
            // A class behind one NAT address: a few connections per browser, some dozens of browsers.
            max_connections_per_client: 128,
            max_requests_per_client: 128,
        }
    }
}

/// A bound, ready server.
pub struct Server {
    /// The state (for seeding demo data before serving).
    pub state: AppState,
    /// The actual listening address (useful with port 0).
    pub addr: SocketAddr,
    /// Where the admin token came from (a freshly generated one is to be shown once).
    pub admin_token: auth::AdminToken,
    listener: TcpListener,
    dist: Option<PathBuf>,
    _lock: Option<DatabaseLock>,
}

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The data directory could not be created.
    #[error("cannot create data dir {0}: {1}")]
    DataDir(PathBuf, std::io::Error),
    /// The database could not be opened or migrated.
    #[error("database: {0}")]
    Database(#[from] sqlx::Error),
    /// The address could not be bound.
    #[error("cannot listen on {0}: {1}")]
    Bind(SocketAddr, std::io::Error),
    /// Another server holds the SQLite database (two writers would corrupt assignment).
    #[error(
        "another SceneRisk server is using the database {0} (it holds {0}.lock); stop it, or give this one \
         another --data-dir (several servers can share one PostgreSQL database instead)"
    )]
    Locked(PathBuf),
    /// The lock file next to the SQLite database could not be opened.
    #[error("cannot open the lock file {0}: {1}")]
    LockFile(PathBuf, std::io::Error),
}

/// An exclusive lock on `<database>.lock`, held for the server's life: one process per SQLite file.
#[derive(Debug)]
pub struct DatabaseLock(#[allow(dead_code)] std::fs::File);

/// Locks the SQLite file of `url` (nothing to lock for PostgreSQL or an in-memory database).
pub fn lock_database(url: &str) -> Result<Option<DatabaseLock>, StartError> {
    let Some(file) = db::sqlite_file(url)? else {
        return Ok(None);
    };
    let lock_path = PathBuf::from(format!("{}.lock", file.display()));
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .map_err(|e| StartError::LockFile(lock_path.clone(), e))?;
    match lock.try_lock() {
        Ok(()) => Ok(Some(DatabaseLock(lock))),
        Err(std::fs::TryLockError::WouldBlock) => Err(StartError::Locked(file)),
        Err(std::fs::TryLockError::Error(e)) => Err(StartError::LockFile(lock_path, e)),
    }
}

impl Server {
    /// Opens the database and binds the address.
    pub async fn bind(config: ServeConfig) -> Result<Self, StartError> {
        let url = match config.database_url {
            Some(url) => url,
            None => {
                std::fs::create_dir_all(&config.data_dir)
                    .map_err(|e| StartError::DataDir(config.data_dir.clone(), e))?;
                db::sqlite_url(&config.data_dir)
            }
        };
        let lock = lock_database(&url)?;
        let db = db::connect(&url).await?;
        let admin_token = auth::ensure_admin_token(&db, config.admin_token.as_deref()).await?;
        let listener = TcpListener::bind(config.addr)
            .await
            .map_err(|e| StartError::Bind(config.addr, e))?;
        let addr = listener.local_addr().map_err(|e| StartError::Bind(config.addr, e))?;
        let mut state = AppState::new(db, format!("http://{addr}"), config.joins_per_minute).with_limits(config.limits);
        if config.trust_forwarded_for {
            state = state.behind_trusted_proxy();
        }
        if config.hsts {
            state = state.behind_tls();
        }
        let pool = state.db().pool.clone();
        state
            .write_lock()
            .await
            .warm(&pool)
            .await
            .map_err(|e| StartError::Database(sqlx::Error::Protocol(e.message)))?;
        Ok(Self {
            state,
            addr,
            admin_token,
            listener,
            dist: config.dist,
            _lock: lock,
        })
    }

    /// Serves until Ctrl-C (or SIGTERM).
    pub async fn run(self) -> std::io::Result<()> {
        let limits = *self.state.limits();
        let per_client = !self.state.trusts_forwarded_for();
        let app = router(self.state, self.dist);
        serve(self.listener, app, limits, per_client, shutdown_signal()).await;
        Ok(())
    }
}

/// Serves `app` on `listener` within `limits` until `shutdown` resolves, then lets the requests
/// in flight finish. Each connection gets its peer address as `ConnectInfo`; with `per_client`,
/// a client beyond [`ConnectionLimits::max_connections_per_client`] gets a 429 and is closed.
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: ConnectionLimits,
    per_client: bool,
    shutdown: impl std::future::Future<Output = ()>,
) {
    let slots = Arc::new(Semaphore::new(limits.max_connections));
    let clients = ClientCounts::default();
    let graceful = GracefulShutdown::new();
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(limits.header_read_timeout);
    let mut shutdown = std::pin::pin!(shutdown);
    loop {
        let slot = tokio::select! {
            slot = Arc::clone(&slots).acquire_owned() => slot.expect("the semaphore is never closed"),
            () = &mut shutdown => break,
        };
        let (stream, peer) = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(accepted) => accepted,
                Err(err) => {
                    // Typically out of file descriptors: give open connections time to close.
                    tracing::warn!("cannot accept a connection: {err}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            },
            () = &mut shutdown => break,
        };
        let client = per_client.then(|| auth::client_key(Some(peer.ip()), None, false));
        let held = match client {
            Some(client) => match clients.hold(client, limits.max_connections_per_client) {
                Some(held) => Some(held),
                None => {
                    drop(slot);
                    tokio::spawn(refuse_connection(stream, peer));
                    continue;
                }
            },
            None => None,
        };
        let app = app.clone();
        let service = hyper::service::service_fn(move |mut request: Request<Incoming>| {
            request.extensions_mut().insert(ConnectInfo(peer));
            app.clone().oneshot(request)
        });
        let connection = graceful.watch(http.serve_connection(TokioIo::new(stream), service));
        tokio::spawn(async move {
            if let Err(err) = connection.await {
                tracing::debug!("connection from {peer}: {err}");
            }
            drop(held);
            drop(slot);
        });
    }
    drop(listener);
    graceful.shutdown().await;
}

/// Answers a connection beyond its client's cap with a 429 (within a second) and closes it.
async fn refuse_connection(mut stream: tokio::net::TcpStream, peer: SocketAddr) {
    use tokio::io::AsyncWriteExt;
    let client = auth::client_key(Some(peer.ip()), None, false);
    tracing::warn!(%client, status = 429, "refused a connection: the client holds its cap of connections");
    let body = r#"{"error":{"code":"rate_limited","message":"too many connections from your network; retry in a few seconds"}}"#;
    let answer = format!(
        "HTTP/1.1 429 Too Many Requests\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\
         retry-after: 5\r\nconnection: close\r\n\r\n{body}",
        body.len()
    );
    let _ = tokio::time::timeout(Duration::from_secs(1), stream.write_all(answer.as_bytes())).await;
}

/// Resolves on Ctrl-C or SIGTERM.
async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let terminate = async {
        if let Ok(mut s) = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            s.recv().await;
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = terminate => {},
    }
}
