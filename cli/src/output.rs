//! Writing outputs atomically (temp file beside the target, then rename), and `--on-error`.

use std::path::Path;

use scenerisk_core::Clip;
use scenerisk_core::import::{OnError, RowError};
use scenerisk_core::validate::validate_clip;

use crate::clips::CliError;

/// `--on-error skip|stop`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum OnErrorArg {
    /// Report each bad row and leave it out.
    Skip,
    /// Report the first bad row and stop.
    Stop,
}

impl From<OnErrorArg> for OnError {
    fn from(arg: OnErrorArg) -> Self {
        match arg {
            OnErrorArg::Skip => OnError::Skip,
            OnErrorArg::Stop => OnError::Stop,
        }
    }
}

/// Writes `text` to `path` atomically, creating parent folders.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), CliError> {
    let fail = |e: std::io::Error| format!("{}: cannot write: {e}", path.display());
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(fail)?;
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let temp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&temp, text).map_err(fail)?;
    std::fs::rename(&temp, path).map_err(|e| {
        let _ = std::fs::remove_file(&temp);
        fail(e)
    })
}

/// Writes clips as JSON Lines, refusing any invalid clip.
pub fn write_clips(path: &Path, clips: &[Clip]) -> Result<(), CliError> {
    let mut text = String::new();
    for clip in clips {
        if let Some(problem) = validate_clip(clip).first() {
            return Err(format!("clip {}: produced an invalid clip: {problem}", clip.clip_id));
        }
        text.push_str(&clip.to_json_line());
        text.push('\n');
    }
    write_atomic(path, &text)
}

/// Reads a text file, naming it on failure.
pub fn read_text(path: &Path) -> Result<String, CliError> {
    std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))
}

/// Prints the skipped rows to stderr.
pub fn report_skipped(skipped: &[RowError]) {
    for err in skipped {
        eprintln!("skipped: {err}");
    }
}
