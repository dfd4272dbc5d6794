//! Load test of the annotation server on loopback: many concurrent annotators submit ratings with
//! random duplicate sends and abandoned requests (the client hangs up after 1 ms and retries), then
//! the database is checked to hold exactly the unique set, every acknowledged rating included.
//!
//! `cargo run --release -p scenerisk-server --example loadtest -- [--annotators 50] [--submissions 10000] [--overlap 5] [--database-url URL]
//! [--max-seconds 300] [--processes N [--kill-one]]`; the default is SQLite (WAL,
//! synchronous=FULL) in a temporary directory, served in this process.
//!
//! With `--processes N` (PostgreSQL) it starts N server processes on the one database and spreads
//! the annotators over them; an annotator whose server stops answering moves to the next one and
//! resends. `--kill-one` kills the first server with SIGKILL half way. Either way it then checks
//! that no blind-rated clip went beyond the overlap k.

use std::collections::HashSet;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use scenerisk_server::serve::{ServeConfig, Server};
use serde_json::{Value, json};
use sqlx::Row;

/// The allocator of the `scenerisk` binary that serves the API in production.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Sends a request and decodes its JSON answer, errors as text.
trait SendJson {
    /// The answer body decoded as `T`.
    async fn send_json<T: serde::de::DeserializeOwned>(self) -> Result<T, String>;
}

impl SendJson for reqwest::RequestBuilder {
    async fn send_json<T: serde::de::DeserializeOwned>(self) -> Result<T, String> {
        self.send()
            .await
            .map_err(|e| e.to_string())?
            .json()
            .await
            .map_err(|e| e.to_string())
    }
}

/// The part of a `next` answer the load test needs.
#[derive(serde::Deserialize)]
struct Leased {
    clip_id: Option<String>,
}

/// Command-line settings.
struct Settings {
    annotators: usize,
    submissions: usize,
    overlap: usize,
    database_url: Option<String>,
    max_seconds: u64,
    processes: Option<usize>,
    kill_one: bool,
}

/// What one annotator task did.
#[derive(Default)]
struct TaskReport {
    acknowledged: Vec<String>,
    latencies_us: Vec<u64>,
    requests: usize,
    duplicates: usize,
    lost_acks: usize,
    failovers: usize,
}

fn parse_settings() -> Result<Settings, String> {
    let mut s = Settings {
        annotators: 50,
        submissions: 10_000,
        overlap: 5,
        database_url: None,
        max_seconds: 300,
        processes: None,
        kill_one: false,
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        if flag == "--kill-one" {
            s.kill_one = true;
            continue;
        }
        let value = args.next().ok_or_else(|| format!("{flag}: missing value"))?;
        let number = || value.parse::<usize>().map_err(|e| format!("{flag}: {e}"));
        match flag.as_str() {
            "--annotators" => s.annotators = number()?.clamp(1, 500),
            "--submissions" => s.submissions = number()?.clamp(1, 1_000_000),
            "--overlap" => s.overlap = number()?.clamp(1, 50),
            "--max-seconds" => s.max_seconds = number()? as u64,
            "--database-url" => s.database_url = Some(value),
            "--processes" => s.processes = Some(number()?.clamp(1, 16)),
            other => return Err(format!("unknown flag {other}")),
        }
    }
    let postgres = s.database_url.as_deref().is_some_and(|u| u.starts_with("postgres"));
    if (s.processes.is_some() || s.kill_one) && !postgres {
        return Err("--processes and --kill-one need --database-url postgres://… (one process per SQLite file)".into());
    }
    if s.kill_one && s.processes.unwrap_or(1) < 2 {
        return Err("--kill-one needs --processes 2 or more".into());
    }
    Ok(s)
}

/// `loadtest --serve URL`: one server process on `URL`, printing its address.
async fn serve_only(database_url: String) -> Result<(), String> {
    let config = server_config(Some(database_url), std::env::temp_dir());
    let server = Server::bind(config).await.map_err(|e| e.to_string())?;
    println!("{}", server.addr);
    server.run().await.map_err(|e| e.to_string())
}

/// The load test's server settings (joins are not what it measures).
fn server_config(database_url: Option<String>, data_dir: std::path::PathBuf) -> ServeConfig {
    ServeConfig {
        data_dir,
        database_url,
        addr: "127.0.0.1:0".parse().expect("valid address"),
        dist: None,
        admin_token: Some("loadtest-admin".into()),
        joins_per_minute: 10_000,
        trust_forwarded_for: false,
        hsts: false,
        limits: scenerisk_server::serve::ConnectionLimits::default(),
    }
}

/// Starts `n` server processes on `database_url`, one after the other; their API bases.
fn spawn_servers(n: usize, database_url: &str) -> Result<(Vec<std::process::Child>, Vec<String>), String> {
    use std::io::BufRead;
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let (mut children, mut bases) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let mut child = std::process::Command::new(&exe)
            .args(["--serve", database_url])
            .stdout(std::process::Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot start a server process: {e}"))?;
        let mut line = String::new();
        let stdout = child.stdout.take().ok_or("no stdout")?;
        std::io::BufReader::new(stdout)
            .read_line(&mut line)
            .map_err(|e| e.to_string())?;
        if line.trim().is_empty() {
            return Err("a server process exited before listening".into());
        }
        bases.push(format!("http://{}/api/v1", line.trim()));
        children.push(child);
    }
    Ok((children, bases))
}

/// A tiny deterministic generator for the retry decisions (xorshift64*).
struct Dice(u64);

impl Dice {
    fn chance(&mut self, p: f64) -> bool {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64 <= p
    }
}

/// The p-th percentile of sorted values.
fn percentile(sorted: &[u64], p: f64) -> u64 {
    sorted
        .get(((sorted.len() as f64 - 1.0) * p).round() as usize)
        .copied()
        .unwrap_or(0)
}

/// Sends the request built for `bases[*server]`; when that server does not answer (it was
/// killed), moves on to the next one and sends again, once per server.
async fn send_with_failover(
    bases: &[String],
    server: &mut usize,
    report: &mut TaskReport,
    build: impl Fn(&str) -> reqwest::RequestBuilder,
) -> Result<reqwest::Response, String> {
    let mut tries = 0;
    loop {
        match build(&bases[*server]).send().await {
            Ok(response) => return Ok(response),
            Err(_) if tries + 1 < bases.len() => {
                tries += 1;
                *server = (*server + 1) % bases.len();
                report.failovers += 1;
            }
            Err(e) => return Err(e.to_string()),
        }
    }
}

/// One annotator: next → rate, with duplicate sends and simulated lost acknowledgements.
async fn annotate(
    client: reqwest::Client,
    bases: Vec<String>,
    token: String,
    seed: u64,
    budget: Arc<AtomicUsize>,
) -> Result<TaskReport, String> {
    let mut report = TaskReport::default();
    let mut dice = Dice(seed | 1);
    let mut server = seed as usize % bases.len();
    while budget
        .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |left| left.checked_sub(1))
        .is_ok()
    {
        let next: Leased = send_with_failover(&bases, &mut server, &mut report, |base| {
            client.get(format!("{base}/next")).bearer_auth(&token)
        })
        .await?
        .json()
        .await
        .map_err(|e| e.to_string())?;
        let Some(clip) = next.clip_id.as_deref() else { break };
        let body = json!({"submission_id": uuid::Uuid::new_v4(), "clip_id": clip, "value": (seed % 5) as i64 - 2,
            "phase": "blind", "time_on_task_ms": 3000});
        let sends = 1 + usize::from(dice.chance(0.1));
        let lost_ack = dice.chance(0.05);
        for attempt in 0..sends + usize::from(lost_ack) {
            if lost_ack && attempt == 0 {
                // A flaky network: give up on the request after 1 ms, whatever the server did.
                let request = client
                    .post(format!("{}/ratings", bases[server]))
                    .bearer_auth(&token)
                    .json(&body);
                let _ = tokio::time::timeout(Duration::from_millis(1), request.send()).await;
                report.lost_acks += 1;
                continue;
            }
            let start = Instant::now();
            let response = send_with_failover(&bases, &mut server, &mut report, |base| {
                client.post(format!("{base}/ratings")).bearer_auth(&token).json(&body)
            })
            .await?;
            let status = response.status();
            let text = response.text().await.map_err(|e| e.to_string())?;
            report.latencies_us.push(start.elapsed().as_micros() as u64);
            report.requests += 1;
            if !status.is_success() {
                return Err(format!("submission answered {status}: {text}"));
            }
            if attempt > 0 {
                report.duplicates += 1;
            }
        }
        report
            .acknowledged
            .push(body["submission_id"].as_str().unwrap_or_default().to_owned());
    }
    Ok(report)
}

async fn run(s: Settings) -> Result<(), String> {
    let dir = std::env::temp_dir().join(format!("scenerisk-loadtest-{}", std::process::id()));
    let (mut children, bases, db) = match (s.processes, &s.database_url) {
        (Some(n), Some(url)) => {
            let (children, bases) = spawn_servers(n, url)?;
            let db = scenerisk_server::db::connect(url).await.map_err(|e| e.to_string())?;
            (children, bases, db)
        }
        _ => {
            let server = Server::bind(server_config(s.database_url.clone(), dir.clone()))
                .await
                .map_err(|e| e.to_string())?;
            let (addr, db) = (server.addr, server.state.db().clone());
            tokio::spawn(server.run());
            (Vec::new(), vec![format!("http://{addr}/api/v1")], db)
        }
    };
    println!("{} server process(es)", bases.len().max(1));
    let base = bases[0].clone();
    let client = reqwest::Client::builder()
        .pool_max_idle_per_host(s.annotators)
        .build()
        .map_err(|e| e.to_string())?;
    let admin = |r: reqwest::RequestBuilder| r.bearer_auth("loadtest-admin");
    let campaign: Value = admin(client.post(format!("{base}/campaigns")))
        .json(&json!({"name": "load test", "overlap": s.overlap, "gold_rate": 0.0}))
        .send_json()
        .await?;
    let id = campaign["id"]
        .as_i64()
        .ok_or(format!("campaign not created: {campaign}"))?;
    let clip_count = s.submissions.div_ceil(s.overlap) + s.annotators;
    let sample = include_str!("../../core/samples/lane-change.jsonl").trim();
    let clips: String = (0..clip_count)
        .map(|i| sample.replacen("sample-0001", &format!("load-{i:05}"), 1) + "\n")
        .collect();
    let imported: Value = admin(client.post(format!("{base}/campaigns/{id}/clips")))
        .body(clips)
        .send_json()
        .await?;
    println!(
        "campaign {id}: {} clips imported, overlap {}",
        imported["imported"], s.overlap
    );
    let mut tokens = Vec::new();
    for _ in 0..s.annotators {
        let invite: Value = admin(client.post(format!("{base}/campaigns/{id}/invites")))
            .send_json()
            .await?;
        let joined: Value = client
            .post(format!("{base}/join"))
            .json(&json!({"invite_token": invite["invite_token"]}))
            .send_json()
            .await?;
        tokens.push(
            joined["token"]
                .as_str()
                .ok_or(format!("join failed: {joined}"))?
                .to_owned(),
        );
    }
    let budget = Arc::new(AtomicUsize::new(s.submissions));
    let start = Instant::now();
    let tasks: Vec<_> = tokens
        .into_iter()
        .enumerate()
        .map(|(i, token)| {
            tokio::spawn(annotate(
                client.clone(),
                bases.clone(),
                token,
                0x9e37_79b9 * (i as u64 + 1),
                budget.clone(),
            ))
        })
        .collect();
    if s.kill_one {
        while budget.load(Ordering::SeqCst) > s.submissions / 2 {
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        children[0]
            .kill()
            .map_err(|e| format!("cannot kill the first server: {e}"))?;
        println!(
            "killed the first server (SIGKILL) with {} submissions left",
            budget.load(Ordering::SeqCst)
        );
    }
    let all = tokio::time::timeout(Duration::from_secs(s.max_seconds), futures_join(tasks))
        .await
        .map_err(|_| "time limit reached".to_owned())??;
    let elapsed = start.elapsed().as_secs_f64();
    let mut latencies: Vec<u64> = all.iter().flat_map(|r| r.latencies_us.iter().copied()).collect();
    latencies.sort_unstable();
    let acknowledged: HashSet<&str> = all
        .iter()
        .flat_map(|r| r.acknowledged.iter().map(String::as_str))
        .collect();
    let requests: usize = all.iter().map(|r| r.requests).sum();
    let rows = sqlx::query("SELECT submission_id FROM ratings")
        .fetch_all(&db.pool)
        .await
        .map_err(|e| e.to_string())?;
    let stored: HashSet<String> = rows
        .iter()
        .map(|r| r.try_get::<String, _>(0))
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    println!(
        "{} ratings acknowledged ({} duplicate sends, {} lost acks, {} failovers) in {requests} rating requests, {elapsed:.2} s",
        acknowledged.len(),
        all.iter().map(|r| r.duplicates).sum::<usize>(),
        all.iter().map(|r| r.lost_acks).sum::<usize>(),
        all.iter().map(|r| r.failovers).sum::<usize>()
    );
    println!(
        "throughput: {:.0} rating requests/s ({:.0} unique ratings/s, each after a GET next)",
        requests as f64 / elapsed,
        acknowledged.len() as f64 / elapsed
    );
    println!(
        "rating request latency: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        percentile(&latencies, 0.5) as f64 / 1e3,
        percentile(&latencies, 0.99) as f64 / 1e3,
        latencies.last().copied().unwrap_or(0) as f64 / 1e3
    );
    let missing = acknowledged.iter().filter(|id| !stored.contains(**id)).count();
    println!(
        "database: {} rows, {} unique acknowledged, {missing} acknowledged missing",
        rows.len(),
        acknowledged.len()
    );
    let over_k: i64 = sqlx::query(
        "SELECT COUNT(*) FROM (SELECT clip_id FROM ratings WHERE phase = 'blind' GROUP BY clip_id HAVING COUNT(*) > $1) AS over",
    )
    .bind(s.overlap as i64)
    .fetch_one(&db.pool)
    .await
    .and_then(|r| r.try_get(0))
    .map_err(|e| e.to_string())?;
    println!("clips rated beyond k = {}: {over_k}", s.overlap);
    for child in &mut children {
        let _ = child.kill();
        let _ = child.wait();
    }
    let _ = std::fs::remove_dir_all(&dir);
    if missing > 0 || stored.len() != rows.len() || rows.len() != acknowledged.len() {
        return Err("the database does not hold exactly the acknowledged ratings".into());
    }
    if over_k > 0 {
        return Err("some clips have more blind ratings than the overlap k".into());
    }
    println!("OK: the database holds exactly the acknowledged ratings, none beyond k");
    Ok(())
}

/// Awaits every task, failing on the first error.
async fn futures_join(
    tasks: Vec<tokio::task::JoinHandle<Result<TaskReport, String>>>,
) -> Result<Vec<TaskReport>, String> {
    let mut reports = Vec::new();
    for task in tasks {
        reports.push(task.await.map_err(|e| e.to_string())??);
    }
    Ok(reports)
}

fn main() -> std::process::ExitCode {
    let runtime = || {
        tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .map_err(|e| e.to_string())
    };
    let mut args = std::env::args().skip(1);
    let result = if args.next().as_deref() == Some("--serve") {
        let url = args.next().unwrap_or_default();
        runtime().and_then(|r| r.block_on(serve_only(url)))
    } else {
        parse_settings().and_then(|s| runtime()?.block_on(run(s)))
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("load test failed: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
