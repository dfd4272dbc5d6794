//! Training: Adam with weight decay, class-weighted cross-entropy towards each clip's label (or
//! its soft target, [`soft_target`]), mini-batches of clips, and model selection on the lowest
//! loss of a held-out selection set.

use burn::module::{ModuleVisitor, Param};
use burn::optim::decay::WeightDecayConfig;
use burn::optim::{AdamConfig, GradientsAccumulator, GradientsParams};
use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use serde::Serialize;

use super::{GraphBatch, ModelConfig, RiskModel, device};
use crate::graph::GraphTensors;
use crate::split::Rng;

/// Optimisation settings; the defaults are the paper's.
#[derive(Config, Debug)]
pub struct TrainConfig {
    /// Adam learning rate.
    #[config(default = 5e-5)]
    pub lr: f64,
    /// L2 weight decay.
    #[config(default = 5e-4)]
    pub weight_decay: f32,
    /// Clips per mini-batch.
    #[config(default = 16)]
    pub batch_size: usize,
    /// Passes over the training clips.
    #[config(default = 200)]
    pub epochs: usize,
    /// Seed of parameter initialisation, dropout and shuffling.
    #[config(default = 0)]
    pub seed: u64,
    /// Stop once the selection loss has not improved for this many epochs (`None`: run them all).
    #[config(default = "None")]
    pub patience: Option<usize>,
    /// Train on each clip or its mirror image (left and right swapped), drawn anew for every clip
    /// in every epoch; needs [`Dataset::mirrored`]. Not in the paper.
    #[config(default = false)]
    pub mirror: bool,
    /// Split every mini-batch into this many shards, each run forward and backward on a thread
    /// of its own (their gradients summed in shard order). The result depends on the shard count,
    /// not on the machine's cores; 1 (the default) runs the whole batch on the calling thread.
    #[config(default = 1)]
    pub shards: usize,
    /// Train towards each clip's soft target ([`soft_target`]: where its raters' mean rating is
    /// known) instead of its 0/1 label, in the training and the selection loss. Not in the paper.
    #[config(default = false)]
    pub soft_labels: bool,
    /// Weigh every clip's loss by its class's inverse frequency ([`class_weights`]), as the
    /// paper does; without, every clip counts the same.
    #[config(default = true)]
    pub balance_classes: bool,
    /// Train this many networks one after the other (seeds `seed`, `seed + 1`, …, each selected
    /// on a validation split of its own) and average their outputs in one model
    /// ([`super::Ensemble`]). Not in the paper.
    #[config(default = 1)]
    pub independent_members: usize,
    /// Share of the training clips set aside (stratified, before anything is trained) to
    /// calibrate the finished model's risk on (`model::calibration`; 0: none, every clip trains).
    /// Not in the paper.
    #[config(default = 0.0)]
    pub calibration_frac: f64,
}

impl TrainConfig {
    /// The training of [`ModelConfig::kinematic`], chosen on validation data (see
    /// `docs/model-card.md`): a larger learning rate, early stopping after 20 epochs without a
    /// better validation loss, mirror images, the average of three models trained one after
    /// the other, and 15 % of the clips set aside for the calibration.
    pub fn kinematic() -> Self {
        Self {
            lr: 1e-3,
            patience: Some(20),
            mirror: true,
            independent_members: 3,
            calibration_frac: 0.15,
            ..Self::new()
        }
    }
}

/// Labelled clips as frame-graph sequences.
#[derive(Debug, Clone, Default)]
pub struct Dataset {
    /// The frame graphs of every clip.
    pub clips: Vec<Vec<GraphTensors>>,
    /// The label of every clip (0 safe, 1 risky).
    pub labels: Vec<u8>,
    /// The frame graphs of every clip's mirror image ([`crate::Clip::mirrored`]), for training with
    /// [`TrainConfig::mirror`]; empty otherwise.
    pub mirrored: Vec<Vec<GraphTensors>>,
    /// Every clip's raters' mean rating (−2 … +2) where it has one, for training with
    /// [`TrainConfig::soft_labels`] (empty: none has).
    pub mean_ratings: Vec<Option<f32>>,
}

impl Dataset {
    /// The clips at `indices`.
    pub fn subset(&self, indices: &[usize]) -> Self {
        let pick = |clips: &[Vec<GraphTensors>]| indices.iter().map(|&i| clips[i].clone()).collect();
        Self {
            clips: pick(&self.clips),
            labels: indices.iter().map(|&i| self.labels[i]).collect(),
            mirrored: if self.mirrored.is_empty() {
                Vec::new()
            } else {
                pick(&self.mirrored)
            },
            mean_ratings: if self.mean_ratings.is_empty() {
                Vec::new()
            } else {
                indices.iter().map(|&i| self.mean_ratings[i]).collect()
            },
        }
    }

    /// Every clip's training target, the probability of "risky" the loss pulls it towards: its
    /// [`soft_target`] when `soft`, else its label.
    pub fn targets(&self, soft: bool) -> Vec<f32> {
        let rating = |i: usize| {
            if soft {
                self.mean_ratings.get(i).copied().flatten()
            } else {
                None
            }
        };
        (0..self.len())
            .map(|i| soft_target(self.labels[i], rating(i)))
            .collect()
    }

    /// Number of clips.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// True without clips.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }
}

/// Losses after one epoch.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EpochStats {
    /// 1-based epoch.
    pub epoch: usize,
    /// Mean training loss over the epoch's batches (dropout on).
    pub train_loss: f64,
    /// Loss on the selection set (dropout off), if there is one.
    pub select_loss: Option<f64>,
    /// Whether this epoch's model became the selected one.
    pub selected: bool,
}

/// A trained model (a [`RiskModel`] from [`train`]; an ensemble of such runs) and how it got
/// there.
#[derive(Debug, Clone)]
pub struct Trained<M = RiskModel> {
    /// The selected model, in inference mode on the inference device.
    pub model: M,
    /// The epoch it was selected at.
    pub best_epoch: usize,
    /// Every epoch's losses.
    pub history: Vec<EpochStats>,
    /// The class weights the loss used (safe, risky).
    pub class_weights: [f32; 2],
}

/// The probability of "risky" a clip with `label` trains towards: with its raters' mean rating
/// (−2 … +2) its place on that scale, `(mean + 2) / 4`, so a clip the raters only just called
/// risky pulls the model less than one they all called dangerous; its label where there is no
/// rating or the two disagree (the label rule decides, e.g. risky only above a mean of 0).
pub fn soft_target(label: u8, mean_rating: Option<f32>) -> f32 {
    let hard = f32::from(label.min(1));
    match mean_rating.map(|mean| ((mean + 2.0) / 4.0).clamp(0.0, 1.0)) {
        Some(soft) if (soft > 0.5) == (label == 1) => soft,
        _ => hard,
    }
}

/// The class whose weight a clip with `target` carries: risky above one half.
fn class_of(target: f32) -> usize {
    usize::from(target > 0.5)
}

/// Inverse-frequency class weights `n / (2 n_c)`, 1 for an absent class.
pub fn class_weights(labels: &[u8]) -> [f32; 2] {
    let n = labels.len() as f32;
    let count = |c: u8| labels.iter().filter(|&&y| y == c).count() as f32;
    [0, 1].map(|c| if count(c) == 0.0 { 1.0 } else { n / (2.0 * count(c)) })
}

/// Weighted cross-entropy of `logits` (`[B, 2]`) towards `targets` (each row's probability of
/// "risky": its label, 0 or 1, or a soft target), normalised by the summed weights.
pub fn weighted_cross_entropy(logits: Tensor<2>, targets: &[f32], weights: [f32; 2]) -> Tensor<1> {
    weighted_cross_entropy_over(logits, targets, weights, summed_weight(targets, weights))
}

/// The summed class weights of `targets`.
fn summed_weight(targets: &[f32], weights: [f32; 2]) -> f32 {
    targets.iter().map(|&t| weights[class_of(t)]).sum()
}

/// Weighted cross-entropy of `logits` (`[B, 2]`) towards `targets`, normalised by `total` (a
/// whole batch's summed weights when these rows are one shard of it). Row `i` adds
/// `−w_i (t_i log p_risky + (1 − t_i) log p_safe)`; with a 0/1 target one of the two terms is an
/// exact zero.
fn weighted_cross_entropy_over(logits: Tensor<2>, targets: &[f32], weights: [f32; 2], total: f32) -> Tensor<1> {
    let device = logits.device();
    let b = targets.len();
    let column = |values: Vec<f32>| Tensor::<2>::from_data(TensorData::new(values, [b, 1]), &device);
    let risky = column(targets.to_vec());
    let safe = column(targets.iter().map(|&t| 1.0 - t).collect());
    let w = column(targets.iter().map(|&t| weights[class_of(t)]).collect());
    let log_p = log_softmax(logits, 1);
    let picked = log_p.clone().slice([0..b, 1..2]) * risky + log_p.slice([0..b, 0..1]) * safe;
    (picked * w).sum().neg() / total
}

/// Fixed mini-batches of a dataset and its training targets, built once on the inference device
/// and scored every epoch.
pub struct Batches(Vec<(GraphBatch, Vec<f32>)>);

impl Batches {
    /// The clips of `data` in order, `batch_size` at a time, towards their soft targets when
    /// `soft` ([`Dataset::targets`]).
    pub fn new(data: &Dataset, batch_size: usize, soft: bool) -> Self {
        let device = device::inference_device();
        let targets = data.targets(soft);
        let chunks = data
            .clips
            .chunks(batch_size.max(1))
            .zip(targets.chunks(batch_size.max(1)));
        Self(
            chunks
                .map(|(clips, targets)| {
                    let refs: Vec<&[GraphTensors]> = clips.iter().map(Vec::as_slice).collect();
                    (GraphBatch::new(&refs, &device), targets.to_vec())
                })
                .collect(),
        )
    }

    /// Mean weighted loss of `model` (inference mode) over the batches.
    pub fn loss(&self, model: &RiskModel, weights: [f32; 2]) -> f64 {
        let (mut sum, mut weight) = (0.0, 0.0);
        for (batch, targets) in &self.0 {
            let out = model.forward(batch);
            let w: f64 = targets.iter().map(|&t| f64::from(weights[class_of(t)])).sum();
            let loss: f32 = weighted_cross_entropy(out.logits, targets, weights).into_scalar();
            sum += f64::from(loss) * w;
            weight += w;
        }
        sum / weight.max(f64::MIN_POSITIVE)
    }
}

/// One optimiser over one model: what a training run steps. It holds the seeded training device
/// (see [`device::HeldDevice`]) for its lifetime, so trainings in one process run one at a time.
pub struct Trainer {
    /// The model being trained (autodiff device, training mode).
    pub model: RiskModel,
    device: device::HeldDevice,
    optim: burn::optim::ModuleOptimizer,
    lr: f64,
    weights: [f32; 2],
    shards: usize,
}

impl Trainer {
    /// A fresh network of `model` on the training device, seeded with `train.seed`.
    pub fn new(model: &ModelConfig, train: &TrainConfig, weights: [f32; 2]) -> Self {
        let device = device::seeded(device::training_device(), train.seed);
        let decay = WeightDecayConfig::new(train.weight_decay);
        Self {
            model: model.init(&device),
            device,
            optim: AdamConfig::new().with_weight_decay(Some(decay)).init(),
            lr: train.lr,
            weights,
            shards: train.shards.max(1),
        }
    }

    /// One optimiser step on one mini-batch towards its `targets` (labels, or soft targets as
    /// [`Dataset::targets`]); returns its loss.
    pub fn step<T: Copy + Into<f32>>(&mut self, clips: &[&[GraphTensors]], targets: &[T]) -> f32 {
        let (value, grads) = self.gradients(clips, targets, self.shards);
        self.model = self.optim.step(self.lr, self.model.clone(), grads);
        value
    }

    /// The loss of one mini-batch and the gradients of the model's parameters, computed in
    /// `shards` shards (as [`TrainConfig::shards`]).
    pub fn gradients<T: Copy + Into<f32>>(
        &self,
        clips: &[&[GraphTensors]],
        targets: &[T],
        shards: usize,
    ) -> (f32, GradientsParams) {
        let targets: Vec<f32> = targets.iter().map(|&t| t.into()).collect();
        if shards <= 1 || clips.len() < 2 {
            let total = summed_weight(&targets, self.weights);
            self.batch_gradients(&self.model, clips, &targets, total)
        } else {
            self.sharded_gradients(clips, &targets, shards)
        }
    }

    /// The loss of `clips` under `model`, normalised by `total`, and its gradients.
    fn batch_gradients(
        &self,
        model: &RiskModel,
        clips: &[&[GraphTensors]],
        targets: &[f32],
        total: f32,
    ) -> (f32, GradientsParams) {
        let batch = GraphBatch::new(clips, &self.device);
        let logits = model.forward(&batch).logits;
        let loss = weighted_cross_entropy_over(logits, targets, self.weights, total);
        let grads = loss.backward();
        let value = loss.into_scalar::<f32>();
        (value, GradientsParams::from_grads(grads, model))
    }

    /// The loss and gradients of one mini-batch, its shards run on threads of their own.
    ///
    /// Every shard gets its own copy of the model ([`Module::fork`]: fresh autodiff leaves, so
    /// no autodiff graph is shared between threads, which burn-autodiff 0.22 does not survive,
    /// tracel-ai/burn#5573) and its own dropout seeds, drawn here from the seeded device.
    fn sharded_gradients(&self, clips: &[&[GraphTensors]], targets: &[f32], shards: usize) -> (f32, GradientsParams) {
        // Initialised here (once, in visiting order), as every fork would initialise a lazily
        // initialised parameter anew.
        self.model.visit(&mut Initialise);
        let total = summed_weight(targets, self.weights);
        let seed = super::dropout::draw_seed(&self.device);
        let per_shard = clips.len().div_ceil(shards);
        let run = |k: usize, clips: &[&[GraphTensors]], targets: &[f32]| {
            let model = self.model.clone().fork(&self.device);
            let seed = seed.wrapping_add(k as u64);
            super::dropout::with_seeds(seed, || self.batch_gradients(&model, clips, targets, total))
        };
        let parts: Vec<_> = clips.chunks(per_shard).zip(targets.chunks(per_shard)).collect();
        let shards: Vec<(f32, GradientsParams)> = std::thread::scope(|scope| {
            let running: Vec<_> = parts[1..]
                .iter()
                .enumerate()
                .map(|(k, &(clips, targets))| scope.spawn(move || run(k + 1, clips, targets)))
                .collect();
            let first = run(0, parts[0].0, parts[0].1);
            std::iter::once(first)
                .chain(
                    running
                        .into_iter()
                        .map(|shard| shard.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic))),
                )
                .collect()
        });
        let mut sum = GradientsAccumulator::new();
        let mut value = 0.0;
        for (loss, grads) in shards {
            value += loss;
            sum.accumulate(&self.model, grads);
        }
        (value, sum.grads())
    }
}

/// Initialises every lazily initialised parameter it visits (in visiting order).
struct Initialise;

impl ModuleVisitor for Initialise {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        param.val();
    }
}

/// Model selection with early stopping, as [`train`] selects (and the pixel baseline,
/// `baseline::pixel`): the epoch with the lowest loss on a selection set, or the last epoch
/// without one; training stops `patience` epochs after the best.
#[derive(Debug, Clone)]
pub struct Selection {
    patience: Option<usize>,
    selecting: bool,
    best_score: f64,
    best_epoch: usize,
}

impl Selection {
    /// Nothing selected yet; `selecting` when there is a selection set.
    pub fn new(patience: Option<usize>, selecting: bool) -> Self {
        Self {
            patience,
            selecting,
            best_score: f64::INFINITY,
            best_epoch: 0,
        }
    }

    /// Records `epoch`'s selection loss (`None` without a selection set); whether that epoch's
    /// model becomes the selected one.
    pub fn observe(&mut self, epoch: usize, select_loss: Option<f64>) -> bool {
        let score = select_loss.unwrap_or(-(epoch as f64));
        let selected = score < self.best_score;
        if selected {
            (self.best_score, self.best_epoch) = (score, epoch);
        }
        selected
    }

    /// The selected epoch (0 before any).
    pub fn best_epoch(&self) -> usize {
        self.best_epoch
    }

    /// Whether training stops after `epoch`: `patience` epochs without a better selection loss.
    pub fn stop(&self, epoch: usize) -> bool {
        self.selecting && self.patience.is_some_and(|p| epoch - self.best_epoch >= p)
    }
}

/// Trains on `train`, selecting the epoch with the lowest loss on `select` (the last epoch when
/// `select` is `None`) and stopping early after `patience` epochs without a better one;
/// `on_epoch` sees every epoch's losses.
pub fn train(
    model: &ModelConfig,
    config: &TrainConfig,
    train: &Dataset,
    select: Option<&Dataset>,
    on_epoch: &mut dyn FnMut(&EpochStats),
) -> Trained {
    assert!(!train.is_empty(), "no training clips");
    assert!(
        !config.mirror || train.mirrored.len() == train.len(),
        "training with `mirror` needs the mirror image of every clip"
    );
    let weights = if config.balance_classes {
        class_weights(&train.labels)
    } else {
        [1.0, 1.0]
    };
    let targets = train.targets(config.soft_labels);
    let mut trainer = Trainer::new(model, config, weights);
    let mut rng = Rng::new(config.seed ^ 0x5EED);
    // Its own stream, so that the shuffle is the same with and without `mirror`.
    let mut mirror_rng = Rng::new(config.seed ^ 0x3141_5926);
    let mut order: Vec<usize> = (0..train.len()).collect();
    let mut best = trainer.model.valid();
    let mut selection = Selection::new(config.patience, select.is_some());
    let mut history = Vec::with_capacity(config.epochs);
    let select = select.map(|s| Batches::new(s, config.batch_size, config.soft_labels));
    for epoch in 1..=config.epochs {
        rng.shuffle(&mut order);
        let mut total = 0.0;
        for chunk in order.chunks(config.batch_size.max(1)) {
            let clips: Vec<&[GraphTensors]> = chunk
                .iter()
                .map(|&i| {
                    let mirrored = config.mirror && mirror_rng.below(2) == 1;
                    if mirrored { &train.mirrored[i] } else { &train.clips[i] }.as_slice()
                })
                .collect();
            let targets: Vec<f32> = chunk.iter().map(|&i| targets[i]).collect();
            total += f64::from(trainer.step(&clips, &targets)) * chunk.len() as f64;
        }
        let current = trainer.model.valid();
        let select_loss = select.as_ref().map(|s| s.loss(&current, weights));
        let selected = selection.observe(epoch, select_loss);
        if selected {
            best = current;
        }
        let stats = EpochStats {
            epoch,
            train_loss: total / train.len() as f64,
            select_loss,
            selected,
        };
        on_epoch(&stats);
        history.push(stats);
        if selection.stop(epoch) {
            break;
        }
    }
    Trained {
        model: best,
        best_epoch: selection.best_epoch(),
        history,
        class_weights: weights,
    }
}

#[cfg(test)]
mod tests {
    use super::soft_target;

    #[test]
    fn a_soft_target_is_the_mean_rating_on_a_zero_to_one_scale() {
        assert_eq!(soft_target(1, Some(2.0)), 1.0);
        assert_eq!(soft_target(1, Some(0.4)), 0.6);
        assert_eq!(soft_target(0, Some(-1.0)), 0.25);
        assert_eq!(soft_target(0, Some(0.0)), 0.5);
    }

    #[test]
    fn the_label_decides_without_a_rating_or_against_it() {
        assert_eq!(soft_target(1, None), 1.0);
        assert_eq!(soft_target(0, None), 0.0);
        // A label rule stricter than "mean above 0" called this mean safe.
        assert_eq!(soft_target(0, Some(0.4)), 0.0);
        assert_eq!(soft_target(1, Some(-0.2)), 1.0);
        assert_eq!(soft_target(1, Some(7.0)), 1.0);
    }
}
