//! The load test's servers: the settings they run with, and `loadtest --serve URL [--hostile]`
//! processes started on one PostgreSQL database for `--processes N`.

use scenerisk_server::serve::{ServeConfig, Server};

/// The admin token the load test's servers install.
pub const ADMIN_TOKEN: &str = "loadtest-admin";

/// `loadtest --serve URL [--hostile]`: one server process on `URL`, printing its address.
pub async fn serve_only(database_url: String, hostile: bool) -> Result<(), String> {
    let config = server_config(Some(database_url), std::env::temp_dir(), hostile);
    let server = Server::bind(config).await.map_err(|e| e.to_string())?;
    println!("{}", server.addr);
    server.run().await.map_err(|e| e.to_string())
}

/// The load test's server settings: the default connection limits; joins are not what it measures,
/// except with `hostile` (a join flood), where the production join limits apply.
pub fn server_config(database_url: Option<String>, data_dir: std::path::PathBuf, hostile: bool) -> ServeConfig {
    ServeConfig {
        data_dir,
        database_url,
        addr: "127.0.0.1:0".parse().expect("valid address"),
        dist: None,
        admin_token: Some(ADMIN_TOKEN.into()),
        joins_per_minute: if hostile {
            scenerisk_server::JOINS_PER_MINUTE
        } else {
            10_000
        },
        trust_forwarded_for: false,
        hsts: false,
        limits: scenerisk_server::serve::ConnectionLimits::default(),
    }
}

/// Starts `n` server processes on `database_url`, one after the other; their API bases.
pub fn spawn_servers(
    n: usize,
    database_url: &str,
    hostile: bool,
) -> Result<(Vec<std::process::Child>, Vec<String>), String> {
    use std::io::BufRead;
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let (mut children, mut bases) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let mut child = std::process::Command::new(&exe)
            .args(["--serve", database_url])
            .args(hostile.then_some("--hostile"))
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
