//! `scenerisk serve --demo`: seeds a ready demo campaign (sample clips) through the running
//! server's own API and prints the dashboard and annotator invite URLs.

use crate::output::outln;
use std::net::SocketAddr;
use std::path::Path;

use anyhow::{Context, bail};
use serde_json::{Value, json};

/// Name of the seeded campaign (reused on later starts with the same data dir).
const DEMO_NAME: &str = "Demo campaign";

async fn call(request: reqwest::RequestBuilder) -> anyhow::Result<Value> {
    let response = request.send().await.context("demo seeding")?;
    let status = response.status();
    let body: Value = response.json().await.context("demo seeding")?;
    if !status.is_success() {
        bail!("demo seeding: {status}: {body}");
    }
    Ok(body)
}

/// Creates (or reuses) the demo campaign with the clips of `clips`, and prints the URLs; the
/// dashboard line says `dashboard_hint` (which admin token to sign in with) after its URL.
pub async fn seed(addr: SocketAddr, admin_token: &str, dashboard_hint: &str, clips: &Path) -> anyhow::Result<()> {
    let base = format!("http://{addr}");
    let api = format!("{base}/api/v1");
    let client = reqwest::Client::new();
    let auth = |r: reqwest::RequestBuilder| r.bearer_auth(admin_token);
    let list = call(auth(client.get(format!("{api}/campaigns")))).await?;
    let existing = list
        .as_array()
        .and_then(|l| l.iter().find(|c| c["name"] == DEMO_NAME))
        .and_then(|c| c["id"].as_i64());
    let id = match existing {
        Some(id) => id,
        None => {
            let body = json!({"name": DEMO_NAME, "overlap": 3, "gold_rate": 0.0,
                "instructions": "Rate how risky the ego's lane change is."});
            let created = call(auth(client.post(format!("{api}/campaigns"))).json(&body)).await?;
            let id = created["id"].as_i64().context("demo seeding: no campaign id")?;
            let text = std::fs::read_to_string(clips).with_context(|| format!("{}: cannot read", clips.display()))?;
            let url = format!("{api}/campaigns/{id}/clips?mode=skip");
            let imported = call(auth(client.post(url)).body(text)).await?;
            outln!("demo: imported {} clips from {}", imported["imported"], clips.display());
            id
        }
    };
    let invite = call(auth(client.post(format!("{api}/campaigns/{id}/invites")))).await?;
    outln!("demo campaign {id}");
    outln!("  dashboard:      {base}/admin   ({dashboard_hint})");
    outln!("  annotator link: {}", invite["url"].as_str().unwrap_or_default());
    outln!("  model demo:     {base}/demo");
    Ok(())
}
