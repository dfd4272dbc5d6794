//! The model's speed kernels, behind one seam: burn backend extensions (`#[backend_extension]`)
//! for the LSTM (`lstm`: the cell update and the whole sequence), the MR-GCN's per-relation
//! transform (`block_matmul`) and its gather–weigh–scatter of edge rows (`scatter`), with the
//! gemm calls on `f32` slices that their Flex paths make (`gemm`).
//!
//! One rule: every operation here has a default body built from burn's tensor operations, which
//! every backend but Flex runs (WebGPU included), and its Flex path agrees with that body (the
//! tests beside each operation check how closely: see ARCHITECTURE.md). The model's layers call
//! only the functions re-exported here and name no backend.

use burn::backend::DType;
use burn::backend::flex::FlexTensor;

mod block_matmul;
mod gemm;
mod lstm;
mod scatter;

pub use block_matmul::block_matmul;
pub use lstm::{lstm_cell, lstm_sequence};
pub use scatter::gather_scatter;

/// `t`, copied into row-major order if it is a strided view (a time step of a batch).
fn contiguous(t: FlexTensor) -> FlexTensor {
    if t.as_slice::<f32>().is_some() {
        t
    } else {
        t.to_contiguous()
    }
}

/// `t` as contiguous `f32` values (copied into row-major order if it is a strided view), or
/// `None` if it holds another type.
fn contiguous_f32(t: FlexTensor) -> Option<FlexTensor> {
    (t.dtype() == DType::F32).then(|| contiguous(t))
}

/// The values of a contiguous `f32` Flex tensor.
fn floats(t: &FlexTensor) -> &[f32] {
    t.as_slice::<f32>().expect("an f32 tensor made contiguous")
}
