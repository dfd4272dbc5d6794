//! `scenerisk validate FILE...`: report every bad clip, exit non-zero if any.

use crate::output::outln;
use std::collections::HashMap;
use std::path::PathBuf;
use std::process::ExitCode;

use scenerisk_core::ReadError;

use crate::input::{message_only, open};

/// Arguments of `scenerisk validate`.
#[derive(clap::Args)]
pub struct Args {
    /// Clip files in JSON Lines format.
    #[arg(required = true)]
    files: Vec<PathBuf>,
}

/// Validates every file; prints problems to stderr and a summary to stdout.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let (mut good, mut bad) = (0usize, 0usize);
    for path in &args.files {
        let mut first_line_of: HashMap<String, usize> = HashMap::new();
        let mut reader = open(path)?;
        while let Some(item) = reader.next() {
            let line = reader.line_number();
            match item {
                Ok(clip) => match first_line_of.get(&clip.clip_id) {
                    Some(first) => {
                        bad += 1;
                        eprintln!(
                            "{}:{line} (clip {}): clip_id: duplicate of the clip on line {first}",
                            path.display(),
                            clip.clip_id
                        );
                    }
                    None => {
                        good += 1;
                        first_line_of.insert(clip.clip_id, line);
                    }
                },
                Err(err @ ReadError::Io { .. }) => return Err(message_only(err)),
                Err(ReadError::Clip(err)) => {
                    bad += 1;
                    eprintln!("{err}");
                }
            }
        }
    }
    outln!("{} clips checked: {good} valid, {bad} invalid", good + bad);
    Ok(if bad == 0 { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}
