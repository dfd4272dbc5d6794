//! Opening clip files for the subcommands.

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

/// One clip of a clip file, as `render`, `graph` and `explain` take it.
#[derive(clap::Args)]
pub struct ClipChoice {
    /// Clip file in JSON Lines format.
    file: std::path::PathBuf,
    /// Id of the clip.
    #[arg(long)]
    clip: String,
}

impl ClipChoice {
    /// The chosen clip (see [`find`]).
    pub fn load(&self) -> Result<Clip, CliError> {
        find(&self.file, &self.clip)
    }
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
