//! `scenerisk serve`: run the annotation server (and the web app, once built).

use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use scenerisk_server::serve::{ServeConfig, Server};

use crate::clips::CliError;

/// Arguments of `scenerisk serve`.
#[derive(clap::Args)]
pub struct Args {
    /// Directory of the embedded SQLite database.
    #[arg(long, default_value = "scenerisk-data")]
    data_dir: PathBuf,
    /// `postgres://user:pass@host/db` (or `sqlite://file`) instead of the data dir's SQLite file.
    #[arg(long)]
    database_url: Option<String>,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:8080")]
    addr: SocketAddr,
    /// Built web app to serve; defaults to `dist` when that folder exists.
    #[arg(long)]
    dist: Option<PathBuf>,
}

/// Starts the server and serves until Ctrl-C.
pub fn run(args: &Args) -> Result<ExitCode, CliError> {
    let dist = args
        .dist
        .clone()
        .or_else(|| Some(PathBuf::from("dist")).filter(|d| d.join("index.html").exists()));
    let config = ServeConfig {
        data_dir: args.data_dir.clone(),
        database_url: args.database_url.clone(),
        addr: args.addr,
        dist,
        admin_token: std::env::var("SCENERISK_ADMIN_TOKEN").ok().filter(|t| !t.is_empty()),
        joins_per_minute: scenerisk_server::JOINS_PER_MINUTE,
    };
    let runtime = tokio::runtime::Runtime::new().map_err(|e| format!("cannot start the async runtime: {e}"))?;
    runtime.block_on(async {
        let server = Server::bind(config).await.map_err(|e| e.to_string())?;
        // A closed stdout (e.g. a supervisor that stopped reading) must not take the server down.
        let mut out = std::io::stdout();
        let _ = writeln!(out, "SceneRisk server listening on http://{}", server.addr);
        let _ = match &server.new_admin_token {
            Some(token) => writeln!(out, "admin token (shown once, stored hashed): {token}"),
            None => writeln!(out, "admin token: already set (or from SCENERISK_ADMIN_TOKEN)"),
        };
        let _ = out.flush();
        server.run().await.map_err(|e| format!("server stopped: {e}"))
    })?;
    Ok(ExitCode::SUCCESS)
}
