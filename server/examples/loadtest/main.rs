//! Load test of the annotation server on loopback: many concurrent annotators submit ratings with
//! random duplicate sends and abandoned requests (the client hangs up after 1 ms and retries), then
//! the database is checked to hold exactly the unique set, every acknowledged rating included.
//!
//! `cargo run --release -p scenerisk-server --example loadtest -- [--annotators 50] [--submissions 10000] [--overlap 5] [--database-url URL]
//! [--max-seconds 300] [--processes N [--kill-one]] [--hostile] [--big-campaign]`; the default is SQLite (WAL,
//! synchronous=FULL) in a temporary directory, served in this process with the default
//! `ConnectionLimits`. With `RUST_LOG` set (e.g. `RUST_LOG=warn`) the server's log goes to stderr.
//!
//! With `--processes N` (PostgreSQL) it starts N server processes (`loadtest --serve URL`, see
//! `servers.rs`) on the one database and spreads the annotators over them; an annotator whose
//! server stops answering moves to the next one and resends. `--kill-one` kills the first server
//! with SIGKILL half way. Either way it then checks that no blind-rated clip went beyond the
//! overlap k.
//!
//! `--hostile` (`hostile.rs`) runs from this process, while the annotators rate from 127.0.0.1, a
//! hostile mix against the first server: 600 slow-body joins from 127.0.0.2 (the headers, then a
//! body byte every 4 s, never finishing), 600 idle sockets from 127.0.0.3 (both reopened, after a
//! jittered 125–375 ms, whenever the server closes or refuses one), a join flood with an unlimited
//! invite from 127.0.0.4, and two dashboards from 127.0.0.5 fetching agreement and aggregates
//! every 250 ms. The servers then apply the production join limits (`JOINS_PER_MINUTE` failed and
//! `SUCCESSFUL_JOINS_PER_MINUTE` successful joins a minute per client, 20 and 60), so at most 60
//! annotators. It prints a line per stream, the machine's listen-queue drops, the rating latency
//! without each annotator's first rating (the server's cold start) and
//! `target rating p99 <= 50 ms: met|missed (X ms)`; honest requests answered 429 are counted,
//! waited out (250 ms) and resent.
//!
//! `--big-campaign` (`big.rs`; overlap 5 only) first seeds the campaign straight into the
//! database with 3,000 extra clips (`big-00000`…) and 1,500 extra annotators with 10 completed
//! blind ratings each, 5 per clip, so the big clips are full and no live annotator gets one;
//! while the annotators rate, two dashboards (127.0.0.5) fetch the agreement in a loop and its
//! latency is reported. The seeded ratings are counted apart from the acknowledged set the
//! database must hold exactly, and are included in the check of k.
//!
//! Latency is reported, never asserted: the exit status is non-zero only when an acknowledged
//! rating is missing, a stored rating was never acknowledged, a clip is beyond k, or the run could
//! not complete.

mod big;
mod hostile;
mod servers;

use std::collections::HashSet;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use scenerisk_server::serve::Server;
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
    hostile: bool,
    big_campaign: bool,
    /// The campaign's lease, seconds (the server's default when unset).
    lease_seconds: Option<usize>,
    /// The chance an annotator leaves a clip for longer than its lease before rating it.
    away: f64,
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
    /// Answers 429 (per-client caps) to this honest annotator, each waited out and resent.
    rate_limited: usize,
    /// When its first rating was answered.
    first_answer: Option<Instant>,
    /// Ratings sent after the annotator stayed away longer than the lease.
    late: usize,
    /// Of those, how many the server declined as given to others (409 `lease_reassigned`).
    given_away: usize,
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
        hostile: false,
        big_campaign: false,
        lease_seconds: None,
        away: 0.0,
    };
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let switch = match flag.as_str() {
            "--kill-one" => Some(&mut s.kill_one),
            "--hostile" => Some(&mut s.hostile),
            "--big-campaign" => Some(&mut s.big_campaign),
            _ => None,
        };
        if let Some(switch) = switch {
            *switch = true;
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
            "--lease-seconds" => s.lease_seconds = Some(number()?.clamp(1, 3600)),
            "--away" => {
                s.away = value
                    .parse::<f64>()
                    .map_err(|e| format!("{flag}: {e}"))?
                    .clamp(0.0, 1.0)
            }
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
    if s.away > 0.0 && s.lease_seconds.is_none() {
        return Err("--away needs --lease-seconds (how long the annotators stay away is the lease plus 40 ms)".into());
    }
    let most = scenerisk_server::SUCCESSFUL_JOINS_PER_MINUTE as usize;
    if s.hostile && s.annotators > most {
        return Err(format!(
            "--hostile keeps the production join limits ({most} successful joins a minute per client, and the \
             annotators all join from 127.0.0.1): use --annotators {most} or fewer"
        ));
    }
    if s.big_campaign && s.overlap != big::BIG_OVERLAP {
        return Err(format!(
            "--big-campaign seeds exactly {} blind ratings per big clip so that they are full: use --overlap {} (the default)",
            big::BIG_OVERLAP,
            big::BIG_OVERLAP
        ));
    }
    Ok(s)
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

/// How long an honest annotator waits before resending a request answered 429.
const RATE_LIMITED_PAUSE: Duration = Duration::from_millis(250);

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

/// How often an annotator stays away from a clip it holds, and for how long.
#[derive(Clone, Copy)]
struct Away {
    chance: f64,
    nap: Duration,
}

/// One annotator: next → rate, with duplicate sends, simulated lost acknowledgements and, with
/// `away`, clips left for longer than their lease (their rating may be declined: not an error).
async fn annotate(
    client: reqwest::Client,
    bases: Vec<String>,
    token: String,
    seed: u64,
    budget: Arc<AtomicUsize>,
    away: Away,
) -> Result<TaskReport, String> {
    let mut report = TaskReport::default();
    let mut dice = Dice(seed | 1);
    let mut server = seed as usize % bases.len();
    while budget
        .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |left| left.checked_sub(1))
        .is_ok()
    {
        let next: Leased = loop {
            let response = send_with_failover(&bases, &mut server, &mut report, |base| {
                client.get(format!("{base}/next")).bearer_auth(&token)
            })
            .await?;
            let status = response.status();
            if status == reqwest::StatusCode::TOO_MANY_REQUESTS {
                report.rate_limited += 1;
                tokio::time::sleep(RATE_LIMITED_PAUSE).await;
                continue;
            }
            if !status.is_success() {
                return Err(format!(
                    "next answered {status}: {}",
                    response.text().await.unwrap_or_default()
                ));
            }
            break response.json().await.map_err(|e| e.to_string())?;
        };
        let Some(clip) = next.clip_id.as_deref() else { break };
        let body = json!({"submission_id": uuid::Uuid::new_v4(), "clip_id": clip, "value": (seed % 5) as i64 - 2,
            "phase": "blind", "time_on_task_ms": 3000});
        if away.chance > 0.0 {
            // Raters think before they rate (0–100 ms), so a lease handed on is still held when
            // the one who was away comes back.
            let think = (0..10).filter(|_| dice.chance(0.5)).count() as u64 * 10;
            tokio::time::sleep(Duration::from_millis(think)).await;
            if dice.chance(away.chance) {
                tokio::time::sleep(away.nap).await;
                report.late += 1;
            }
        }
        let sends = 1 + usize::from(dice.chance(0.1));
        let lost_ack = dice.chance(0.05);
        let mut given_away = false;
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
            let (status, text) = loop {
                let start = Instant::now();
                let response = send_with_failover(&bases, &mut server, &mut report, |base| {
                    client.post(format!("{base}/ratings")).bearer_auth(&token).json(&body)
                })
                .await?;
                let status = response.status();
                let text = response.text().await.map_err(|e| e.to_string())?;
                if status != reqwest::StatusCode::TOO_MANY_REQUESTS {
                    report.latencies_us.push(start.elapsed().as_micros() as u64);
                    report.requests += 1;
                    break (status, text);
                }
                report.rate_limited += 1;
                tokio::time::sleep(RATE_LIMITED_PAUSE).await;
            };
            if status == reqwest::StatusCode::CONFLICT && text.contains("lease_reassigned") {
                report.given_away += 1;
                given_away = true;
                break;
            }
            if !status.is_success() {
                return Err(format!("submission answered {status}: {text}"));
            }
            report.first_answer.get_or_insert_with(Instant::now);
            if attempt > 0 {
                report.duplicates += 1;
            }
        }
        if !given_away {
            report
                .acknowledged
                .push(body["submission_id"].as_str().unwrap_or_default().to_owned());
        }
    }
    Ok(report)
}

async fn run(s: Settings) -> Result<(), String> {
    let dir = std::env::temp_dir().join(format!("scenerisk-loadtest-{}", std::process::id()));
    let (mut children, bases, db) = match (s.processes, &s.database_url) {
        (Some(n), Some(url)) => {
            let (children, bases) = servers::spawn_servers(n, url, s.hostile)?;
            let db = scenerisk_server::db::connect(url).await.map_err(|e| e.to_string())?;
            (children, bases, db)
        }
        _ => {
            let config = servers::server_config(s.database_url.clone(), dir.clone(), s.hostile);
            let server = Server::bind(config).await.map_err(|e| e.to_string())?;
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
    let admin = |r: reqwest::RequestBuilder| r.bearer_auth(servers::ADMIN_TOKEN);
    let campaign: Value = admin(client.post(format!("{base}/campaigns")))
        .json(&json!({"name": "load test", "overlap": s.overlap, "gold_rate": 0.0,
            "lease_seconds": s.lease_seconds.unwrap_or(600)}))
        .send_json()
        .await?;
    let id = campaign["id"]
        .as_i64()
        .ok_or(format!("campaign not created: {campaign}"))?;
    let sample = include_str!("../../../core/samples/lane-change.jsonl").trim();
    if s.big_campaign {
        // Before the import below, which makes every server reload the campaign's ledger.
        println!("{}", big::seed_big_campaign(&db, id, sample).await?);
    }
    let clip_count = s.submissions.div_ceil(s.overlap) + s.annotators;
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
    let plan = hostile::Plan {
        hostile: s.hostile,
        big_campaign: s.big_campaign,
        base: base.clone(),
        campaign: id,
    };
    let background = hostile::Background::start(&plan).await?;
    let budget = Arc::new(AtomicUsize::new(s.submissions));
    let away = Away {
        chance: s.away,
        nap: Duration::from_secs(s.lease_seconds.unwrap_or(600) as u64) + Duration::from_millis(40),
    };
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
                away,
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
    let window = (
        all.iter().filter_map(|r| r.first_answer).min().unwrap_or(start),
        Instant::now(),
    );
    let background = background.stop();
    let mut latencies: Vec<u64> = all.iter().flat_map(|r| r.latencies_us.iter().copied()).collect();
    latencies.sort_unstable();
    let acknowledged: HashSet<&str> = all
        .iter()
        .flat_map(|r| r.acknowledged.iter().map(String::as_str))
        .collect();
    let requests: usize = all.iter().map(|r| r.requests).sum();
    // The seeded big campaign's ratings were never sent, so they are counted apart.
    let rows = sqlx::query("SELECT submission_id FROM ratings WHERE campaign_id = $1 AND clip_id NOT LIKE 'big-%'")
        .bind(id)
        .fetch_all(&db.pool)
        .await
        .map_err(|e| e.to_string())?;
    let stored: HashSet<String> = rows
        .iter()
        .map(|r| r.try_get::<String, _>(0))
        .collect::<Result<_, _>>()
        .map_err(|e| e.to_string())?;
    let seeded: i64 = sqlx::query("SELECT COUNT(*) FROM ratings WHERE campaign_id = $1 AND clip_id LIKE 'big-%'")
        .bind(id)
        .fetch_one(&db.pool)
        .await
        .and_then(|r| r.try_get(0))
        .map_err(|e| e.to_string())?;
    println!(
        "{} ratings acknowledged ({} duplicate sends, {} lost acks, {} failovers) in {requests} rating requests, {elapsed:.2} s",
        acknowledged.len(),
        all.iter().map(|r| r.duplicates).sum::<usize>(),
        all.iter().map(|r| r.lost_acks).sum::<usize>(),
        all.iter().map(|r| r.failovers).sum::<usize>()
    );
    if s.away > 0.0 {
        let late: usize = all.iter().map(|r| r.late).sum();
        let declined: usize = all.iter().map(|r| r.given_away).sum();
        println!(
            "{late} ratings sent after staying away longer than the {} s lease: {declined} declined as given to others \
             (409 lease_reassigned, never stored), {} stored",
            s.lease_seconds.unwrap_or(600),
            late - declined
        );
    }
    let rate_limited: usize = all.iter().map(|r| r.rate_limited).sum();
    if s.hostile || rate_limited > 0 {
        println!("honest annotators (127.0.0.1) answered 429: {rate_limited} times (each waited out and resent)");
    }
    println!(
        "throughput: {:.0} rating requests/s ({:.0} unique ratings/s, each after a GET next)",
        requests as f64 / elapsed,
        acknowledged.len() as f64 / elapsed
    );
    let p99_ms = percentile(&latencies, 0.99) as f64 / 1e3;
    println!(
        "rating request latency: p50 {:.2} ms, p99 {p99_ms:.2} ms, max {:.2} ms",
        percentile(&latencies, 0.5) as f64 / 1e3,
        latencies.last().copied().unwrap_or(0) as f64 / 1e3
    );
    if s.hostile || s.big_campaign {
        // The first rating batch also loads every stored submission id, the first `next` the ledger.
        let mut warm: Vec<u64> = all
            .iter()
            .flat_map(|r| r.latencies_us.iter().skip(1).copied())
            .collect();
        warm.sort_unstable();
        println!(
            "rating request latency without each annotator's first rating (the server's cold start): p50 {:.2} ms, p99 {:.2} ms",
            percentile(&warm, 0.5) as f64 / 1e3,
            percentile(&warm, 0.99) as f64 / 1e3
        );
    }
    let missing = acknowledged.iter().filter(|id| !stored.contains(**id)).count();
    let seeded_note = if s.big_campaign {
        format!(" (besides {seeded} seeded big-campaign ratings, not compared)")
    } else {
        String::new()
    };
    println!(
        "database: {} rows{seeded_note}, {} unique acknowledged, {missing} acknowledged missing",
        rows.len(),
        acknowledged.len()
    );
    let over_k: i64 = sqlx::query(
        "SELECT COUNT(*) FROM (SELECT clip_id FROM ratings WHERE campaign_id = $1 AND phase = 'blind' \
         GROUP BY clip_id HAVING COUNT(*) > $2) AS over",
    )
    .bind(id)
    .bind(s.overlap as i64)
    .fetch_one(&db.pool)
    .await
    .and_then(|r| r.try_get(0))
    .map_err(|e| e.to_string())?;
    println!("clips rated beyond k = {}: {over_k}", s.overlap);
    for line in background.lines(p99_ms, window) {
        println!("{line}");
    }
    if s.hostile {
        let met = if p99_ms <= 50.0 { "met" } else { "missed" };
        println!("target rating p99 <= 50 ms: {met} ({p99_ms:.2} ms)");
    }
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
    if std::env::var_os("RUST_LOG").is_some() {
        tracing_subscriber::fmt()
            .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
            .with_writer(std::io::stderr)
            .init();
    }
    let runtime = || {
        tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .map_err(|e| e.to_string())
    };
    let mut args = std::env::args().skip(1);
    let result = if args.next().as_deref() == Some("--serve") {
        let url = args.next().unwrap_or_default();
        let hostile = args.next().as_deref() == Some("--hostile");
        runtime().and_then(|r| r.block_on(servers::serve_only(url, hostile)))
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
