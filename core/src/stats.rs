//! Summary statistics of a clip file: counts, label balance, sizes and metric distributions.

use std::collections::BTreeMap;
use std::fmt::Write;

use serde_json::Value;

use crate::clip::Clip;

/// Accumulates clips; [`ClipStats::report`] prints the summary.
#[derive(Debug, Clone, Default)]
pub struct ClipStats {
    clips: usize,
    labels: [usize; 2],
    unlabelled: usize,
    frames: Vec<f64>,
    objects_per_frame: Vec<f64>,
    rating_sd: Vec<f64>,
    numbers: BTreeMap<String, (Vec<f64>, usize)>,
    flags: BTreeMap<String, (usize, usize)>,
    words: BTreeMap<String, BTreeMap<String, usize>>,
}

impl ClipStats {
    /// Adds one clip.
    pub fn add(&mut self, clip: &Clip) {
        self.clips += 1;
        match clip.label {
            Some(l @ 0..=1) => self.labels[l as usize] += 1,
            _ => self.unlabelled += 1,
        }
        self.frames.push(clip.frames.len() as f64);
        self.objects_per_frame
            .extend(clip.frames.iter().map(|f| f.objects.len() as f64));
        if let Some(r) = clip.ratings.as_ref().filter(|r| r.len() > 1) {
            self.rating_sd.push(sd(r));
        }
        for (key, value) in clip.metrics.iter().flatten() {
            match value {
                Value::Number(n) => self
                    .numbers
                    .entry(key.clone())
                    .or_default()
                    .0
                    .push(n.as_f64().unwrap_or(f64::NAN)),
                Value::Null => self.numbers.entry(key.clone()).or_default().1 += 1,
                Value::Bool(b) => {
                    let e = self.flags.entry(key.clone()).or_default();
                    e.0 += usize::from(*b);
                    e.1 += 1;
                }
                Value::String(s) => {
                    *self.words.entry(key.clone()).or_default().entry(s.clone()).or_default() += 1;
                }
                _ => {}
            }
        }
    }

    /// Number of clips added.
    pub fn clips(&self) -> usize {
        self.clips
    }

    /// The human-readable summary.
    pub fn report(&self) -> String {
        let mut out = String::new();
        let [safe, risky] = self.labels;
        let _ = writeln!(out, "clips: {}", self.clips);
        let ratio = if risky > 0 {
            format!("{:.2}:1", safe as f64 / risky as f64)
        } else {
            "-".into()
        };
        let _ = writeln!(
            out,
            "labels: safe {safe}, risky {risky}, unlabelled {} (safe:risky {ratio})",
            self.unlabelled
        );
        let _ = writeln!(out, "frames per clip: {}", summary(&self.frames));
        let _ = writeln!(out, "objects per frame: {}", summary(&self.objects_per_frame));
        if !self.rating_sd.is_empty() {
            let _ = writeln!(out, "rating sd per clip: {}", summary(&self.rating_sd));
        }
        let _ = writeln!(out, "metrics:");
        for (key, (values, nulls)) in &self.numbers {
            let _ = writeln!(out, "  {key}: {} null {nulls}", summary(values));
        }
        for (key, (yes, of)) in &self.flags {
            let pct = 100.0 * *yes as f64 / (*of).max(1) as f64;
            let _ = writeln!(out, "  {key}: true {yes} of {of} ({pct:.1}%)");
        }
        for (key, counts) in &self.words {
            let mut list: Vec<_> = counts.iter().collect();
            list.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
            let shown: Vec<String> = list.iter().map(|(w, n)| format!("{w} {n}")).collect();
            let _ = writeln!(out, "  {key}: {}", shown.join(", "));
        }
        out
    }
}

/// Sample standard deviation of integer ratings.
pub fn sd(ratings: &[i8]) -> f64 {
    let n = ratings.len() as f64;
    let mean = ratings.iter().map(|&r| f64::from(r)).sum::<f64>() / n;
    let var = ratings.iter().map(|&r| (f64::from(r) - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    var.sqrt()
}

/// `n, mean, min / p10 / median / p90 / max` of `values`.
fn summary(values: &[f64]) -> String {
    if values.is_empty() {
        return "n 0".into();
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    format!(
        "n {} mean {:.3} min {:.3} p10 {:.3} median {:.3} p90 {:.3} max {:.3}",
        v.len(),
        mean,
        v[0],
        q(0.1),
        q(0.5),
        q(0.9),
        v[v.len() - 1]
    )
}
