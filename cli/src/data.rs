//! Labelled data sets for the model subcommands: clips as frame-graph sequences.

use std::path::Path;

use anyhow::bail;
use scenerisk_core::model::train::Dataset;
use scenerisk_core::{Clip, GraphConfig, SceneGraph};

use crate::input::read_clips;

/// Checks that `labels`, those of the clips of `path`, hold at least `min` risky and `min` safe
/// clips, as `purpose` needs (a model trained on one class learns nothing, and a test set of one
/// class has no ROC AUC).
pub fn require_both_classes(path: &Path, labels: &[u8], min: usize, purpose: &str) -> anyhow::Result<()> {
    let risky = labels.iter().filter(|&&label| label == 1).count();
    let safe = labels.len() - risky;
    if risky >= min && safe >= min {
        return Ok(());
    }
    bail!(
        "{}: {purpose} needs at least {min} risky and {min} safe labelled clips; it has {risky} risky and {safe} safe",
        path.display()
    )
}

/// The labelled clips of `path`, and the same clips as a dataset (with their mirror images when
/// `mirror`); unlabelled clips are skipped.
pub fn labelled(path: &Path, config: &GraphConfig, mirror: bool) -> anyhow::Result<(Vec<Clip>, Dataset)> {
    let (mut kept, mut data, mut unlabelled) = (Vec::new(), Dataset::default(), 0);
    for clip in read_clips(path)? {
        let Some(label) = clip.label else {
            unlabelled += 1;
            continue;
        };
        let tensors = |clip: &Clip| -> anyhow::Result<Vec<_>> {
            let graphs = SceneGraph::of_clip(clip, config)?;
            Ok(graphs.iter().map(SceneGraph::tensors).collect())
        };
        data.clips.push(tensors(&clip)?);
        if mirror {
            data.mirrored.push(tensors(&clip.mirrored())?);
        }
        data.labels.push(label);
        data.mean_ratings.push(clip.risk_score.map(|mean| mean as f32));
        kept.push(clip);
    }
    if unlabelled > 0 {
        eprintln!("warning: {}: skipped {unlabelled} unlabelled clips", path.display());
    }
    if data.is_empty() {
        bail!("{}: no labelled clips", path.display());
    }
    Ok((kept, data))
}
