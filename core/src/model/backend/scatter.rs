//! Message passing's gather–weigh–scatter as one burn backend extension operation: row `dst[e]`
//! of the output accumulates `weight[e] · x[src[e]]` over every edge `e`. On Flex (burn's CPU
//! backend, also in the browser's CPU module) it is one pass over the edges, instead of a select,
//! a multiply and a scatter with an edge-sized buffer between each (and, under autodiff, their
//! three backward nodes); its backward pass is the same pass with `src` and `dst` swapped
//! (`scatter/autodiff.rs`). On every other backend it runs those tensor operations (the trait's
//! default body).
//!
//! Both visit the edges in order and round each product and sum alike, so they agree bit for
//! bit on Flex (a test checks it, gradients included).

use burn::backend::flex::FlexTensor;
use burn::backend::{
    Backend, DType, Dispatch, Flex, TensorMetadata, backend_extension,
    tensor::{FloatTensor, IntTensor},
};
use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;

#[cfg(feature = "train")]
mod autodiff;

/// Backends that can gather, weigh and scatter rows in one operation.
#[backend_extension(Flex, Cube: cfg(feature = "wgpu"), Autodiff: cfg(feature = "train"))]
pub trait ScatterBackend: Backend {
    /// `[rows, d]`: row `dst[e]` sums `x[src[e]]` over the edges `e` (`src`, `dst`: `[E]`) of
    /// `x` (`[N, d]`).
    fn gather_scatter(
        x: FloatTensor<Self>,
        src: IntTensor<Self>,
        dst: IntTensor<Self>,
        rows: usize,
    ) -> FloatTensor<Self> {
        composed::<Self>(x, src, dst, None, rows)
    }

    /// The same with every edge's row weighed by `weight[e]` (`[E, 1]`, a constant).
    fn gather_weigh_scatter(
        x: FloatTensor<Self>,
        src: IntTensor<Self>,
        dst: IntTensor<Self>,
        weight: FloatTensor<Self>,
        rows: usize,
    ) -> FloatTensor<Self> {
        composed::<Self>(x, src, dst, Some(weight), rows)
    }
}

/// The operation from burn's tensor operations: the reference, and every non-Flex backend.
fn composed<B: Backend>(
    x: FloatTensor<B>,
    src: IntTensor<B>,
    dst: IntTensor<B>,
    weight: Option<FloatTensor<B>>,
    rows: usize,
) -> FloatTensor<B> {
    let (d, device, dtype) = (x.shape()[1], x.device(), x.dtype());
    let mut messages = B::float_select(x, 0, src);
    if let Some(weight) = weight {
        let shape = messages.shape();
        messages = B::float_mul(messages, B::float_expand(weight, shape));
    }
    let zeros = B::float_zeros([rows, d].into(), &device, dtype.into());
    B::float_select_assign(zeros, 0, dst, messages, IndexingUpdateOp::Add)
}

impl ScatterBackend for Flex {
    fn gather_scatter(x: FlexTensor, src: FlexTensor, dst: FlexTensor, rows: usize) -> FlexTensor {
        flex_or_composed(x, src, dst, None, rows)
    }

    fn gather_weigh_scatter(
        x: FlexTensor,
        src: FlexTensor,
        dst: FlexTensor,
        weight: FlexTensor,
        rows: usize,
    ) -> FlexTensor {
        flex_or_composed(x, src, dst, Some(weight), rows)
    }
}

/// The one pass where it applies, else the tensor operations, on Flex.
fn flex_or_composed(
    x: FlexTensor,
    src: FlexTensor,
    dst: FlexTensor,
    weight: Option<FlexTensor>,
    rows: usize,
) -> FlexTensor {
    flex_gather_scatter(&x, &src, &dst, weight.as_ref(), rows)
        .unwrap_or_else(|| composed::<Flex>(x, src, dst, weight, rows))
}

#[cfg(feature = "wgpu")]
impl ScatterBackend for burn::backend::Cube {}

#[cfg(all(feature = "train", feature = "wgpu"))]
impl<C: burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy> ScatterBackend
    for burn::backend::Autodiff<burn::backend::Cube, C>
{
}

/// The operation by one pass over the edges, for `f32` rows and contiguous `f32` weights and
/// `i64` or `i32` indices; `None` for any other kind of input (the caller then composes it).
fn flex_gather_scatter(
    x: &FlexTensor,
    src: &FlexTensor,
    dst: &FlexTensor,
    weight: Option<&FlexTensor>,
    rows: usize,
) -> Option<FlexTensor> {
    if x.dtype() != DType::F32 {
        return None;
    }
    let d = x.shape()[1];
    let contiguous = x.as_slice::<f32>().is_none().then(|| x.to_contiguous());
    let values = contiguous.as_ref().unwrap_or(x).as_slice::<f32>()?;
    let weight = match weight {
        Some(w) => Some(w.as_slice::<f32>()?),
        None => None,
    };
    let mut out = vec![0.0; rows * d];
    let mut add = |e: usize, from: usize, to: usize| {
        let (from, to) = (&values[from * d..(from + 1) * d], &mut out[to * d..(to + 1) * d]);
        match weight {
            Some(w) => to.iter_mut().zip(from).for_each(|(o, v)| *o += w[e] * v),
            None => to.iter_mut().zip(from).for_each(|(o, v)| *o += v),
        }
    };
    match (src.dtype(), dst.dtype()) {
        (DType::I64, DType::I64) => edges(src.as_slice::<i64>()?, dst.as_slice::<i64>()?, &mut add),
        (DType::I32, DType::I32) => edges(src.as_slice::<i32>()?, dst.as_slice::<i32>()?, &mut add),
        _ => return None,
    }
    Some(FlexTensor::from_data(TensorData::new(out, [rows, d])))
}

/// Calls `add(e, src[e], dst[e])` for every edge in order.
fn edges<I: Copy + TryInto<usize>>(src: &[I], dst: &[I], add: &mut impl FnMut(usize, usize, usize)) {
    assert_eq!(src.len(), dst.len(), "one source and one destination per edge");
    let index = |i: I| i.try_into().ok().expect("a non-negative row index");
    for (e, (&from, &to)) in src.iter().zip(dst).enumerate() {
        add(e, index(from), index(to));
    }
}

/// Row `dst[e]` of the `[rows, d]` result sums `weight[e] · x[src[e]]` (see
/// [`ScatterBackend::gather_scatter`]) on any device.
pub fn gather_scatter(
    x: Tensor<2>,
    src: Tensor<1, Int>,
    dst: Tensor<1, Int>,
    weight: Option<Tensor<2>>,
    rows: usize,
) -> Tensor<2> {
    let (x, src, dst) = (x.into_dispatch(), src.into_dispatch(), dst.into_dispatch());
    Tensor::from_dispatch(match weight {
        Some(weight) => <Dispatch as ScatterBackend>::gather_weigh_scatter(x, src, dst, weight.into_dispatch(), rows),
        None => <Dispatch as ScatterBackend>::gather_scatter(x, src, dst, rows),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::device;
    use burn::tensor::Distribution;

    /// Edges with repeated sources and destinations, and a destination row that gets none.
    fn edges(device: &Device) -> (Tensor<1, Int>, Tensor<1, Int>, Tensor<2>) {
        let int = |v: Vec<i64>| Tensor::<1, Int>::from_data(TensorData::new(v, [6]), device);
        let weight = Tensor::<2>::from_data(TensorData::new(vec![0.5f32, 1.0, 0.25, 2.0, 1.0, 0.5], [6, 1]), device);
        (int(vec![0, 2, 2, 1, 3, 0]), int(vec![1, 1, 0, 3, 3, 3]), weight)
    }

    fn values(t: Tensor<2>) -> Vec<f32> {
        t.into_data().try_to_vec::<f32>().expect("floats")
    }

    /// The one pass gives the tensor operations' result bit for bit, weighted and not, and
    /// leaves a destination row without edges at zero.
    #[test]
    fn the_one_pass_matches_the_composed_operations() {
        let device = device::seeded(device::inference_device(), 5);
        let x = Tensor::<2>::random([4, 11], Distribution::Normal(0.0, 1.0), &*device);
        let (src, dst, weight) = edges(&device);
        for weight in [Some(weight), None] {
            let got = values(gather_scatter(x.clone(), src.clone(), dst.clone(), weight.clone(), 5));
            let want = composed::<Dispatch>(
                x.clone().into_dispatch(),
                src.clone().into_dispatch(),
                dst.clone().into_dispatch(),
                weight.map(Tensor::into_dispatch),
                5,
            );
            assert!(got[11..22].iter().all(|&v| v != 0.0), "row 1 gets two edges");
            let empty = got[22..33].iter().chain(&got[44..55]);
            assert!(empty.copied().all(|v| v == 0.0), "rows 2 and 4 get none");
            assert_eq!(got, values(Tensor::from_dispatch(want)));
        }
    }

    /// On the training device, the backward pass gives the tensor operations' gradient of `x`.
    #[cfg(feature = "train")]
    #[test]
    fn the_backward_pass_gives_the_composed_gradient() {
        let device = device::seeded(device::training_device(), 7);
        let x = Tensor::<2>::random([4, 11], Distribution::Normal(0.0, 1.0), &*device).require_grad();
        let probe = Tensor::<2>::random([5, 11], Distribution::Normal(0.0, 1.0), &*device);
        let (src, dst, weight) = edges(&device);
        let fused = (gather_scatter(x.clone(), src.clone(), dst.clone(), Some(weight.clone()), 5) * probe.clone())
            .sum()
            .backward();
        let composed = composed::<Dispatch>(
            x.clone().into_dispatch(),
            src.into_dispatch(),
            dst.into_dispatch(),
            Some(weight.into_dispatch()),
            5,
        );
        let reference = (Tensor::<2>::from_dispatch(composed) * probe).sum().backward();
        let grad = |grads| values(x.grad(grads).expect("a gradient"));
        let got = grad(&fused);
        assert!(got.iter().any(|&v| v != 0.0), "the gradient is not all zero");
        assert_eq!(got, grad(&reference));
    }
}
