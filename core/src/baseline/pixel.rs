//! The pixel baseline, after the image-based model the paper compares against (DeepTL, Yurtsever
//! et al.: a CNN per frame, an LSTM over the frames, a classifier): every clip becomes the
//! bird's-eye rasters of a few evenly spaced frames ([`crate::raster`]), each raster's paints one-hot
//! channels, three stride-2 3×3 convolutions with ReLU and a dense layer embed each frame, an LSTM
//! (the model's own, [`LstmCell`]) runs over the frames and a dense layer turns its last state
//! into two logits (safe, risky).
//!
//! Trained from scratch: no pretrained weights (none can be downloaded here, and an ImageNet CNN
//! would not know rasters anyway). It trains as the graph models do: Adam with weight decay, the
//! class-weighted cross-entropy ([`weighted_cross_entropy`], [`class_weights`]), seeded
//! shuffles ([`Rng`]) and the same model selection and early stopping ([`Selection`]).

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Linear, LinearConfig, PaddingConfig2d};
use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, GradientsParams};
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};

use crate::clip::Clip;
use crate::model::device;
use crate::model::temporal::LstmCell;
use crate::model::train::{Selection, class_weights, weighted_cross_entropy};
use crate::raster::{Paint, RasterConfig, clip_codes};
use crate::split::Rng;

/// Input channels: one per paint but [`Paint::Off`] (road, marking, car, truck, small, ego).
pub const CHANNELS: usize = Paint::ALL.len() - 1;

/// The pixel baseline's network and training settings.
#[derive(Config, Debug)]
pub struct PixelConfig {
    /// Frames per clip, evenly spaced from the first to the last ([`crate::raster::frame_indices`]).
    #[config(default = 8)]
    pub frames: usize,
    /// The raster of every frame.
    #[config(default = "RasterConfig::default()")]
    pub raster: RasterConfig,
    /// Output channels of the three convolutions (3×3, stride 2, padding 1).
    #[config(default = "[8, 16, 16]")]
    pub channels: [usize; 3],
    /// Width of a frame's embedding.
    #[config(default = 32)]
    pub features: usize,
    /// LSTM units.
    #[config(default = 32)]
    pub lstm_hidden: usize,
    /// Adam learning rate.
    #[config(default = 1e-3)]
    pub lr: f64,
    /// L2 weight decay.
    #[config(default = 5e-4)]
    pub weight_decay: f32,
    /// Clips per mini-batch.
    #[config(default = 16)]
    pub batch_size: usize,
    /// Passes over the training clips at most.
    #[config(default = 40)]
    pub epochs: usize,
    /// Stop once the selection loss has not improved for this many epochs.
    #[config(default = "Some(10)")]
    pub patience: Option<usize>,
    /// Seed of initialisation and shuffling.
    #[config(default = 0)]
    pub seed: u64,
}

/// The network: CNN per frame, LSTM over the frames, classifier.
#[derive(Module, Debug)]
pub struct PixelNet {
    /// The convolutions, in order.
    pub convs: Vec<Conv2d>,
    /// The last feature map → a frame's embedding.
    pub frame: Linear,
    /// The LSTM over the frame embeddings.
    pub lstm: LstmCell,
    /// The last LSTM state → 2 logits (safe, risky).
    pub out: Linear,
}

impl PixelConfig {
    /// A freshly initialised network on `device`.
    pub fn init(&self, device: &Device) -> PixelNet {
        let (mut c_in, mut w, mut h) = (CHANNELS, self.raster.width, self.raster.height);
        let mut convs = Vec::with_capacity(self.channels.len());
        for &c in &self.channels {
            let conv = Conv2dConfig::new([c_in, c], [3, 3])
                .with_stride([2, 2])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1));
            convs.push(conv.init(device));
            (c_in, w, h) = (c, w.div_ceil(2), h.div_ceil(2));
        }
        PixelNet {
            convs,
            frame: LinearConfig::new(c_in * w * h, self.features).init(device),
            lstm: LstmCell::new(self.features, self.lstm_hidden, device),
            out: LinearConfig::new(self.lstm_hidden, 2).init(device),
        }
    }
}

impl PixelNet {
    /// Logits `[B, 2]` of `clips` clips from their frames' one-hot rasters `[B · T, CHANNELS, H, W]`
    /// (clip by clip, each clip's frames in order).
    pub fn forward(&self, images: Tensor<4>, clips: usize) -> Tensor<2> {
        let mut x = images;
        for conv in &self.convs {
            x = relu(conv.forward(x));
        }
        let [n, c, h, w] = x.dims();
        let frames = relu(self.frame.forward(x.reshape([n, c * h * w])));
        let t = n / clips;
        let gx = self.lstm.input.forward(frames).reshape([clips as i32, t as i32, -1]);
        let (hs, _) = self.lstm.run(gx);
        let d = hs.dims()[2];
        self.out.forward(hs.slice(s![.., t - 1..t, ..]).reshape([clips, d]))
    }

    /// The risk (probability of "risky") of every clip of `data`, in batches of `batch_size`.
    pub fn risks(&self, data: &PixelData, batch_size: usize, device: &Device) -> Vec<f32> {
        let indices: Vec<usize> = (0..data.len()).collect();
        let mut risks = Vec::with_capacity(data.len());
        for chunk in indices.chunks(batch_size.max(1)) {
            let logits = self.forward(data.images(chunk, device), chunk.len());
            let risk = softmax(logits, 1).slice(s![.., 1..2]).reshape([chunk.len()]);
            risks.extend(
                risk.into_data()
                    .convert::<f32>()
                    .try_to_vec::<f32>()
                    .expect("float tensor"),
            );
        }
        risks
    }

    /// Mean weighted loss over `data` (as the graph models' selection loss).
    fn loss(&self, data: &PixelData, weights: [f32; 2], batch_size: usize, device: &Device) -> f64 {
        let indices: Vec<usize> = (0..data.len()).collect();
        let (mut sum, mut weight) = (0.0, 0.0);
        for chunk in indices.chunks(batch_size.max(1)) {
            let targets = data.targets(chunk);
            let w: f64 = targets.iter().map(|&t| f64::from(weights[usize::from(t > 0.5)])).sum();
            let logits = self.forward(data.images(chunk, device), chunk.len());
            let loss: f32 = weighted_cross_entropy(logits, &targets, weights).into_scalar();
            sum += f64::from(loss) * w;
            weight += w;
        }
        sum / weight.max(f64::MIN_POSITIVE)
    }
}

/// Labelled clips as the paint codes of their rasters.
#[derive(Debug, Clone, Default)]
pub struct PixelData {
    /// Every clip's rasters' paint codes (`frames × height × width`, frame by frame).
    pub codes: Vec<Vec<u8>>,
    /// Every clip's label (0 safe, 1 risky).
    pub labels: Vec<u8>,
    /// Frames per clip.
    pub frames: usize,
    /// Pixels per frame.
    pub pixels: usize,
    /// The rasters' shape (height, width).
    pub shape: [usize; 2],
}

impl PixelData {
    /// The rasters of `clips` as `config` draws them, with their `labels`.
    pub fn of(clips: &[&Clip], labels: &[u8], config: &PixelConfig) -> Self {
        let r = &config.raster;
        Self {
            codes: clips.iter().map(|c| clip_codes(c, config.frames, r)).collect(),
            labels: labels.to_vec(),
            frames: config.frames,
            pixels: r.width * r.height,
            shape: [r.height, r.width],
        }
    }

    /// The clips at `indices`.
    pub fn subset(&self, indices: &[usize]) -> Self {
        Self {
            codes: indices.iter().map(|&i| self.codes[i].clone()).collect(),
            labels: indices.iter().map(|&i| self.labels[i]).collect(),
            ..self.clone_empty()
        }
    }

    /// The same shape, no clips.
    fn clone_empty(&self) -> Self {
        Self {
            codes: Vec::new(),
            labels: Vec::new(),
            ..*self
        }
    }

    /// Number of clips.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// True without clips.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// The labels at `indices` as training targets.
    fn targets(&self, indices: &[usize]) -> Vec<f32> {
        indices.iter().map(|&i| f32::from(self.labels[i])).collect()
    }

    /// The one-hot rasters of the clips at `indices`, `[clips · frames, CHANNELS, H, W]`.
    pub fn images(&self, indices: &[usize], device: &Device) -> Tensor<4> {
        let p = self.pixels;
        let mut values = vec![0.0f32; indices.len() * self.frames * CHANNELS * p];
        for (k, &i) in indices.iter().enumerate() {
            for (f, frame) in self.codes[i].chunks(p).enumerate() {
                let base = (k * self.frames + f) * CHANNELS * p;
                for (pixel, &code) in frame.iter().enumerate() {
                    if code > 0 {
                        values[base + (code as usize - 1) * p + pixel] = 1.0;
                    }
                }
            }
        }
        let [h, w] = self.shape;
        let shape = [indices.len() * self.frames, CHANNELS, h, w];
        Tensor::from_data(TensorData::new(values, shape), device)
    }
}

/// A trained pixel network and how it got there.
#[derive(Debug, Clone)]
pub struct PixelTrained {
    /// The selected network, in inference mode.
    pub model: PixelNet,
    /// The epoch it was selected at.
    pub best_epoch: usize,
    /// The epochs that ran.
    pub epochs: usize,
}

/// One optimiser over one pixel network: what a training run steps. It holds the seeded training
/// device ([`device::HeldDevice`]) for its lifetime, as the graph models' trainer does.
pub struct PixelTrainer {
    /// The network being trained (autodiff device).
    pub model: PixelNet,
    device: device::HeldDevice,
    optim: burn::optim::ModuleOptimizer,
    lr: f64,
    weights: [f32; 2],
}

impl PixelTrainer {
    /// A fresh network of `config` on the training device, seeded with `config.seed`, whose loss
    /// weighs the classes by `weights`.
    pub fn new(config: &PixelConfig, weights: [f32; 2]) -> Self {
        let device = device::seeded(device::training_device(), config.seed);
        let decay = WeightDecayConfig::new(config.weight_decay);
        Self {
            model: config.init(&device),
            device,
            optim: AdamConfig::new().with_weight_decay(Some(decay)).init(),
            lr: config.lr,
            weights,
        }
    }

    /// One optimiser step on the clips of `data` at `indices`; returns its loss.
    pub fn step(&mut self, data: &PixelData, indices: &[usize]) -> f32 {
        let logits = self.model.forward(data.images(indices, &self.device), indices.len());
        let loss = weighted_cross_entropy(logits, &data.targets(indices), self.weights);
        let grads = GradientsParams::from_grads(loss.backward(), &self.model);
        let value = loss.into_scalar::<f32>();
        self.model = self.optim.step(self.lr, self.model.clone(), grads);
        value
    }
}

/// Trains on `train`, selecting the epoch with the lowest loss on `select` (the last epoch
/// without) and stopping early after `config.patience` epochs without a better one.
pub fn train(config: &PixelConfig, train: &PixelData, select: Option<&PixelData>) -> PixelTrained {
    assert!(!train.is_empty(), "no training clips");
    let weights = class_weights(&train.labels);
    let mut trainer = PixelTrainer::new(config, weights);
    let inference = device::inference_device();
    let mut rng = Rng::new(config.seed ^ 0x5EED);
    let mut order: Vec<usize> = (0..train.len()).collect();
    let mut selection = Selection::new(config.patience, select.is_some());
    let (mut best, mut epochs) = (trainer.model.valid(), 0);
    for epoch in 1..=config.epochs {
        rng.shuffle(&mut order);
        for chunk in order.chunks(config.batch_size.max(1)) {
            trainer.step(train, chunk);
        }
        let current = trainer.model.valid();
        let loss = select.map(|s| current.loss(s, weights, config.batch_size, &inference));
        if selection.observe(epoch, loss) {
            best = current;
        }
        epochs = epoch;
        if selection.stop(epoch) {
            break;
        }
    }
    PixelTrained {
        model: best,
        best_epoch: selection.best_epoch(),
        epochs,
    }
}
