//! Reading the subcommands' inputs: clip files and text files, each named in its errors.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use anyhow::{Context, anyhow, bail};
use scenerisk_core::{Clip, ClipReader, ReadError};

/// Streams the clips of `path`.
pub fn open(path: &Path) -> anyhow::Result<ClipReader<BufReader<File>>> {
    let file = File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    Ok(ClipReader::new(path.display().to_string(), BufReader::new(file)))
}

/// `err` as a command error of its message alone, for errors whose message already shows their
/// cause (the clip reader's, the camera's, sqlx's), which `main`'s `{:#}` would print again.
pub fn message_only(err: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("{err}")
}

/// Finds clip `id` in `path`; bad lines of other clips are reported as warnings and skipped.
pub fn find(path: &Path, id: &str) -> anyhow::Result<Clip> {
    for item in open(path)? {
        match item {
            Ok(clip) if clip.clip_id == id => return Ok(clip),
            Ok(_) => {}
            Err(ReadError::Clip(err)) if err.location.clip_id.as_deref() == Some(id) => return Err(err.into()),
            Err(err @ ReadError::Io { .. }) => return Err(message_only(err)),
            Err(err) => eprintln!("warning: skipping a bad line:\n{err}"),
        }
    }
    bail!("{}: no clip with id {id:?}", path.display())
}

/// Every valid clip of `path`; bad lines are reported as warnings and skipped.
pub fn read_clips(path: &Path) -> anyhow::Result<Vec<Clip>> {
    let mut clips = Vec::new();
    for item in open(path)? {
        match item {
            Ok(clip) => clips.push(clip),
            Err(err @ ReadError::Io { .. }) => return Err(message_only(err)),
            Err(err) => eprintln!("warning: skipping a bad line:\n{err}"),
        }
    }
    Ok(clips)
}

/// Reads a text file, naming it on failure.
pub fn read_text(path: &Path) -> anyhow::Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))
}
