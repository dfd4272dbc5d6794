//! Deterministic numerics: a seeded RNG and libm-free helpers.
//!
//! Everything the simulator computes uses only `+ - * /`, `sqrt` and `round`, which IEEE 754
//! defines exactly, so the same seed gives the same bits on every platform. No `exp`, `ln`,
//! `sin` or `atan` from the platform's libm is used on the simulation path.

use chacha20::ChaCha8Rng;
use rand::{Rng, SeedableRng};

/// SplitMix64 finaliser: a strong 64-bit mix used to derive independent seeds.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seeded random source of one clip (or one rater panel).
pub struct SimRng(ChaCha8Rng);

impl SimRng {
    /// A generator for `(seed, index, stream)`: independent for every triple.
    pub fn new(seed: u64, index: u64, stream: u64) -> Self {
        let key = mix64(mix64(seed ^ 0x5CE9_E215) ^ mix64(index.wrapping_add(stream << 48)));
        Self(ChaCha8Rng::seed_from_u64(key))
    }

    /// Uniform in [0, 1), 53 random bits.
    pub fn unit(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// Uniform integer in 0..n (n > 0).
    pub fn index(&mut self, n: usize) -> usize {
        ((self.unit() * n as f64) as usize).min(n - 1)
    }

    /// Approximately standard normal: Irwin–Hall sum of 12 uniforms minus 6 (|z| <= 6).
    pub fn normal(&mut self) -> f64 {
        (0..12).map(|_| self.unit()).sum::<f64>() - 6.0
    }

    /// Index drawn with probability proportional to `weights`.
    pub fn weighted(&mut self, weights: &[f64]) -> usize {
        let total: f64 = weights.iter().sum();
        let mut u = self.unit() * total;
        for (i, w) in weights.iter().enumerate() {
            if u < *w {
                return i;
            }
            u -= w;
        }
        weights.len() - 1
    }
}

/// `value` rounded to `1/per_unit` (e.g. 1000.0 for millimetres): the f64 nearest to that
/// decimal, so it prints short; negative zero is normalised to zero.
pub fn round_to(value: f64, per_unit: f64) -> f64 {
    (value * per_unit).round() / per_unit + 0.0
}

/// `value` clamped to [0, 1].
pub fn unit_clamp(value: f64) -> f64 {
    value.clamp(0.0, 1.0)
}

/// Arc tangent without libm: two half-angle reductions, then an odd Taylor polynomial.
/// Absolute error below 1e-9 for every finite input.
pub fn atan(z: f64) -> f64 {
    if z.abs() > 1.0 {
        let half_pi = core::f64::consts::FRAC_PI_2;
        return z.signum() * half_pi - atan(1.0 / z);
    }
    // atan(z) = 2 atan(z / (1 + sqrt(1 + z^2))), applied twice: |w| <= tan(pi/16) ~ 0.199.
    let w1 = z / (1.0 + (1.0 + z * z).sqrt());
    let w = w1 / (1.0 + (1.0 + w1 * w1).sqrt());
    let w2 = w * w;
    let mut term = w;
    let mut sum = 0.0;
    for k in 0..12 {
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        sum += sign * term / (2 * k + 1) as f64;
        term *= w2;
    }
    4.0 * sum
}

/// A quintic y(u) on u in [0, 1] fixed by value, slope and curvature at both ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    c: [f64; 6],
}

impl Quintic {
    /// From y(0)=y0, y'(0)=d0, y''(0)=a0 to y(1)=y1 with y'(1)=y''(1)=0.
    /// With d0 = a0 = 0 this is the minimum-jerk profile 10u³ − 15u⁴ + 6u⁵.
    pub fn to_rest(y0: f64, d0: f64, a0: f64, y1: f64) -> Self {
        let (c0, c1, c2) = (y0, d0, a0 / 2.0);
        let h = y1 - c0 - c1 - c2;
        let p = -(c1 + 2.0 * c2);
        let q = -2.0 * c2;
        let c5 = (q - 6.0 * p + 12.0 * h) / 2.0;
        let c4 = p - 3.0 * h - 2.0 * c5;
        let c3 = h - c4 - c5;
        Self {
            c: [c0, c1, c2, c3, c4, c5],
        }
    }

    /// y(u).
    pub fn value(&self, u: f64) -> f64 {
        self.c.iter().rev().fold(0.0, |acc, c| acc * u + c)
    }

    /// dy/du.
    pub fn slope(&self, u: f64) -> f64 {
        let c = &self.c;
        c[1] + u * (2.0 * c[2] + u * (3.0 * c[3] + u * (4.0 * c[4] + u * 5.0 * c[5])))
    }

    /// d²y/du².
    pub fn curvature(&self, u: f64) -> f64 {
        let c = &self.c;
        2.0 * c[2] + u * (6.0 * c[3] + u * (12.0 * c[4] + u * 20.0 * c[5]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atan_matches_std_closely() {
        for i in -400..=400 {
            let z = i as f64 * 0.025;
            assert!((atan(z) - z.atan()).abs() < 1e-9, "z={z}");
        }
    }

    #[test]
    fn quintic_meets_its_boundary_conditions() {
        let q = Quintic::to_rest(1.0, 0.5, -0.2, 4.5);
        assert!((q.value(0.0) - 1.0).abs() < 1e-12);
        assert!((q.slope(0.0) - 0.5).abs() < 1e-12);
        assert!((q.curvature(0.0) + 0.2).abs() < 1e-12);
        assert!((q.value(1.0) - 4.5).abs() < 1e-12);
        assert!(q.slope(1.0).abs() < 1e-12 && q.curvature(1.0).abs() < 1e-12);
        let mj = Quintic::to_rest(0.0, 0.0, 0.0, 1.0);
        assert!((mj.value(0.5) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn rng_is_reproducible_and_streams_differ() {
        let a: Vec<f64> = (0..5).map(|_| SimRng::new(7, 3, 0).unit()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(SimRng::new(7, 3, 0).unit(), SimRng::new(7, 3, 1).unit());
        assert_ne!(SimRng::new(7, 3, 0).unit(), SimRng::new(7, 4, 0).unit());
    }
}
