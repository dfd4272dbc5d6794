//! What the tests that drive a real `scenerisk serve` share.

use std::io::{BufRead, BufReader};
use std::process::{Child, ChildStdout, Command, Stdio};

/// A started `scenerisk serve`: the child, its stdout (kept open: the server ends when its
/// stdout reader goes) and its base URL.
pub struct Served {
    /// The server process.
    pub child: Child,
    /// Its stdout, past the first line.
    pub _stdout: BufReader<ChildStdout>,
    /// `http://127.0.0.1:PORT`.
    pub base: String,
}

/// Starts `scenerisk serve` on a free port with the data dir and admin token given.
pub fn start_server(data_dir: &std::path::Path, admin: &str) -> Served {
    let mut child = Command::new(env!("CARGO_BIN_EXE_scenerisk"))
        .args(["serve", "--addr", "127.0.0.1:0", "--data-dir"])
        .arg(data_dir)
        .env("SCENERISK_ADMIN_TOKEN", admin)
        .stdout(Stdio::piped())
        .spawn()
        .expect("the server starts");
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let base = line.trim().rsplit(' ').next().unwrap().to_owned();
    assert!(base.starts_with("http://127.0.0.1:"), "unexpected first line {line:?}");
    Served {
        child,
        _stdout: stdout,
        base,
    }
}
