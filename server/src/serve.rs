//! Starting the server: open the database, make sure an admin token exists, bind and serve.

use std::net::SocketAddr;
use std::path::PathBuf;

use tokio::net::TcpListener;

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
    /// Joins allowed per client IP per minute.
    pub joins_per_minute: u32,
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
        let db = db::connect(&url).await?;
        let admin_token = auth::ensure_admin_token(&db, config.admin_token.as_deref()).await?;
        let listener = TcpListener::bind(config.addr)
            .await
            .map_err(|e| StartError::Bind(config.addr, e))?;
        let addr = listener.local_addr().map_err(|e| StartError::Bind(config.addr, e))?;
        let state = AppState::new(db, format!("http://{addr}"), config.joins_per_minute);
        Ok(Self {
            state,
            addr,
            admin_token,
            listener,
            dist: config.dist,
        })
    }

    /// Serves until Ctrl-C (or SIGTERM).
    pub async fn run(self) -> std::io::Result<()> {
        let app = router(self.state, self.dist).into_make_service_with_connect_info::<SocketAddr>();
        axum::serve(self.listener, app)
            .with_graceful_shutdown(shutdown_signal())
            .await
    }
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
