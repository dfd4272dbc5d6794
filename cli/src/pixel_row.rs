//! `eval`'s pixel baseline row (`--no-pixel` leaves it out): the DeepTL-style CNN + LSTM of
//! `scenerisk_core::baseline::pixel` on bird's-eye rasters of the frames, trained once per split
//! (or training seed, with `--train-on`) as one more training run beside the model rows', on the
//! same training clips, validation split and seed, and scored on every test set.

use scenerisk_core::Clip;
use scenerisk_core::baseline::pixel::{PixelConfig, PixelData, train};
use scenerisk_core::metrics::Metrics;
use scenerisk_core::model::device;
use scenerisk_core::model::train::TrainConfig;

use crate::eval_rows::{RowResult, empty_row, print_split};
use crate::fit::validation_split;
use crate::opts::TrainArgs;
use crate::workers::RunResult;

/// The row's name.
pub const PIXEL_BASELINE: &str =
    "baseline: pixel CNN+LSTM (DeepTL-style) on bird's-eye rasters of the frames (learned)";

/// The pixel baseline's settings for a run of `train` with `seed`: the defaults of
/// [`PixelConfig`] (at most 40 epochs, stopped 10 after the best validation loss), with
/// `--epochs` and `--patience` where they are fewer, and `--batch-size`.
pub fn pixel_config(train: &TrainConfig, seed: u64) -> PixelConfig {
    let defaults = PixelConfig::new();
    let fewer = |a: Option<usize>, b: Option<usize>| a.into_iter().chain(b).min();
    PixelConfig {
        epochs: defaults.epochs.min(train.epochs),
        patience: fewer(defaults.patience, train.patience),
        batch_size: train.batch_size,
        seed,
        ..defaults
    }
}

/// One training run of the pixel baseline: trained on the clips `train` (with their `labels`),
/// selected on the validation split the graph models of the same seed carve (`--val-frac`; on
/// the test clips with `--paper-selection`), scored on `test`. Reports the run on stderr as it ends.
pub fn train_and_predict(
    (train_clips, labels): (&[&Clip], &[u8]),
    (test_clips, test_labels): (&[&Clip], &[u8]),
    (config, args): (&PixelConfig, &TrainArgs),
    label: &str,
) -> RunResult {
    let all = PixelData::of(train_clips, labels, config);
    let test = PixelData::of(test_clips, test_labels, config);
    let (fit, select) = if args.paper_selection {
        (all, Some(test.clone()))
    } else if args.val_frac > 0.0 {
        let (rest, val) = validation_split(labels, args.val_frac, config.seed);
        (all.subset(&rest), Some(all.subset(&val)))
    } else {
        (all, None)
    };
    let trained = train(config, &fit, select.as_ref());
    let risk = trained
        .model
        .risks(&test, config.batch_size, &device::inference_device());
    let m = Metrics::of(test_labels, &risk);
    let line = format!(
        "{label}: done, epoch {} of {} selected, test acc {:.3} auc {:.3}\n",
        trained.best_epoch, trained.epochs, m.accuracy, m.auc
    );
    // One write of the whole line, as the model rows' workers do.
    let _ = std::io::Write::write_all(&mut std::io::stderr(), line.as_bytes());
    RunResult {
        risk,
        best_epoch: trained.best_epoch,
        drops: Vec::new(),
    }
}

/// The row from the pixel runs' `outcomes` (one per split, in split order): every split's test
/// clips at `tests` (their `labels`), within the risks from `offset` on (a transfer run's risks
/// cover every test set).
pub fn pixel_row(outcomes: &[RunResult], tests: &[Vec<u8>], offset: usize, config: PixelConfig) -> RowResult {
    let mut row = RowResult {
        pixel: Some(config),
        ..empty_row(PIXEL_BASELINE, None)
    };
    for (split, (outcome, labels)) in outcomes.iter().zip(tests).enumerate() {
        let risk = &outcome.risk[offset..offset + labels.len()];
        let m = Metrics::of(labels, risk);
        print_split(PIXEL_BASELINE, split, &m, &format!("epoch {}", outcome.best_epoch));
        row.splits.push(m);
        row.best_epochs.push(outcome.best_epoch);
    }
    row
}
