//! `scenerisk serve`: run the annotation server (and the web app, once built).

use std::io::{IsTerminal, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use scenerisk_server::auth::{AdminToken, process_admin_token};
use scenerisk_server::precompress;
use scenerisk_server::serve::{ConnectionLimits, ServeConfig, Server};

use crate::input::message_only;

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
    /// Log lines on stderr as text or as JSON objects (one per line); `RUST_LOG` filters them
    /// (default `info`: requests, warnings and every 5xx with its cause).
    #[arg(long, value_enum, default_value_t = LogFormat::Text)]
    log_format: LogFormat,
    /// The server runs behind a reverse proxy you trust to append the client's address to
    /// `X-Forwarded-For`; the join limiter then counts failed joins per that address.
    #[arg(long)]
    trust_forwarded_for: bool,
    /// Most connections served at once (keep it below the process's open-file limit).
    #[arg(long, default_value_t = ConnectionLimits::default().max_connections)]
    max_connections: usize,
    /// Seconds a client has to send a request's headers (and an idle keep-alive connection stays open).
    #[arg(long, default_value_t = ConnectionLimits::default().header_read_timeout.as_secs())]
    header_timeout_seconds: u64,
    /// Seconds a request may take, its body included (then 408).
    #[arg(long, default_value_t = ConnectionLimits::default().request_timeout.as_secs())]
    request_timeout_seconds: u64,
    /// Seconds the server waits for the next piece of a request body (then 408).
    #[arg(long, default_value_t = ConnectionLimits::default().body_read_timeout.as_secs())]
    body_timeout_seconds: u64,
    /// Most connections one client (IPv4 address, IPv6 /64) may hold (not applied with
    /// --trust-forwarded-for: the proxy should cap them).
    #[arg(long, default_value_t = ConnectionLimits::default().max_connections_per_client)]
    max_connections_per_client: usize,
    /// Most requests one client may have in flight (the X-Forwarded-For entry with
    /// --trust-forwarded-for).
    #[arg(long, default_value_t = ConnectionLimits::default().max_requests_per_client)]
    max_requests_per_client: usize,
    /// TLS is in front of the server (a proxy terminates it): send Strict-Transport-Security.
    #[arg(long)]
    hsts: bool,
}

/// How `serve` writes its log.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line, for log collectors.
    Json,
}

/// Installs the log subscriber: `RUST_LOG` (default `info`) filters, stderr receives.
fn init_logging(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // Colour codes only when a person reads the terminal, never in a log file.
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr);
    // A second call (a subscriber already installed) keeps the first: nothing to report.
    let _ = match format {
        LogFormat::Text => builder.try_init(),
        LogFormat::Json => builder.json().try_init(),
    };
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
                 (to replace it, start with SCENERISK_ADMIN_TOKEN=<token> or run `scenerisk admin rotate-token`)"
            ),
            "sign in with the stored admin token",
        ),
        AdminToken::Given => (
            "admin token: from SCENERISK_ADMIN_TOKEN (any other stored admin token no longer works)".to_owned(),
            "sign in with $SCENERISK_ADMIN_TOKEN",
        ),
    }
}

/// Starts the server and serves until Ctrl-C.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    init_logging(args.log_format);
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
        trust_forwarded_for: args.trust_forwarded_for,
        hsts: args.hsts,
        limits: ConnectionLimits {
            header_read_timeout: Duration::from_secs(args.header_timeout_seconds.max(1)),
            body_read_timeout: Duration::from_secs(args.body_timeout_seconds.max(1)),
            request_timeout: Duration::from_secs(args.request_timeout_seconds.max(1)),
            max_connections: args.max_connections.max(1),
            max_connections_per_client: args.max_connections_per_client.max(1),
            max_requests_per_client: args.max_requests_per_client.max(1),
        },
    };
    let runtime = tokio::runtime::Runtime::new().context("cannot start the async runtime")?;
    runtime.block_on(async {
        let server = Server::bind(config).await.map_err(message_only)?;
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
        running.await.context("server stopped")?.context("server stopped")
    })?;
    Ok(ExitCode::SUCCESS)
}
