//! Lane-change traffic simulator: IDM/MOBIL traffic on a straight multi-lane road, one ego lane
//! change per clip, objective risk measures and a simulated annotator panel.
//!
//! Every candidate clip `i` of a data set with seed `s` is simulated from its own random stream
//! `(s, i)`, so clips are independent of each other, of the preset and of thread count, and the
//! same `(preset, seed)` gives byte-identical output everywhere (see [`num`]). Quota presets keep
//! the first clips of each class, in candidate order, until each class's quota is full; the
//! output is in candidate order. Because of that, `96-syn` is exactly the first 48 safe and 48
//! risky clips of `271-syn` with the same seed, and `306-syn` likewise of `1043-syn`.
//!
//! Conventions: lane ids 0..n−1 with lane 0 the rightmost, centred at y = k·lane_width;
//! objects are `ego` and `v<N>` (stable across frames), ordered ego first then by number;
//! `lane_id` is the lane with the nearest centre. Positions and sizes are rounded to 1 mm,
//! speeds to 1 mm/s, headings to 1e-4 rad, times to 1 ms; x is 0 at the ego's first position.
//! Collisions: both bodies become wrecks (speeds merged by length-weighted momentum, lateral
//! motion frozen, separated to 1 cm contact) and brake at 7 m/s² to a standstill; the clip runs
//! on to its full length. Metric formulas: [`metrics`]; rater model and label rules: [`raters`].

pub mod ego;
pub mod episode;
pub mod idm;
pub mod metrics;
pub mod mobil;
pub mod num;
pub mod raters;
pub mod traffic;
pub mod world;

mod build;

pub use crate::labels::LabelRule;
pub use build::{build_clip, generate_candidate};
pub use raters::Panel;

/// How many clips a run produces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// Exactly this many candidates, whatever their labels.
    Count(usize),
    /// The first `safe` safe and `risky` risky clips.
    Quota {
        /// Safe clips wanted.
        safe: usize,
        /// Risky clips wanted.
        risky: usize,
    },
}

impl Target {
    /// Total number of clips.
    pub fn total(&self) -> usize {
        match *self {
            Self::Count(n) => n,
            Self::Quota { safe, risky } => safe + risky,
        }
    }
}

/// Everything a simulation run needs besides the seed.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Name written into each clip's `source`.
    pub name: String,
    /// Sampling rate of the frames.
    pub fps: f64,
    /// Frames per clip (>= 2).
    pub frames: usize,
    /// Objects farther than this from the ego (centre to centre, m) are left out of a frame.
    pub radius_m: f64,
    /// Number of simulated raters (>= 1).
    pub raters: usize,
    /// How ratings become labels.
    pub label_rule: LabelRule,
    /// How many clips, and of which class.
    pub target: Target,
    /// The traffic the clips are drawn from.
    pub traffic: traffic::TrafficMix,
}

/// Names of the built-in presets: the paper's data sets, then variants for transfer tests.
pub const PRESETS: [&str; 8] = [
    "271-syn",
    "1043-syn",
    "96-syn",
    "306-syn",
    "300-five-lanes",
    "300-stop-and-go",
    "300-truck-heavy",
    "300-25hz",
];

impl SimConfig {
    /// Defaults (10 fps, 36 frames, 60 m, 5 raters, mean > 0) for `target`.
    pub fn new(name: &str, target: Target) -> Self {
        Self {
            name: name.to_owned(),
            fps: 10.0,
            frames: 36,
            radius_m: 60.0,
            raters: 5,
            label_rule: LabelRule::MeanAboveZero,
            target,
            traffic: traffic::TrafficMix::Mixed,
        }
    }

    /// A paper data set: `271-syn` 189 safe / 82 risky, `1043-syn` 727 / 316 (both about
    /// 2.30 : 1), `96-syn` 48 / 48 and `306-syn` 153 / 153 (balanced subsets of those two). Or a
    /// transfer variant of 210 safe / 90 risky clips with the same physics and raters:
    /// `300-five-lanes`, `300-stop-and-go`, `300-truck-heavy` ([`traffic::TrafficMix`]) and
    /// `300-25hz` (90 frames at 25 Hz, the same 3.6 s).
    pub fn preset(name: &str) -> Result<Self, SimError> {
        let variant = |traffic| {
            let mut config = Self::new(name, Target::Quota { safe: 210, risky: 90 });
            config.traffic = traffic;
            Ok(config)
        };
        let (safe, risky) = match name {
            "271-syn" => (189, 82),
            "1043-syn" => (727, 316),
            "96-syn" => (48, 48),
            "306-syn" => (153, 153),
            "300-five-lanes" => return variant(traffic::TrafficMix::FiveLanes),
            "300-stop-and-go" => return variant(traffic::TrafficMix::StopAndGo),
            "300-truck-heavy" => return variant(traffic::TrafficMix::TruckHeavy),
            "300-25hz" => {
                let mut config = variant(traffic::TrafficMix::Mixed)?;
                config.fps = 25.0;
                config.frames = 90;
                return Ok(config);
            }
            _ => return Err(SimError::UnknownPreset(name.to_owned())),
        };
        Ok(Self::new(name, Target::Quota { safe, risky }))
    }

    /// Checks the numbers.
    pub fn check(&self) -> Result<(), SimError> {
        let bad = |what: &str| Err(SimError::BadConfig(what.to_owned()));
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= 100.0) {
            return bad("fps must be in (0, 100]");
        }
        if self.frames < 2 || self.frames > 1000 {
            return bad("frames must be in 2..=1000");
        }
        if !(self.radius_m.is_finite() && self.radius_m >= 10.0 && self.radius_m <= 500.0) {
            return bad("radius must be in [10, 500] m");
        }
        if self.raters == 0 || self.raters > 100 {
            return bad("raters must be in 1..=100");
        }
        Ok(())
    }
}

/// Why a simulation run failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SimError {
    /// No such preset.
    #[error(
        "unknown preset {0:?} (known: 271-syn, 1043-syn, 96-syn, 306-syn, 300-five-lanes, 300-stop-and-go, 300-truck-heavy, 300-25hz)"
    )]
    UnknownPreset(String),
    /// A configuration value out of range.
    #[error("bad simulation settings: {0}")]
    BadConfig(String),
    /// The quotas could not be filled within the candidate budget.
    #[error("could not fill the class quotas after {0} candidates")]
    QuotaNotFilled(usize),
}

/// Simulates a whole data set (see the module docs for the order and the quotas).
pub fn simulate(config: &SimConfig, seed: u64) -> Result<Vec<crate::clip::Clip>, SimError> {
    simulate_with_progress(config, seed, |_, _| {})
}

/// [`simulate`], calling `progress(kept, total)` after every kept clip.
pub fn simulate_with_progress(
    config: &SimConfig,
    seed: u64,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<crate::clip::Clip>, SimError> {
    config.check()?;
    let panel = Panel::new(config.raters, seed);
    let total = config.target.total();
    let (mut want_safe, mut want_risky) = match config.target {
        Target::Quota { safe, risky } if config.label_rule.label(0.0).is_some() => (safe, risky),
        _ => (total, 0),
    };
    let quota_mode = matches!(config.target, Target::Quota { .. }) && config.label_rule.label(0.0).is_some();
    let budget = 100 * total.max(10);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get().min(8));
    let batch = (threads * 16) as u64;
    let mut clips = Vec::with_capacity(total);
    let mut next = 0u64;
    while clips.len() < total {
        if next as usize >= budget {
            return Err(SimError::QuotaNotFilled(budget));
        }
        let made = generate_batch(config, &panel, seed, next..next + batch, threads);
        next += batch;
        for clip in made.into_iter().flatten() {
            if clips.len() == total {
                break;
            }
            if quota_mode {
                let slot = if clip.label == Some(1) {
                    &mut want_risky
                } else {
                    &mut want_safe
                };
                if *slot == 0 {
                    continue;
                }
                *slot -= 1;
            }
            clips.push(clip);
            progress(clips.len(), total);
        }
    }
    if let LabelRule::TopPercent(q) = config.label_rule {
        let scores: Vec<f64> = clips.iter().map(|c| c.risk_score.unwrap_or(0.0)).collect();
        for (clip, label) in clips.iter_mut().zip(LabelRule::TopPercent(q).apply(&scores)) {
            clip.label = Some(label);
        }
    }
    Ok(clips)
}

/// Simulates the candidates of `range`, split over `threads` OS threads; results in order.
fn generate_batch(
    config: &SimConfig,
    panel: &Panel,
    seed: u64,
    range: std::ops::Range<u64>,
    threads: usize,
) -> Vec<Option<crate::clip::Clip>> {
    let indices: Vec<u64> = range.collect();
    if threads <= 1 {
        return indices
            .iter()
            .map(|&i| generate_candidate(config, panel, seed, i))
            .collect();
    }
    let mut out: Vec<Option<crate::clip::Clip>> = vec![None; indices.len()];
    std::thread::scope(|scope| {
        let chunks: Vec<_> = out
            .chunks_mut(indices.len().div_ceil(threads))
            .zip(indices.chunks(indices.len().div_ceil(threads)))
            .map(|(slots, idx)| {
                scope.spawn(move || {
                    for (slot, &i) in slots.iter_mut().zip(idx) {
                        *slot = generate_candidate(config, panel, seed, i);
                    }
                })
            })
            .collect();
        for handle in chunks {
            handle.join().expect("simulation thread panicked");
        }
    });
    out
}
