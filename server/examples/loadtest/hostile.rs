//! The load test's hostile mix (`--hostile`) and the big campaign's dashboards (`--big-campaign`;
//! the seeding is `big.rs`).
//!
//! The hostile mix runs from the load test's process against the first server while the honest
//! annotators rate from 127.0.0.1; each stream has its own loopback source address (Linux routes
//! all of 127.0.0.0/8 to loopback), so each is one client to the server's per-client caps:
//! - 127.0.0.2: [`SLOW_BODY_SOCKETS`] connections that send the headers of `POST /api/v1/join`
//!   announcing a 300-byte JSON body, then a byte every 4 s, never finishing;
//! - 127.0.0.3: [`IDLE_SOCKETS`] connections that send nothing;
//! - 127.0.0.4: one task that creates an unlimited invite and joins with it as fast as the server
//!   answers, counting 201s and 429s;
//! - 127.0.0.5: two dashboards fetching agreement and aggregates every 250 ms.
//!
//! A socket the server closes (or refuses with a 429) is opened again after a jittered pause
//! around [`RECONNECT_PAUSE`], so the pressure lasts the whole run. The jitter matters: sockets
//! refused together and reopened in step send ~1,000 SYNs at once and overflow the server's listen
//! queue, and a connection opened then (an honest one too) waits a second for its SYN to be
//! resent; the report shows the machine's `ListenOverflows` during the run.
//!
//! With `--big-campaign`, two dashboards (127.0.0.5) fetch the agreement report in a loop.

use std::collections::BTreeMap;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWriteExt};
use tokio::task::JoinHandle;

use crate::percentile;
use crate::servers::ADMIN_TOKEN;

/// Slow-body joins held open at once (from 127.0.0.2).
const SLOW_BODY_SOCKETS: usize = 600;
/// Idle connections held open at once (from 127.0.0.3).
const IDLE_SOCKETS: usize = 600;
const SLOW_BODY_FROM: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 2);
const IDLE_FROM: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 3);
const FLOOD_FROM: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 4);
const DASHBOARD_FROM: Ipv4Addr = Ipv4Addr::new(127, 0, 0, 5);
/// The body length a slow join announces (it never sends all of it).
const SLOW_BODY_LENGTH: usize = 300;
const SLOW_BODY_BYTE_EVERY: Duration = Duration::from_secs(4);
const DASHBOARD_EVERY: Duration = Duration::from_millis(250);
/// Wait before opening a socket again after the server closed or refused it.
const RECONNECT_PAUSE: Duration = Duration::from_millis(250);
/// Time the hostile sockets get to take their places before the annotators start.
const PRESSURE_BUILD_UP: Duration = Duration::from_secs(1);

/// What to run beside the annotators.
pub struct Plan {
    /// The hostile mix.
    pub hostile: bool,
    /// The agreement dashboards of the big campaign.
    pub big_campaign: bool,
    /// The first server's API base, `http://ADDR/api/v1`.
    pub base: String,
    /// The campaign the annotators rate.
    pub campaign: i64,
}

/// The background tasks while they run.
pub struct Background {
    tasks: Vec<JoinHandle<()>>,
    kernel_before: Option<[u64; 2]>,
    started: Instant,
    hostile: Option<HostileStats>,
    big: Option<BigDashboards>,
}

/// What the background tasks did, once stopped.
pub struct Finished {
    seconds: f64,
    /// The change of [`listen_drops`] over the run.
    kernel: Option<[u64; 2]>,
    hostile: Option<HostileStats>,
    big: Option<BigDashboards>,
}

/// The big campaign's agreement calls: the first one alone, then the two loops.
struct BigDashboards {
    first: Arc<Calls>,
    calls: Arc<Calls>,
}

struct HostileStats {
    slow: Arc<SocketStats>,
    idle: Arc<SocketStats>,
    flood: Arc<FloodStats>,
    agreement: Arc<Calls>,
    aggregates: Arc<Calls>,
}

/// How one stream's sockets fared.
#[derive(Default)]
struct SocketStats {
    opened: AtomicU64,
    /// Answers the server sent before closing, by status.
    answers: Mutex<BTreeMap<u16, u64>>,
    /// Closed by the server without an answer.
    closed: AtomicU64,
    /// Reset by the server (with unread request bytes, a close is a reset).
    reset: AtomicU64,
    connect_errors: AtomicU64,
    body_bytes: AtomicU64,
}

/// How a socket ended.
enum End {
    Answer(u16),
    Closed,
    Reset,
}

impl SocketStats {
    fn ended(&self, end: End) {
        match end {
            End::Answer(status) => {
                *self
                    .answers
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .entry(status)
                    .or_default() += 1;
            }
            End::Closed => _ = self.closed.fetch_add(1, Ordering::Relaxed),
            End::Reset => _ = self.reset.fetch_add(1, Ordering::Relaxed),
        }
    }

    fn line(&self, what: &str) -> String {
        let answers = self.answers.lock().unwrap_or_else(|p| p.into_inner());
        let answered: u64 = answers.values().sum();
        let (closed, reset) = (self.closed.load(Ordering::Relaxed), self.reset.load(Ordering::Relaxed));
        let opened = self.opened.load(Ordering::Relaxed);
        let listed: Vec<String> = answers.iter().map(|(s, n)| format!("{n} x {s}")).collect();
        let listed = if listed.is_empty() {
            "none".to_owned()
        } else {
            listed.join(", ")
        };
        format!(
            "{what}: {opened} connections ({} open at the end); the server answered and closed {listed}, \
             closed {closed} without an answer, reset {reset}; {} connect errors; {} body bytes sent",
            opened.saturating_sub(answered + closed + reset),
            self.connect_errors.load(Ordering::Relaxed),
            self.body_bytes.load(Ordering::Relaxed),
        )
    }
}

/// The join flood's answers.
#[derive(Default)]
struct FloodStats {
    accepted: AtomicU64,
    refused: AtomicU64,
    other: AtomicU64,
    errors: AtomicU64,
}

/// Latencies of successful calls (with their start) and the count of failed ones.
#[derive(Default)]
struct Calls {
    done: Mutex<Vec<(Instant, u64)>>,
    failed: AtomicU64,
    last_failure: Mutex<Option<String>>,
}

impl Calls {
    /// `GET url` with the admin token, timed; whether it succeeded.
    async fn get(&self, client: &reqwest::Client, url: &str) -> bool {
        let started = Instant::now();
        let failure = match client.get(url).bearer_auth(ADMIN_TOKEN).send().await {
            Ok(response) => {
                let status = response.status();
                match response.bytes().await {
                    Ok(_) if status.is_success() => None,
                    Ok(body) => Some(format!("{status}: {}", String::from_utf8_lossy(&body))),
                    Err(e) => Some(e.to_string()),
                }
            }
            Err(e) => Some(e.to_string()),
        };
        match failure {
            None => {
                let us = started.elapsed().as_micros() as u64;
                self.done.lock().unwrap_or_else(|p| p.into_inner()).push((started, us));
                true
            }
            Some(failure) => {
                self.failed.fetch_add(1, Ordering::Relaxed);
                *self.last_failure.lock().unwrap_or_else(|p| p.into_inner()) = Some(failure);
                false
            }
        }
    }

    /// The latency of the first successful call.
    fn first_ms(&self) -> Option<f64> {
        let done = self.done.lock().unwrap_or_else(|p| p.into_inner());
        done.iter()
            .min_by_key(|&&(started, _)| started)
            .map(|&(_, us)| us as f64 / 1e3)
    }

    /// `N calls while the annotators rated (overlapping `window`), p50, p99` and failures.
    fn summary(&self, window: (Instant, Instant)) -> String {
        let done = self.done.lock().unwrap_or_else(|p| p.into_inner()).clone();
        let mut latencies: Vec<u64> = done
            .iter()
            .filter(|&&(started, us)| started <= window.1 && started + Duration::from_micros(us) >= window.0)
            .map(|&(_, us)| us)
            .collect();
        latencies.sort_unstable();
        let ms = |p| percentile(&latencies, p) as f64 / 1e3;
        let failed = self.failed.load(Ordering::Relaxed);
        let last = self.last_failure.lock().unwrap_or_else(|p| p.into_inner()).clone();
        let last = last.map(|f| format!(" (last: {f})")).unwrap_or_default();
        format!(
            "{} calls while the annotators rated, p50 {:.1} ms, p99 {:.1} ms ({} in all), {failed} failed{last}",
            latencies.len(),
            ms(0.5),
            ms(0.99),
            done.len()
        )
    }
}

/// The `ADDR` of `http://ADDR/api/v1`.
fn address_of(base: &str) -> Result<SocketAddr, String> {
    base.strip_prefix("http://")
        .and_then(|rest| rest.strip_suffix("/api/v1"))
        .and_then(|addr| addr.parse().ok())
        .ok_or_else(|| format!("no host:port in the API base {base}"))
}

/// Linux's `TcpExt` counters `ListenOverflows` and `TCPSynRetrans` (whole machine), if readable.
fn listen_drops() -> Option<[u64; 2]> {
    let text = std::fs::read_to_string("/proc/net/netstat").ok()?;
    let mut lines = text.lines().filter(|l| l.starts_with("TcpExt:"));
    let (names, values) = (lines.next()?, lines.next()?);
    let field = |name: &str| {
        let i = names.split_whitespace().position(|n| n == name)?;
        values.split_whitespace().nth(i)?.parse().ok()
    };
    Some([field("ListenOverflows")?, field("TCPSynRetrans")?])
}

/// An HTTP client whose connections come from `from`.
fn client_from(from: Ipv4Addr) -> Result<reqwest::Client, String> {
    reqwest::Client::builder()
        .local_address(IpAddr::V4(from))
        .build()
        .map_err(|e| e.to_string())
}

impl Background {
    /// Starts what `plan` asks for; with the hostile mix, returns once its sockets had a moment to
    /// take their places.
    pub async fn start(plan: &Plan) -> Result<Self, String> {
        let target = address_of(&plan.base)?;
        let (base, id) = (plan.base.as_str(), plan.campaign);
        let mut tasks = Vec::new();
        let kernel_before = listen_drops();
        // The big campaign's agreement on a quiet server, nothing kept (the joins changed it).
        let big_first = Arc::<Calls>::default();
        if plan.big_campaign {
            let client = client_from(DASHBOARD_FROM)?;
            big_first
                .get(&client, &format!("{base}/campaigns/{id}/agreement"))
                .await;
        }
        let started = Instant::now();
        let hostile = if plan.hostile {
            let stats = HostileStats {
                slow: Arc::default(),
                idle: Arc::default(),
                flood: Arc::default(),
                agreement: Arc::default(),
                aggregates: Arc::default(),
            };
            for n in 0..SLOW_BODY_SOCKETS {
                let stats = stats.slow.clone();
                tasks.push(tokio::spawn(keep_socket(target, SLOW_BODY_FROM, true, n, stats)));
            }
            for n in 0..IDLE_SOCKETS {
                let stats = stats.idle.clone();
                tasks.push(tokio::spawn(keep_socket(
                    target,
                    IDLE_FROM,
                    false,
                    SLOW_BODY_SOCKETS + n,
                    stats,
                )));
            }
            let flood = client_from(FLOOD_FROM)?;
            tasks.push(tokio::spawn(join_flood(
                flood,
                base.to_owned(),
                id,
                stats.flood.clone(),
            )));
            let dashboard = client_from(DASHBOARD_FROM)?;
            for _ in 0..2 {
                let (agreement, aggregates) = (stats.agreement.clone(), stats.aggregates.clone());
                let (client, base) = (dashboard.clone(), base.to_owned());
                tasks.push(tokio::spawn(async move {
                    let mut tick = tokio::time::interval(DASHBOARD_EVERY);
                    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
                    loop {
                        tick.tick().await;
                        agreement
                            .get(&client, &format!("{base}/campaigns/{id}/agreement"))
                            .await;
                        aggregates
                            .get(&client, &format!("{base}/campaigns/{id}/aggregates"))
                            .await;
                    }
                }));
            }
            tokio::time::sleep(PRESSURE_BUILD_UP).await;
            Some(stats)
        } else {
            None
        };
        let big = if plan.big_campaign {
            let calls = Arc::<Calls>::default();
            let first = big_first;
            let client = client_from(DASHBOARD_FROM)?;
            for _ in 0..2 {
                let (calls, client) = (calls.clone(), client.clone());
                let url = format!("{base}/campaigns/{id}/agreement");
                tasks.push(tokio::spawn(async move {
                    loop {
                        if !calls.get(&client, &url).await {
                            tokio::time::sleep(Duration::from_millis(100)).await;
                        }
                    }
                }));
            }
            Some(BigDashboards { first, calls })
        } else {
            None
        };
        Ok(Self {
            tasks,
            kernel_before,
            started,
            hostile,
            big,
        })
    }

    /// Stops every background task.
    pub fn stop(self) -> Finished {
        for task in &self.tasks {
            task.abort();
        }
        let kernel = self
            .kernel_before
            .zip(listen_drops())
            .map(|(before, after)| [0, 1].map(|i| after[i].saturating_sub(before[i])));
        Finished {
            seconds: self.started.elapsed().as_secs_f64(),
            kernel,
            hostile: self.hostile,
            big: self.big,
        }
    }
}

impl Finished {
    /// One report line per stream; `rating_p99_ms` is the honest annotators' rating p99.
    /// `window`: from the annotators' first rating answer to the end of the run.
    pub fn lines(&self, rating_p99_ms: f64, window: (Instant, Instant)) -> Vec<String> {
        let mut lines = Vec::new();
        if let Some(h) = &self.hostile {
            lines.push(h.slow.line(&format!(
                "hostile slow-body joins from {SLOW_BODY_FROM} ({SLOW_BODY_SOCKETS} sockets, a byte every {} s of {SLOW_BODY_LENGTH})",
                SLOW_BODY_BYTE_EVERY.as_secs()
            )));
            lines.push(h.idle.line(&format!(
                "hostile idle sockets from {IDLE_FROM} ({IDLE_SOCKETS} sockets)"
            )));
            let f = &h.flood;
            let tried = [&f.accepted, &f.refused, &f.other, &f.errors]
                .iter()
                .map(|n| n.load(Ordering::Relaxed))
                .sum::<u64>();
            lines.push(format!(
                "hostile join flood from {FLOOD_FROM}: {} joins accepted (201), {} refused (429), {} other answers, \
                 {} errors; {:.0} tries/s",
                f.accepted.load(Ordering::Relaxed),
                f.refused.load(Ordering::Relaxed),
                f.other.load(Ordering::Relaxed),
                f.errors.load(Ordering::Relaxed),
                tried as f64 / self.seconds.max(1e-3)
            ));
            lines.push(format!(
                "hostile dashboards from {DASHBOARD_FROM} (2, every {} ms): agreement {}; aggregates {}",
                DASHBOARD_EVERY.as_millis(),
                h.agreement.summary(window),
                h.aggregates.summary(window)
            ));
            if let Some([overflows, retransmits]) = self.kernel {
                lines.push(format!(
                    "kernel (whole machine, during the run): {overflows} connections dropped from full listen queues \
                     (TcpExt ListenOverflows), {retransmits} SYNs resent (TCPSynRetrans)"
                ));
            }
        }
        if let Some(big) = &self.big {
            let first = match big.first.first_ms() {
                Some(ms) => format!("{ms:.1} ms"),
                None => format!("failed: {}", big.first.summary(window)),
            };
            lines.push(format!(
                "big campaign agreement (dashboards from {DASHBOARD_FROM}): first call {first} (quiet server, nothing kept); \
                 2 in a loop: {}; rating p99 while they ran {rating_p99_ms:.2} ms",
                big.calls.summary(window)
            ));
        }
        lines
    }
}

/// Keeps one socket from `from` open against `target` for the whole run, opening it again
/// whenever the server closes it: a slow join (`slow_body`) or an idle connection.
async fn keep_socket(target: SocketAddr, from: Ipv4Addr, slow_body: bool, n: usize, stats: Arc<SocketStats>) {
    // Jitter (xorshift64): the sockets start spread over the build-up and do not reconnect in step.
    let mut state = (n as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let mut share_of = |span: Duration| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        span.mul_f64((state >> 11) as f64 / (1u64 << 53) as f64)
    };
    tokio::time::sleep(share_of(PRESSURE_BUILD_UP)).await;
    loop {
        match connect_from(from, target).await {
            Ok(stream) => {
                stats.opened.fetch_add(1, Ordering::Relaxed);
                let end = if slow_body {
                    slow_join(stream, target, &stats).await
                } else {
                    let (mut reader, _writer) = stream.into_split();
                    read_end(&mut reader).await
                };
                stats.ended(end);
            }
            Err(_) => _ = stats.connect_errors.fetch_add(1, Ordering::Relaxed),
        }
        tokio::time::sleep(RECONNECT_PAUSE / 2 + share_of(RECONNECT_PAUSE)).await;
    }
}

async fn connect_from(from: Ipv4Addr, to: SocketAddr) -> std::io::Result<tokio::net::TcpStream> {
    let socket = tokio::net::TcpSocket::new_v4()?;
    socket.bind(SocketAddr::new(IpAddr::V4(from), 0))?;
    socket.connect(to).await
}

/// Waits for the server to answer or close.
async fn read_end(reader: &mut (impl AsyncRead + Unpin)) -> End {
    let mut buf = [0u8; 512];
    end_of(reader.read(&mut buf).await, &buf)
}

fn end_of(read: std::io::Result<usize>, buf: &[u8]) -> End {
    match read {
        Ok(0) => End::Closed,
        Ok(n) => {
            let head = String::from_utf8_lossy(&buf[..n]);
            let status = head.split(' ').nth(1).and_then(|s| s.parse().ok()).unwrap_or(0);
            End::Answer(status)
        }
        Err(_) => End::Reset,
    }
}

/// The headers of a join, then a body byte every 4 s, never all of it, until the server answers
/// or closes.
async fn slow_join(stream: tokio::net::TcpStream, target: SocketAddr, stats: &SocketStats) -> End {
    let (mut reader, mut writer) = stream.into_split();
    let head = format!(
        "POST /api/v1/join HTTP/1.1\r\nhost: {target}\r\ncontent-type: application/json\r\n\
         content-length: {SLOW_BODY_LENGTH}\r\n\r\n"
    );
    if writer.write_all(head.as_bytes()).await.is_err() {
        return read_end(&mut reader).await;
    }
    let mut sent = 0;
    let mut tick = tokio::time::interval_at(tokio::time::Instant::now() + SLOW_BODY_BYTE_EVERY, SLOW_BODY_BYTE_EVERY);
    let mut buf = [0u8; 512];
    loop {
        tokio::select! {
            read = reader.read(&mut buf) => return end_of(read, &buf),
            _ = tick.tick(), if sent + 1 < SLOW_BODY_LENGTH => {
                let byte: &[u8] = if sent == 0 { b"{" } else { b" " };
                if writer.write_all(byte).await.is_ok() {
                    sent += 1;
                    stats.body_bytes.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }
}

/// Creates an unlimited invite, then joins with it as fast as the server answers.
async fn join_flood(client: reqwest::Client, base: String, id: i64, stats: Arc<FloodStats>) {
    let invite = loop {
        let created = client
            .post(format!("{base}/campaigns/{id}/invites"))
            .bearer_auth(ADMIN_TOKEN)
            .send()
            .await;
        let token = match created {
            Ok(response) => response.json::<Value>().await.ok().map(|v| v["invite_token"].clone()),
            Err(_) => None,
        };
        match token {
            Some(token) if token.is_string() => break token,
            _ => {
                stats.errors.fetch_add(1, Ordering::Relaxed);
                tokio::time::sleep(RECONNECT_PAUSE).await;
            }
        }
    };
    let body = json!({ "invite_token": invite });
    loop {
        match client.post(format!("{base}/join")).json(&body).send().await {
            Ok(response) => {
                let counter = match response.status().as_u16() {
                    201 => &stats.accepted,
                    429 => &stats.refused,
                    _ => &stats.other,
                };
                counter.fetch_add(1, Ordering::Relaxed);
                let _ = response.bytes().await;
            }
            Err(_) => {
                stats.errors.fetch_add(1, Ordering::Relaxed);
                tokio::time::sleep(RECONNECT_PAUSE).await;
            }
        }
    }
}
