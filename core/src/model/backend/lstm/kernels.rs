//! The LSTM cell's loops on row-major `f32` rows, eight lanes at a time with `wide` (its `exp`
//! and `tanh` are vectorised; deterministic for a build, as `wide` picks its instructions when
//! compiling, not at run time).

use wide::f32x8;

/// Width of the vectors the loops work on.
const LANES: usize = 8;

/// What one cell update of `b` rows of `d` units writes.
pub struct CellRows {
    /// `[h' | c']` of every row, `[b, 2d]`.
    pub joint: Vec<f32>,
    /// `[i | f | o | g | tanh c']` of every row, `[b, 5d]`: what the backward pass needs (empty
    /// when not asked for).
    pub tape: Vec<f32>,
}

/// The cell update from the gate pre-activations `gx + gh` (`[b, 4d]`, gates i, f, o, g) and
/// the cell state `c` (`[b, d]`), with the tape if `taped`.
pub fn forward(gx: &[f32], gh: &[f32], c: &[f32], b: usize, d: usize, taped: bool) -> CellRows {
    let mut rows = CellRows {
        joint: vec![0.0; b * 2 * d],
        tape: if taped { vec![0.0; b * 5 * d] } else { Vec::new() },
    };
    for row in 0..b {
        let z = |gate: usize, lanes: &Lanes| {
            load(&gx[lanes.at(row * 4 * d + gate * d)]) + load(&gh[lanes.at(row * 4 * d + gate * d)])
        };
        for lanes in lanes(d) {
            let (i, f, o, g) = (
                sigmoid(z(0, &lanes)),
                sigmoid(z(1, &lanes)),
                sigmoid(z(2, &lanes)),
                z(3, &lanes).tanh(),
            );
            let cell = f * load(&c[lanes.at(row * d)]) + i * g;
            let tanh_cell = cell.tanh();
            store(o * tanh_cell, &mut rows.joint[lanes.at(row * 2 * d)]);
            store(cell, &mut rows.joint[lanes.at(row * 2 * d + d)]);
            if taped {
                for (k, value) in [i, f, o, g, tanh_cell].into_iter().enumerate() {
                    store(value, &mut rows.tape[lanes.at(row * 5 * d + k * d)]);
                }
            }
        }
    }
    rows
}

/// The gradients of the gate pre-activations (`[b, 4d]`) and of `c` (`[b, d]`) from the
/// forward pass's `tape`, its input `c`, and the gradient of `[h' | c']` (`[b, 2d]`).
#[cfg(feature = "train")]
pub fn backward(tape: &[f32], c: &[f32], grad: &[f32], b: usize, d: usize) -> (Vec<f32>, Vec<f32>) {
    let (mut dz, mut dc) = (vec![0.0; b * 4 * d], vec![0.0; b * d]);
    let one = f32x8::ONE;
    for row in 0..b {
        for lanes in lanes(d) {
            let taped = |k: usize| load(&tape[lanes.at(row * 5 * d + k * d)]);
            let (i, f, o, g, tanh_cell) = (taped(0), taped(1), taped(2), taped(3), taped(4));
            let dh = load(&grad[lanes.at(row * 2 * d)]);
            let d_cell = load(&grad[lanes.at(row * 2 * d + d)]) + dh * o * (one - tanh_cell * tanh_cell);
            let gates = [
                d_cell * g * i * (one - i),
                d_cell * load(&c[lanes.at(row * d)]) * f * (one - f),
                dh * tanh_cell * o * (one - o),
                d_cell * i * (one - g * g),
            ];
            for (k, value) in gates.into_iter().enumerate() {
                store(value, &mut dz[lanes.at(row * 4 * d + k * d)]);
            }
            store(d_cell * f, &mut dc[lanes.at(row * d)]);
        }
    }
    (dz, dc)
}

/// A run of at most [`LANES`] units.
struct Lanes {
    start: usize,
    end: usize,
}

impl Lanes {
    /// These units' indices in a row block that starts at `offset`.
    fn at(&self, offset: usize) -> std::ops::Range<usize> {
        offset + self.start..offset + self.end
    }
}

/// `0..d` cut into runs of [`LANES`] units.
fn lanes(d: usize) -> impl Iterator<Item = Lanes> {
    (0..d).step_by(LANES).map(move |start| Lanes {
        start,
        end: (start + LANES).min(d),
    })
}

/// Up to [`LANES`] values, zero-padded.
fn load(values: &[f32]) -> f32x8 {
    let mut lanes = [0.0; LANES];
    lanes[..values.len()].copy_from_slice(values);
    f32x8::from(lanes)
}

/// The first `out.len()` lanes of `v`.
fn store(v: f32x8, out: &mut [f32]) {
    out.copy_from_slice(&v.to_array()[..out.len()]);
}

/// The logistic function, lane by lane.
fn sigmoid(x: f32x8) -> f32x8 {
    f32x8::ONE / (f32x8::ONE + (-x).exp())
}
