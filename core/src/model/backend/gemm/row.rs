//! One row times a matrix, the LSTM's hidden-state product at batch 1. gemm takes about 4 µs
//! for a 1×100×400 product here (10 G multiply-adds per second, against 25 G at 16 rows); on
//! x86-64 with AVX2 and FMA a kernel of fused multiply-adds, eight columns to a register, keeps
//! 64 columns in registers per pass over the matrix.

use super::{Strided, gemm_into};

/// `dst = row · matrix` for a row-major `matrix` of `row.len()` rows and `dst.len()` columns.
///
/// With AVX2 and FMA every output is one chain of fused multiply-adds over the row in order,
/// starting from zero (so the result does not depend on which columns share a register);
/// without them, gemm.
pub fn row_times_matrix(dst: &mut [f32], row: &[f32], matrix: &[f32]) {
    let (k, n) = (row.len(), dst.len());
    assert_eq!(matrix.len(), k * n, "a [{k}, {n}] matrix");
    #[cfg(target_arch = "x86_64")]
    if fma_available() {
        // SAFETY: the CPU has the two features the kernel is compiled for.
        unsafe { fma::row_times_matrix(dst, row, matrix) };
        return;
    }
    gemm_into(
        [1, n, k],
        (dst, n, false),
        Strided::rows(row, k),
        Strided::rows(matrix, n),
    );
}

/// Whether this CPU runs [`fma::row_times_matrix`].
#[cfg(target_arch = "x86_64")]
fn fma_available() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

#[cfg(target_arch = "x86_64")]
mod fma {
    use std::arch::x86_64::{
        __m256, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_set1_ps, _mm256_setzero_ps, _mm256_storeu_ps,
    };

    /// Lanes of one register.
    const LANES: usize = 8;
    /// Columns per pass over the matrix: eight accumulator registers.
    const TILE: usize = 8 * LANES;

    /// [`super::row_times_matrix`] with AVX2 and FMA; the caller checks the slices' shapes.
    #[target_feature(enable = "avx2,fma")]
    pub fn row_times_matrix(dst: &mut [f32], row: &[f32], matrix: &[f32]) {
        let n = dst.len();
        let mut start = 0;
        while start + TILE <= n {
            let mut acc = [_mm256_setzero_ps(); TILE / LANES];
            for (k, &x) in row.iter().enumerate() {
                let x = _mm256_set1_ps(x);
                let w: &[f32; TILE] = matrix[k * n + start..][..TILE].try_into().expect("a tile");
                for (lane, a) in acc.iter_mut().enumerate() {
                    *a = _mm256_fmadd_ps(x, load(&w[lane * LANES..]), *a);
                }
            }
            for (lane, a) in acc.iter().enumerate() {
                store(&mut dst[start + lane * LANES..], *a);
            }
            start += TILE;
        }
        while start + LANES <= n {
            let mut a = _mm256_setzero_ps();
            for (k, &x) in row.iter().enumerate() {
                a = _mm256_fmadd_ps(_mm256_set1_ps(x), load(&matrix[k * n + start..]), a);
            }
            store(&mut dst[start..], a);
            start += LANES;
        }
        for (j, out) in dst.iter_mut().enumerate().skip(start) {
            *out = row
                .iter()
                .enumerate()
                .fold(0.0, |a, (k, &x)| x.mul_add(matrix[k * n + j], a));
        }
    }

    /// The first eight values of `values`.
    #[target_feature(enable = "avx2,fma")]
    fn load(values: &[f32]) -> __m256 {
        let lanes: &[f32; LANES] = values[..LANES].try_into().expect("eight values");
        // SAFETY: `lanes` holds the eight values that an unaligned load reads.
        unsafe { _mm256_loadu_ps(lanes.as_ptr()) }
    }

    /// Writes `a` to the first eight values of `values`.
    #[target_feature(enable = "avx2,fma")]
    fn store(values: &mut [f32], a: __m256) {
        let lanes: &mut [f32; LANES] = (&mut values[..LANES]).try_into().expect("eight values");
        // SAFETY: `lanes` holds the eight values that an unaligned store writes.
        unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), a) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values in [-1, 1) from a fixed linear congruential sequence.
    fn values(len: usize, seed: u32) -> Vec<f32> {
        let mut s = seed;
        (0..len)
            .map(|_| {
                s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (s >> 8) as f32 / (1 << 23) as f32 - 1.0
            })
            .collect()
    }

    /// Full tiles, a register's worth and single columns (100 × 64·6 + 8 + 3), against gemm;
    /// where the kernel runs, also against each output's multiply-add chain, exactly.
    #[test]
    fn one_row_products_match_gemm_and_the_multiply_add_chain() {
        for (k, n) in [(100, 400), (100, 64 * 6 + 8 + 3), (7, 5), (3, 64)] {
            let (row, matrix) = (values(k, 1), values(k * n, 2));
            let mut got = vec![f32::NAN; n];
            row_times_matrix(&mut got, &row, &matrix);
            let mut want = vec![0.0; n];
            gemm_into(
                [1, n, k],
                (&mut want, n, false),
                Strided::rows(&row, k),
                Strided::rows(&matrix, n),
            );
            for (j, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!((g - w).abs() < 1e-5, "[{k}, {n}] column {j}: {g} vs {w}");
            }
            #[cfg(target_arch = "x86_64")]
            if fma_available() {
                let chain: Vec<f32> = (0..n)
                    .map(|j| (0..k).fold(0.0f32, |a, i| row[i].mul_add(matrix[i * n + j], a)))
                    .collect();
                assert_eq!(got, chain, "[{k}, {n}]");
            }
        }
    }
}
