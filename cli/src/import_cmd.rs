//! `scenerisk import carla DIR... | highd --tracks ... --meta ...`: reference formats → clips.

use crate::output::outln;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use scenerisk_core::import::Rows;
use scenerisk_core::import::carla::{CarlaConfig, CarlaFolder, import_folder};
use scenerisk_core::import::highd::{HighdConfig, HighdInput, import, parse_markings};

use crate::input::read_text;
use crate::opts::OnErrorArg;
use crate::output::{report_skipped, write_clips};

/// Arguments of `scenerisk import`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    source: Source,
}

/// The importable formats.
#[derive(clap::Subcommand)]
enum Source {
    /// roadscene2vec / sg-risk-assessment CARLA raw clip folders.
    Carla {
        /// Clip folders (each with `scene_raw/*.json`, optional `label.txt`, `ignore.txt`).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Simulator frames per second (t = (frame − first) / fps).
        #[arg(long, default_value_t = 10.0)]
        fps: f64,
        /// Also import folders whose `ignore.txt` says 1.
        #[arg(long)]
        keep_ignored: bool,
        /// What to do with a bad row.
        #[arg(long, value_enum, default_value = "stop")]
        on_error: OnErrorArg,
        /// Output clip file.
        #[arg(long)]
        out: PathBuf,
    },
    /// highD-style tracks: one clip per lane change.
    Highd {
        /// `tracks.csv`.
        #[arg(long)]
        tracks: PathBuf,
        /// `tracksMeta.csv`.
        #[arg(long)]
        meta: PathBuf,
        /// `recordingMeta.csv` (frame rate, lane markings, id).
        #[arg(long)]
        recording_meta: Option<PathBuf>,
        /// Lane markings `UPPER/LOWER`, each `y;y;...` in highD image metres (overrides the meta).
        #[arg(long)]
        lane_markings: Option<String>,
        /// Frame rate of the clips.
        #[arg(long, default_value_t = 10.0)]
        fps: f64,
        /// Frames per clip.
        #[arg(long, default_value_t = 36)]
        frames: usize,
        /// What to do with a bad row.
        #[arg(long, value_enum, default_value = "stop")]
        on_error: OnErrorArg,
        /// Output clip file.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Runs the import.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    match &args.source {
        Source::Carla {
            dirs,
            fps,
            keep_ignored,
            on_error,
            out,
        } => {
            let mut rows = Rows::new((*on_error).into());
            let config = CarlaConfig {
                fps: *fps,
                ..CarlaConfig::default()
            };
            let mut clips = Vec::new();
            for dir in dirs {
                let texts = carla_texts(dir)?;
                let name = dir
                    .file_name()
                    .unwrap_or(dir.as_os_str())
                    .to_string_lossy()
                    .into_owned();
                let folder = CarlaFolder {
                    name: &name,
                    scene_raw: texts.scene_raw.iter().map(|(f, t)| (f.clone(), t.as_str())).collect(),
                    label: texts.label.as_ref().map(|(f, t)| (f.clone(), t.as_str())),
                    ignore: texts.ignore.as_deref(),
                };
                let imported = import_folder(&folder, &config, &mut rows)?;
                if imported.ignored && !keep_ignored {
                    eprintln!("{}: ignore.txt says 1: left out", dir.display());
                } else {
                    clips.push(imported.clip);
                }
            }
            finish(out, &clips, &rows)
        }
        Source::Highd {
            tracks,
            meta,
            recording_meta,
            lane_markings,
            fps,
            frames,
            on_error,
            out,
        } => {
            let markings = match lane_markings {
                Some(text) => {
                    let (upper, lower) = text.split_once('/').context("--lane-markings: expected UPPER/LOWER")?;
                    let markings = |text| parse_markings(text).map_err(anyhow::Error::msg);
                    Some((markings(upper)?, markings(lower)?))
                }
                None => None,
            };
            let recording = tracks.file_name().unwrap_or_default().to_string_lossy();
            let recording = recording.strip_suffix("_tracks.csv").unwrap_or("highd").to_owned();
            let config = HighdConfig {
                fps: *fps,
                frames: *frames,
                markings,
                recording,
                ..HighdConfig::default()
            };
            let (t, m) = (read_text(tracks)?, read_text(meta)?);
            let r = recording_meta.as_deref().map(read_text).transpose()?;
            let names = [tracks, meta].map(|p| p.display().to_string());
            let r_name = recording_meta.as_ref().map(|p| p.display().to_string());
            let input = HighdInput {
                tracks: (&names[0], &t),
                meta: (&names[1], &m),
                recording_meta: r_name.as_deref().zip(r.as_deref()),
            };
            let mut rows = Rows::new((*on_error).into());
            let imported = import(&input, &config, &mut rows)?;
            if imported.too_short > 0 {
                eprintln!(
                    "{} lane changes too close to their track's start or end for a whole clip: left out",
                    imported.too_short
                );
            }
            finish(out, &imported.clips, &rows)
        }
    }
}

/// Reports skipped rows, writes the clips and prints a summary.
fn finish(out: &Path, clips: &[scenerisk_core::Clip], rows: &Rows) -> anyhow::Result<ExitCode> {
    report_skipped(&rows.skipped);
    write_clips(out, clips)?;
    outln!(
        "{} clips written to {} ({} bad rows skipped)",
        clips.len(),
        out.display(),
        rows.skipped.len()
    );
    Ok(ExitCode::SUCCESS)
}

/// The texts of one CARLA folder.
struct CarlaTexts {
    scene_raw: Vec<(String, String)>,
    label: Option<(String, String)>,
    ignore: Option<String>,
}

/// Reads `scene_raw/*.json` (sorted), `label.txt` and `ignore.txt` of `dir`.
fn carla_texts(dir: &Path) -> anyhow::Result<CarlaTexts> {
    let raw = dir.join("scene_raw");
    let entries = std::fs::read_dir(&raw).with_context(|| format!("{}: cannot list", raw.display()))?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    let scene_raw = files
        .iter()
        .map(|p| Ok((p.display().to_string(), read_text(p)?)))
        .collect::<anyhow::Result<_>>()?;
    let optional = |name: &str| {
        let path = dir.join(name);
        path.exists()
            .then(|| read_text(&path).map(|t| (path.display().to_string(), t)))
            .transpose()
    };
    Ok(CarlaTexts {
        scene_raw,
        label: optional("label.txt")?,
        ignore: optional("ignore.txt")?.map(|(_, t)| t),
    })
}
