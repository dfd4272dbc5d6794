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
    /// Seed a demo campaign with sample clips and print the dashboard and invite URLs.
    #[arg(long)]
    demo: bool,
    /// Clips the demo campaign is seeded with.
    #[arg(long, default_value = "public/clips/samples.jsonl")]
    demo_clips: PathBuf,
}

/// Starts the server and serves until Ctrl-C.
pub fn run(args: &Args) -> Result<ExitCode, CliError> {
    let dist = args
        .dist
        .clone()
        .or_else(|| Some(PathBuf::from("dist")).filter(|d| d.join("index.html").exists()));
    let admin_token = std::env::var("SCENERISK_ADMIN_TOKEN")
        .ok()
        .filter(|t| !t.is_empty())
        .or_else(|| args.demo.then(scenerisk_server::auth::new_token));
    let config = ServeConfig {
        data_dir: args.data_dir.clone(),
        database_url: args.database_url.clone(),
        addr: args.addr,
        dist,
        admin_token: admin_token.clone(),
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
        let addr = server.addr;
        let running = tokio::spawn(server.run());
        if let (true, Some(token)) = (args.demo, &admin_token) {
            crate::demo::seed(addr, token, &args.demo_clips).await?;
        }
        running
            .await
            .map_err(|e| format!("server stopped: {e}"))?
            .map_err(|e| format!("server stopped: {e}"))
    })?;
    Ok(ExitCode::SUCCESS)
}
