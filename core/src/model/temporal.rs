//! Temporal models over the frame embeddings: mean, LSTM-last and LSTM with temporal attention.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::softmax;

use super::backend::{lstm_cell, lstm_sequence};
use super::batch::GraphBatch;
use super::config::{ModelConfig, Temporal};

/// Stands for minus infinity in masked softmaxes.
const NEG_LARGE: f32 = -1e9;

/// An LSTM whose input projection runs once for the whole sequence (gate order i, f, o, g).
#[derive(Module, Debug)]
pub struct LstmCell {
    /// Input → 4 gates, with bias.
    pub input: Linear,
    /// Hidden → 4 gates, no bias.
    pub hidden: Linear,
}

impl LstmCell {
    /// A cell from `d_input` features to `d_hidden` units.
    pub fn new(d_input: usize, d_hidden: usize, device: &Device) -> Self {
        Self {
            input: LinearConfig::new(d_input, 4 * d_hidden).init(device),
            hidden: LinearConfig::new(d_hidden, 4 * d_hidden).with_bias(false).init(device),
        }
    }

    /// One step from the projected input `gx` (`[B, 4H]`) and state `(h, c)`.
    pub fn step(&self, gx: Tensor<2>, h: Tensor<2>, c: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        lstm_cell(gx, h.matmul(self.hidden.weight.val()), c)
    }

    /// Runs over the projected inputs `gx` (`[B, T, 4H]`, from [`Self::input`]) from a zero
    /// state: all hidden and all cell states `[B, T, H]`.
    pub fn run(&self, gx: Tensor<3>) -> (Tensor<3>, Tensor<3>) {
        let d = self.hidden.weight.dims()[0];
        let joint = lstm_sequence(gx, self.hidden.weight.val());
        (joint.clone().slice(s![.., .., 0..d]), joint.slice(s![.., .., d..2 * d]))
    }
}

/// The temporal part of the model.
#[derive(Module, Debug)]
pub struct TemporalModel {
    /// The sequence LSTM (`lstm_last`, `lstm_attn`).
    pub lstm: Option<LstmCell>,
    /// Luong "general" attention score `o_t · W h_last` (`lstm_attn`).
    pub attention: Option<Linear>,
    /// The decoder LSTM that takes the attention context for one step (`lstm_attn`).
    pub decoder: Option<LstmCell>,
}

impl TemporalModel {
    /// The temporal model of `config` over frame embeddings of width `dim`.
    pub fn new(config: &ModelConfig, dim: usize, device: &Device) -> Self {
        let h = config.lstm_hidden;
        let lstm = config.temporal != Temporal::Mean;
        let attn = config.temporal == Temporal::LstmAttn;
        Self {
            lstm: lstm.then(|| LstmCell::new(dim, h, device)),
            attention: attn.then(|| LinearConfig::new(h, h).with_bias(false).init(device)),
            decoder: attn.then(|| LstmCell::new(h, h, device)),
        }
    }

    /// Width of the clip embedding for `config` and frame embeddings of width `dim`.
    pub fn output_dim(config: &ModelConfig, dim: usize) -> usize {
        match config.temporal {
            Temporal::Mean => dim,
            _ => config.lstm_hidden,
        }
    }

    /// Clip embeddings `[B, out]` and frame weights β `[B, T]` from the embeddings of the
    /// batch's graphs `x` (`[G, D]`).
    pub fn forward(&self, x: Tensor<2>, batch: &GraphBatch) -> (Tensor<2>, Tensor<2>) {
        let (b, t) = (batch.layout.clips, batch.layout.t_max);
        let frames = |x: Tensor<2>| batch.per_frame(x).reshape([b as i32, t as i32, -1]);
        let mask = batch.frame_mask.clone();
        let Some(lstm) = &self.lstm else {
            let x = frames(x);
            let lengths = mask.clone().sum_dim(1);
            let beta = mask / lengths;
            let pooled = (x * beta.clone().reshape([b, t, 1])).sum_dim(1);
            return (pooled.reshape([b as i32, -1]), beta);
        };
        // Where frames share graphs, the input projection runs once per graph; otherwise on the
        // frames' layout, whose rounding training has always had.
        let gx = match batch.frame_graph {
            Some(_) => frames(lstm.input.forward(x)),
            None => lstm.input.forward(frames(x)),
        };
        let (hs, cs) = lstm.run(gx);
        let d = hs.dims()[2];
        let last = batch.last_frame.clone().reshape([b, 1, 1]).expand([b, 1, d]);
        let h_last = hs.clone().gather(1, last.clone()).reshape([b, d]);
        let (Some(attention), Some(decoder)) = (&self.attention, &self.decoder) else {
            let beta = batch.last_frame.clone().reshape([b, 1]).expand([b, t]);
            let steps = Tensor::<1, Int>::arange(0..t as i64, &hs.device()).reshape([1, t]);
            return (h_last, steps.expand([b, t]).equal(beta).float());
        };
        let c_last = cs.gather(1, last).reshape([b, d]);
        let scores = (attention.forward(hs.clone()) * h_last.clone().reshape([b, 1, d]))
            .sum_dim(2)
            .reshape([b, t])
            .mask_fill(mask.equal_elem(0.0), NEG_LARGE);
        let beta = softmax(scores, 1);
        let context = (hs * beta.clone().reshape([b, t, 1])).sum_dim(1).reshape([b, d]);
        let (h, _) = decoder.step(decoder.input.forward(context), h_last, c_last);
        (h, beta)
    }
}
