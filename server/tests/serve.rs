//! The running server over real TCP: one process per SQLite file, timeouts for slow and idle
//! clients, the connection cap, and the log line of every 5xx.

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

#[tokio::test]
async fn a_5xx_is_logged_with_its_cause_and_every_request_with_its_status() {
    let log = Captured::default();
    let writer = log.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_writer(move || writer.clone())
        .with_ansi(false)
        .with_max_level(tracing::Level::INFO)
        .finish();
    let _guard = tracing::subscriber::set_default(subscriber);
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
