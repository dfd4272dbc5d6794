//! A linear layer over rows that repeat, as one burn backend extension operation. The MR-GCN's
//! root transform runs over every node of every graph, and in inference most of those rows repeat
//! (in the bundled sample clip 23 of layer 2's 100 node rows are distinct, in the benchmark clip
//! 16 of 70). On Flex without autodiff every distinct row is multiplied once
//! (`gemm::gemm_distinct_rows`); everywhere else, training included, it is burn's own `linear`
//! (the trait's default body), so training's arithmetic is unchanged.

use burn::backend::flex::FlexTensor;
use burn::backend::ops::ModuleOps;
use burn::backend::{Backend, Dispatch, Flex, TensorMetadata, backend_extension, tensor::FloatTensor};
use burn::nn::Linear;
use burn::prelude::*;

use super::gemm::{Strided, gemm_distinct_rows};
use super::{contiguous_f32, floats};

/// Backends that can apply a linear layer computing each distinct row once.
#[backend_extension(Flex, Cube: cfg(feature = "wgpu"), Autodiff: cfg(feature = "train"))]
pub trait DistinctLinearBackend: Backend {
    /// `x · weight + bias` for `x` `[rows, d_in]`, `weight` `[d_in, d_out]`, `bias` `[d_out]`.
    fn linear_distinct_rows(
        x: FloatTensor<Self>,
        weight: FloatTensor<Self>,
        bias: FloatTensor<Self>,
    ) -> FloatTensor<Self> {
        Self::linear(x, weight, Some(bias))
    }
}

impl DistinctLinearBackend for Flex {
    fn linear_distinct_rows(x: FlexTensor, weight: FlexTensor, bias: FlexTensor) -> FlexTensor {
        let operands = [&x, &weight, &bias].map(|t| contiguous_f32(t.clone()));
        let [Some(values), Some(matrix), Some(offsets)] = operands else {
            return Self::linear(x, weight, Some(bias));
        };
        let ([rows, d_in], d_out) = ([values.shape()[0], values.shape()[1]], matrix.shape()[1]);
        let mut out = vec![0.0; rows * d_out];
        gemm_distinct_rows(
            [rows, d_out, d_in],
            &mut out,
            floats(&values),
            Strided::rows(floats(&matrix), d_out),
        );
        for row in out.chunks_exact_mut(d_out) {
            row.iter_mut()
                .zip(floats(&offsets))
                .for_each(|(value, offset)| *value += offset);
        }
        FlexTensor::from_data(TensorData::new(out, [rows, d_out]))
    }
}

#[cfg(feature = "wgpu")]
impl DistinctLinearBackend for burn::backend::Cube {}

#[cfg(feature = "train")]
impl<C: burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy> DistinctLinearBackend
    for burn::backend::Autodiff<Flex, C>
{
}

#[cfg(all(feature = "train", feature = "wgpu"))]
impl<C: burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy> DistinctLinearBackend
    for burn::backend::Autodiff<burn::backend::Cube, C>
{
}

/// `linear` over the rows `x` (`[rows, d_in]`), each distinct row computed once where the
/// backend can (see [`DistinctLinearBackend`]), on any device; a layer without bias runs as it is.
pub fn linear_distinct_rows(linear: &Linear, x: Tensor<2>) -> Tensor<2> {
    let Some(bias) = &linear.bias else {
        return linear.forward(x);
    };
    Tensor::from_dispatch(<Dispatch as DistinctLinearBackend>::linear_distinct_rows(
        x.into_dispatch(),
        linear.weight.val().into_dispatch(),
        bias.val().into_dispatch(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::device;
    use burn::nn::LinearConfig;
    use burn::tensor::Distribution;

    /// Rows that repeat (and one that differs from another only in its last value) give burn's
    /// `linear` bit for bit, with and without a bias.
    #[test]
    fn repeated_rows_give_linears_values() {
        let device = device::seeded(device::inference_device(), 11);
        let distinct = Tensor::<2>::random([4, 48], Distribution::Normal(0.0, 1.0), &*device);
        let picks = Tensor::<1, Int>::from_data(TensorData::new(vec![0i64, 1, 0, 2, 3, 1, 1, 0, 2], [9]), &*device);
        let x = distinct.select(0, picks);
        let nudged = x
            .clone()
            .slice_assign(s![3..4, 47..48], Tensor::<2>::ones([1, 1], &*device));
        for bias in [true, false] {
            let linear = LinearConfig::new(48, 33).with_bias(bias).init(&device);
            for rows in [x.clone(), nudged.clone()] {
                let got: Vec<u32> = linear_distinct_rows(&linear, rows.clone())
                    .into_data()
                    .iter::<f32>()
                    .map(f32::to_bits)
                    .collect();
                let want: Vec<u32> = linear
                    .forward(rows)
                    .into_data()
                    .iter::<f32>()
                    .map(f32::to_bits)
                    .collect();
                assert_eq!(got, want, "bias {bias}");
            }
        }
    }

    /// Under autodiff it is burn's `linear`, gradients included.
    #[cfg(feature = "train")]
    #[test]
    fn training_gets_linears_gradients() {
        let device = device::seeded(device::training_device(), 12);
        let x = Tensor::<2>::random([6, 40], Distribution::Normal(0.0, 1.0), &*device).require_grad();
        let linear = LinearConfig::new(40, 7).init(&device);
        let grads = linear_distinct_rows(&linear, x.clone()).sum().backward();
        let reference = linear.forward(x.clone()).sum().backward();
        let values = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().expect("floats");
        assert_eq!(
            values(x.grad(&grads).expect("x grad")),
            values(x.grad(&reference).expect("x grad"))
        );
        let weight = |g| {
            linear
                .weight
                .grad(g)
                .expect("weight grad")
                .into_data()
                .try_to_vec::<f32>()
                .expect("floats")
        };
        assert_eq!(weight(&grads), weight(&reference));
    }
}
