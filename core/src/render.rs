//! Bird's-eye-view SVG strip of a clip: one panel every few frames, road, lane lines and
//! vehicles as oriented rectangles (ego in red). Pure: returns the SVG text.
//!
//! Each panel is centred on the ego, spans ±`half_span_m` along the road and shows the whole
//! carriageway; +x points right, +y (left) points up, so a heading θ (CCW from +x) is drawn as
//! an SVG rotation of −θ.

use std::fmt::Write;

use crate::clip::{Clip, ObjectClass};

/// Pixels per metre.
const SCALE: f64 = 6.0;
/// Height of a panel's caption, px.
const CAPTION: f64 = 16.0;

/// Renders panels at frames 0, every, 2·every, … (and the last frame) of `clip`.
pub fn render_svg(clip: &Clip, every: usize, half_span_m: f64) -> String {
    let every = every.max(1);
    let mut frames: Vec<usize> = (0..clip.frames.len()).step_by(every).collect();
    if clip.frames.len() > 1 && frames.last() != Some(&(clip.frames.len() - 1)) {
        frames.push(clip.frames.len() - 1);
    }
    let half_w = clip.lane_width_m / 2.0;
    let y_top = clip.lanes.iter().map(|l| l.y_center_m).fold(f64::MIN, f64::max) + half_w;
    let y_bottom = clip.lanes.iter().map(|l| l.y_center_m).fold(f64::MAX, f64::min) - half_w;
    let road_h = (y_top - y_bottom) * SCALE;
    let panel_h = road_h + CAPTION + 10.0;
    let width = 2.0 * half_span_m * SCALE;
    let header = 34.0;
    let height = header + panel_h * frames.len() as f64;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="sans-serif">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="4" y="14" font-size="13">{}</text><text x="4" y="29" font-size="11">{}</text>"#,
        escape(&clip.clip_id),
        escape(&describe(clip))
    );
    for (p, &f) in frames.iter().enumerate() {
        let top = header + p as f64 * panel_h;
        let frame = &clip.frames[f];
        let Some(ego) = frame.object(&clip.ego_id) else {
            continue;
        };
        let _ = writeln!(
            s,
            r#"<text x="4" y="{:.1}" font-size="11">frame {f}  t={:.2}s  ego {:.1} m/s</text>"#,
            top + 12.0,
            frame.t,
            ego.speed
        );
        let road_top = top + CAPTION;
        let _ = writeln!(
            s,
            r##"<rect x="0" y="{road_top:.1}" width="{width:.0}" height="{road_h:.1}" fill="#d9d9d9"/>"##
        );
        let to_px = |x: f64, y: f64| ((x - ego.x + half_span_m) * SCALE, road_top + (y_top - y) * SCALE);
        let mut lines: Vec<(f64, bool)> = clip
            .lanes
            .iter()
            .flat_map(|l| [l.y_center_m - half_w, l.y_center_m + half_w])
            .map(|y| (y, (y - y_top).abs() < 1e-6 || (y - y_bottom).abs() < 1e-6))
            .collect();
        lines.sort_by(|a, b| a.0.total_cmp(&b.0));
        lines.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-6);
        for (y, edge) in lines {
            let (_, py) = to_px(0.0, y);
            let dash = if edge { "" } else { r#" stroke-dasharray="18 18""# };
            let _ = writeln!(
                s,
                r#"<line x1="0" y1="{py:.1}" x2="{width:.0}" y2="{py:.1}" stroke="white" stroke-width="1.5"{dash}/>"#
            );
        }
        for o in &frame.objects {
            let (cx, cy) = to_px(o.x, o.y);
            let is_ego = o.id == clip.ego_id;
            let fill = match (is_ego, o.class) {
                (true, _) => "#d62728",
                (_, ObjectClass::Truck) => "#8c6d31",
                (_, ObjectClass::Motorcycle) => "#2ca02c",
                _ => "#1f77b4",
            };
            let (l, w) = (o.length * SCALE, o.width * SCALE);
            let _ = writeln!(
                s,
                r#"<g transform="translate({cx:.1} {cy:.1}) rotate({:.2})"><rect x="{:.1}" y="{:.1}" width="{l:.1}" height="{w:.1}" fill="{fill}" stroke="black" stroke-width="0.5"/><text x="0" y="3" font-size="8" text-anchor="middle" fill="white">{}</text></g>"#,
                -o.heading.to_degrees(),
                -l / 2.0,
                -w / 2.0,
                escape(&o.id)
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

/// One-line caption: label, ratings and the main metrics.
fn describe(clip: &Clip) -> String {
    let mut parts = Vec::new();
    if let Some(l) = clip.label {
        parts.push(format!("label {}", if l == 1 { "risky" } else { "safe" }));
    }
    if let Some(r) = &clip.ratings {
        parts.push(format!("ratings {r:?}"));
    }
    for (key, value) in clip.metrics.iter().flatten() {
        if [
            "min_ttc_s",
            "min_gap_m",
            "max_follower_decel_mps2",
            "collision",
            "scenario",
        ]
        .contains(&key.as_str())
        {
            parts.push(format!("{key} {value}"));
        }
    }
    parts.join("  ")
}

/// Escapes text for SVG.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
