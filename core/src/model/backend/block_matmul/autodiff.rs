//! Training on Flex: the block matmul as one autodiff node whose backward pass is two gemm calls
//! per run of blocks, `dx = dy · W_rᵀ` and `dW_r += xᵀ · dy`, with no per-block copies.

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, Flex, TensorMetadata, tensor::FloatTensor, tensor::IntTensor};
use burn::prelude::TensorData;

use super::{BlockMatmulBackend, FlexOperands, composed};
use crate::model::backend::contiguous_f32;
use crate::model::backend::gemm::{Strided, gemm_into};

impl<C: CheckpointStrategy> BlockMatmulBackend for Autodiff<Flex, C> {
    fn block_matmul(
        x: FloatTensor<Self>,
        weights: FloatTensor<Self>,
        relation: IntTensor<Self>,
        fill: IntTensor<Self>,
        block_size: usize,
    ) -> FloatTensor<Self> {
        let inputs = contiguous_f32(x.primitive().clone()).zip(contiguous_f32(weights.primitive().clone()));
        let Some((values, matrices)) = inputs else {
            return composed::<Self>(x, weights, relation, block_size);
        };
        let Some(out) = FlexOperands::new(&values, &matrices, (&relation, &fill), block_size).map(|op| op.forward())
        else {
            return composed::<Self>(x, weights, relation, block_size);
        };
        match BlockMatmulBackward
            .prepare::<C>([x.node(), weights.node()])
            .compute_bound()
            .stateful()
        {
            OpsKind::Tracked(prep) => prep.finish((values, matrices, [relation, fill], block_size), out),
            OpsKind::UnTracked(prep) => prep.finish(out),
        }
    }
}

/// The backward pass of one block matmul.
#[derive(Debug)]
struct BlockMatmulBackward;

impl Backward<Flex, 2> for BlockMatmulBackward {
    /// The contiguous rows and matrices, the blocks' relations and fills, and the block size.
    type State = (FlexTensor, FlexTensor, [FlexTensor; 2], usize);

    fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, _: &mut Checkpointer) {
        let (x, weights, [relation, fill], block_size) = ops.state;
        let grad = contiguous_f32(grads.consume::<Flex>(&ops.node)).expect("an f32 gradient");
        let blocks = (&relation, &fill);
        let operands = FlexOperands::new(&x, &weights, blocks, block_size).expect("the forward pass's operands");
        let dy = grad.as_slice::<f32>().expect("contiguous");
        let [x_parent, weights_parent] = ops.parents;
        if let Some(parent) = x_parent {
            grads.register::<Flex>(parent.id, operands.input_gradient(dy));
        }
        if let Some(parent) = weights_parent {
            grads.register::<Flex>(parent.id, operands.weight_gradient(dy, weights.shape()[0]));
        }
    }
}

impl FlexOperands<'_> {
    /// `dx = dy · W_rᵀ`, run by run, `[rows, d_in]` (zero in the padding rows).
    fn input_gradient(&self, dy: &[f32]) -> FlexTensor {
        let (rows, d_in, d_out) = (self.rows, self.d_in, self.d_out);
        let mut dx = vec![0.0; rows * d_in];
        for run in &self.runs {
            gemm_into(
                [run.rows, d_in, d_out],
                (&mut dx[run.start * d_in..], d_in, false),
                Strided::rows(&dy[run.start * d_out..], d_out),
                Strided::transposed(self.matrix(run.relation), d_out),
            );
        }
        FlexTensor::from_data(TensorData::new(dx, [rows, d_in]))
    }

    /// `dW_r = Σ xᵀ · dy` over the runs of relation `r`, zero for relations without blocks,
    /// `[relations, d_in, d_out]`.
    fn weight_gradient(&self, dy: &[f32], relations: usize) -> FlexTensor {
        let (d_in, d_out) = (self.d_in, self.d_out);
        let mut dw = vec![0.0; relations * d_in * d_out];
        for run in &self.runs {
            gemm_into(
                [d_in, d_out, run.rows],
                (&mut dw[run.relation * d_in * d_out..], d_out, true),
                Strided::transposed(&self.x[run.start * d_in..], d_in),
                Strided::rows(&dy[run.start * d_out..], d_out),
            );
        }
        FlexTensor::from_data(TensorData::new(dw, [relations, d_in, d_out]))
    }
}
