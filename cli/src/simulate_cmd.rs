//! `scenerisk simulate`: generate lane-change clips with the built-in traffic simulator.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::bail;
use indicatif::{ProgressBar, ProgressStyle};
use scenerisk_core::sim::{LabelRule, SimConfig, Target, simulate_with_progress};

/// Arguments of `scenerisk simulate`.
#[derive(clap::Args)]
pub struct Args {
    /// Data-set preset: 271-syn, 1043-syn, 96-syn or 306-syn (the paper's), or a transfer variant:
    /// 300-five-lanes, 300-stop-and-go, 300-truck-heavy or 300-25hz.
    #[arg(long, required_unless_present = "clips")]
    preset: Option<String>,
    /// Seed of the whole data set; the same seed and settings give the same bytes.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output file (JSON Lines); written atomically, parent folders created.
    #[arg(long)]
    out: PathBuf,
    /// Exactly N clips, whatever their labels (overrides the preset's class quotas).
    #[arg(long)]
    clips: Option<usize>,
    /// Frames per clip [the preset's: 36, 90 for 300-25hz].
    #[arg(long)]
    frames: Option<usize>,
    /// Frames per second [the preset's: 10, 25 for 300-25hz].
    #[arg(long)]
    fps: Option<f64>,
    /// Keep objects within this distance of the ego, m.
    #[arg(long, default_value_t = 60.0)]
    radius: f64,
    /// Number of simulated raters.
    #[arg(long, default_value_t = 5)]
    raters: usize,
    /// Label rule: gt0 (mean > 0, the paper), ge0 (mean >= 0) or top:Q (top Q % risky;
    /// ignores class quotas).
    #[arg(long, default_value = "gt0")]
    label_rule: String,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

/// Simulates and writes the clips.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let mut config = match &args.preset {
        Some(name) => SimConfig::preset(name)?,
        None => SimConfig::new("custom", Target::Count(0)),
    };
    if let Some(n) = args.clips {
        config.target = Target::Count(n);
    }
    config.frames = args.frames.unwrap_or(config.frames);
    config.fps = args.fps.unwrap_or(config.fps);
    config.radius_m = args.radius;
    config.raters = args.raters;
    config.label_rule = args.label_rule.parse::<LabelRule>().map_err(anyhow::Error::msg)?;
    if config.label_rule.debiased() {
        bail!(
            "--label-rule: gt0-debiased is a campaign rule (it estimates the crowd's biases); \
                    the simulator's panel labels with gt0, ge0 or top:Q"
        );
    }
    config.check()?;
    let total = config.target.total() as u64;
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(ProgressStyle::with_template(
        "{bar:40} {pos}/{len} clips {elapsed} eta {eta}",
    )?);
    let clips = simulate_with_progress(&config, args.seed, |done, _| bar.set_position(done as u64))?;
    bar.finish_and_clear();
    let mut text = String::new();
    for clip in &clips {
        text.push_str(&clip.to_json_line());
        text.push('\n');
    }
    crate::output::write_atomic(&args.out, &text)?;
    let risky = clips.iter().filter(|c| c.label == Some(1)).count();
    eprintln!(
        "wrote {} clips ({} safe, {risky} risky) to {}",
        clips.len(),
        clips.len() - risky,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
