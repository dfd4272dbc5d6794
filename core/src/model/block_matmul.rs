//! The MR-GCN's per-relation transform as one burn backend extension operation: every block of
//! `block_size` rows of `x` times the matrix of its relation. The tensor operations copy one
//! `[d_in, d_out]` matrix per block (a select) for a batched matmul, and under autodiff sum one
//! gradient matrix per block back into the relations (a scatter). On Flex (burn's CPU backend,
//! also in the browser's CPU module) the blocks of one relation are consecutive, so every run of
//! them is one gemm call against the relation's matrix where it lies, and the backward pass
//! (`block_matmul/autodiff.rs`) is two gemm calls per run with no copies. On every other backend
//! it runs the tensor operations (the trait's default body).

use burn::backend::flex::FlexTensor;
use burn::backend::{
    Backend, DType, Dispatch, Flex, TensorMetadata, backend_extension,
    tensor::{FloatTensor, IntTensor},
};
use burn::prelude::*;

use super::gemm::{Strided, gemm_into};

#[cfg(feature = "train")]
mod autodiff;

/// Backends that can multiply row blocks by per-block relation matrices in one operation.
#[backend_extension(Flex, Cube: cfg(feature = "wgpu"), Autodiff: cfg(feature = "train"))]
pub trait BlockMatmulBackend: Backend {
    /// `[blocks * block_size, d_out]`: rows `b * block_size ..` of `x` (`[blocks * block_size,
    /// d_in]`) times `weights[relation[b]]` (`weights`: `[R, d_in, d_out]`, `relation`:
    /// `[blocks]`).
    fn block_matmul(
        x: FloatTensor<Self>,
        weights: FloatTensor<Self>,
        relation: IntTensor<Self>,
        block_size: usize,
    ) -> FloatTensor<Self> {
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
    fn block_matmul(x: FlexTensor, weights: FlexTensor, relation: FlexTensor, block_size: usize) -> FlexTensor {
        let (Some(x), Some(weights)) = (contiguous_f32(x.clone()), contiguous_f32(weights.clone())) else {
            return composed::<Flex>(x, weights, relation, block_size);
        };
        match FlexOperands::new(&x, &weights, &relation, block_size) {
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

/// A run of consecutive blocks of one relation: `rows` rows from row `start`.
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
    d_in: usize,
    d_out: usize,
}

impl<'a> FlexOperands<'a> {
    /// The operands, for contiguous `f32` values and `i64` or `i32` relations; `None` for any
    /// other kind of input (the caller then composes the operation).
    fn new(x: &'a FlexTensor, weights: &'a FlexTensor, relation: &FlexTensor, block_size: usize) -> Option<Self> {
        let (values, matrices) = (x.as_slice::<f32>()?, weights.as_slice::<f32>()?);
        let [relations, d_in, d_out] = [weights.shape()[0], weights.shape()[1], weights.shape()[2]];
        let runs = match relation.dtype() {
            DType::I64 => runs(relation.as_slice::<i64>()?, block_size),
            DType::I32 => runs(relation.as_slice::<i32>()?, block_size),
            _ => return None,
        };
        assert!(
            runs.iter().all(|run| run.relation < relations),
            "a block's relation is out of range"
        );
        let rows = runs.last().map_or(0, |run| run.start + run.rows);
        assert_eq!(x.shape().dims::<2>(), [rows, d_in], "one block of rows per relation id");
        Some(Self {
            x: values,
            weights: matrices,
            runs,
            d_in,
            d_out,
        })
    }

    /// The product, `[rows, d_out]`.
    fn forward(&self) -> FlexTensor {
        let (d_in, d_out) = (self.d_in, self.d_out);
        let rows = self.x.len() / d_in.max(1);
        let mut out = vec![0.0; rows * d_out];
        for run in &self.runs {
            gemm_into(
                [run.rows, d_out, d_in],
                (&mut out[run.start * d_out..], d_out, false),
                Strided::rows(&self.x[run.start * d_in..], d_in),
                Strided::rows(self.matrix(run.relation), d_out),
            );
        }
        FlexTensor::from_data(TensorData::new(out, [rows, d_out]))
    }

    /// The values of relation `r`'s matrix onwards.
    fn matrix(&self, r: usize) -> &'a [f32] {
        &self.weights[r * self.d_in * self.d_out..]
    }
}

/// `t` as contiguous `f32` values (copied into row-major order if it is a strided view), or
/// `None` if it holds another type.
fn contiguous_f32(t: FlexTensor) -> Option<FlexTensor> {
    match t.dtype() {
        DType::F32 if t.as_slice::<f32>().is_some() => Some(t),
        DType::F32 => Some(t.to_contiguous()),
        _ => None,
    }
}

/// The runs of equal consecutive `relation` ids, `block_size` rows per block.
fn runs<I: Copy + TryInto<usize>>(relation: &[I], block_size: usize) -> Vec<Run> {
    let mut runs: Vec<Run> = Vec::new();
    for (b, &r) in relation.iter().enumerate() {
        let r = r.try_into().ok().expect("a non-negative relation id");
        match runs.last_mut() {
            Some(run) if run.relation == r => run.rows += block_size,
            _ => runs.push(Run {
                relation: r,
                start: b * block_size,
                rows: block_size,
            }),
        }
    }
    runs
}

/// Rows `b * block_size ..` of `x` (`[blocks * block_size, d_in]`) times `weights[relation[b]]`
/// (see [`BlockMatmulBackend::block_matmul`]) on any device.
pub fn block_matmul(x: Tensor<2>, weights: Tensor<3>, relation: Tensor<1, Int>, block_size: usize) -> Tensor<2> {
    Tensor::from_dispatch(<Dispatch as BlockMatmulBackend>::block_matmul(
        x.into_dispatch(),
        weights.into_dispatch(),
        relation.into_dispatch(),
        block_size,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::device;
    use burn::tensor::Distribution;

    /// Five blocks of three rows: relation 2 twice, then 0, then 2 again, then 1 (relation 3 of
    /// the weights is unused).
    fn operands(device: &Device) -> (Tensor<2>, Tensor<3>, Tensor<1, Int>) {
        let x = Tensor::<2>::random([15, 7], Distribution::Normal(0.0, 1.0), device);
        let weights = Tensor::<3>::random([4, 7, 5], Distribution::Normal(0.0, 1.0), device);
        let relation = Tensor::<1, Int>::from_data(TensorData::new(vec![2i64, 2, 0, 2, 1], [5]), device);
        (x, weights, relation)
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

    #[test]
    fn runs_join_consecutive_blocks_of_one_relation() {
        let run = |relation, start, rows| Run { relation, start, rows };
        let got = runs(&[2i64, 2, 0, 2, 1], 3);
        assert_eq!(got, vec![run(2, 0, 6), run(0, 6, 3), run(2, 9, 3), run(1, 12, 3)]);
        assert!(runs::<i64>(&[], 3).is_empty());
    }

    /// The runs of gemm calls give the select and batched matmul's product.
    #[test]
    fn the_runs_match_the_composed_operations() {
        let device = device::seeded(device::inference_device(), 3);
        let (x, weights, relation) = operands(&device);
        let got = values(block_matmul(x.clone(), weights.clone(), relation.clone(), 3));
        let want = composed::<Dispatch>(x.into_dispatch(), weights.into_dispatch(), relation.into_dispatch(), 3);
        assert_close(&got, &values(Tensor::<2>::from_dispatch(want)), "product");
    }

    /// On the training device, the backward pass gives the tensor operations' gradients of both
    /// operands, zero for the unused relation.
    #[cfg(feature = "train")]
    #[test]
    fn the_backward_pass_gives_the_composed_gradients() {
        let device = device::seeded(device::training_device(), 5);
        let (x, weights, relation) = operands(&device);
        let (x, weights) = (x.require_grad(), weights.require_grad());
        let probe = Tensor::<2>::random([15, 5], Distribution::Normal(0.0, 1.0), &*device);
        let fused = (block_matmul(x.clone(), weights.clone(), relation.clone(), 3) * probe.clone())
            .sum()
            .backward();
        let composed = composed::<Dispatch>(
            x.clone().into_dispatch(),
            weights.clone().into_dispatch(),
            relation.into_dispatch(),
            3,
        );
        let reference = (Tensor::<2>::from_dispatch(composed) * probe).sum().backward();
        let (gx, gx_ref) = (x.grad(&fused), x.grad(&reference));
        assert_close(&values(gx.expect("x grad")), &values(gx_ref.expect("x grad")), "x");
        let gw = values(weights.grad(&fused).expect("weight grad"));
        assert_close(&gw, &values(weights.grad(&reference).expect("weight grad")), "weights");
        assert!(gw[3 * 35..].iter().all(|&v| v == 0.0), "relation 3 is unused");
    }
}
