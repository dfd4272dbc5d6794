//! Matrix products on row-major `f32` slices by gemm, the kernels burn-flex itself calls, for
//! the Flex side of the model's backend extensions: strided operands, so transposes cost no
//! copies, and products that accumulate into a slice of a larger output.

/// A matrix in a slice: element `(i, j)` at `i * row_stride + j * col_stride`.
#[derive(Clone, Copy)]
pub struct Strided<'a> {
    values: &'a [f32],
    row_stride: usize,
    col_stride: usize,
}

impl<'a> Strided<'a> {
    /// Row-major with `width` values per row.
    pub fn rows(values: &'a [f32], width: usize) -> Self {
        Self {
            values,
            row_stride: width,
            col_stride: 1,
        }
    }

    /// The transpose of a row-major matrix with `width` values per row (for the backward pass).
    #[cfg(feature = "train")]
    pub fn transposed(values: &'a [f32], width: usize) -> Self {
        Self {
            values,
            row_stride: 1,
            col_stride: width,
        }
    }

    /// Whether an `[m, n]` matrix fits in the slice.
    fn fits(&self, [m, n]: [usize; 2]) -> bool {
        m == 0 || n == 0 || (m - 1) * self.row_stride + (n - 1) * self.col_stride < self.values.len()
    }
}

/// `dst = lhs · rhs` (or `dst += lhs · rhs` when `accumulate`) for `lhs` `[m, k]`, `rhs` `[k, n]`
/// and a row-major `dst` `[m, n]` of `dst_width` values per row, by gemm (burn-flex's own matrix
/// kernels), on this thread.
pub fn gemm_into(
    [m, n, k]: [usize; 3],
    (dst, dst_width, accumulate): (&mut [f32], usize, bool),
    lhs: Strided,
    rhs: Strided,
) {
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        // An empty sum: gemm is not asked to decide what that writes.
        if !accumulate {
            dst.chunks_mut(dst_width).take(m).for_each(|row| row[..n].fill(0.0));
        }
        return;
    }
    assert!(
        lhs.fits([m, k]) && rhs.fits([k, n]) && Strided::rows(dst, dst_width).fits([m, n]),
        "gemm operands out of bounds"
    );
    let stride = |s: usize| isize::try_from(s).expect("a stride that fits isize");
    // SAFETY: the assert above keeps every element gemm reads or writes inside its slice, `dst`
    // is borrowed mutably and so overlaps neither operand, and no other thread is involved.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            stride(dst_width),
            accumulate,
            lhs.values.as_ptr(),
            stride(lhs.col_stride),
            stride(lhs.row_stride),
            rhs.values.as_ptr(),
            stride(rhs.col_stride),
            stride(rhs.row_stride),
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A strided product into a slice of a wider output, accumulated, and an empty sum.
    #[test]
    fn products_land_in_their_rows() {
        let lhs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]; // [2, 3]
        let rhs = [1.0, 0.0, 0.0, 1.0, 1.0, 1.0]; // [3, 2]
        let mut dst = [9.0; 6]; // [2, 3], the product in its first two columns
        gemm_into(
            [2, 2, 3],
            (&mut dst, 3, false),
            Strided::rows(&lhs, 3),
            Strided::rows(&rhs, 2),
        );
        assert_eq!(dst, [4.0, 5.0, 9.0, 10.0, 11.0, 9.0]);
        gemm_into(
            [2, 2, 3],
            (&mut dst, 3, true),
            Strided::rows(&lhs, 3),
            Strided::rows(&rhs, 2),
        );
        assert_eq!(dst, [8.0, 10.0, 9.0, 20.0, 22.0, 9.0]);
        gemm_into(
            [2, 2, 0],
            (&mut dst, 3, false),
            Strided::rows(&[], 0),
            Strided::rows(&[], 2),
        );
        assert_eq!(dst, [0.0, 0.0, 9.0, 0.0, 0.0, 9.0]);
    }

    /// A transposed operand reads the same matrix as its row-major twin.
    #[cfg(feature = "train")]
    #[test]
    fn a_transposed_operand_is_read_in_place() {
        let (lhs, lhs_t) = ([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [1.0, 4.0, 2.0, 5.0, 3.0, 6.0]);
        let rhs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let (mut want, mut got) = ([0.0; 4], [0.0; 4]);
        gemm_into(
            [2, 2, 3],
            (&mut want, 2, false),
            Strided::rows(&lhs, 3),
            Strided::rows(&rhs, 2),
        );
        gemm_into(
            [2, 2, 3],
            (&mut got, 2, false),
            Strided::transposed(&lhs_t, 2),
            Strided::rows(&rhs, 2),
        );
        assert_eq!(got, want);
        assert_eq!(want, [22.0, 28.0, 49.0, 64.0]);
    }
}
