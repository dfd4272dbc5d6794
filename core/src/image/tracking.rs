//! Frame-to-frame association of ground points when the detector gives no track ids: greedy
//! nearest-neighbour matching against constant-velocity predictions, within a gating distance.

use crate::clip::ObjectClass;

/// Settings of the tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerConfig {
    /// A detection further than this (metres) from a track's prediction never joins it.
    pub gate_m: f64,
    /// A track unmatched for more than this many frames is closed.
    pub max_missed: usize,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            gate_m: 4.0,
            max_missed: 2,
        }
    }
}

/// A live track: where it was last seen and how it moved per frame.
struct Track {
    class: ObjectClass,
    last_frame: usize,
    position: [f64; 2],
    velocity: [f64; 2],
}

impl Track {
    /// Where the track should be at `frame`.
    fn predict(&self, frame: usize) -> [f64; 2] {
        let steps = (frame - self.last_frame) as f64;
        [
            self.position[0] + self.velocity[0] * steps,
            self.position[1] + self.velocity[1] * steps,
        ]
    }
}

/// Gives every detection a track number: `frames[f][i]` is (position, class) of detection `i` of
/// frame `f`; the result has the same shape. Tracks are numbered from 0 in order of appearance.
pub fn assign_tracks(frames: &[Vec<([f64; 2], ObjectClass)>], config: &TrackerConfig) -> Vec<Vec<usize>> {
    let mut tracks: Vec<Track> = Vec::new();
    let mut result = Vec::with_capacity(frames.len());
    for (f, detections) in frames.iter().enumerate() {
        let mut pairs = Vec::new();
        for (t, track) in tracks.iter().enumerate() {
            if f - track.last_frame > config.max_missed + 1 {
                continue;
            }
            let [px, py] = track.predict(f);
            for (d, &([x, y], class)) in detections.iter().enumerate() {
                let dist = (x - px).hypot(y - py);
                if class == track.class && dist <= config.gate_m {
                    pairs.push((dist, t, d));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut assigned: Vec<Option<usize>> = vec![None; detections.len()];
        let mut used = vec![false; tracks.len()];
        for (_, t, d) in pairs {
            if used[t] || assigned[d].is_some() {
                continue;
            }
            used[t] = true;
            assigned[d] = Some(t);
            let track = &mut tracks[t];
            let steps = (f - track.last_frame) as f64;
            let position = detections[d].0;
            track.velocity = [
                (position[0] - track.position[0]) / steps,
                (position[1] - track.position[1]) / steps,
            ];
            track.position = position;
            track.last_frame = f;
        }
        let ids = assigned
            .into_iter()
            .zip(detections)
            .map(|(slot, &(position, class))| {
                slot.unwrap_or_else(|| {
                    tracks.push(Track {
                        class,
                        last_frame: f,
                        position,
                        velocity: [0.0, 0.0],
                    });
                    tracks.len() - 1
                })
            })
            .collect();
        result.push(ids);
    }
    result
}
