//! `scenerisk campaign …`: talk to a running server's admin API.

use crate::output::outln;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Subcommand;
use serde_json::Value;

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
        /// Completed ratings wanted per clip (with --dynamic-min: the most, k).
        #[arg(long, default_value_t = 5)]
        overlap: i64,
        /// Label rule: gt0, ge0, gt0-debiased or top:Q.
        #[arg(long, default_value = "gt0")]
        label_rule: String,
        /// Dynamic overlap: at least this many ratings per clip, more only where the label is
        /// not settled, at most --overlap.
        #[arg(long)]
        dynamic_min: Option<i64>,
        /// Dynamic overlap's confidence [server default].
        #[arg(long, requires = "dynamic_min")]
        confidence: Option<f64>,
        /// Hand out the clips whose stored model risk is nearest 0.5 first.
        #[arg(long)]
        model_aware_order: bool,
    },
    /// Write the campaign's crowd-labelled clips (`export/clips.jsonl`), ready for `scenerisk train`.
    Export {
        /// Campaign id.
        #[arg(long)]
        campaign: i64,
        /// Where to write them.
        #[arg(long)]
        out: PathBuf,
    },
    /// Point the campaign at another model file (the URL path the annotators' browsers load).
    SetModel {
        /// Campaign id.
        #[arg(long)]
        campaign: i64,
        /// Model URL, such as `/models/campaign-1.srm` (a file in the served `dist/models/`).
        model_file: String,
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
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let token = args
        .token
        .clone()
        .context("no admin token: pass --token or set SCENERISK_ADMIN_TOKEN")?;
    let base = format!("{}/api/v1", args.server.trim_end_matches('/'));
    let client = reqwest::Client::new();
    let request = match &args.action {
        Action::Create {
            name,
            instructions,
            overlap,
            label_rule,
            dynamic_min,
            confidence,
            model_aware_order,
        } => {
            let mut body = serde_json::json!({"name": name, "instructions": instructions, "label_rule": label_rule});
            match dynamic_min {
                Some(min) => {
                    body["dynamic_overlap"] = serde_json::json!({"min": min, "max": overlap});
                    if let Some(confidence) = confidence {
                        body["dynamic_overlap"]["confidence"] = serde_json::json!(confidence);
                    }
                }
                None => body["overlap"] = serde_json::json!(overlap),
            }
            if *model_aware_order {
                body["model_aware_order"] = serde_json::json!(true);
            }
            client.post(format!("{base}/campaigns")).json(&body)
        }
        Action::Import {
            campaign,
            skip_bad,
            file,
        } => {
            let text = std::fs::read_to_string(file).with_context(|| format!("{}: cannot read", file.display()))?;
            let mode = if *skip_bad { "skip" } else { "atomic" };
            client
                .post(format!("{base}/campaigns/{campaign}/clips?mode={mode}"))
                .body(text)
        }
        Action::Invite { campaign } => client.post(format!("{base}/campaigns/{campaign}/invites")),
        Action::Export { campaign, out } => {
            return export(
                &client,
                &format!("{base}/campaigns/{campaign}/export/clips.jsonl"),
                &token,
                out,
            );
        }
        Action::SetModel { campaign, model_file } => client
            .patch(format!("{base}/campaigns/{campaign}"))
            .json(&serde_json::json!({"model_file": model_file})),
    };
    let runtime = tokio::runtime::Runtime::new().context("cannot start the async runtime")?;
    let (status, body) = runtime.block_on(async {
        let response = request
            .bearer_auth(token)
            .send()
            .await
            .with_context(|| args.server.clone())?;
        let status = response.status();
        let body: Value = response.json().await.context("unreadable answer")?;
        anyhow::Ok((status, body))
    })?;
    outln!("{}", serde_json::to_string_pretty(&body).unwrap_or_default());
    Ok(if status.is_success() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Downloads an export to `out` (written whole or not at all).
fn export(client: &reqwest::Client, url: &str, token: &str, out: &std::path::Path) -> anyhow::Result<ExitCode> {
    let runtime = tokio::runtime::Runtime::new().context("cannot start the async runtime")?;
    let text = runtime.block_on(async {
        let response = client
            .get(url)
            .bearer_auth(token)
            .send()
            .await
            .with_context(|| url.to_owned())?;
        let status = response.status();
        let text = response.text().await.with_context(|| url.to_owned())?;
        if !status.is_success() {
            bail!("{url}: {status}: {text}");
        }
        anyhow::Ok(text)
    })?;
    crate::output::write_atomic(out, &text)?;
    outln!("wrote {} clips to {}", text.lines().count(), out.display());
    Ok(ExitCode::SUCCESS)
}
