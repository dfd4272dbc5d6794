//! The MR-GCN's per-relation transform as one burn backend extension operation: every block of
//! `block_size` rows of `x` times the matrix of its relation. The tensor operations copy one
//! `[d_in, d_out]` matrix per block (a select) for a batched matmul, and under autodiff sum one
//! gradient matrix per block back into the relations (a scatter). On Flex (burn's CPU backend,
//! also in the browser's CPU module) the blocks of one relation are consecutive, so every run of
//! them is one gemm call against the relation's matrix where it lies, and the backward pass
//! (`block_matmul/autodiff.rs`) is two gemm calls per run with no copies; the padding rows of a
//! relation's last block are skipped. On every other backend it runs the tensor operations (the
//! trait's default body).

use burn::backend::flex::FlexTensor;
use burn::backend::{
    Backend, DType, Dispatch, Flex, TensorMetadata, backend_extension,
    tensor::{FloatTensor, IntTensor},
};
use burn::prelude::*;

use super::contiguous_f32;
use super::gemm::{Strided, gemm_into};

#[cfg(feature = "train")]
mod autodiff;

/// Backends that can multiply row blocks by per-block relation matrices in one operation.
#[backend_extension(Flex, Cube: cfg(feature = "wgpu"), Autodiff: cfg(feature = "train"))]
pub trait BlockMatmulBackend: Backend {
    /// `[blocks * block_size, d_out]`: rows `b * block_size ..` of `x` (`[blocks * block_size,
    /// d_in]`) times `weights[relation[b]]` (`weights`: `[R, d_in, d_out]`, `relation`:
    /// `[blocks]`). Only the first `fill[b]` rows of block `b` hold values (`fill`: `[blocks]`);
    /// the rest must be zero rows, whose products are zero rows and whose gradient is not used.
    fn block_matmul(
        x: FloatTensor<Self>,
        weights: FloatTensor<Self>,
        relation: IntTensor<Self>,
        fill: IntTensor<Self>,
        block_size: usize,
    ) -> FloatTensor<Self> {
        // The tensor operations multiply the zero padding rows too, so they need no fill.
        let _ = fill;
        composed::<Self>(x, weights, relation, block_size)
    }
}

/// The operation from burn's tensor operations: the reference, and every non-Flex backend.
fn composed<B: Backend>(
    x: FloatTensor<B>,
    weights: FloatTensor<B>,
    relation: IntTensor<B>,
    block_size: usize,
) -> FloatTensor<B> {
    let ([rows, d_in], d_out) = ([x.shape()[0], x.shape()[1]], weights.shape()[2]);
    let blocks = rows / block_size;
    let x = B::float_reshape(x, [blocks, block_size, d_in].into());
    let per_block = B::float_select(weights, 0, relation);
    B::float_reshape(B::float_matmul(x, per_block), [rows, d_out].into())
}

impl BlockMatmulBackend for Flex {
    fn block_matmul(
        x: FlexTensor,
        weights: FlexTensor,
        relation: FlexTensor,
        fill: FlexTensor,
        block_size: usize,
    ) -> FlexTensor {
        let (Some(x), Some(weights)) = (contiguous_f32(x.clone()), contiguous_f32(weights.clone())) else {
            return composed::<Flex>(x, weights, relation, block_size);
        };
        match FlexOperands::new(&x, &weights, (&relation, &fill), block_size) {
            Some(operands) => operands.forward(),
            None => composed::<Flex>(x, weights, relation, block_size),
        }
    }
}

#[cfg(feature = "wgpu")]
impl BlockMatmulBackend for burn::backend::Cube {}

#[cfg(all(feature = "train", feature = "wgpu"))]
impl<C: burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy> BlockMatmulBackend
    for burn::backend::Autodiff<burn::backend::Cube, C>
{
}

/// A run of consecutive blocks of one relation, all but the last full: `rows` rows with values
/// from row `start`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Run {
    relation: usize,
    start: usize,
    rows: usize,
}

/// The operands of the operation on Flex, as row-major `f32` values, and its runs of blocks.
struct FlexOperands<'a> {
    x: &'a [f32],
    weights: &'a [f32],
    runs: Vec<Run>,
    rows: usize,
    d_in: usize,
    d_out: usize,
}

impl<'a> FlexOperands<'a> {
    /// The operands, for contiguous `f32` values and `i64` or `i32` relations and fills; `None`
    /// for any other kind of input (the caller then composes the operation).
    fn new(
        x: &'a FlexTensor,
        weights: &'a FlexTensor,
        (relation, fill): (&FlexTensor, &FlexTensor),
        block_size: usize,
    ) -> Option<Self> {
        let (values, matrices) = (x.as_slice::<f32>()?, weights.as_slice::<f32>()?);
        let [relations, d_in, d_out] = [weights.shape()[0], weights.shape()[1], weights.shape()[2]];
        let (relation, fill) = (indices(relation)?, indices(fill)?);
        assert_eq!(relation.len(), fill.len(), "one fill per block");
        assert!(
            relation.iter().all(|&r| r < relations) && fill.iter().all(|&f| f <= block_size),
            "a block's relation or fill is out of range"
        );
        let rows = relation.len() * block_size;
        assert_eq!(x.shape().dims::<2>(), [rows, d_in], "one block of rows per relation id");
        Some(Self {
            x: values,
            weights: matrices,
            runs: runs(&relation, &fill, block_size),
            rows,
            d_in,
            d_out,
        })
    }

    /// The product, `[rows, d_out]`.
    fn forward(&self) -> FlexTensor {
        let (rows, d_in, d_out) = (self.rows, self.d_in, self.d_out);
        let mut out = vec![0.0; rows * d_out];
        for run in &self.runs {
            let (x, matrix) = (
                &self.x[run.start * d_in..],
                Strided::rows(self.matrix(run.relation), d_out),
            );
            let dst = &mut out[run.start * d_out..];
            gemm_into(
                [run.rows, d_out, d_in],
                (dst, d_out, false),
                Strided::rows(x, d_in),
                matrix,
            );
        }
        FlexTensor::from_data(TensorData::new(out, [rows, d_out]))
    }

    /// The values of relation `r`'s matrix onwards.
    fn matrix(&self, r: usize) -> &'a [f32] {
        &self.weights[r * self.d_in * self.d_out..]
    }
}

/// The values of an `i64` or `i32` index tensor; `None` for another type or a negative value.
fn indices(t: &FlexTensor) -> Option<Vec<usize>> {
    match t.dtype() {
        DType::I64 => t.as_slice::<i64>()?.iter().map(|&i| usize::try_from(i).ok()).collect(),
        DType::I32 => t.as_slice::<i32>()?.iter().map(|&i| usize::try_from(i).ok()).collect(),
        _ => None,
    }
}

/// The runs of consecutive blocks of one `relation` id, `block_size` rows per block of which
/// the first `fill` hold values; a block after a partly filled one starts a new run.
fn runs(relation: &[usize], fill: &[usize], block_size: usize) -> Vec<Run> {
    let mut runs: Vec<Run> = Vec::new();
    for (b, (&relation, &rows)) in relation.iter().zip(fill).enumerate() {
        let start = b * block_size;
        match runs.last_mut() {
            Some(run) if run.relation == relation && run.start + run.rows == start => run.rows += rows,
            _ => runs.push(Run { relation, start, rows }),
        }
    }
    runs
}

/// Rows `b * block_size ..` of `x` (`[blocks * block_size, d_in]`) times `weights[relation[b]]`,
/// of which the first `fill[b]` hold values (see [`BlockMatmulBackend::block_matmul`]), on any
/// device.
pub fn block_matmul(
    x: Tensor<2>,
    weights: Tensor<3>,
    (relation, fill): (Tensor<1, Int>, Tensor<1, Int>),
    block_size: usize,
) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as BlockMatmulBackend>::block_matmul(
        x.into_dispatch(),
        weights.into_dispatch(),
        relation.into_dispatch(),
        fill.into_dispatch(),
        block_size,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::device;
    use burn::tensor::Distribution;

    /// Relations and fills of five blocks of three rows: relation 2 twice (the second block with
    /// one padding row), then 0, then 2 again with two padding rows, then 1 (relation 3 unused).
    const RELATION: [i64; 5] = [2, 2, 0, 2, 1];
    const FILL: [i64; 5] = [3, 2, 3, 1, 3];
    /// The padding rows of those blocks.
    const PADDING: [usize; 3] = [5, 10, 11];

    /// Rows with zero padding rows, four relation matrices, and the blocks' relations and fills.
    fn operands(device: &Device) -> (Tensor<2>, Tensor<3>, (Tensor<1, Int>, Tensor<1, Int>)) {
        let x = Tensor::<2>::random([15, 7], Distribution::Normal(0.0, 1.0), device);
        let valued: Vec<f32> = (0..15)
            .map(|row| f32::from(u8::from(!PADDING.contains(&row))))
            .collect();
        let x = x * Tensor::<2>::from_data(TensorData::new(valued, [15, 1]), device);
        let weights = Tensor::<3>::random([4, 7, 5], Distribution::Normal(0.0, 1.0), device);
        let ints = |v: [i64; 5]| Tensor::<1, Int>::from_data(TensorData::new(v.to_vec(), [5]), device);
        (x, weights, (ints(RELATION), ints(FILL)))
    }

    fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().expect("floats")
    }

    /// `got` equals `want` to float rounding, and is not all zero.
    fn assert_close(got: &[f32], want: &[f32], what: &str) {
        assert_eq!(got.len(), want.len(), "{what}");
        assert!(want.iter().any(|v| v.abs() > 0.1), "{what}: not all near zero");
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() <= 1e-5 * w.abs().max(1.0), "{what}: {g} against {w}");
        }
    }

    /// Runs join full blocks of one relation, end at padding, and skip it.
    #[test]
    fn runs_join_consecutive_blocks_of_one_relation() {
        let run = |relation, start, rows| Run { relation, start, rows };
        let got = runs(&[2, 2, 0, 2, 1], &[3, 2, 3, 1, 3], 3);
        assert_eq!(got, vec![run(2, 0, 5), run(0, 6, 3), run(2, 9, 1), run(1, 12, 3)]);
        let after_padding = runs(&[4, 4, 4], &[3, 1, 3], 3);
        assert_eq!(after_padding, vec![run(4, 0, 4), run(4, 6, 3)]);
        assert!(runs(&[], &[], 3).is_empty());
    }

    /// The runs of gemm calls give the select and batched matmul's product, zero in the padding.
    #[test]
    fn the_runs_match_the_composed_operations() {
        let device = device::seeded(device::inference_device(), 3);
        let (x, weights, blocks) = operands(&device);
        let got = values(block_matmul(x.clone(), weights.clone(), blocks.clone(), 3));
        let want = composed::<Dispatch>(x.into_dispatch(), weights.into_dispatch(), blocks.0.into_dispatch(), 3);
        assert_close(&got, &values(Tensor::<2>::from_dispatch(want)), "product");
        assert!(PADDING.iter().all(|&row| got[row * 5..][..5].iter().all(|&v| v == 0.0)));
    }

    /// On the training device, the backward pass gives the tensor operations' gradients of the
    /// weights (zero for the unused relation) and of the rows that hold values.
    #[cfg(feature = "train")]
    #[test]
    fn the_backward_pass_gives_the_composed_gradients() {
        let device = device::seeded(device::training_device(), 5);
        let (x, weights, blocks) = operands(&device);
        let (x, weights) = (x.require_grad(), weights.require_grad());
        let probe = Tensor::<2>::random([15, 5], Distribution::Normal(0.0, 1.0), &*device);
        let fused = (block_matmul(x.clone(), weights.clone(), blocks.clone(), 3) * probe.clone())
            .sum()
            .backward();
        let composed = composed::<Dispatch>(
            x.clone().into_dispatch(),
            weights.clone().into_dispatch(),
            blocks.0.into_dispatch(),
            3,
        );
        let reference = (Tensor::<2>::from_dispatch(composed) * probe).sum().backward();
        let valued = |grad: Vec<f32>| -> Vec<f32> {
            let rows = grad.chunks(7).enumerate().filter(|(row, _)| !PADDING.contains(row));
            rows.flat_map(|(_, values)| values.to_vec()).collect()
        };
        let gx = values(x.grad(&fused).expect("x grad"));
        let gx_ref = values(x.grad(&reference).expect("x grad"));
        assert_close(&valued(gx.clone()), &valued(gx_ref), "x");
        assert!(PADDING.iter().all(|&row| gx[row * 7..][..7].iter().all(|&v| v == 0.0)));
        let gw = values(weights.grad(&fused).expect("weight grad"));
        assert_close(&gw, &values(weights.grad(&reference).expect("weight grad")), "weights");
        assert!(gw[3 * 35..].iter().all(|&v| v == 0.0), "relation 3 is unused");
    }
}
