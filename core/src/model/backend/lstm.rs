//! The LSTM cell update as one burn backend extension operation. On Flex (burn's CPU backend,
//! also in the browser's CPU module) it is one pass over the gates, eight lanes at a time with
//! `wide`'s vectorised `exp` and `tanh`, instead of a dozen tensor operations with their own
//! output buffers and burn-flex's scalar `tanh` (34 ns a value on an AMD EPYC); under autodiff on
//! Flex (training) one node whose backward pass is a second such loop (`lstm/autodiff.rs`). On
//! every other backend it runs the tensor operations (the trait's default body).
//!
//! The second operation runs a whole sequence: on Flex every step's hidden-state product is a
//! gemm call on the previous step's rows and the cell update the same loop, with no tensor or
//! autodiff node per step; under autodiff on Flex one node whose backward pass runs back through
//! time (`lstm/sequence.rs`).
//!
//! The Flex paths agree with the tensor operations to float rounding (the tests check the cell
//! to 1e-6, the sequence and every gradient to 1e-5); the fused loops are deterministic for a
//! build, as `wide` picks its instructions when compiling, not at run time.

use burn::backend::flex::FlexTensor;
use burn::backend::{Backend, DType, Dispatch, Flex, TensorMetadata, backend_extension, tensor::FloatTensor};
use burn::prelude::*;
use burn::tensor::Slice;

use super::{contiguous, floats};

#[cfg(feature = "train")]
mod autodiff;
mod kernels;
mod sequence;

/// Backends that can update an LSTM cell.
#[backend_extension(Flex, Cube: cfg(feature = "wgpu"), Autodiff: cfg(feature = "train"))]
pub trait LstmCellBackend: Backend {
    /// `(h', c')` from the input and hidden gate pre-activations `gx`, `gh` (`[B, 4H]`, gate
    /// order i, f, o, g) and the cell state `c` (`[B, H]`).
    fn lstm_cell(
        gx: FloatTensor<Self>,
        gh: FloatTensor<Self>,
        c: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>) {
        composed::<Self>(gx, gh, c)
    }

    /// `[h_t | c_t]` of every step (`[B, T, 2H]`) of an LSTM run from a zero state over the input
    /// gate pre-activations `gx` (`[B, T, 4H]`) with the hidden-to-gates matrix `w` (`[H, 4H]`).
    fn lstm_sequence(gx: FloatTensor<Self>, w: FloatTensor<Self>) -> FloatTensor<Self> {
        composed_sequence::<Self>(gx, w)
    }
}

/// The sequence step by step from tensor operations and the backend's cell update: the
/// reference, and every non-Flex backend.
fn composed_sequence<B: LstmCellBackend>(gx: FloatTensor<B>, w: FloatTensor<B>) -> FloatTensor<B> {
    let ([b, t, _], d) = (gx.shape().dims::<3>(), w.shape()[0]);
    let mut h = B::float_zeros([b, d].into(), &gx.device(), gx.dtype().into());
    let mut c = h.clone();
    let mut joints = Vec::with_capacity(t);
    for step in 0..t {
        let gates = B::float_slice(
            gx.clone(),
            &[Slice::from(..), Slice::from(step..step + 1), Slice::from(..)],
        );
        let gh = B::float_matmul(h, w.clone());
        (h, c) = B::lstm_cell(B::float_reshape(gates, [b, 4 * d].into()), gh, c);
        let joint = B::float_cat(vec![h.clone(), c.clone()], 1);
        joints.push(B::float_reshape(joint, [b, 1, 2 * d].into()));
    }
    B::float_cat(joints, 1)
}

/// The cell update from burn's tensor operations: the reference, and every non-Flex backend.
fn composed<B: Backend>(gx: FloatTensor<B>, gh: FloatTensor<B>, c: FloatTensor<B>) -> (FloatTensor<B>, FloatTensor<B>) {
    let d = c.shape()[1];
    let gates = B::float_add(gx, gh);
    let ifo = B::sigmoid(B::float_slice(gates.clone(), &columns(0, 3 * d)));
    let g = B::float_tanh(B::float_slice(gates, &columns(3 * d, 4 * d)));
    let i = B::float_slice(ifo.clone(), &columns(0, d));
    let f = B::float_slice(ifo.clone(), &columns(d, 2 * d));
    let o = B::float_slice(ifo, &columns(2 * d, 3 * d));
    let c = B::float_add(B::float_mul(f, c), B::float_mul(i, g));
    (B::float_mul(o, B::float_tanh(c.clone())), c)
}

/// Every row, columns `from..to`, of a matrix.
fn columns(from: usize, to: usize) -> [Slice; 2] {
    [Slice::from(..), Slice::from(from..to)]
}

impl LstmCellBackend for Flex {
    fn lstm_cell(gx: FlexTensor, gh: FlexTensor, c: FlexTensor) -> (FlexTensor, FlexTensor) {
        if [&gx, &gh, &c].iter().any(|t| t.dtype() != DType::F32) {
            return composed::<Flex>(gx, gh, c);
        }
        let d = c.shape()[1];
        let (joint, _) = flex_forward(gx, gh, c, false);
        (joint.narrow(1, 0, d), joint.narrow(1, d, d))
    }

    fn lstm_sequence(gx: FlexTensor, w: FlexTensor) -> FlexTensor {
        if [&gx, &w].iter().any(|t| t.dtype() != DType::F32) {
            return composed_sequence::<Flex>(gx, w);
        }
        let ([b, t, _], d) = (gx.shape().dims::<3>(), w.shape()[0]);
        let (gx, w) = (contiguous(gx), contiguous(w));
        let rows = sequence::forward(floats(&gx), floats(&w), [b, t, d], false);
        flex_tensor(rows.joint(), [b, t, 2 * d])
    }
}

#[cfg(feature = "wgpu")]
impl LstmCellBackend for burn::backend::Cube {}

#[cfg(all(feature = "train", feature = "wgpu"))]
impl<C: burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy> LstmCellBackend
    for burn::backend::Autodiff<burn::backend::Cube, C>
{
}

/// `[h' | c']` (`[B, 2H]`) of `f32` Flex tensors by the fused loop, and if `taped` the tape
/// `[i | f | o | g | tanh c']` (`[B, 5H]`) for the backward pass.
fn flex_forward(gx: FlexTensor, gh: FlexTensor, c: FlexTensor, taped: bool) -> (FlexTensor, Option<FlexTensor>) {
    let [b, d] = [c.shape()[0], c.shape()[1]];
    let (gx, gh, c) = (contiguous(gx), contiguous(gh), contiguous(c));
    let rows = kernels::forward(floats(&gx), floats(&gh), floats(&c), b, d, taped);
    let tape = taped.then(|| flex_tensor(rows.tape, [b, 5 * d]));
    (flex_tensor(rows.joint, [b, 2 * d]), tape)
}

/// A Flex tensor of `values` in row-major order.
fn flex_tensor<const N: usize>(values: Vec<f32>, shape: [usize; N]) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(values, shape))
}

/// `[h_t | c_t]` of every step of an LSTM sequence (see [`LstmCellBackend::lstm_sequence`]) on
/// any device.
pub fn lstm_sequence(gx: Tensor<3>, w: Tensor<2>) -> Tensor<3> {
    Tensor::from_dispatch(<Dispatch as LstmCellBackend>::lstm_sequence(
        gx.into_dispatch(),
        w.into_dispatch(),
    ))
}

/// `(h', c')` of an LSTM cell (see [`LstmCellBackend::lstm_cell`]) on any device.
pub fn lstm_cell(gx: Tensor<2>, gh: Tensor<2>, c: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
    let (h, c) = <Dispatch as LstmCellBackend>::lstm_cell(gx.into_dispatch(), gh.into_dispatch(), c.into_dispatch());
    (Tensor::from_dispatch(h), Tensor::from_dispatch(c))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::device;
    use burn::tensor::Distribution;

    /// The fused Flex loop agrees with the tensor operations to float rounding, for a batch of
    /// rows whose width is not a multiple of the vector width, also when the gates are a strided
    /// view (one time step of a batch of sequences).
    #[test]
    fn the_fused_cell_matches_the_composed_one() {
        let device = device::seeded(device::inference_device(), 11);
        let normal = |shape: [usize; 3]| Tensor::<3>::random(shape, Distribution::Normal(0.0, 3.0), &*device);
        let (d, b) = (13, 3);
        let step = |x: Tensor<3>| x.slice(s![.., 1..2, ..]).reshape([b, 4 * d]);
        let (gx, gh) = (step(normal([b, 5, 4 * d])), normal([b, 1, 4 * d]).reshape([b, 4 * d]));
        let c = normal([b, 1, d]).reshape([b, d]);
        let (h, c_next) = lstm_cell(gx.clone(), gh.clone(), c.clone());
        let (h_ref, c_ref) = composed::<Flex>(flex(gx), flex(gh), flex(c));
        let values = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().expect("floats");
        let ref_values = |t: FlexTensor| t.into_data().try_to_vec::<f32>().expect("floats");
        let h = values(h);
        assert!(h.iter().any(|v| v.abs() > 0.1), "the output is not all near zero");
        for (got, want) in [(h, ref_values(h_ref)), (values(c_next), ref_values(c_ref))] {
            assert_eq!(got.len(), want.len());
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() <= 1e-6 * w.abs().max(1.0), "fused {g} against {w}");
            }
        }
    }

    /// On the training device, the fused backward pass gives the tensor operations' gradients
    /// of the gates and of the cell state, through both outputs.
    #[cfg(feature = "train")]
    #[test]
    fn the_fused_backward_gives_the_composed_gradients() {
        let device = device::seeded(device::training_device(), 13);
        let (d, b) = (13, 3);
        let normal = |shape: [usize; 2]| Tensor::<2>::random(shape, Distribution::Normal(0.0, 2.0), &*device);
        let (gx, gh) = (normal([b, 4 * d]).require_grad(), normal([b, 4 * d]).require_grad());
        // The cell state is a strided view, as the previous step's output is.
        let state = normal([b, 2 * d]).require_grad();
        let c = || state.clone().slice(s![.., d..2 * d]);
        let (w_h, w_c) = (normal([b, d]), normal([b, d]));
        let loss = |(h, c): (Tensor<2>, Tensor<2>)| (h * w_h.clone() + c * w_c.clone()).sum();
        let fused = loss(lstm_cell(gx.clone(), gh.clone(), c())).backward();
        let (h, c_next) = composed::<Dispatch>(
            gx.clone().into_dispatch(),
            gh.clone().into_dispatch(),
            c().into_dispatch(),
        );
        let reference = loss((Tensor::from_dispatch(h), Tensor::from_dispatch(c_next))).backward();
        for (name, input) in [("gx", gx), ("gh", gh), ("state", state)] {
            let grad = |grads| {
                let grad = input.grad(grads).expect("a gradient");
                grad.into_data().try_to_vec::<f32>().expect("floats")
            };
            let (got, want) = (grad(&fused), grad(&reference));
            assert!(
                want.iter().any(|v| v.abs() > 0.1),
                "{name}: the gradient is not all near zero"
            );
            assert_eq!(got.len(), want.len(), "{name}");
            for (g, w) in got.iter().zip(&want) {
                assert!(
                    (g - w).abs() <= 1e-5 * w.abs().max(1.0),
                    "{name}: fused {g} against {w}"
                );
            }
        }
    }

    /// The sequence op agrees with the composed steps to float rounding, one step or several, for
    /// one row and two, of a width that is not a multiple of the vector width.
    #[test]
    fn the_sequence_matches_the_composed_steps() {
        let device = device::seeded(device::inference_device(), 17);
        let d = 13;
        for (b, t) in [(2, 1), (2, 6), (1, 1), (1, 6)] {
            let gx = Tensor::<3>::random([b, t, 4 * d], Distribution::Normal(0.0, 2.0), &*device);
            let w = Tensor::<2>::random([d, 4 * d], Distribution::Normal(0.0, 0.5), &*device);
            let got = lstm_sequence(gx.clone(), w.clone()).into_data().try_to_vec::<f32>();
            let want = composed_sequence::<Flex>(flex(gx), flex(w))
                .into_data()
                .try_to_vec::<f32>();
            assert_close(
                &got.expect("floats"),
                &want.expect("floats"),
                1e-5,
                &format!("{b} rows, {t} steps"),
            );
        }
    }

    /// On the training device, the backward pass through time gives the composed steps'
    /// gradients of the gates and of the hidden-to-gates matrix, through both outputs.
    #[cfg(feature = "train")]
    #[test]
    fn the_sequence_backward_gives_the_composed_gradients() {
        let device = device::seeded(device::training_device(), 19);
        let (b, d) = (2, 13);
        for t in [1, 6] {
            let gx = Tensor::<3>::random([b, t, 4 * d], Distribution::Normal(0.0, 2.0), &*device).require_grad();
            let w = Tensor::<2>::random([d, 4 * d], Distribution::Normal(0.0, 0.5), &*device).require_grad();
            let probe = Tensor::<3>::random([b, t, 2 * d], Distribution::Normal(0.0, 1.0), &*device);
            let fused = (lstm_sequence(gx.clone(), w.clone()) * probe.clone()).sum().backward();
            let composed = composed_sequence::<Dispatch>(gx.clone().into_dispatch(), w.clone().into_dispatch());
            let reference = (Tensor::<3>::from_dispatch(composed) * probe).sum().backward();
            let grad = |grads, input: &dyn Fn(&_) -> Option<Vec<f32>>| input(grads).expect("a gradient");
            let of_gx = |g: &_| gx.grad(g).map(|t| t.into_data().try_to_vec::<f32>().expect("floats"));
            let of_w = |g: &_| w.grad(g).map(|t| t.into_data().try_to_vec::<f32>().expect("floats"));
            assert_close(
                &grad(&fused, &of_gx),
                &grad(&reference, &of_gx),
                1e-5,
                &format!("gx, {t} steps"),
            );
            if t > 1 {
                assert_close(
                    &grad(&fused, &of_w),
                    &grad(&reference, &of_w),
                    1e-5,
                    &format!("w, {t} steps"),
                );
            }
        }
    }

    /// `got` equals `want` within `tolerance` (relative above 1), and `want` is not all near zero.
    fn assert_close(got: &[f32], want: &[f32], tolerance: f32, what: &str) {
        assert_eq!(got.len(), want.len(), "{what}");
        assert!(want.iter().any(|v| v.abs() > 0.1), "{what}: not all near zero");
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() <= tolerance * w.abs().max(1.0), "{what}: {g} against {w}");
        }
    }

    /// The Flex primitive of a tensor on the CPU device.
    fn flex<const D: usize>(t: Tensor<D>) -> FlexTensor {
        FlexTensor::from_data(t.into_data())
    }
}
