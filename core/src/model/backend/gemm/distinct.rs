//! Products that compute each distinct row of the left operand once. In inference the MR-GCN's
//! rows repeat a lot: a node's embedding depends only on its neighbourhood, and the lanes, the
//! road and vehicles in the same relations look alike in every frame (in the bundled sample
//! clip 71 of layer 2's 154 relation rows are distinct, in the benchmark clip 38 of 86).

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hash, Hasher};

use super::{Strided, gemm_into};

/// Products with fewer columns on either side are computed row by row as they are: finding the
/// repeats would cost more than the products (and gemm's kernels for one output column depend
/// on the row count, so their values would change by float rounding).
const MIN_WIDTH: usize = 32;

/// `dst = lhs · rhs` for a row-major `lhs` (`[m, k]`), `rhs` (`[k, n]`) and a row-major `dst`
/// (`[m, n]`, `n` values per row), with every distinct row of `lhs` (by its bits) multiplied
/// once and its product copied to the rows that repeat it (for `k` and `n` of at least
/// [`MIN_WIDTH`]).
pub fn gemm_distinct_rows([m, n, k]: [usize; 3], dst: &mut [f32], lhs: &[f32], rhs: Strided) {
    let rows = &lhs[..m * k];
    let every_row = |dst: &mut [f32]| gemm_into([m, n, k], (dst, n, false), Strided::rows(rows, k), rhs);
    if k < MIN_WIDTH || n < MIN_WIDTH {
        return every_row(dst);
    }
    let (first, of_row) = distinct_rows(rows, k);
    if first.len() == m {
        return every_row(dst);
    }
    let mut compact = Vec::with_capacity(first.len() * k);
    for &row in &first {
        compact.extend_from_slice(&rows[row * k..][..k]);
    }
    let mut products = vec![0.0; first.len() * n];
    gemm_into(
        [first.len(), n, k],
        (&mut products, n, false),
        Strided::rows(&compact, k),
        rhs,
    );
    for (out, &distinct) in dst.chunks_exact_mut(n).zip(&of_row) {
        out.copy_from_slice(&products[distinct * n..][..n]);
    }
}

/// The first row of every distinct row of `rows` (`width` values each, compared by their bits)
/// in order, and every row's index among them.
fn distinct_rows(rows: &[f32], width: usize) -> (Vec<usize>, Vec<usize>) {
    let mut index: HashMap<Bits, usize, BuildHasherDefault<Spread>> = HashMap::default();
    let mut first = Vec::new();
    let of_row = rows
        .chunks_exact(width)
        .enumerate()
        .map(|(row, values)| {
            *index.entry(Bits(values)).or_insert_with(|| {
                first.push(row);
                first.len() - 1
            })
        })
        .collect();
    (first, of_row)
}

/// A row compared and hashed by the bits of its values (so `-0.0` and `0.0` differ, and a NaN
/// equals itself). Both loops run without early exits, so the compiler can vectorise them.
struct Bits<'a>(&'a [f32]);

impl PartialEq for Bits<'_> {
    fn eq(&self, other: &Self) -> bool {
        let differing = self
            .0
            .iter()
            .zip(other.0)
            .fold(0, |acc, (a, b)| acc | (a.to_bits() ^ b.to_bits()));
        self.0.len() == other.0.len() && differing == 0
    }
}

impl Eq for Bits<'_> {}

impl Hash for Bits<'_> {
    /// Eight interleaved polynomial sums of the bits (independent lanes, so they vectorise),
    /// then the lanes and the remainder folded in turn.
    fn hash<H: Hasher>(&self, state: &mut H) {
        const LANES: usize = 8;
        let mut lanes = [0u32; LANES];
        let mut chunks = self.0.chunks_exact(LANES);
        for chunk in &mut chunks {
            for (lane, value) in lanes.iter_mut().zip(chunk) {
                *lane = lane.wrapping_mul(0x0100_0193).wrapping_add(value.to_bits());
            }
        }
        let rest = chunks.remainder().iter().map(|value| value.to_bits());
        let folded = lanes
            .into_iter()
            .chain(rest)
            .fold(0u32, |acc, bits| acc.wrapping_mul(0x9E37_79B1).wrapping_add(bits));
        state.write_u32(folded);
    }
}

/// A hasher for one `u32` that spreads it over 64 bits with one multiply (the rows' sums are
/// already mixed; SipHash cost more than the sums).
#[derive(Default)]
struct Spread(u64);

impl Hasher for Spread {
    fn write(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            self.write_u32(u32::from(byte));
        }
    }

    fn write_u32(&mut self, value: u32) {
        self.0 = (self.0 ^ u64::from(value)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }

    fn finish(&self) -> u64 {
        self.0 ^ (self.0 >> 29)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows 0, 2 and 4 repeat; row 3 differs from row 1 only in a zero's sign.
    const ROWS: [[f32; 3]; 5] = [
        [1.0, 2.0, 3.0],
        [0.0, 1.0, -1.0],
        [1.0, 2.0, 3.0],
        [-0.0, 1.0, -1.0],
        [1.0, 2.0, 3.0],
    ];

    #[test]
    fn repeated_rows_are_found_by_their_bits() {
        let flat: Vec<f32> = ROWS.iter().flatten().copied().collect();
        let (first, of_row) = distinct_rows(&flat, 3);
        assert_eq!(first, vec![0, 1, 3]);
        assert_eq!(of_row, vec![0, 1, 0, 2, 0]);
    }

    /// The product of the distinct rows, copied, is gemm's product of every row: bit for bit with
    /// seven distinct rows, to float rounding with one (gemm may take another kernel for fewer
    /// rows, such as a vector product for one).
    #[test]
    fn the_product_is_every_rows_product() {
        let (m, n, k) = (40, 37, 100);
        let distinct: Vec<f32> = (0..7 * k).map(|i| ((i * 7919) % 211) as f32 / 50.0 - 2.0).collect();
        let rhs: Vec<f32> = (0..k * n).map(|i| ((i * 104_729) % 97) as f32 / 30.0 - 1.5).collect();
        for (kinds, exact) in [(7, true), (1, false)] {
            let lhs: Vec<f32> = (0..m)
                .flat_map(|row| &distinct[(row * row % kinds) * k..][..k])
                .copied()
                .collect();
            let mut want = vec![0.0; m * n];
            gemm_into(
                [m, n, k],
                (&mut want, n, false),
                Strided::rows(&lhs, k),
                Strided::rows(&rhs, n),
            );
            let mut got = vec![f32::NAN; m * n];
            gemm_distinct_rows([m, n, k], &mut got, &lhs, Strided::rows(&rhs, n));
            assert!(want.iter().any(|v| v.abs() > 1.0));
            for (g, w) in got.iter().zip(&want) {
                match exact {
                    true => assert_eq!(g.to_bits(), w.to_bits(), "{kinds} distinct rows: {g} against {w}"),
                    false => assert!(
                        (g - w).abs() <= 1e-6 * w.abs().max(1.0),
                        "{kinds} distinct row: {g} against {w}"
                    ),
                }
            }
        }
    }
}
