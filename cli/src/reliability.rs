//! `eval`'s calibration report: the reliability table of a model row (every split's test clips
//! pooled) and, with `--reliability-svg`, the diagram as SVG.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use scenerisk_core::metrics::ReliabilityBin;

use crate::output::outln;

/// Bins of every reliability table and of the ECE `eval` prints.
pub const BINS: usize = 10;

/// Prints `name`'s reliability table.
pub fn print_table(name: &str, bins: &[ReliabilityBin]) {
    let clips: usize = bins.iter().map(|b| b.clips).sum();
    outln!(
        "\n{name}: reliability ({BINS} equal-width bins, {clips} test clips of every split pooled)\n\n| bin | clips | mean predicted | observed risky fraction |\n|---|---|---|---|"
    );
    for b in bins {
        let (predicted, observed) = if b.clips == 0 {
            ("—".to_owned(), "—".to_owned())
        } else {
            (format!("{:.3}", b.mean_predicted), format!("{:.3}", b.observed))
        };
        outln!(
            "| {:.1}–{:.1} | {} | {predicted} | {observed} |",
            b.lower,
            b.upper,
            b.clips
        );
    }
}

/// Where table `table` of `tables` writes its diagram: `path` itself for one table, else `path`
/// with `-N` (1-based) before its extension.
pub fn svg_path(path: &Path, table: usize, tables: usize) -> PathBuf {
    if tables <= 1 {
        return path.to_owned();
    }
    let stem = path
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let name = match path.extension() {
        Some(ext) => format!("{stem}-{}.{}", table + 1, ext.to_string_lossy()),
        None => format!("{stem}-{}", table + 1),
    };
    path.with_file_name(name)
}

/// The reliability diagram of every `(name, bins)` row as SVG: observed risky fraction against
/// mean predicted risk per non-empty bin (a dot's area grows with its clips), and the diagonal.
pub fn svg(title: &str, rows: &[(String, Vec<ReliabilityBin>)]) -> String {
    const SIZE: f64 = 320.0;
    const PAD: f64 = 40.0;
    const COLOURS: [&str; 4] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd"];
    let (x, y) = (|p: f64| PAD + p * SIZE, |p: f64| PAD + (1.0 - p) * SIZE);
    let full = SIZE + 2.0 * PAD;
    let mut out = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{full}\" height=\"{h}\" viewBox=\"0 0 {full} {h}\" font-family=\"sans-serif\" font-size=\"11\">\n",
        h = full + 16.0 * rows.len() as f64
    );
    let _ = writeln!(out, "<title>{}</title>", escape(title));
    let _ = writeln!(
        out,
        "<rect x=\"{PAD}\" y=\"{PAD}\" width=\"{SIZE}\" height=\"{SIZE}\" fill=\"none\" stroke=\"#888\"/>"
    );
    let _ = writeln!(
        out,
        "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#bbb\" stroke-dasharray=\"4 3\"/>",
        x(0.0),
        y(0.0),
        x(1.0),
        y(1.0)
    );
    for t in 0..=5 {
        let p = f64::from(t) / 5.0;
        let _ = writeln!(
            out,
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{p:.1}</text>\n<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{p:.1}</text>",
            x(p),
            y(0.0) + 14.0,
            x(0.0) - 4.0,
            y(p) + 4.0
        );
    }
    let _ = writeln!(
        out,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">mean predicted risk</text>\n<text x=\"12\" y=\"{:.1}\" transform=\"rotate(-90 12 {:.1})\" text-anchor=\"middle\">observed risky fraction</text>",
        x(0.5),
        y(0.0) + 30.0,
        y(0.5),
        y(0.5)
    );
    for (r, (name, bins)) in rows.iter().enumerate() {
        let colour = COLOURS[r % COLOURS.len()];
        let total = bins.iter().map(|b| b.clips).sum::<usize>().max(1) as f64;
        let points: Vec<&ReliabilityBin> = bins.iter().filter(|b| b.clips > 0).collect();
        let line: Vec<String> = points
            .iter()
            .map(|b| format!("{:.1},{:.1}", x(b.mean_predicted), y(b.observed)))
            .collect();
        let _ = writeln!(
            out,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\"/>",
            line.join(" ")
        );
        for b in points {
            let radius = 2.0 + 10.0 * (b.clips as f64 / total).sqrt();
            let _ = writeln!(
                out,
                "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{radius:.1}\" fill=\"{colour}\" fill-opacity=\"0.5\"><title>{:.1}–{:.1}: {} clips, predicted {:.3}, observed {:.3}</title></circle>",
                x(b.mean_predicted),
                y(b.observed),
                b.lower,
                b.upper,
                b.clips,
                b.mean_predicted,
                b.observed
            );
        }
        let _ = writeln!(
            out,
            "<text x=\"{PAD}\" y=\"{:.1}\" fill=\"{colour}\">{}</text>",
            full + 4.0 + 16.0 * r as f64,
            escape(name)
        );
    }
    out.push_str("</svg>\n");
    out
}

/// `text` safe inside SVG text.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn several_tables_get_numbered_files() {
        assert_eq!(svg_path(Path::new("out/r.svg"), 0, 1), PathBuf::from("out/r.svg"));
        assert_eq!(svg_path(Path::new("out/r.svg"), 1, 3), PathBuf::from("out/r-2.svg"));
    }

    #[test]
    fn the_diagram_has_a_dot_per_non_empty_bin() {
        let bins = scenerisk_core::metrics::reliability(&[0, 1, 1], &[0.15, 0.55, 0.95], BINS);
        let svg = svg("t <1>", &[("model".into(), bins)]);
        assert_eq!(svg.matches("<circle").count(), 3);
        assert!(svg.contains("t &lt;1&gt;") && svg.ends_with("</svg>\n"));
    }
}
