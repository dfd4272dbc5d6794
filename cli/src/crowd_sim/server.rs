//! The real annotation server `crowd-sim` drives: started as a `scenerisk serve` child process
//! on a free port (or given by URL), and talked to over HTTP as the web app and an owner do.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use reqwest::{Method, StatusCode};
use serde_json::Value;

/// How long a started server may take to answer.
const START_TIMEOUT: Duration = Duration::from_secs(120);

/// A server and its admin token.
pub struct Server {
    base: String,
    admin: String,
    client: reqwest::Client,
    child: Option<Child>,
    /// The started server's stdout, kept open (the server ends when its stdout reader goes).
    _stdout: Option<BufReader<ChildStdout>>,
}

impl Drop for Server {
    fn drop(&mut self) {
        self.stop();
    }
}

impl Server {
    /// Starts `scenerisk serve` with a fresh SQLite database in `dir`, trusting
    /// `X-Forwarded-For` (each simulated annotator sends its own address, as behind a proxy).
    pub async fn start(dir: &Path) -> anyhow::Result<Self> {
        let exe = std::env::current_exe().context("cannot find this program")?;
        let dist = dir.join("no-web-app");
        std::fs::create_dir_all(&dist).with_context(|| dist.display().to_string())?;
        let admin = format!("crowd-sim-{}", std::process::id());
        let log = std::fs::File::create(dir.join("server.log")).with_context(|| dir.display().to_string())?;
        let mut child = Command::new(exe)
            .args(["serve", "--trust-forwarded-for", "--addr", "127.0.0.1:0", "--data-dir"])
            .arg(dir.join("db"))
            .arg("--dist")
            .arg(&dist)
            .env("SCENERISK_ADMIN_TOKEN", &admin)
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .context("cannot start `scenerisk serve`")?;
        // Its first line names the address it listens on.
        let mut line = String::new();
        let mut stdout = BufReader::new(child.stdout.take().context("`scenerisk serve` has no stdout")?);
        stdout.read_line(&mut line).context("`scenerisk serve`")?;
        let url = line.trim().rsplit(' ').next().unwrap_or_default().to_owned();
        let mut server = Self {
            base: format!("{url}/api/v1"),
            admin,
            client: reqwest::Client::new(),
            child: Some(child),
            _stdout: Some(stdout),
        };
        if !url.starts_with("http://") {
            server.stop();
            bail!(
                "`scenerisk serve` did not start (its log: {}): {line:?}",
                dir.join("server.log").display()
            );
        }
        let started = Instant::now();
        while server.admin_call(Method::GET, "/campaigns", None).await.is_err() {
            if started.elapsed() > START_TIMEOUT {
                bail!(
                    "`scenerisk serve` did not answer within {} s (its log: {})",
                    START_TIMEOUT.as_secs(),
                    dir.join("server.log").display()
                );
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        Ok(server)
    }

    /// Stops a started server.
    fn stop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }

    /// A running server at `url` (its base URL, such as `http://127.0.0.1:8080`).
    pub fn at(url: &str, admin: String) -> Self {
        Self {
            base: format!("{}/api/v1", url.trim_end_matches('/')),
            admin,
            client: reqwest::Client::new(),
            child: None,
            _stdout: None,
        }
    }

    /// One request; the answer's status and JSON body (`null` for an empty one).
    pub async fn call(
        &self,
        method: Method,
        path: &str,
        token: &str,
        body: Option<Body>,
        client_address: Option<&str>,
    ) -> anyhow::Result<(StatusCode, Value)> {
        let mut request = self
            .client
            .request(method, format!("{}{path}", self.base))
            .bearer_auth(token);
        if let Some(address) = client_address {
            request = request.header("X-Forwarded-For", address);
        }
        request = match body {
            Some(Body::Json(json)) => request.json(&json),
            Some(Body::Text(text)) => request.body(text),
            None => request,
        };
        let response = request.send().await.with_context(|| path.to_owned())?;
        let status = response.status();
        let text = response.text().await.with_context(|| path.to_owned())?;
        let value = if text.trim().is_empty() {
            Value::Null
        } else {
            serde_json::from_str(&text).unwrap_or(Value::String(text))
        };
        Ok((status, value))
    }

    /// An admin request that must succeed: its JSON body.
    pub async fn admin_call(&self, method: Method, path: &str, body: Option<Body>) -> anyhow::Result<Value> {
        let (status, value) = self.call(method.clone(), path, &self.admin, body, None).await?;
        if !status.is_success() {
            bail!("{method} {path}: {status}: {value}");
        }
        Ok(value)
    }

    /// An admin GET of a text export.
    pub async fn admin_text(&self, path: &str) -> anyhow::Result<String> {
        let response = self
            .client
            .get(format!("{}{path}", self.base))
            .bearer_auth(&self.admin)
            .send()
            .await
            .with_context(|| path.to_owned())?;
        let status = response.status();
        let text = response.text().await.with_context(|| path.to_owned())?;
        if !status.is_success() {
            bail!("GET {path}: {status}: {text}");
        }
        Ok(text)
    }
}

/// A request body.
pub enum Body {
    /// JSON.
    Json(Value),
    /// Text (JSON Lines imports).
    Text(String),
}
