//! `scenerisk image-clip`: dash-cam frames + detections + camera → one ego-centred clip.

use crate::output::outln;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use scenerisk_core::image::Camera;
use scenerisk_core::image::detections::{FrameIndex, parse_coco, parse_yolo};
use scenerisk_core::image::pipeline::{ClassMap, ImageClipConfig, build_clip};
use scenerisk_core::image::tracking::TrackerConfig;
use scenerisk_core::import::Rows;

use crate::input::{message_only, read_text};
use crate::opts::OnErrorArg;
use crate::output::{report_skipped, write_clips};

/// Detection file format.
#[derive(Clone, Copy, clap::ValueEnum)]
enum Format {
    /// COCO results JSON (one file).
    Coco,
    /// YOLO txt (a folder with one `<frame stem>.txt` per frame).
    Yolo,
}

/// Arguments of `scenerisk image-clip`.
#[derive(clap::Args)]
pub struct Args {
    /// Folder of frames (`.jpg`, `.jpeg`, `.png`), in file-name order.
    #[arg(long)]
    frames: PathBuf,
    /// COCO results file, or YOLO label folder.
    #[arg(long)]
    detections: PathBuf,
    /// Detection format.
    #[arg(long, value_enum)]
    format: Format,
    /// Camera file from `scenerisk calibrate`.
    #[arg(long)]
    camera: PathBuf,
    /// Frame rate of the frames.
    #[arg(long, default_value_t = 10.0)]
    fps: f64,
    /// Lane width in metres.
    #[arg(long, default_value_t = 3.5)]
    lane_width: f64,
    /// Boxes scoring below this are dropped.
    #[arg(long, default_value_t = 0.5)]
    score_threshold: f64,
    /// Detector class → clip class, `key=class,...`, or `coco-ids` / `yolo-ids`; default: COCO names.
    #[arg(long)]
    class_map: Option<String>,
    /// The ego's own speed in m/s, if known (0: speeds relative to the ego).
    #[arg(long, default_value_t = 0.0)]
    ego_speed: f64,
    /// Gating distance (m) of frame-to-frame matching when there are no track ids.
    #[arg(long, default_value_t = 4.0)]
    gate_m: f64,
    /// Clip id (default: the frames folder's name).
    #[arg(long)]
    clip_id: Option<String>,
    /// Record each frame's image as `PREFIX<file name>` with the detector's boxes (`frames[i].image`),
    /// for the web app's player; e.g. `/media/drive-1/` when the frames are served there.
    #[arg(long)]
    image_url_prefix: Option<String>,
    /// What to do with a bad detection row.
    #[arg(long, value_enum, default_value = "stop")]
    on_error: OnErrorArg,
    /// Output clip file (JSON Lines).
    #[arg(long)]
    out: PathBuf,
}

/// The frame files of `dir`, sorted by name.
fn list_frames(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).with_context(|| format!("{}: cannot list", dir.display()))?;
    let mut frames: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            let ext = p.extension().map(|e| e.to_string_lossy().to_lowercase());
            matches!(ext.as_deref(), Some("jpg" | "jpeg" | "png"))
        })
        .collect();
    frames.sort();
    if frames.is_empty() {
        bail!("{}: no .jpg/.jpeg/.png frames", dir.display());
    }
    Ok(frames)
}

/// Builds and writes the clip.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let camera_text = read_text(&args.camera)?;
    let camera = Camera::from_toml_str(&camera_text)
        .map_err(message_only)
        .with_context(|| args.camera.display().to_string())?;
    let projector = camera
        .projector()
        .map_err(message_only)
        .with_context(|| args.camera.display().to_string())?;
    let frames = list_frames(&args.frames)?;
    let names: Vec<String> = frames
        .iter()
        .map(|p| p.file_name().unwrap_or_default().to_string_lossy().into_owned())
        .collect();
    let mut rows = Rows::new(args.on_error.into());
    let detections = match args.format {
        Format::Coco => {
            let text = read_text(&args.detections)?;
            parse_coco(
                &args.detections.display().to_string(),
                &text,
                &FrameIndex::new(&names),
                &mut rows,
            )?
        }
        Format::Yolo => {
            let mut all = Vec::new();
            for (i, frame) in frames.iter().enumerate() {
                let stem = frame.file_stem().unwrap_or_default().to_string_lossy();
                let label = args.detections.join(format!("{stem}.txt"));
                if !label.exists() {
                    continue;
                }
                let size = imagesize::size(frame)
                    .with_context(|| format!("{}: cannot read the image size", frame.display()))?;
                let text = read_text(&label)?;
                let wh = [size.width as f64, size.height as f64];
                all.extend(parse_yolo(&label.display().to_string(), &text, i, wh, &mut rows)?);
            }
            all
        }
    };
    report_skipped(&rows.skipped);
    let class_map = match &args.class_map {
        Some(text) => ClassMap::parse(text).map_err(anyhow::Error::msg)?,
        None => ClassMap::default(),
    };
    let folder_name = args.frames.file_name().map(|n| n.to_string_lossy().into_owned());
    let config = ImageClipConfig {
        clip_id: args
            .clip_id
            .clone()
            .or(folder_name)
            .unwrap_or_else(|| "image-clip".into()),
        source: format!(
            "real-image pipeline: {} + {}",
            args.frames.display(),
            args.detections.display()
        ),
        fps: args.fps,
        lane_width_m: args.lane_width,
        score_threshold: args.score_threshold,
        class_map,
        ego_speed_mps: args.ego_speed,
        tracker: TrackerConfig {
            gate_m: args.gate_m,
            ..TrackerConfig::default()
        },
        frame_urls: args
            .image_url_prefix
            .as_ref()
            .map(|prefix| names.iter().map(|n| format!("{prefix}{n}")).collect())
            .unwrap_or_default(),
        ..ImageClipConfig::default()
    };
    let (clip, stats) = build_clip(frames.len(), &detections, &projector, &config).map_err(anyhow::Error::msg)?;
    write_clips(&args.out, &[clip])?;
    outln!(
        "{} frames, {} detections: {} kept in {} tracks; dropped {} low score, {} unmapped class, {} off road, {} duplicate; wrote {}",
        frames.len(),
        stats.detections,
        stats.kept,
        stats.tracks,
        stats.low_score,
        stats.unmapped_class,
        stats.off_road,
        stats.duplicate,
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
