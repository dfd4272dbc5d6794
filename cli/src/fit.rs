//! One training run with its progress report: carve the validation split, train, select.

use indicatif::{ProgressBar, ProgressStyle};
use scenerisk_core::model::ModelConfig;
use scenerisk_core::model::train::{Dataset, TrainConfig, Trained, train};
use scenerisk_core::split::{Rng, stratified_split};

use crate::opts::TrainArgs;

/// Trains on `data` with `config`, selecting on a stratified validation split of it, or on `test`
/// with `--paper-selection`. With `show_bar`, progress shows as a bar prefixed by `label`; without, not
/// at all (for worker processes, whose bars would garble one another).
pub fn fit(
    model: &ModelConfig,
    config: &TrainConfig,
    args: &TrainArgs,
    data: &Dataset,
    test: Option<&Dataset>,
    label: &str,
    show_bar: bool,
) -> Trained {
    let (train_set, select) = if args.paper_selection {
        (data.clone(), test.cloned())
    } else if args.val_frac > 0.0 {
        let (rest, val) = stratified_split(&data.labels, args.val_frac, &mut Rng::new(config.seed ^ 0xA11));
        (data.subset(&rest), Some(data.subset(&val)))
    } else {
        (data.clone(), None)
    };
    let bar = if show_bar {
        ProgressBar::new(config.epochs as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} epochs {msg} ({elapsed})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_prefix(label.to_owned());
    let trained = train(model, config, &train_set, select.as_ref(), &mut |s| {
        let select = s.select_loss.map_or(String::new(), |l| format!(" select {l:.4}"));
        bar.set_message(format!(
            "train {:.4}{select}{}",
            s.train_loss,
            if s.selected { " *" } else { "" }
        ));
        bar.inc(1);
    });
    bar.finish_and_clear();
    trained
}
