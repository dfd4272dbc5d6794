//! Writing outputs: command output to stdout, files atomically (temp file beside the target,
//! then rename), skipped rows to stderr.

use std::io::Write as _;
use std::path::Path;

use anyhow::{Context, bail};
use scenerisk_core::Clip;
use scenerisk_core::import::RowError;
use scenerisk_core::validate::validate_clip;

/// `print!` for command output, through [`write_stdout`].
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::output::write_stdout(format_args!($($arg)*))
    };
}

/// `println!` for command output, through [`write_stdout`].
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::output::write_stdout(format_args!("{}\n", format_args!($($arg)*)))
    };
}

pub(crate) use {out, outln};

/// Writes command output to stdout. When the reader has gone (`scenerisk graph … | head`), the
/// process ends quietly with success, as the reader has what it wanted; any other failure ends
/// it with a message and status 1. (`println!` panics on both.)
pub fn write_stdout(args: std::fmt::Arguments) {
    if let Err(e) = std::io::stdout().lock().write_fmt(args) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: cannot write to standard output: {e}");
        std::process::exit(1);
    }
}

/// Writes `text` to `path` atomically (a synced temporary file renamed over it), creating parent
/// folders.
pub fn write_atomic(path: &Path, text: &str) -> anyhow::Result<()> {
    let fail = || format!("{}: cannot write", path.display());
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    }
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let temp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let written = std::fs::File::create(&temp)
        .and_then(|mut file| file.write_all(text.as_bytes()).and_then(|()| file.sync_all()))
        .and_then(|()| std::fs::rename(&temp, path));
    written.with_context(|| {
        let _ = std::fs::remove_file(&temp);
        fail()
    })
}

/// Writes clips as JSON Lines, refusing any invalid clip.
pub fn write_clips(path: &Path, clips: &[Clip]) -> anyhow::Result<()> {
    let mut text = String::new();
    for clip in clips {
        if let Some(problem) = validate_clip(clip).first() {
            bail!("clip {}: produced an invalid clip: {problem}", clip.clip_id);
        }
        text.push_str(&clip.to_json_line());
        text.push('\n');
    }
    write_atomic(path, &text)
}

/// Prints the skipped rows to stderr.
pub fn report_skipped(skipped: &[RowError]) {
    for err in skipped {
        eprintln!("skipped: {err}");
    }
}
