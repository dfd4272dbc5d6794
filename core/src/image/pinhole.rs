//! A pinhole dash-cam over a flat road: projection of ground-frame points and back-projection of
//! pixels onto the road plane.
//!
//! Ground frame: origin on the road below the camera, `X` forward, `Y` left, `Z` up (metres).
//! Image: `u` right, `v` down (pixels). The camera has no roll or yaw; `pitch` tilts it down.

use serde::{Deserialize, Serialize};

/// Intrinsics and mounting of a pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pinhole {
    /// Focal length in pixels.
    pub focal_px: f64,
    /// Principal point, horizontal (pixels).
    pub cx: f64,
    /// Principal point, vertical (pixels).
    pub cy: f64,
    /// Height of the optical centre above the road in metres.
    pub height_m: f64,
    /// Downward tilt of the optical axis in degrees (0 = parallel to the road).
    pub pitch_deg: f64,
}

impl Pinhole {
    /// The camera axes (right, down, forward) in ground coordinates.
    fn axes(&self) -> [[f64; 3]; 3] {
        let (s, c) = self.pitch_deg.to_radians().sin_cos();
        [[0.0, -1.0, 0.0], [-s, 0.0, -c], [c, 0.0, -s]]
    }

    /// Projects the ground-frame point (`x`, `y`, `z`); `None` unless it is in front of the camera.
    pub fn project(&self, [x, y, z]: [f64; 3]) -> Option<[f64; 2]> {
        let d = [x, y, z - self.height_m];
        let dot = |a: [f64; 3]| a[0] * d[0] + a[1] * d[1] + a[2] * d[2];
        let [right, down, forward] = self.axes().map(dot);
        (forward > 1e-6).then(|| {
            [
                self.cx + self.focal_px * right / forward,
                self.cy + self.focal_px * down / forward,
            ]
        })
    }

    /// The road point (`X`, `Y`) seen at pixel (`u`, `v`); `None` at or above the horizon.
    pub fn ground_point(&self, [u, v]: [f64; 2]) -> Option<[f64; 2]> {
        let [a, b, c] = self.axes();
        let (du, dv) = ((u - self.cx) / self.focal_px, (v - self.cy) / self.focal_px);
        let ray: [f64; 3] = std::array::from_fn(|i| a[i] * du + b[i] * dv + c[i]);
        if ray[2] >= -1e-9 {
            return None;
        }
        let t = self.height_m / -ray[2];
        Some([t * ray[0], t * ray[1]])
    }

    /// Whether every number is finite and focal length and height are positive.
    pub fn is_usable(&self) -> bool {
        let all = [self.focal_px, self.cx, self.cy, self.height_m, self.pitch_deg];
        all.iter().all(|v| v.is_finite()) && self.focal_px > 0.0 && self.height_m > 0.0 && self.pitch_deg.abs() < 89.0
    }
}
