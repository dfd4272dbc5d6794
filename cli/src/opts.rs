//! Model and training options shared by `train` and `eval`.

use scenerisk_core::model::train::TrainConfig;
use scenerisk_core::model::{Aggregation, ModelConfig, Pooling, Readout, Temporal};

use crate::clips::CliError;

/// Model hyper-parameters; the defaults are the paper's best configuration.
#[derive(clap::Args, Clone)]
pub struct ModelArgs {
    /// MR-GCN layers, 0..=3 (0 = "No MR-GCN").
    #[arg(long, default_value_t = 2)]
    pub layers: usize,
    /// Width of every MR-GCN layer.
    #[arg(long, default_value_t = 100)]
    pub hidden: usize,
    /// Node pooling: none, topk or sagpool.
    #[arg(long, default_value = "sagpool", value_parser = parse_pooling)]
    pub pooling: Pooling,
    /// Fraction of nodes pooling keeps.
    #[arg(long, default_value_t = 0.5)]
    pub pool_ratio: f64,
    /// Frame readout: sum, mean or max.
    #[arg(long, default_value = "sum", value_parser = parse_readout)]
    pub readout: Readout,
    /// Temporal model: mean, lstm-last or lstm-attn.
    #[arg(long, default_value = "lstm-attn", value_parser = parse_temporal)]
    pub temporal: Temporal,
    /// LSTM width.
    #[arg(long, default_value_t = 100)]
    pub lstm_hidden: usize,
    /// Dropout probability.
    #[arg(long, default_value_t = 0.1)]
    pub dropout: f64,
    /// Add each vehicle's position, speed and heading relative to the ego to its node features
    /// (off by default, as in the paper).
    #[arg(long)]
    pub kinematic: bool,
    /// How each MR-GCN layer combines a relation's sources: mean (the paper) or sum.
    #[arg(long, default_value = "mean", value_parser = parse_aggregation)]
    pub aggregation: Aggregation,
}

/// Optimisation options; the defaults are the paper's.
#[derive(clap::Args, Clone)]
pub struct TrainArgs {
    /// Adam learning rate (the paper tried 5e-4, 1e-4 and 5e-5).
    #[arg(long, default_value_t = 5e-5, value_parser = positive)]
    pub lr: f64,
    /// L2 weight decay.
    #[arg(long, default_value_t = 5e-4, value_parser = non_negative)]
    pub weight_decay: f32,
    /// Clips per mini-batch.
    #[arg(long, default_value_t = 16, value_parser = at_least_one)]
    pub batch_size: usize,
    /// Training epochs.
    #[arg(long, default_value_t = 200, value_parser = at_least_one)]
    pub epochs: usize,
    /// Seed of initialisation, dropout, shuffling and splits.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Stop once the validation loss has not improved for this many epochs (default: run every epoch).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub patience: Option<u64>,
    /// Fraction of the training clips held out (stratified) for model selection, in [0, 1)
    /// (0: keep the last epoch).
    #[arg(long, default_value_t = 0.15, value_parser = fraction_below_one)]
    pub val_frac: f64,
    /// Select the epoch with the lowest *test* loss, as the reference code did (optimistic; for
    /// comparison with the paper only).
    #[arg(long)]
    pub paper_selection: bool,
    /// Train on each clip or its mirror image (left and right swapped), drawn anew every epoch
    /// (data augmentation; not in the paper). Validation and test clips are never mirrored.
    #[arg(long)]
    pub mirror: bool,
    /// Split every mini-batch into this many shards, trained at once on threads of their own
    /// (faster on several cores; with `eval --jobs`, jobs × shards threads). The trained model
    /// depends on the shard count, not on the machine.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=64))]
    pub shards: u64,
}

/// A count of at least 1.
pub fn at_least_one(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("expected at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// A number that passes `ok`, or `expected` as the error.
fn number_where<T: std::str::FromStr<Err = std::num::ParseFloatError>>(
    s: &str,
    ok: impl Fn(&T) -> bool,
    expected: &str,
) -> Result<T, String> {
    let x = s.parse::<T>().map_err(|e| e.to_string())?;
    if ok(&x) {
        Ok(x)
    } else {
        Err(format!("expected {expected}"))
    }
}

/// A finite number above 0.
fn positive(s: &str) -> Result<f64, String> {
    number_where(s, |x: &f64| x.is_finite() && *x > 0.0, "a finite number above 0")
}

/// A finite number of at least 0.
fn non_negative(s: &str) -> Result<f32, String> {
    number_where(s, |x: &f32| x.is_finite() && *x >= 0.0, "a finite number of at least 0")
}

/// A fraction in [0, 1).
fn fraction_below_one(s: &str) -> Result<f64, String> {
    number_where(s, |x: &f64| (0.0..1.0).contains(x), "a fraction in [0, 1)")
}

/// A fraction strictly between 0 and 1.
pub fn open_fraction(s: &str) -> Result<f64, String> {
    number_where(s, |x: &f64| *x > 0.0 && *x < 1.0, "a fraction strictly between 0 and 1")
}

fn parse_pooling(s: &str) -> Result<Pooling, String> {
    match s {
        "none" => Ok(Pooling::None),
        "topk" => Ok(Pooling::TopK),
        "sagpool" => Ok(Pooling::SagPool),
        _ => Err("expected none, topk or sagpool".into()),
    }
}

fn parse_aggregation(s: &str) -> Result<Aggregation, String> {
    match s {
        "mean" => Ok(Aggregation::Mean),
        "sum" => Ok(Aggregation::Sum),
        _ => Err("expected mean or sum".into()),
    }
}

fn parse_readout(s: &str) -> Result<Readout, String> {
    match s {
        "sum" => Ok(Readout::Sum),
        "mean" => Ok(Readout::Mean),
        "max" => Ok(Readout::Max),
        _ => Err("expected sum, mean or max".into()),
    }
}

fn parse_temporal(s: &str) -> Result<Temporal, String> {
    match s {
        "mean" => Ok(Temporal::Mean),
        "lstm-last" => Ok(Temporal::LstmLast),
        "lstm-attn" => Ok(Temporal::LstmAttn),
        _ => Err("expected mean, lstm-last or lstm-attn".into()),
    }
}

impl ModelArgs {
    /// The model configuration, checked.
    pub fn config(&self) -> Result<ModelConfig, CliError> {
        let config = ModelConfig {
            layers: self.layers,
            hidden: self.hidden,
            pooling: self.pooling,
            pool_ratio: self.pool_ratio,
            readout: self.readout,
            temporal: self.temporal,
            lstm_hidden: self.lstm_hidden,
            dropout: self.dropout,
            kinematic: self.kinematic,
            aggregation: self.aggregation,
            relations: scenerisk_core::Relation::COUNT,
        };
        config.validate()?;
        Ok(config)
    }
}

impl TrainArgs {
    /// The training configuration with `seed` in place of `--seed`.
    pub fn config(&self, seed: u64) -> TrainConfig {
        TrainConfig {
            lr: self.lr,
            weight_decay: self.weight_decay,
            batch_size: self.batch_size,
            epochs: self.epochs,
            seed,
            patience: self.patience.map(|p| p as usize),
            mirror: self.mirror,
            shards: self.shards as usize,
        }
    }
}
