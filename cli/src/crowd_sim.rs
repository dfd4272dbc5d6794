//! `scenerisk crowd-sim`: simulated crowds drive a real annotation server, one campaign per
//! policy and seed, and the ratings each policy spends are weighed against the labels it gets.
//!
//! Each seed simulates its clips and its crowd: annotator j rates clip c as the simulator's
//! panel does, clamp(round(−2 + 4·r_c + b_j + e_c + ε)), with r_c the clip's objective risk, b_j
//! the annotator's bias, e_c the clip's impression shared by everyone and ε the rating's noise;
//! every draw is seeded by (seed, clip id, annotator), so each policy meets the same crowd.
//! The reference label of a clip is the mean of a separate panel of `--reference-raters` raters
//! (same model, own biases) > 0.

mod report;
mod server;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use reqwest::{Method, StatusCode};
use scenerisk_core::Clip;
use scenerisk_core::consensus::DEFAULT_CONFIDENCE;
use scenerisk_core::model::predict::Predictor;
use scenerisk_core::sim::num::SimRng;
use scenerisk_core::sim::raters::{BIAS_SD, NOISE_SD, Panel, impression};
use scenerisk_core::sim::{SimConfig, Target};
use scenerisk_core::wire::{Aggregate, Prediction};
use serde::Serialize;
use serde_json::json;

use crate::output::outln;
use server::{Body, Server};

/// Arguments of `scenerisk crowd-sim`.
#[derive(clap::Args)]
pub struct Args {
    /// Simulator preset of the clips every campaign rates.
    #[arg(long, default_value = "1043-syn")]
    preset: String,
    /// Clips per campaign.
    #[arg(long, default_value_t = 300)]
    clips: usize,
    /// Seeds, comma-separated: each gives its own clips and its own crowd.
    #[arg(long, value_delimiter = ',', default_value = "101,102,103")]
    seeds: Vec<u64>,
    /// Policies to run, comma-separated.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "fixed,dynamic,dynamic-debiased,dynamic-model"
    )]
    policies: Vec<Policy>,
    /// Simulated annotators per campaign.
    #[arg(long, default_value_t = 25)]
    annotators: usize,
    /// Sd of the annotators' personal biases [the simulator's panel: 0.3].
    #[arg(long, default_value_t = BIAS_SD)]
    bias_sd: f64,
    /// Sd of one rating's noise [the simulator's panel: 0.55].
    #[arg(long, default_value_t = NOISE_SD)]
    noise_sd: f64,
    /// Raters of the reference panel whose mean rating labels each clip.
    #[arg(long, default_value_t = 25)]
    reference_raters: usize,
    /// Overlap of the `fixed` policy.
    #[arg(long, default_value_t = 5)]
    fixed: usize,
    /// Dynamic overlap's least ratings per clip.
    #[arg(long, default_value_t = 3)]
    min: usize,
    /// Dynamic overlap's most ratings per clip.
    #[arg(long, default_value_t = 9)]
    max: usize,
    /// Dynamic overlap's confidence.
    #[arg(long, default_value_t = DEFAULT_CONFIDENCE)]
    confidence: f64,
    /// Model whose stored predictions order `dynamic-model` campaigns; in the accuracy curve its
    /// label stands in for a clip not rated yet.
    #[arg(long, default_value = "public/models/default.srm")]
    model: PathBuf,
    /// Train a model (`--preset kinematic`) on each campaign's exported labels and report its
    /// ROC AUC on this many fresh clips of the preset (0: skip; each training takes minutes).
    #[arg(long, default_value_t = 0)]
    test_clips: usize,
    /// Seed of the fresh test clips and of their reference panel.
    #[arg(long, default_value_t = 9001)]
    test_seed: u64,
    /// A running server's base URL to drive instead of starting one (it must run with
    /// `--trust-forwarded-for`, or the annotators' joins hit its per-address limit).
    #[arg(long)]
    server: Option<String>,
    /// That server's admin token (default: `SCENERISK_ADMIN_TOKEN`).
    #[arg(long, env = "SCENERISK_ADMIN_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// Output folder: crowd-sim.md (the table), crowd-sim.json, crowd-sim.svg (accuracy against
    /// ratings spent), each campaign's clips.jsonl export and, with --test-clips, its model.
    #[arg(long)]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// How a campaign spends its ratings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Policy {
    /// `--fixed` blind ratings per clip, label mean > 0 (the paper's way).
    Fixed,
    /// Dynamic overlap `--min`..`--max`, label mean > 0.
    Dynamic,
    /// Dynamic overlap, label `gt0-debiased`.
    DynamicDebiased,
    /// Dynamic overlap with model-aware order, label mean > 0.
    DynamicModel,
}

impl Policy {
    /// The name in tables and file names.
    pub fn name(self) -> &'static str {
        match self {
            Self::Fixed => "fixed",
            Self::Dynamic => "dynamic",
            Self::DynamicDebiased => "dynamic-debiased",
            Self::DynamicModel => "dynamic-model",
        }
    }
}

/// A seed's simulated crowd and reference panel.
struct Crowd {
    seed: u64,
    panel: Panel,
    reference: Panel,
}

/// A stable key of a clip id (FNV-1a), so a clip's draws do not depend on its position.
fn clip_key(id: &str) -> u64 {
    id.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

impl Crowd {
    fn new(args: &Args, seed: u64) -> Self {
        Self {
            seed,
            panel: Panel::with_spread(args.annotators, seed ^ 0xc0de, args.bias_sd, args.noise_sd),
            reference: Panel::with_spread(args.reference_raters, seed ^ 0x5ef, args.bias_sd, args.noise_sd),
        }
    }

    /// The clip's objective risk and shared impression.
    fn view(&self, clip: &Clip) -> (f64, f64) {
        let risk = clip
            .metrics
            .as_ref()
            .and_then(|m| m.get("objective_risk"))
            .and_then(|v| v.as_f64())
            .unwrap_or(0.0);
        (
            risk,
            impression(&mut SimRng::new(self.seed, clip_key(&clip.clip_id), 1)),
        )
    }

    /// Annotator j's blind rating of the clip.
    fn rating(&self, j: usize, clip: &Clip) -> i8 {
        let (risk, shared) = self.view(clip);
        let mut rng = SimRng::new(self.seed, clip_key(&clip.clip_id), 100 + j as u64);
        self.panel.rate_as(j, risk, shared, &mut rng)
    }

    /// The reference label: the reference panel's mean rating > 0.
    fn reference_label(&self, clip: &Clip) -> u8 {
        let (risk, shared) = self.view(clip);
        let sum: i64 = (0..self.reference.biases().len())
            .map(|k| {
                let mut rng = SimRng::new(self.seed, clip_key(&clip.clip_id), 1_000_000 + k as u64);
                i64::from(self.reference.rate_as(k, risk, shared, &mut rng))
            })
            .sum();
        u8::from(sum > 0)
    }
}

/// One campaign's result.
#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    /// The policy.
    pub policy: Policy,
    /// The seed of its clips and crowd.
    pub seed: u64,
    /// Blind ratings stored.
    pub ratings: usize,
    /// Fraction of clips whose label equals the reference label.
    pub accuracy: f64,
    /// (ratings spent, accuracy) while the campaign ran: crowd labels where there are any, the
    /// model's elsewhere.
    pub curve: Vec<(usize, f64)>,
    /// ROC AUC on the fresh test clips of a model trained on the campaign's labels.
    pub test_auc: Option<f64>,
}

/// Runs every policy on every seed and writes the report.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    if args.min > args.max {
        bail!("--min {} is above --max {}", args.min, args.max);
    }
    std::fs::create_dir_all(&args.out).with_context(|| args.out.display().to_string())?;
    let predictor = crate::predict_cmd::load_model(&args.model)?;
    let runtime = tokio::runtime::Runtime::new().context("cannot start the async runtime")?;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new((args.seeds.len() * args.policies.len()) as u64)
    };
    bar.set_style(ProgressStyle::with_template(
        "{bar:30} {pos}/{len} campaigns {elapsed} {msg}",
    )?);
    let test = test_set(args)?;
    let outcomes = runtime.block_on(async {
        let scratch = args.out.join("server");
        let server = match &args.server {
            Some(url) => Server::at(
                url,
                args.token
                    .clone()
                    .context("--server needs an admin token: --token or SCENERISK_ADMIN_TOKEN")?,
            ),
            None => {
                let _ = std::fs::remove_dir_all(&scratch);
                std::fs::create_dir_all(&scratch).with_context(|| scratch.display().to_string())?;
                Server::start(&scratch).await?
            }
        };
        let mut outcomes = Vec::new();
        for &seed in &args.seeds {
            let clips = simulate(&args.preset, args.clips, seed)?;
            let crowd = Crowd::new(args, seed);
            let predicted = predict(&predictor, &clips)?;
            let guesses: Vec<f64> = predicted.iter().map(|p| p.risk).collect();
            let references: Vec<u8> = clips.iter().map(|c| crowd.reference_label(c)).collect();
            let predictions: String = predicted.iter().map(|p| p.to_json_line() + "\n").collect();
            for &policy in &args.policies {
                bar.set_message(format!("seed {seed} {}", policy.name()));
                let campaign = Campaign {
                    policy,
                    seed,
                    clips: &clips,
                    crowd: &crowd,
                    guesses: &guesses,
                    references: &references,
                };
                let mut outcome = campaign.run(&server, args, &predictions, &bar).await?;
                if let Some((test_clips, labels)) = &test {
                    outcome.test_auc = Some(test_auc(args, &outcome, test_clips, labels)?);
                }
                outcomes.push(outcome);
                bar.inc(1);
            }
        }
        anyhow::Ok(outcomes)
    })?;
    bar.finish_and_clear();
    let table = report::table(args, &outcomes);
    outln!("{table}");
    report::write(&args.out, &table, &outcomes, args.fixed * args.clips)?;
    Ok(ExitCode::SUCCESS)
}

/// The model's predictions of the clips, 16 at a time (as `scenerisk predict`).
fn predict(predictor: &Predictor, clips: &[Clip]) -> anyhow::Result<Vec<Prediction>> {
    let mut out = Vec::with_capacity(clips.len());
    for chunk in clips.chunks(16) {
        out.extend(predictor.predict_batch(chunk)?);
    }
    Ok(out)
}

/// The preset's first `clips` clips of `seed`.
fn simulate(preset: &str, clips: usize, seed: u64) -> anyhow::Result<Vec<Clip>> {
    let mut config = SimConfig::preset(preset)?;
    config.target = Target::Count(clips);
    Ok(scenerisk_core::sim::simulate(&config, seed)?)
}

/// Fresh test clips and their reference labels.
type TestSet = (Vec<Clip>, Vec<u8>);

/// With `--test-clips`: the fresh test clips and their reference labels.
fn test_set(args: &Args) -> anyhow::Result<Option<TestSet>> {
    if args.test_clips == 0 {
        return Ok(None);
    }
    let clips = simulate(&args.preset, args.test_clips, args.test_seed)?;
    let crowd = Crowd::new(args, args.test_seed);
    let labels = clips.iter().map(|c| crowd.reference_label(c)).collect();
    Ok(Some((clips, labels)))
}

/// One campaign of one policy on one seed's clips.
struct Campaign<'a> {
    policy: Policy,
    seed: u64,
    clips: &'a [Clip],
    crowd: &'a Crowd,
    /// The model's risk of every clip, in clip order.
    guesses: &'a [f64],
    /// Every clip's reference label, in clip order.
    references: &'a [u8],
}

impl Campaign<'_> {
    /// The `POST /campaigns` body.
    fn settings(&self, args: &Args) -> serde_json::Value {
        let name = format!("crowd-sim {} seed {}", self.policy.name(), self.seed);
        let dynamic = json!({"min": args.min, "max": args.max, "confidence": args.confidence});
        let mut body = json!({"name": name, "gold_rate": 0.0, "lease_seconds": 3600});
        match self.policy {
            Policy::Fixed => body["overlap"] = json!(args.fixed),
            Policy::Dynamic => body["dynamic_overlap"] = dynamic,
            Policy::DynamicDebiased => {
                body["dynamic_overlap"] = dynamic;
                body["label_rule"] = json!("gt0-debiased");
            }
            Policy::DynamicModel => {
                body["dynamic_overlap"] = dynamic;
                body["model_aware_order"] = json!(true);
            }
        }
        body
    }

    /// Creates the campaign, lets the crowd rate until nothing is handed out, and scores it.
    async fn run(&self, server: &Server, args: &Args, predictions: &str, bar: &ProgressBar) -> anyhow::Result<Outcome> {
        let campaign = server
            .admin_call(Method::POST, "/campaigns", Some(Body::Json(self.settings(args))))
            .await?;
        let id = campaign["id"]
            .as_i64()
            .context("POST /campaigns: no id in the answer")?;
        let lines: String = self.clips.iter().map(|c| c.to_json_line() + "\n").collect();
        server
            .admin_call(
                Method::POST,
                &format!("/campaigns/{id}/clips?mode=atomic"),
                Some(Body::Text(lines)),
            )
            .await?;
        if self.policy == Policy::DynamicModel {
            let path = format!("/campaigns/{id}/predictions");
            server
                .admin_call(Method::POST, &path, Some(Body::Text(predictions.to_owned())))
                .await?;
        }
        let tokens = self.join(server, id, args.annotators).await?;
        let by_id: BTreeMap<&str, &Clip> = self.clips.iter().map(|c| (c.clip_id.as_str(), c)).collect();
        let step = (args.fixed * self.clips.len() / 20).max(1);
        let (mut spent, mut curve) = (0, vec![(0, self.accuracy(&[], true))]);
        loop {
            let mut held = Vec::new();
            for (j, token) in tokens.iter().enumerate() {
                let (status, next) = server
                    .call(Method::GET, "/next", token, None, Some(&address(j)))
                    .await?;
                if !status.is_success() {
                    bail!("GET /next: {status}: {next}");
                }
                if let Some(clip) = next["clip_id"].as_str() {
                    held.push((j, clip.to_owned()));
                }
            }
            if held.is_empty() {
                break;
            }
            for (j, clip_id) in held {
                let clip = by_id
                    .get(clip_id.as_str())
                    .with_context(|| format!("the server handed out an unknown clip {clip_id:?}"))?;
                let submission = json!({
                    "submission_id": submission_id(self.seed, self.policy, j, &clip_id),
                    "clip_id": clip_id, "phase": "blind", "value": self.crowd.rating(j, clip),
                });
                let (status, body) = server
                    .call(
                        Method::POST,
                        "/ratings",
                        &tokens[j],
                        Some(Body::Json(submission)),
                        Some(&address(j)),
                    )
                    .await?;
                if status != StatusCode::CREATED {
                    bail!("POST /ratings: {status}: {body}");
                }
                spent += 1;
                if spent % step == 0 {
                    curve.push((spent, self.accuracy(&aggregates(server, id).await?, true)));
                }
            }
            bar.set_message(format!("seed {} {}: {spent} ratings", self.seed, self.policy.name()));
        }
        let final_aggregates = aggregates(server, id).await?;
        let accuracy = self.accuracy(&final_aggregates, false);
        curve.push((spent, self.accuracy(&final_aggregates, true)));
        let export = server
            .admin_text(&format!("/campaigns/{id}/export/clips.jsonl"))
            .await?;
        let path = export_path(&args.out, self.seed, self.policy);
        std::fs::write(&path, export).with_context(|| path.display().to_string())?;
        Ok(Outcome {
            policy: self.policy,
            seed: self.seed,
            ratings: spent,
            accuracy,
            curve,
            test_auc: None,
        })
    }

    /// Joins the crowd through one invite, each annotator from its own address.
    async fn join(&self, server: &Server, id: i64, annotators: usize) -> anyhow::Result<Vec<String>> {
        let invite = server
            .admin_call(Method::POST, &format!("/campaigns/{id}/invites"), None)
            .await?;
        let invite = invite["invite_token"]
            .as_str()
            .context("POST invites: no invite_token")?
            .to_owned();
        let mut tokens = Vec::with_capacity(annotators);
        for j in 0..annotators {
            let body = json!({"invite_token": invite, "name": format!("sim-{j}")});
            let (status, joined) = server
                .call(Method::POST, "/join", "", Some(Body::Json(body)), Some(&address(j)))
                .await?;
            let token = joined["token"].as_str().filter(|_| status.is_success());
            tokens.push(
                token
                    .with_context(|| format!("POST /join: {status}: {joined}"))?
                    .to_owned(),
            );
        }
        Ok(tokens)
    }

    /// Fraction of clips whose label is the reference label; `fill` gives a clip without a
    /// crowd label the model's label (risk > 0.5), otherwise it counts as wrong.
    fn accuracy(&self, aggregates: &[Aggregate], fill: bool) -> f64 {
        let labels: BTreeMap<&str, u8> = aggregates
            .iter()
            .filter_map(|a| Some((a.clip_id.as_str(), a.label?)))
            .collect();
        let right = (0..self.clips.len())
            .filter(|&i| {
                let label = labels
                    .get(self.clips[i].clip_id.as_str())
                    .copied()
                    .or_else(|| fill.then(|| u8::from(self.guesses[i] > 0.5)));
                label == Some(self.references[i])
            })
            .count();
        right as f64 / self.clips.len() as f64
    }
}

/// The address annotator j's requests come from.
fn address(j: usize) -> String {
    format!("10.77.{}.{}", j / 250, j % 250 + 1)
}

/// A submission id fixed by seed, policy, annotator and clip (the same run stores the same rows).
fn submission_id(seed: u64, policy: Policy, j: usize, clip_id: &str) -> String {
    let key = clip_key(&format!("{seed}/{}/{j}/{clip_id}", policy.name()));
    let low = clip_key(&format!("{clip_id}/{j}/{seed}"));
    // Version 4, variant 1 bits, so the server's UUID check reads it as any random id.
    let value = (u128::from(key) << 64 | u128::from(low)) & !(0xf << 76) & !(0x3 << 62) | (0x4 << 76) | (0x2 << 62);
    uuid_text(value)
}

/// A 128-bit value as hyphenated UUID text.
fn uuid_text(value: u128) -> String {
    let hex = format!("{value:032x}");
    format!(
        "{}-{}-{}-{}-{}",
        &hex[0..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..32]
    )
}

/// The campaign's aggregates now.
async fn aggregates(server: &Server, id: i64) -> anyhow::Result<Vec<Aggregate>> {
    let value = server
        .admin_call(Method::GET, &format!("/campaigns/{id}/aggregates"), None)
        .await?;
    serde_json::from_value(value).context("GET aggregates: unexpected answer")
}

/// Where a campaign's clips.jsonl export is written.
fn export_path(out: &Path, seed: u64, policy: Policy) -> PathBuf {
    out.join(format!("seed{seed}-{}.jsonl", policy.name()))
}

/// Trains `scenerisk train --preset kinematic` on the campaign's export and scores the model on
/// the test clips.
fn test_auc(args: &Args, outcome: &Outcome, clips: &[Clip], labels: &[u8]) -> anyhow::Result<f64> {
    let data = export_path(&args.out, outcome.seed, outcome.policy);
    let model = data.with_extension("srm");
    let exe = std::env::current_exe().context("cannot find this program")?;
    let status = std::process::Command::new(exe)
        .args(["train", "--preset", "kinematic", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(&model)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .context("cannot run `scenerisk train`")?;
    if !status.success() {
        bail!("`scenerisk train --data {}` failed ({status})", data.display());
    }
    let predictor = crate::predict_cmd::load_model(&model)?;
    let risks: Vec<f32> = predict(&predictor, clips)?.iter().map(|p| p.risk as f32).collect();
    Ok(scenerisk_core::metrics::roc_auc(labels, &risks))
}
