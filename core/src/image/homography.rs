//! Plane-to-plane homographies: image pixels to ground metres (and back), from four point pairs.

use serde::{Deserialize, Serialize};

/// A 3×3 homography `H` mapping `[u, v, 1]` to `[X, Y, W]` (row-major, `H[2][2]` normalised to 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Homography {
    /// The matrix, row-major.
    pub matrix: [[f64; 3]; 3],
}

/// Why four point pairs give no homography.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HomographyError {
    /// A coordinate is NaN or infinite.
    #[error("point coordinates must be finite numbers")]
    NotFinite,
    /// Three of the points are collinear (or two coincide): the 8×8 system is singular.
    #[error("degenerate points: three of the four are (nearly) collinear or two coincide")]
    Degenerate,
}

impl Homography {
    /// The homography taking each `from[i]` to `to[i]` (direct linear transform with `h33 = 1`).
    pub fn from_points(from: &[[f64; 2]; 4], to: &[[f64; 2]; 4]) -> Result<Self, HomographyError> {
        if from.iter().chain(to).flatten().any(|v| !v.is_finite()) {
            return Err(HomographyError::NotFinite);
        }
        let mut a = [[0.0; 9]; 8];
        for (i, (&[x, y], &[u, v])) in from.iter().zip(to).enumerate() {
            a[2 * i] = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, u];
            a[2 * i + 1] = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, v];
        }
        let h = solve8(a).ok_or(HomographyError::Degenerate)?;
        let m = [[h[0], h[1], h[2]], [h[3], h[4], h[5]], [h[6], h[7], 1.0]];
        let result = Self { matrix: m };
        // Collinear input can leave a numerically solvable but useless system: check the fit.
        let scale = to.iter().flatten().fold(1.0_f64, |s, v| s.max(v.abs()));
        for (p, q) in from.iter().zip(to) {
            match result.apply(*p) {
                Some([x, y]) if (x - q[0]).abs() + (y - q[1]).abs() <= 1e-6 * scale => {}
                _ => return Err(HomographyError::Degenerate),
            }
        }
        Ok(result)
    }

    /// Maps a point; `None` where it maps to infinity (on the horizon line) or beyond.
    pub fn apply(&self, [x, y]: [f64; 2]) -> Option<[f64; 2]> {
        let m = &self.matrix;
        let w = m[2][0] * x + m[2][1] * y + m[2][2];
        if w.abs() < 1e-12 {
            return None;
        }
        let out = [
            (m[0][0] * x + m[0][1] * y + m[0][2]) / w,
            (m[1][0] * x + m[1][1] * y + m[1][2]) / w,
        ];
        out.iter().all(|v| v.is_finite()).then_some(out)
    }

    /// The sign of the homogeneous `w` of a point: points with `w <= 0` lie beyond the horizon.
    pub fn w(&self, [x, y]: [f64; 2]) -> f64 {
        let m = &self.matrix;
        m[2][0] * x + m[2][1] * y + m[2][2]
    }

    /// The inverse mapping, if the matrix is invertible.
    pub fn inverse(&self) -> Option<Self> {
        let m = &self.matrix;
        let cof = |r0: usize, r1: usize, c0: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
        let adj = [
            [cof(1, 2, 1, 2), -cof(0, 2, 1, 2), cof(0, 1, 1, 2)],
            [-cof(1, 2, 0, 2), cof(0, 2, 0, 2), -cof(0, 1, 0, 2)],
            [cof(1, 2, 0, 1), -cof(0, 2, 0, 1), cof(0, 1, 0, 1)],
        ];
        let det = m[0][0] * adj[0][0] + m[0][1] * adj[1][0] + m[0][2] * adj[2][0];
        if det.abs() < 1e-15 || adj[2][2].abs() < 1e-15 {
            return None;
        }
        let norm = adj[2][2];
        Some(Self {
            matrix: adj.map(|row| row.map(|v| v / norm)),
        })
    }
}

/// Solves the 8×8 system `[A | b]` by Gaussian elimination with partial pivoting.
fn solve8(mut a: [[f64; 9]; 8]) -> Option<[f64; 8]> {
    let scale = a.iter().flatten().fold(0.0_f64, |s, v| s.max(v.abs()));
    for col in 0..8 {
        let pivot = (col..8).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[pivot][col].abs() <= 1e-12 * scale.max(1.0) {
            return None;
        }
        a.swap(col, pivot);
        let pivot_row = a[col];
        for row in a.iter_mut().skip(col + 1) {
            let factor = row[col] / pivot_row[col];
            for (v, p) in row.iter_mut().zip(pivot_row).skip(col) {
                *v -= factor * p;
            }
        }
    }
    let mut x = [0.0; 8];
    for row in (0..8).rev() {
        let tail: f64 = (row + 1..8).map(|k| a[row][k] * x[k]).sum();
        x[row] = (a[row][8] - tail) / a[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}
