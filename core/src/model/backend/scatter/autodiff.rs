//! Training on Flex: the gather–weigh–scatter as one autodiff node whose backward pass is the
//! same one pass with sources and destinations swapped.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, Flex, TensorMetadata, tensor::FloatTensor, tensor::IntTensor};

use super::{ScatterBackend, composed, flex_gather_scatter};

impl<C: CheckpointStrategy> ScatterBackend for Autodiff<Flex, C> {
    fn gather_scatter(
        x: FloatTensor<Self>,
        src: IntTensor<Self>,
        dst: IntTensor<Self>,
        rows: usize,
    ) -> FloatTensor<Self> {
        tracked::<C>(x, src, dst, None, rows)
    }

    fn gather_weigh_scatter(
        x: FloatTensor<Self>,
        src: IntTensor<Self>,
        dst: IntTensor<Self>,
        weight: FloatTensor<Self>,
        rows: usize,
    ) -> FloatTensor<Self> {
        tracked::<C>(x, src, dst, Some(weight), rows)
    }
}

/// The one pass as one autodiff node (the tensor operations where the pass does not apply).
fn tracked<C: CheckpointStrategy>(
    x: FloatTensor<Autodiff<Flex, C>>,
    src: IntTensor<Flex>,
    dst: IntTensor<Flex>,
    weight: Option<FloatTensor<Autodiff<Flex, C>>>,
    rows: usize,
) -> FloatTensor<Autodiff<Flex, C>> {
    let node = x.node();
    let input = x.primitive();
    let constant = weight.as_ref().map(|w| w.primitive().clone());
    let Some(out) = flex_gather_scatter(input, &src, &dst, constant.as_ref(), rows) else {
        return composed::<Autodiff<Flex, C>>(x, src, dst, weight, rows);
    };
    let input_rows = input.shape()[0];
    match ScatterBackward.prepare::<C>([node]).compute_bound().stateful() {
        OpsKind::Tracked(prep) => prep.finish((src, dst, constant, input_rows), out),
        OpsKind::UnTracked(prep) => prep.finish(out),
    }
}

/// The backward pass of one gather–weigh–scatter; the weights are constants.
#[derive(Debug)]
struct ScatterBackward;

impl Backward<Flex, 1> for ScatterBackward {
    /// The sources, the destinations, the weights and the input's row count.
    type State = (FlexTensor, FlexTensor, Option<FlexTensor>, usize);

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let (src, dst, weight, rows) = ops.state;
        let grad = grads.consume::<Flex>(&ops.node);
        let [parent] = ops.parents;
        if let Some(parent) = parent {
            let back = super::flex_or_composed(grad, dst, src, weight, rows);
            grads.register::<Flex>(parent.id, back);
        }
    }
}
