//! `scenerisk campaign …`: talk to a running server's admin API.

use crate::output::outln;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Subcommand;
use serde_json::Value;

use crate::input::CliError;

/// Arguments of `scenerisk campaign`.
#[derive(clap::Args)]
pub struct Args {
    /// Server base URL.
    #[arg(long, global = true, default_value = "http://127.0.0.1:8080")]
    server: String,
    /// Admin token (default: `SCENERISK_ADMIN_TOKEN`).
    #[arg(long, global = true, env = "SCENERISK_ADMIN_TOKEN", hide_env_values = true)]
    token: Option<String>,
    #[command(subcommand)]
    action: Action,
}

#[derive(Subcommand)]
enum Action {
    /// Create a campaign; prints it as JSON.
    Create {
        /// Campaign name.
        #[arg(long)]
        name: String,
        /// Instructions shown to annotators.
        #[arg(long, default_value = "")]
        instructions: String,
        /// Completed ratings wanted per clip.
        #[arg(long, default_value_t = 5)]
        overlap: i64,
        /// Label rule: gt0, ge0 or top:Q.
        #[arg(long, default_value = "gt0")]
        label_rule: String,
    },
    /// Import clip-format JSON Lines into a campaign.
    Import {
        /// Campaign id.
        #[arg(long)]
        campaign: i64,
        /// Import the good lines even if some are bad (default: all or nothing).
        #[arg(long)]
        skip_bad: bool,
        /// Clip file.
        file: PathBuf,
    },
    /// Create an invite link; prints it.
    Invite {
        /// Campaign id.
        #[arg(long)]
        campaign: i64,
    },
}

/// Runs the action against the server.
pub fn run(args: &Args) -> Result<ExitCode, CliError> {
    let token = args
        .token
        .clone()
        .ok_or("no admin token: pass --token or set SCENERISK_ADMIN_TOKEN")?;
    let base = format!("{}/api/v1", args.server.trim_end_matches('/'));
    let client = reqwest::Client::new();
    let request = match &args.action {
        Action::Create { name, instructions, overlap, label_rule } => client.post(format!("{base}/campaigns")).json(
            &serde_json::json!({"name": name, "instructions": instructions, "overlap": overlap, "label_rule": label_rule}),
        ),
        Action::Import { campaign, skip_bad, file } => {
            let text = std::fs::read_to_string(file).map_err(|e| format!("{}: cannot read: {e}", file.display()))?;
            let mode = if *skip_bad { "skip" } else { "atomic" };
            client.post(format!("{base}/campaigns/{campaign}/clips?mode={mode}")).body(text)
        }
        Action::Invite { campaign } => client.post(format!("{base}/campaigns/{campaign}/invites")),
    };
    let runtime = tokio::runtime::Runtime::new().map_err(|e| format!("cannot start the async runtime: {e}"))?;
    let (status, body) = runtime.block_on(async {
        let response = request
            .bearer_auth(token)
            .send()
            .await
            .map_err(|e| format!("{}: {e}", args.server))?;
        let status = response.status();
        let body: Value = response.json().await.map_err(|e| format!("unreadable answer: {e}"))?;
        Ok::<_, CliError>((status, body))
    })?;
    outln!("{}", serde_json::to_string_pretty(&body).unwrap_or_default());
    Ok(if status.is_success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
