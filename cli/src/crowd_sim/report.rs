//! `crowd-sim`'s report: the table (Markdown), the outcomes (JSON) and the plot of label
//! accuracy against ratings spent (SVG), the same bytes for the same run.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;

use super::{Args, Outcome, Policy};

/// Mean and sample sd.
fn mean_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let sd = if values.len() > 1 {
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (mean, sd)
}

/// The policies in the order they ran, each once.
fn policies(outcomes: &[Outcome]) -> Vec<Policy> {
    let mut out: Vec<Policy> = Vec::new();
    for o in outcomes {
        if !out.contains(&o.policy) {
            out.push(o.policy);
        }
    }
    out
}

/// The Markdown table: per policy, the mean over seeds of ratings spent, label accuracy and test AUC.
pub fn table(args: &Args, outcomes: &[Outcome]) -> String {
    let seeds: Vec<String> = args.seeds.iter().map(u64::to_string).collect();
    let mut out = format!(
        "crowd-sim: {} clips of {} per campaign, seeds {}; {} annotators (bias sd {}, noise sd {}); \
         reference: the mean of {} other raters > 0; fixed overlap {}, dynamic {}..{} at confidence {}\n\n",
        args.clips,
        args.preset,
        seeds.join(", "),
        args.annotators,
        args.bias_sd,
        args.noise_sd,
        args.reference_raters,
        args.fixed,
        args.min,
        args.max,
        args.confidence
    );
    let fixed_ratings = (args.fixed * args.clips) as f64;
    out.push_str("| policy | ratings spent | of fixed | label accuracy (mean ± sd over seeds) | test AUC |\n");
    out.push_str("|---|---|---|---|---|\n");
    for policy in policies(outcomes) {
        let runs: Vec<&Outcome> = outcomes.iter().filter(|o| o.policy == policy).collect();
        let (ratings, _) = mean_sd(&runs.iter().map(|o| o.ratings as f64).collect::<Vec<_>>());
        let (accuracy, accuracy_sd) = mean_sd(&runs.iter().map(|o| o.accuracy).collect::<Vec<_>>());
        let aucs: Vec<f64> = runs.iter().filter_map(|o| o.test_auc).collect();
        let auc = if aucs.len() == runs.len() {
            let (mean, sd) = mean_sd(&aucs);
            format!("{mean:.3} ± {sd:.3}")
        } else {
            "–".to_owned()
        };
        let _ = writeln!(
            out,
            "| {} | {ratings:.1} | {:.1} % | {accuracy:.3} ± {accuracy_sd:.3} | {auc} |",
            policy.name(),
            100.0 * ratings / fixed_ratings
        );
    }
    out.push_str("\nper seed (ratings, accuracy, test AUC):\n");
    for o in outcomes {
        let auc = o.test_auc.map_or_else(|| "–".to_owned(), |a| format!("{a:.3}"));
        let _ = writeln!(
            out,
            "- seed {} {}: {}, {:.3}, {auc}",
            o.seed,
            o.policy.name(),
            o.ratings,
            o.accuracy
        );
    }
    out
}

/// Writes crowd-sim.md, crowd-sim.json and crowd-sim.svg into `dir`.
pub fn write(dir: &Path, table: &str, outcomes: &[Outcome], fixed_ratings: usize) -> anyhow::Result<()> {
    let json = serde_json::to_string_pretty(outcomes)? + "\n";
    for (name, text) in [
        ("crowd-sim.md", table.to_owned()),
        ("crowd-sim.json", json),
        ("crowd-sim.svg", plot(outcomes, fixed_ratings)),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| path.display().to_string())?;
    }
    Ok(())
}

/// Colours of the policies' lines.
const COLOURS: [&str; 4] = ["#444444", "#1f77b4", "#d62728", "#2ca02c"];

/// A policy's curve averaged over its seeds: the checkpoints every run reached, then the mean end.
fn mean_curve(runs: &[&Outcome]) -> Vec<(f64, f64)> {
    let shortest = runs.iter().map(|o| o.curve.len() - 1).min().unwrap_or(0);
    let mut points: Vec<(f64, f64)> = (0..shortest)
        .map(|i| {
            let x = runs[0].curve[i].0 as f64;
            let ys: Vec<f64> = runs.iter().map(|o| o.curve[i].1).collect();
            (x, mean_sd(&ys).0)
        })
        .collect();
    let ends: Vec<(f64, f64)> = runs
        .iter()
        .map(|o| o.curve[o.curve.len() - 1])
        .map(|(x, y)| (x as f64, y))
        .collect();
    let end = (
        mean_sd(&ends.iter().map(|e| e.0).collect::<Vec<_>>()).0,
        mean_sd(&ends.iter().map(|e| e.1).collect::<Vec<_>>()).0,
    );
    points.retain(|p| p.0 < end.0);
    points.push(end);
    points
}

/// The plot: label accuracy (crowd labels, the model's where none yet) against ratings spent.
fn plot(outcomes: &[Outcome], fixed_ratings: usize) -> String {
    let (width, height, left, right, top, bottom) = (640.0, 400.0, 60.0, 20.0, 20.0, 50.0);
    let curves: Vec<(Policy, Vec<(f64, f64)>)> = policies(outcomes)
        .into_iter()
        .map(|p| {
            (
                p,
                mean_curve(&outcomes.iter().filter(|o| o.policy == p).collect::<Vec<_>>()),
            )
        })
        .collect();
    let x_max = curves
        .iter()
        .flat_map(|(_, c)| c.iter().map(|p| p.0))
        .fold(fixed_ratings as f64, f64::max);
    let y_min = curves
        .iter()
        .flat_map(|(_, c)| c.iter().map(|p| p.1))
        .fold(1.0, f64::min);
    let y_min = ((y_min * 20.0).floor() / 20.0).min(0.95);
    let sx = |x: f64| left + (width - left - right) * x / x_max;
    let sy = |y: f64| top + (height - top - bottom) * (1.0 - (y - y_min) / (1.0 - y_min));
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" viewBox=\"0 0 {width} {height}\" \
         font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    let _ = writeln!(
        svg,
        "<line x1=\"{left}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"black\"/><line x1=\"{left}\" y1=\"{top}\" x2=\"{left}\" y2=\"{}\" stroke=\"black\"/>",
        height - bottom,
        width - right,
        height - bottom,
        height - bottom
    );
    for i in 0..=4 {
        let x = x_max * f64::from(i) / 4.0;
        let _ = writeln!(
            svg,
            "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{x:.0}</text>",
            sx(x),
            height - bottom + 16.0
        );
        let y = y_min + (1.0 - y_min) * f64::from(i) / 4.0;
        let _ = writeln!(
            svg,
            "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{y:.3}</text>",
            left - 6.0,
            sy(y) + 4.0
        );
    }
    let _ = writeln!(
        svg,
        "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">blind ratings spent</text>\n<text x=\"14\" y=\"{:.1}\" text-anchor=\"middle\" transform=\"rotate(-90 14 {:.1})\">label accuracy against the reference</text>",
        (left + width - right) / 2.0,
        height - 10.0,
        (top + height - bottom) / 2.0,
        (top + height - bottom) / 2.0
    );
    for (i, (policy, curve)) in curves.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let points: Vec<String> = curve
            .iter()
            .map(|&(x, y)| format!("{:.1},{:.1}", sx(x), sy(y)))
            .collect();
        let _ = writeln!(
            svg,
            "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\" points=\"{}\"/>",
            points.join(" ")
        );
        if let Some(&(x, y)) = curve.last() {
            let _ = writeln!(
                svg,
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"{colour}\"/>",
                sx(x),
                sy(y)
            );
        }
        let ly = height - bottom - 16.0 * (curves.len() - i) as f64;
        let _ = writeln!(
            svg,
            "<line x1=\"{}\" y1=\"{ly}\" x2=\"{}\" y2=\"{ly}\" stroke=\"{colour}\" stroke-width=\"2\"/><text x=\"{}\" y=\"{}\">{}</text>",
            width - right - 170.0,
            width - right - 150.0,
            width - right - 144.0,
            ly + 4.0,
            policy.name()
        );
    }
    svg.push_str("</svg>\n");
    svg
}
