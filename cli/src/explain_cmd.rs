//! `scenerisk explain --model M FILE --clip ID --out fig.svg`: an attention figure. One
//! bird's-eye panel per frame (vehicles light yellow → red by α), and a white → red bar chart of β.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use crate::clips::{CliError, find};
use crate::predict_cmd::{explain_clips, load_model};

/// Arguments of `scenerisk explain`.
#[derive(clap::Args)]
pub struct Args {
    /// Model file written by `scenerisk train`.
    #[arg(long)]
    model: PathBuf,
    /// Clip file in JSON Lines format.
    file: PathBuf,
    /// Id of the clip to explain.
    #[arg(long)]
    clip: String,
    /// Where to write the SVG figure.
    #[arg(long)]
    out: PathBuf,
}

/// Panel size in pixels, panels per row, and metres shown ahead/behind and to either side.
const PANEL: (f64, f64) = (160.0, 90.0);
const COLUMNS: usize = 6;
const RANGE: (f64, f64) = (30.0, 9.0);

/// Linear mix from `a` to `b` at `t` in [0, 1], as an SVG colour.
fn mix(a: (u8, u8, u8), b: (u8, u8, u8), t: f64) -> String {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let m = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * t).round() as u8;
    format!("rgb({},{},{})", m(a.0, b.0), m(a.1, b.1), m(a.2, b.2))
}

/// Writes the figure.
pub fn run(args: &Args) -> Result<ExitCode, CliError> {
    let (model, header) = load_model(&args.model)?;
    let clip = find(&args.file, &args.clip)?;
    let (graphs, e) = explain_clips(&model, &header, std::slice::from_ref(&clip), 1)?
        .pop()
        .ok_or("no explanation")?;
    let alphas = e.node_scores.iter().flatten().copied();
    let (lo, hi) = alphas.fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), a| (l.min(a), h.max(a)));
    let beta_max = e.frame_weights.iter().copied().fold(0.0f32, f32::max);
    let rows = graphs.len().div_ceil(COLUMNS);
    let (w, chart_h) = (PANEL.0 * COLUMNS as f64, 120.0);
    let h = PANEL.1 * rows as f64 + chart_h + 40.0;
    let mut svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"10\">\n<text x=\"4\" y=\"12\">{} risk {:.3}</text>\n",
        clip.clip_id, e.risk
    );
    for (t, (frame, graph)) in clip.frames.iter().zip(&graphs).enumerate() {
        let (ox, oy) = (PANEL.0 * (t % COLUMNS) as f64, 20.0 + PANEL.1 * (t / COLUMNS) as f64);
        let _ = writeln!(
            svg,
            "<rect x=\"{ox}\" y=\"{oy}\" width=\"{}\" height=\"{}\" fill=\"#eee\" stroke=\"#999\"/><text x=\"{}\" y=\"{}\">t={t}</text>",
            PANEL.0,
            PANEL.1,
            ox + 3.0,
            oy + 10.0
        );
        let Some(ego) = frame.object(&clip.ego_id) else {
            continue;
        };
        let scale = (PANEL.0 / (2.0 * RANGE.0)).min(PANEL.1 / (2.0 * RANGE.1));
        for (i, node) in graph.graph.node_weights().enumerate() {
            let Some(o) = frame.object(&node.id) else {
                continue;
            };
            let alpha = e.node_scores.get(t).and_then(|s| s.get(i)).copied().unwrap_or(lo);
            let fill = mix((255, 255, 204), (220, 0, 0), f64::from((alpha - lo) / (hi - lo)));
            let cx = ox + PANEL.0 / 2.0 + (o.x - ego.x) * scale;
            let cy = oy + PANEL.1 / 2.0 - (o.y - ego.y) * scale;
            let stroke = if o.id == clip.ego_id { "blue" } else { "black" };
            let _ = writeln!(
                svg,
                "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{fill}\" stroke=\"{stroke}\"><title>{} α={alpha:.3}</title></rect>",
                cx - o.length * scale / 2.0,
                cy - o.width * scale / 2.0,
                o.length * scale,
                o.width * scale,
                o.id
            );
        }
    }
    let base = 20.0 + PANEL.1 * rows as f64 + 20.0;
    let bar = w / e.frame_weights.len().max(1) as f64;
    let _ = writeln!(svg, "<text x=\"4\" y=\"{}\">temporal attention β</text>", base - 4.0);
    for (t, &b) in e.frame_weights.iter().enumerate() {
        let frac = if beta_max > 0.0 { f64::from(b / beta_max) } else { 0.0 };
        let fill = mix((255, 255, 255), (220, 0, 0), frac);
        let _ = writeln!(
            svg,
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"{fill}\" stroke=\"#999\"><title>t={t} β={b:.4}</title></rect>",
            bar * t as f64,
            base + chart_h * (1.0 - frac),
            bar,
            chart_h * frac
        );
    }
    svg.push_str("</svg>\n");
    std::fs::write(&args.out, svg).map_err(|e| format!("{}: {e}", args.out.display()))?;
    println!("wrote {}", args.out.display());
    Ok(ExitCode::SUCCESS)
}
