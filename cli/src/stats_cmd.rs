//! `scenerisk stats FILE`: summary of a clip file.

use crate::output::{out, outln};
use std::path::PathBuf;
use std::process::ExitCode;

use scenerisk_core::stats::ClipStats;

use crate::input::open;

/// Arguments of `scenerisk stats`.
#[derive(clap::Args)]
pub struct Args {
    /// Clip file in JSON Lines format.
    file: PathBuf,
}

/// Prints the summary; bad lines are reported and skipped.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let mut stats = ClipStats::default();
    let mut bad = 0usize;
    for item in open(&args.file)? {
        match item {
            Ok(clip) => stats.add(&clip),
            Err(err) => {
                bad += 1;
                eprintln!("warning: skipping a bad line:\n{err}");
            }
        }
    }
    out!("{}", stats.report());
    if bad > 0 {
        outln!("bad lines skipped: {bad}");
    }
    Ok(ExitCode::SUCCESS)
}
