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
