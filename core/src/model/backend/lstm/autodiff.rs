//! Training on Flex: the cell update as one autodiff node whose backward pass is the fused loop
//! of [`kernels::backward`], instead of the dozen nodes of the tensor operations.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, DType, Flex, TensorMetadata, ops::FloatTensorOps, tensor::FloatTensor};

use super::sequence::{self, SequenceRows};
use super::{LstmCellBackend, columns, composed, composed_sequence, flex_forward, flex_tensor, kernels};
use crate::model::backend::{contiguous, floats};

impl<C: CheckpointStrategy> LstmCellBackend for Autodiff<Flex, C> {
    fn lstm_cell(
        gx: FloatTensor<Self>,
        gh: FloatTensor<Self>,
        c: FloatTensor<Self>,
    ) -> (FloatTensor<Self>, FloatTensor<Self>) {
        if [&gx, &gh, &c].iter().any(|t| t.primitive().dtype() != DType::F32) {
            return composed::<Self>(gx, gh, c);
        }
        let d = c.primitive().shape()[1];
        let nodes = [gx.node(), gh.node(), c.node()];
        let (gx, gh) = (gx.into_primitive(), gh.into_primitive());
        // The state keeps `c`, which may be a strided view (a slice of the previous step's output).
        let c = contiguous(c.into_primitive());
        let joint = match CellBackward.prepare::<C>(nodes).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let (joint, tape) = flex_forward(gx, gh, c.clone(), true);
                prep.finish((tape.expect("a taped forward pass"), c), joint)
            }
            OpsKind::UnTracked(prep) => prep.finish(flex_forward(gx, gh, c, false).0),
        };
        let h = Self::float_slice(joint.clone(), &columns(0, d));
        (h, Self::float_slice(joint, &columns(d, 2 * d)))
    }

    fn lstm_sequence(gx: FloatTensor<Self>, w: FloatTensor<Self>) -> FloatTensor<Self> {
        if [&gx, &w].iter().any(|t| t.primitive().dtype() != DType::F32) {
            return composed_sequence::<Self>(gx, w);
        }
        let dims = [
            gx.primitive().shape()[0],
            gx.primitive().shape()[1],
            w.primitive().shape()[0],
        ];
        let nodes = [gx.node(), w.node()];
        let (gx, w) = (contiguous(gx.into_primitive()), contiguous(w.into_primitive()));
        let [b, t, d] = dims;
        match SequenceBackward.prepare::<C>(nodes).compute_bound().stateful() {
            OpsKind::Tracked(prep) => {
                let rows = sequence::forward(floats(&gx), floats(&w), dims, true);
                let joint = flex_tensor(rows.joint(), [b, t, 2 * d]);
                prep.finish((rows, w), joint)
            }
            OpsKind::UnTracked(prep) => {
                let rows = sequence::forward(floats(&gx), floats(&w), dims, false);
                prep.finish(flex_tensor(rows.joint(), [b, t, 2 * d]))
            }
        }
    }
}

/// The backward pass of one sequence, through time.
#[derive(Debug)]
struct SequenceBackward;

impl Backward<Flex, 2> for SequenceBackward {
    /// The forward pass's states and tapes, and the hidden-to-gates matrix.
    type State = (SequenceRows, FlexTensor);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
        let (rows, w) = ops.state;
        let grad = contiguous(grads.consume::<Flex>(&ops.node));
        let (dgx, dw) = rows.backward(floats(&w), floats(&grad));
        let [b, t, d] = rows.dims;
        let [gx_parent, w_parent] = ops.parents;
        if let Some(parent) = gx_parent {
            grads.register::<Flex>(parent.id, flex_tensor(dgx, [b, t, 4 * d]));
        }
        if let Some(parent) = w_parent {
            grads.register::<Flex>(parent.id, flex_tensor(dw, [d, 4 * d]));
        }
    }
}

/// The backward pass of one cell update.
#[derive(Debug)]
struct CellBackward;

impl Backward<Flex, 3> for CellBackward {
    /// The forward pass's tape (`[B, 5H]`) and its input cell state (`[B, H]`).
    type State = (FlexTensor, FlexTensor);

    fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, _: &mut Checkpointer) {
        let (tape, c) = ops.state;
        let grad = grads.consume::<Flex>(&ops.node);
        let [b, d] = [c.shape()[0], c.shape()[1]];
        let grad = contiguous(grad);
        let (dz, dc) = kernels::backward(floats(&tape), floats(&c), floats(&grad), b, d);
        let [gx, gh, c_parent] = ops.parents;
        let dz = flex_tensor(dz, [b, 4 * d]);
        for parent in [gx, gh].into_iter().flatten() {
            grads.register::<Flex>(parent.id, dz.clone());
        }
        if let Some(parent) = c_parent {
            grads.register::<Flex>(parent.id, flex_tensor(dc, [b, d]));
        }
    }
}
