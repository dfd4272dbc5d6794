//! `scenerisk explain --model M FILE --clip ID --out fig.svg`: an attention figure. One
//! bird's-eye panel per frame (vehicles light yellow → red by α), and a white → red bar chart of β.

use crate::output::outln;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use scenerisk_core::model::explain::Explanation;
use scenerisk_core::{Clip, SceneGraph};

use crate::opts::ClipChoice;
use crate::predict_cmd::load_model;

/// Arguments of `scenerisk explain`.
#[derive(clap::Args)]
pub struct Args {
    /// Model file written by `scenerisk train`.
    #[arg(long)]
    model: PathBuf,
    #[command(flatten)]
    chosen: ClipChoice,
    /// Where to write the SVG figure.
    #[arg(long)]
    out: PathBuf,
}

/// Panel size in pixels, panels per row, and metres shown ahead/behind and to either side.
const PANEL: (f64, f64) = (160.0, 90.0);
const COLUMNS: usize = 6;
const RANGE: (f64, f64) = (30.0, 9.0);
/// Colours: α from light yellow to red, β from white to red, pooled-out vehicles grey.
const LOW: (u8, u8, u8) = (255, 255, 204);
const HIGH: (u8, u8, u8) = (220, 0, 0);
const WHITE: (u8, u8, u8) = (255, 255, 255);
const POOLED_OUT: &str = "#bbbbbb";

/// Linear mix from `a` to `b` at `t` in [0, 1], as an SVG colour.
fn mix(a: (u8, u8, u8), b: (u8, u8, u8), t: f64) -> String {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let m = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * t).round() as u8;
    format!("rgb({},{},{})", m(a.0, b.0), m(a.1, b.1), m(a.2, b.2))
}

/// Writes the figure.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let predictor = load_model(&args.model)?;
    let clip = args.chosen.load()?;
    let explained = predictor
        .explanations(std::slice::from_ref(&clip))?
        .pop()
        .context("no explanation")?;
    std::fs::write(&args.out, figure(&clip, &explained.graphs, &explained.explanation))
        .with_context(|| args.out.display().to_string())?;
    outln!("wrote {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}

/// α of every vehicle node pooling kept, by frame: (node id, α, kept).
fn vehicle_scores<'a>(
    clip: &Clip,
    graphs: &'a [SceneGraph],
    e: &Explanation,
) -> Vec<Vec<(&'a str, Option<f32>, bool)>> {
    graphs
        .iter()
        .enumerate()
        .map(|(t, graph)| {
            let frame = &clip.frames[t];
            graph
                .graph
                .node_weights()
                .enumerate()
                .filter(|(_, node)| frame.object(&node.id).is_some())
                .map(|(i, node)| {
                    let alpha = e.node_scores.get(t).and_then(|s| s.get(i)).copied();
                    let kept = e.kept.get(t).and_then(|k| k.get(i)).copied().unwrap_or(true);
                    (node.id.as_str(), alpha, kept)
                })
                .collect()
        })
        .collect()
}

/// The SVG: one bird's-eye panel per frame with lane lines, the β chart, and a legend.
fn figure(clip: &Clip, graphs: &[SceneGraph], e: &Explanation) -> String {
    let scores = vehicle_scores(clip, graphs, e);
    let kept_alphas = scores.iter().flatten().filter(|v| v.2).filter_map(|v| v.1);
    let (lo, hi) = kept_alphas.fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), a| (l.min(a), h.max(a)));
    let shade = |alpha: Option<f32>| match alpha {
        Some(a) if hi > lo => mix(LOW, HIGH, f64::from((a - lo) / (hi - lo))),
        Some(_) => mix(LOW, HIGH, 1.0),
        None => mix(LOW, HIGH, 0.0),
    };
    let rows = graphs.len().div_ceil(COLUMNS);
    let (w, chart_h, legend_h) = (PANEL.0 * COLUMNS as f64, 120.0, 40.0);
    let h = 20.0 + PANEL.1 * rows as f64 + 20.0 + chart_h + legend_h;
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"10\">\n<text x=\"4\" y=\"12\">{} risk {:.3}</text>\n",
        clip.clip_id, e.risk
    );
    let scale = (PANEL.0 / (2.0 * RANGE.0)).min(PANEL.1 / (2.0 * RANGE.1));
    for (t, frame) in clip.frames.iter().enumerate().take(graphs.len()) {
        let (ox, oy) = (PANEL.0 * (t % COLUMNS) as f64, 20.0 + PANEL.1 * (t / COLUMNS) as f64);
        // A nested <svg> clips whatever lies outside the panel.
        let _ = writeln!(
            svg,
            "<svg x=\"{ox}\" y=\"{oy}\" width=\"{}\" height=\"{}\"><rect width=\"100%\" height=\"100%\" fill=\"#eee\" stroke=\"#999\"/>",
            PANEL.0, PANEL.1
        );
        if let Some(ego) = frame.object(&clip.ego_id) {
            let to_px = |x: f64, y: f64| (PANEL.0 / 2.0 + (x - ego.x) * scale, PANEL.1 / 2.0 - (y - ego.y) * scale);
            for lane in &clip.lanes {
                for edge in [-0.5, 0.5] {
                    let (_, y) = to_px(0.0, lane.y_center_m + edge * clip.lane_width_m);
                    let _ = writeln!(
                        svg,
                        "<line x1=\"0\" x2=\"{}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"#888\" stroke-dasharray=\"4 3\"/>",
                        PANEL.0
                    );
                }
            }
            for &(id, alpha, kept) in &scores[t] {
                let Some(o) = frame.object(id) else { continue };
                let fill = if kept { shade(alpha) } else { POOLED_OUT.to_owned() };
                let (stroke, width) = if o.id == clip.ego_id {
                    ("blue", 1.5)
                } else {
                    ("black", 0.5)
                };
                let (cx, cy) = to_px(o.x, o.y);
                let title = match alpha {
                    Some(a) => format!("{id} α={a:.3}{}", if kept { "" } else { " (pooled out)" }),
                    None => id.to_owned(),
                };
                let _ = writeln!(
                    svg,
                    "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{fill}\" stroke=\"{stroke}\" stroke-width=\"{width}\"><title>{title}</title></rect>",
                    cx - o.length * scale / 2.0,
                    cy - o.width * scale / 2.0,
                    o.length * scale,
                    o.width * scale,
                );
            }
        }
        let _ = writeln!(svg, "<text x=\"3\" y=\"10\">t={t}</text></svg>");
    }
    let base = 20.0 + PANEL.1 * rows as f64 + 20.0;
    beta_chart(&mut svg, &e.frame_weights, base, w, chart_h);
    legend(&mut svg, base + chart_h + 14.0, (lo, hi));
    svg.push_str("</svg>\n");
    svg
}

/// The white → red bar chart of the temporal weights β, scaled to the largest.
fn beta_chart(svg: &mut String, beta: &[f32], base: f64, w: f64, chart_h: f64) {
    let beta_max = beta.iter().copied().fold(0.0f32, f32::max);
    let bar = w / beta.len().max(1) as f64;
    let _ = writeln!(
        svg,
        "<text x=\"4\" y=\"{}\">temporal attention β (tallest bar: β = {beta_max:.3})</text>",
        base - 4.0
    );
    for (t, &b) in beta.iter().enumerate() {
        let frac = if beta_max > 0.0 { f64::from(b / beta_max) } else { 0.0 };
        let _ = writeln!(
            svg,
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{}\" stroke=\"#999\"><title>t={t} β={b:.4}</title></rect>",
            bar * t as f64,
            base + chart_h * (1.0 - frac),
            bar,
            chart_h * frac,
            mix(WHITE, HIGH, frac)
        );
    }
}

/// The colour key: the α gradient with its range, pooled-out grey, the ego's outline, lane lines.
fn legend(svg: &mut String, y: f64, (lo, hi): (f32, f32)) {
    let bottom = if lo <= hi { format!("{lo:.3}") } else { "–".into() };
    let top = if lo <= hi { format!("{hi:.3}") } else { "–".into() };
    let _ = writeln!(
        svg,
        "<defs><linearGradient id=\"alpha\"><stop offset=\"0\" stop-color=\"{}\"/><stop offset=\"1\" stop-color=\"{}\"/></linearGradient></defs>\n\
         <text x=\"4\" y=\"{ty}\">node attention α of kept vehicles</text>\n\
         <text x=\"4\" y=\"{ly}\">{bottom}</text><rect x=\"40\" y=\"{y}\" width=\"120\" height=\"12\" fill=\"url(#alpha)\" stroke=\"#999\"/><text x=\"164\" y=\"{ly}\">{top}</text>\n\
         <rect x=\"220\" y=\"{y}\" width=\"20\" height=\"12\" fill=\"{POOLED_OUT}\" stroke=\"black\" stroke-width=\"0.5\"/><text x=\"244\" y=\"{ly}\">pooled out</text>\n\
         <rect x=\"320\" y=\"{y}\" width=\"20\" height=\"12\" fill=\"none\" stroke=\"blue\" stroke-width=\"1.5\"/><text x=\"344\" y=\"{ly}\">ego</text>\n\
         <line x1=\"390\" x2=\"420\" y1=\"{my}\" y2=\"{my}\" stroke=\"#888\" stroke-dasharray=\"4 3\"/><text x=\"424\" y=\"{ly}\">lane boundaries</text>",
        mix(LOW, HIGH, 0.0),
        mix(LOW, HIGH, 1.0),
        ty = y - 3.0,
        ly = y + 10.0,
        my = y + 6.0,
    );
}
