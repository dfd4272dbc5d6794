//! The running server over real TCP: one process per SQLite file (however its URL spells it),
//! timeouts for slow and idle clients and for bodies that stop arriving, the connection caps (all
//! clients, and per client), and the log lines of every 5xx and every 408.

mod common;

use std::io::Write;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::http::StatusCode;
use common::{ADMIN, TestApp};
use scenerisk_server::serve::{ConnectionLimits, ServeConfig, Server, StartError};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::time::timeout;

/// A server config on a free loopback port over `data_dir`'s SQLite file.
fn config(data_dir: &std::path::Path, limits: ConnectionLimits) -> ServeConfig {
    ServeConfig {
        data_dir: data_dir.to_owned(),
        database_url: None,
        addr: "127.0.0.1:0".parse().unwrap(),
        dist: None,
        admin_token: Some(ADMIN.to_owned()),
        joins_per_minute: scenerisk_server::JOINS_PER_MINUTE,
        trust_forwarded_for: false,
        hsts: false,
        limits,
    }
}

/// Starts a server with `limits` in the background; its address (the temp dir lives as long as the guard).
async fn start(limits: ConnectionLimits) -> (SocketAddr, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::bind(config(dir.path(), limits)).await.unwrap();
    let addr = server.addr;
    tokio::spawn(server.run());
    (addr, dir)
}

/// Short limits, so tests wait a second, not minutes.
fn short_limits(max_connections: usize) -> ConnectionLimits {
    ConnectionLimits {
        header_read_timeout: Duration::from_secs(1),
        body_read_timeout: Duration::from_secs(1),
        request_timeout: Duration::from_secs(1),
        max_connections,
        ..ConnectionLimits::default()
    }
}

/// Reads until the server closes the connection (or 10 s pass, which fails the test).
async fn read_to_close(stream: &mut TcpStream) -> String {
    let mut answer = Vec::new();
    let read = timeout(Duration::from_secs(10), stream.read_to_end(&mut answer)).await;
    assert!(
        read.is_ok(),
        "the server kept the connection open: {:?}",
        String::from_utf8_lossy(&answer)
    );
    String::from_utf8_lossy(&answer).into_owned()
}

const ME: &[u8] = b"GET /api/v1/me HTTP/1.1\r\nhost: x\r\nauthorization: Bearer test-admin-token\r\n\r\n";

#[tokio::test]
async fn a_second_server_on_the_same_data_dir_refuses_to_start() {
    let dir = tempfile::tempdir().unwrap();
    let first = Server::bind(config(dir.path(), ConnectionLimits::default()))
        .await
        .unwrap();
    let second = Server::bind(config(dir.path(), ConnectionLimits::default())).await;
    let Err(err) = second else {
        panic!("a second server started on the same data dir")
    };
    assert!(matches!(err, StartError::Locked(_)), "{err}");
    assert!(
        err.to_string()
            .contains("another SceneRisk server is using the database"),
        "{err}"
    );
    drop(first);
    let again = Server::bind(config(dir.path(), ConnectionLimits::default())).await;
    assert!(again.is_ok(), "the lock is released with the server");
}

#[tokio::test]
async fn half_sent_headers_are_dropped_after_the_header_timeout() {
    let (addr, _dir) = start(short_limits(8)).await;
    let mut stream = TcpStream::connect(addr).await.unwrap();
    stream
        .write_all(b"GET /api/v1/me HTTP/1.1\r\nhost: x\r\n")
        .await
        .unwrap();
    let answer = read_to_close(&mut stream).await;
    assert!(!answer.contains("200 OK"), "{answer}");
}

#[tokio::test]
async fn an_idle_keep_alive_connection_is_closed_after_the_header_timeout() {
    let (addr, _dir) = start(short_limits(8)).await;
    let mut stream = TcpStream::connect(addr).await.unwrap();
    stream.write_all(ME).await.unwrap();
    let mut first = [0u8; 12];
    stream.read_exact(&mut first).await.unwrap();
    assert_eq!(&first, b"HTTP/1.1 200");
    // Nothing more is sent: the server must hang up rather than keep the connection forever.
    read_to_close(&mut stream).await;
}

#[tokio::test]
async fn a_request_whose_body_never_arrives_gets_408() {
    let (addr, _dir) = start(short_limits(8)).await;
    let mut stream = TcpStream::connect(addr).await.unwrap();
    let head = "POST /api/v1/campaigns HTTP/1.1\r\nhost: x\r\nauthorization: Bearer test-admin-token\r\n\
                content-type: application/json\r\ncontent-length: 100\r\n\r\n{\"name\":";
    stream.write_all(head.as_bytes()).await.unwrap();
    let answer = read_to_close(&mut stream).await;
    assert!(answer.starts_with("HTTP/1.1 408"), "{answer}");
}

#[tokio::test]
async fn a_connection_beyond_the_cap_waits_until_one_closes() {
    let limits = ConnectionLimits {
        header_read_timeout: Duration::from_secs(30),
        ..short_limits(1)
    };
    let (addr, _dir) = start(limits).await;
    let idle = TcpStream::connect(addr).await.unwrap();
    // Give the server time to accept the idle connection into the only slot.
    tokio::time::sleep(Duration::from_millis(200)).await;
    let mut waiting = TcpStream::connect(addr).await.unwrap();
    waiting.write_all(ME).await.unwrap();
    let mut first = [0u8; 12];
    let early = timeout(Duration::from_millis(500), waiting.read_exact(&mut first)).await;
    assert!(early.is_err(), "served beyond the cap");
    drop(idle);
    timeout(Duration::from_secs(5), waiting.read_exact(&mut first))
        .await
        .expect("served once the slot is free")
        .unwrap();
    assert_eq!(&first, b"HTTP/1.1 200");
}

/// A `tracing` writer into a shared buffer.
#[derive(Clone, Default)]
struct Captured(Arc<Mutex<Vec<u8>>>);

impl Write for Captured {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// This thread's log lines at `info` and above, while the guard lives.
fn capture_log() -> (Captured, tracing::subscriber::DefaultGuard) {
    let log = Captured::default();
    let writer = log.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_writer(move || writer.clone())
        .with_ansi(false)
        .with_max_level(tracing::Level::INFO)
        .finish();
    (log, tracing::subscriber::set_default(subscriber))
}

#[tokio::test]
async fn a_5xx_is_logged_with_its_cause_and_every_request_with_its_status() {
    let (log, _guard) = capture_log();
    let app = TestApp::new().await;
    let (status, _) = app.get("/api/v1/campaigns", ADMIN).await;
    assert_eq!(status, StatusCode::OK);
    app.state.db().pool.close().await;
    let (status, body) = app.get("/api/v1/campaigns", "another-token").await;
    assert_eq!(status, StatusCode::INTERNAL_SERVER_ERROR, "{body}");
    let text = String::from_utf8(log.0.lock().unwrap().clone()).unwrap();
    assert!(text.contains("database error: "), "the cause: {text}");
    assert!(text.contains("internal database error"), "the answer: {text}");
    assert!(text.contains("status=200"), "the request log: {text}");
    assert!(text.contains("status=500"), "the request log: {text}");
}

#[tokio::test]
async fn a_second_server_on_the_same_file_under_another_spelling_refuses_to_start() {
    let dir = tempfile::tempdir().unwrap();
    let _first = Server::bind(config(dir.path(), ConnectionLimits::default()))
        .await
        .unwrap();
    let spelled = format!("sqlite://{}/./scenerisk%2Edb?mode=rwc", dir.path().display());
    let second = Server::bind(ServeConfig {
        database_url: Some(spelled.clone()),
        ..config(dir.path(), ConnectionLimits::default())
    })
    .await;
    assert!(
        matches!(second, Err(StartError::Locked(_))),
        "{spelled} started a second server"
    );
}

/// A connection from `source` (a loopback address such as 127.0.0.2: one more client).
async fn connect_from(source: &str, addr: SocketAddr) -> TcpStream {
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.bind(format!("{source}:0").parse().unwrap()).unwrap();
    socket.connect(addr).await.unwrap()
}

const SLOW_JOIN: &[u8] = b"POST /api/v1/join HTTP/1.1\r\nhost: x\r\ncontent-type: application/json\r\ncontent-length: 300\r\n\r\n{\"invite_token\":";

#[tokio::test]
async fn six_hundred_slow_joins_from_one_client_leave_everyone_else_served_at_once() {
    let (addr, _dir) = start(ConnectionLimits::default()).await;
    let mut hostile = Vec::new();
    for _ in 0..600 {
        let mut stream = connect_from("127.0.0.2", addr).await;
        // A refused connection may already be closed: the write is allowed to fail.
        let _ = stream.write_all(SLOW_JOIN).await;
        hostile.push(stream);
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let started = std::time::Instant::now();
    let mut honest = connect_from("127.0.0.1", addr).await;
    honest.write_all(ME).await.unwrap();
    let mut status = [0u8; 12];
    timeout(Duration::from_secs(5), honest.read_exact(&mut status))
        .await
        .expect("answered")
        .unwrap();
    let waited = started.elapsed();
    assert_eq!(&status, b"HTTP/1.1 200");
    assert!(waited <= Duration::from_secs(1), "an honest request waited {waited:?}");
    // Of the hostile connections, those beyond the client's cap were answered 429 at once.
    let mut refused = 0;
    for stream in hostile.iter_mut().rev().take(10) {
        let mut head = [0u8; 12];
        if timeout(Duration::from_secs(2), stream.read_exact(&mut head))
            .await
            .is_ok_and(|r| r.is_ok())
        {
            refused += usize::from(&head == b"HTTP/1.1 429");
        }
    }
    assert_eq!(refused, 10, "the last connections were beyond the per-client cap");
}

#[tokio::test]
async fn a_body_that_stops_arriving_gets_408_within_the_body_timeout_and_is_logged() {
    let (log, _guard) = capture_log();
    let limits = ConnectionLimits {
        body_read_timeout: Duration::from_secs(1),
        request_timeout: Duration::from_secs(60),
        ..ConnectionLimits::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let server = Server::bind(config(dir.path(), limits)).await.unwrap();
    // In this task, so the test's log subscriber sees the server's lines.
    let app = scenerisk_server::router(server.state.clone(), None);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let bound = listener.local_addr().unwrap();
    let serving = scenerisk_server::serve::serve(listener, app, limits, true, std::future::pending());
    let client = async move {
        let mut stream = connect_from("127.0.0.6", bound).await;
        stream.write_all(SLOW_JOIN).await.unwrap();
        let started = std::time::Instant::now();
        let answer = read_to_close(&mut stream).await;
        (answer, started.elapsed())
    };
    let (answer, waited) = tokio::select! {
        () = serving => unreachable!("serve runs until shutdown"),
        done = client => done,
    };
    drop(server);
    assert!(answer.starts_with("HTTP/1.1 408"), "{answer}");
    assert!(
        waited < Duration::from_secs(5),
        "not the 60 s request timeout: {waited:?}"
    );
    let text = String::from_utf8(log.0.lock().unwrap().clone()).unwrap();
    let line = text
        .lines()
        .find(|l| l.contains("status=408"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(
        line.contains("WARN") && line.contains("127.0.0.6") && line.contains("/api/v1/join"),
        "{line}"
    );
}
