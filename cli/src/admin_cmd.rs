//! `scenerisk admin …`: the operator's actions on a server's database, with or without the
//! server running.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Subcommand;
use scenerisk_server::{auth, db};

use crate::input::message_only;

/// Arguments of `scenerisk admin`.
#[derive(clap::Args)]
pub struct Args {
    /// Data directory of the server's embedded SQLite database.
    #[arg(long, global = true, default_value = "scenerisk-data")]
    data_dir: PathBuf,
    /// The server's `postgres://…` (or `sqlite://…`) URL instead of the data dir's SQLite file.
    #[arg(long, global = true)]
    database_url: Option<String>,
    #[command(subcommand)]
    action: Action,
}

#[derive(Subcommand)]
enum Action {
    /// Replace every stored admin token with a new one and print it (once). A running server
    /// stops accepting the old token within 10 s; restart it with SCENERISK_ADMIN_TOKEN unset
    /// (or set to the new token), or it installs that one again.
    RotateToken,
}

/// Runs the admin action.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let url = match &args.database_url {
        Some(url) => url.clone(),
        None if args.data_dir.join("scenerisk.db").exists() => db::sqlite_url(&args.data_dir),
        None => {
            bail!(
                "no database in {} (give the server's --data-dir or --database-url)",
                args.data_dir.display()
            );
        }
    };
    let runtime = tokio::runtime::Runtime::new().context("cannot start the async runtime")?;
    let token = runtime.block_on(async {
        let db = db::connect(&url).await.map_err(message_only).context("database")?;
        let token = auth::new_token();
        auth::replace_admin_token(&db, &token)
            .await
            .map_err(message_only)
            .context("database")?;
        anyhow::Ok(token)
    })?;
    let mut out = std::io::stdout();
    let _ = writeln!(
        out,
        "new admin token (stored hashed; shown only now, keep it):\n  {token}"
    );
    Ok(ExitCode::SUCCESS)
}
