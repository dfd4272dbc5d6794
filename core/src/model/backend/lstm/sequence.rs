//! A whole LSTM sequence on row-major `f32` slices: every step's hidden-state product by gemm
//! and the cell update by [`kernels`], and the backward pass through time. States are kept step-major (`[T, B, H]`), so one step's rows are contiguous and
//! the weight gradient is one product over every step.

use super::kernels;
use crate::model::backend::gemm::{Strided, gemm_into};

/// The states of every step of a sequence of `b` rows, `t` steps and `d` units, step-major.
#[derive(Debug, Clone)]
pub struct SequenceRows {
    /// Hidden states, `[t, b, d]`.
    pub h: Vec<f32>,
    /// Cell states, `[t, b, d]`.
    pub c: Vec<f32>,
    /// Every step's cell tape (see [`kernels::CellRows::tape`]), `[t, b, 5d]`; empty when not
    /// asked for.
    pub tape: Vec<f32>,
    /// Rows, steps and units.
    pub dims: [usize; 3],
}

/// Runs the LSTM from a zero state over the input gate pre-activations `gx` (`[b, t, 4d]`) with
/// the hidden-to-gates matrix `w` (`[d, 4d]`), keeping the tapes if `taped`.
pub fn forward(gx: &[f32], w: &[f32], [b, t, d]: [usize; 3], taped: bool) -> SequenceRows {
    let mut rows = SequenceRows {
        h: Vec::with_capacity(t * b * d),
        c: Vec::with_capacity(t * b * d),
        tape: Vec::with_capacity(if taped { t * b * 5 * d } else { 0 }),
        dims: [b, t, d],
    };
    let (zero, mut gh, mut gates) = (vec![0.0; b * d], vec![0.0; b * 4 * d], vec![0.0; b * 4 * d]);
    for step in 0..t {
        for (row, out) in gates.chunks_exact_mut(4 * d).enumerate() {
            out.copy_from_slice(&gx[(row * t + step) * 4 * d..][..4 * d]);
        }
        let (h, c) = match step {
            0 => (&zero[..], &zero[..]),
            _ => (rows.state(&rows.h, step - 1), rows.state(&rows.c, step - 1)),
        };
        gemm_into(
            [b, 4 * d, d],
            (&mut gh, 4 * d, false),
            Strided::rows(h, d),
            Strided::rows(w, 4 * d),
        );
        let cell = kernels::forward(&gates, &gh, c, b, d, taped);
        for joint in cell.joint.chunks_exact(2 * d) {
            rows.h.extend_from_slice(&joint[..d]);
            rows.c.extend_from_slice(&joint[d..]);
        }
        rows.tape.extend_from_slice(&cell.tape);
    }
    rows
}

impl SequenceRows {
    /// The `[b, d]` rows of step `step` of `states` (`h` or `c`).
    fn state<'a>(&self, states: &'a [f32], step: usize) -> &'a [f32] {
        let [b, _, d] = self.dims;
        &states[step * b * d..][..b * d]
    }

    /// `[h_t | c_t]` of every row and step, `[b, t, 2d]`.
    pub fn joint(&self) -> Vec<f32> {
        let [b, t, d] = self.dims;
        let mut joint = Vec::with_capacity(b * t * 2 * d);
        for row in 0..b {
            for step in 0..t {
                let at = (step * b + row) * d;
                joint.extend_from_slice(&self.h[at..at + d]);
                joint.extend_from_slice(&self.c[at..at + d]);
            }
        }
        joint
    }

    /// The gradients of `gx` (`[b, t, 4d]`) and of `w` (`[d, 4d]`) from the gradient of
    /// [`Self::joint`] (`grad`, `[b, t, 2d]`), through time from the last step back.
    #[cfg(feature = "train")]
    pub fn backward(&self, w: &[f32], grad: &[f32]) -> (Vec<f32>, Vec<f32>) {
        let [b, t, d] = self.dims;
        let (mut dh, mut dc) = (vec![0.0; b * d], vec![0.0; b * d]);
        let mut dz = vec![0.0; t * b * 4 * d];
        let zero = vec![0.0; b * d];
        let mut incoming = vec![0.0; b * 2 * d];
        for step in (0..t).rev() {
            for (row, out) in incoming.chunks_exact_mut(2 * d).enumerate() {
                let from = &grad[(row * t + step) * 2 * d..][..2 * d];
                let (carried_h, carried_c) = (&dh[row * d..][..d], &dc[row * d..][..d]);
                let carried = carried_h.iter().chain(carried_c);
                out.iter_mut()
                    .zip(from.iter().zip(carried))
                    .for_each(|(o, (g, c))| *o = g + c);
            }
            let c = if step == 0 {
                &zero[..]
            } else {
                self.state(&self.c, step - 1)
            };
            let tape = &self.tape[step * b * 5 * d..][..b * 5 * d];
            let (gates, d_cell) = kernels::backward(tape, c, &incoming, b, d);
            gemm_into(
                [b, d, 4 * d],
                (&mut dh, d, false),
                Strided::rows(&gates, 4 * d),
                Strided::transposed(w, 4 * d),
            );
            dc = d_cell;
            dz[step * b * 4 * d..][..b * 4 * d].copy_from_slice(&gates);
        }
        // `dW = Σ_t h_{t-1}ᵀ · dz_t`: step-major rows line step t - 1's states up with step t's
        // gate gradients, so this is one product over every row of steps 1.. (step 0 starts
        // from a zero state).
        let mut dw = vec![0.0; d * 4 * d];
        if t > 1 {
            gemm_into(
                [d, 4 * d, (t - 1) * b],
                (&mut dw, 4 * d, false),
                Strided::transposed(&self.h, d),
                Strided::rows(&dz[b * 4 * d..], 4 * d),
            );
        }
        let mut dgx = Vec::with_capacity(b * t * 4 * d);
        for row in 0..b {
            for step in 0..t {
                dgx.extend_from_slice(&dz[(step * b + row) * 4 * d..][..4 * d]);
            }
        }
        (dgx, dw)
    }
}
