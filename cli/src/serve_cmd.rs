//! `scenerisk serve`: run the annotation server (and the web app, once built).

use std::io::Write;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use scenerisk_server::auth::{AdminToken, process_admin_token};
use scenerisk_server::precompress;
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

/// Brings the brotli and gzip siblings of the web app's files up to date (a new build is
/// compressed once), reporting on stderr. A failure is a warning: the server then compresses
/// those responses on the fly.
fn precompress_dist(dist: &Path) {
    let mut err = std::io::stderr();
    let started = Instant::now();
    let jobs = match precompress::plan(dist) {
        Ok(jobs) => jobs,
        Err(e) => {
            let _ = writeln!(err, "warning: {e}; the web app is compressed on the fly instead");
            return;
        }
    };
    if jobs.is_empty() {
        let _ = writeln!(
            err,
            "web app {}: precompressed (brotli, gzip) and up to date",
            dist.display()
        );
        return;
    }
    let mut files: Vec<_> = jobs.iter().map(|j| (&j.source, j.size)).collect();
    files.dedup();
    let bytes: u64 = files.iter().map(|(_, size)| size).sum();
    let _ = writeln!(
        err,
        "web app {}: compressing {} new files ({:.1} MB) with brotli (quality {}) and gzip (-9), once per build ...",
        dist.display(),
        files.len(),
        bytes as f64 / 1e6,
        precompress::BROTLI_QUALITY,
    );
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    match precompress::run(&jobs, threads) {
        Ok(report) => {
            let _ = writeln!(
                err,
                "  {} compressed files written in {:.1} s",
                report.written,
                started.elapsed().as_secs_f64()
            );
        }
        Err(e) => {
            let _ = writeln!(err, "warning: {e}; what is missing is compressed on the fly instead");
        }
    }
}

/// The start-up line about the admin token, and how the demo's dashboard line refers to it.
fn admin_token_lines(token: &AdminToken, store: &str) -> (String, &'static str) {
    match token {
        AdminToken::Generated(token) => (
            format!(
                "admin token: new, generated on this first start (stored hashed in {store}; shown only now, keep it):\n  {token}"
            ),
            "sign in with the new admin token above",
        ),
        AdminToken::Stored => (
            format!(
                "admin token: stored (hashed) in {store}, as printed on its first start \
                 (to add another, start with SCENERISK_ADMIN_TOKEN=<token>)"
            ),
            "sign in with the stored admin token",
        ),
        AdminToken::Given => (
            "admin token: from SCENERISK_ADMIN_TOKEN".to_owned(),
            "sign in with $SCENERISK_ADMIN_TOKEN",
        ),
    }
}

/// Starts the server and serves until Ctrl-C.
pub fn run(args: &Args) -> Result<ExitCode, CliError> {
    let dist = args
        .dist
        .clone()
        .or_else(|| Some(PathBuf::from("dist")).filter(|d| d.join("index.html").exists()));
    if let Some(dir) = &dist {
        precompress_dist(dir);
    }
    let env_token = std::env::var("SCENERISK_ADMIN_TOKEN").ok().filter(|t| !t.is_empty());
    let store = match &args.database_url {
        Some(_) => "the database".to_owned(),
        None => format!("{}/", args.data_dir.display()),
    };
    let config = ServeConfig {
        data_dir: args.data_dir.clone(),
        database_url: args.database_url.clone(),
        addr: args.addr,
        dist,
        admin_token: env_token.clone(),
        joins_per_minute: scenerisk_server::JOINS_PER_MINUTE,
    };
    let runtime = tokio::runtime::Runtime::new().map_err(|e| format!("cannot start the async runtime: {e}"))?;
    runtime.block_on(async {
        let server = Server::bind(config).await.map_err(|e| e.to_string())?;
        // A closed stdout (e.g. a supervisor that stopped reading) must not take the server down.
        let mut out = std::io::stdout();
        let _ = writeln!(out, "SceneRisk server listening on http://{}", server.addr);
        let (token_line, dashboard_hint) = admin_token_lines(&server.admin_token, &store);
        let _ = writeln!(out, "{token_line}");
        let _ = out.flush();
        // The demo seeds through the API, so it needs an admin token in clear: the new or given
        // one, else (the stored one is only a hash) one valid while this process runs.
        let demo_token = match (&server.admin_token, &env_token) {
            (AdminToken::Generated(token), _) | (AdminToken::Given, Some(token)) => token.clone(),
            _ => process_admin_token(&server.state),
        };
        let addr = server.addr;
        let running = tokio::spawn(server.run());
        if args.demo {
            crate::demo::seed(addr, &demo_token, dashboard_hint, &args.demo_clips).await?;
        }
        running
            .await
            .map_err(|e| format!("server stopped: {e}"))?
            .map_err(|e| format!("server stopped: {e}"))
    })?;
    Ok(ExitCode::SUCCESS)
}
