//! Reading the subcommands' inputs: clip files and text files, each named in its errors.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use scenerisk_core::{Clip, ClipReader, ReadError};

/// A command failure, already worded for the user.
pub type CliError = String;

/// Streams the clips of `path`.
pub fn open(path: &Path) -> Result<ClipReader<BufReader<File>>, CliError> {
    let file = File::open(path).map_err(|e| format!("{}: cannot open: {e}", path.display()))?;
    Ok(ClipReader::new(path.display().to_string(), BufReader::new(file)))
}

/// Finds clip `id` in `path`; bad lines of other clips are reported as warnings and skipped.
pub fn find(path: &Path, id: &str) -> Result<Clip, CliError> {
    for item in open(path)? {
        match item {
            Ok(clip) if clip.clip_id == id => return Ok(clip),
            Ok(_) => {}
            Err(ReadError::Clip(err)) if err.location.clip_id.as_deref() == Some(id) => {
                return Err(err.to_string());
            }
            Err(err @ ReadError::Io { .. }) => return Err(err.to_string()),
            Err(err) => eprintln!("warning: skipping a bad line:\n{err}"),
        }
    }
    Err(format!("{}: no clip with id {id:?}", path.display()))
}

/// Every valid clip of `path`; bad lines are reported as warnings and skipped.
pub fn read_clips(path: &Path) -> Result<Vec<Clip>, CliError> {
    let mut clips = Vec::new();
    for item in open(path)? {
        match item {
            Ok(clip) => clips.push(clip),
            Err(err @ ReadError::Io { .. }) => return Err(err.to_string()),
            Err(err) => eprintln!("warning: skipping a bad line:\n{err}"),
        }
    }
    Ok(clips)
}

/// Reads a text file, naming it on failure.
pub fn read_text(path: &Path) -> Result<String, CliError> {
    std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))
}
