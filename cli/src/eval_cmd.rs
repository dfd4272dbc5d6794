//! `scenerisk eval`: repeated stratified splits, the paper's ablation table, and transfer.

use crate::output::outln;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use scenerisk_core::baseline::relation_profile::relation_profile;
use scenerisk_core::baseline::{Vehicles, closest_relation_m, min_corridor_gap_m};
use scenerisk_core::kinematics::clip_statistics;
use scenerisk_core::metrics::{Metrics, ReliabilityBin, expected_calibration_error, mean_sd, reliability};
use scenerisk_core::model::faithfulness::{Faithfulness, RemovalDrop};
use scenerisk_core::model::train::{Dataset, TrainConfig};
use scenerisk_core::model::{ModelConfig, device};
use scenerisk_core::split::{Rng, stratified_split};
use scenerisk_core::{Clip, GraphConfig, GraphTensors};

use crate::data::{labelled, require_both_classes};
use crate::eval_rows::{
    BASELINES, LEARNED_BASELINES, RowResult, baseline_row, boosted_baseline_row, cell, empty_row, learned_baseline_row,
    print_split,
};
use crate::fit::fit;
use crate::opts::GraphArgs;
use crate::opts::{ModelArgs, TrainArgs};
use crate::pixel_row::{pixel_config, pixel_row};
use crate::reliability::{BINS, print_table, svg, svg_path};
use crate::workers::{RunResult, run_in_workers, runs_of, write_worker_results};

/// Arguments of `scenerisk eval`.
#[derive(clap::Args)]
pub struct Args {
    /// Labelled clips to split into training and test parts.
    #[arg(long, required_unless_present = "train_on")]
    data: Option<PathBuf>,
    /// Number of random stratified splits (or of training seeds with `--train-on`).
    #[arg(long, default_value_t = 10, value_parser = crate::opts::at_least_one)]
    splits: usize,
    /// Fraction of every split held out for testing.
    #[arg(long, default_value_t = 0.3, value_parser = crate::opts::open_fraction)]
    test_frac: f64,
    /// Run the paper's ablation rows and print a markdown table.
    #[arg(long)]
    ablation: bool,
    /// Train on these clips (transfer mode, with `--test-on`).
    #[arg(long, requires = "test_on", conflicts_with = "data")]
    #[arg(required_unless_present = "data")]
    train_on: Option<PathBuf>,
    /// Test on these clips (transfer mode); repeat for several test sets, each with a table of
    /// its own, from the same trained models.
    #[arg(long, requires = "train_on")]
    test_on: Vec<PathBuf>,
    /// Learnability check: replace every label by the rule "a vehicle sharing a lane with the ego
    /// came within this many metres (a distance-relation bound) in some frame", read off the
    /// scene graphs. The graph baseline then scores 1.0; a model that learns the rule does too.
    #[arg(long, value_name = "METRES")]
    rule_labels: Option<f64>,
    /// With `--rule-labels`: count every vehicle, not only those sharing a lane with the ego (a
    /// rule the ego's own edges state, with no lanes to join).
    #[arg(long, requires = "rule_labels")]
    rule_any_lane: bool,
    /// Faithfulness of the explanations: for every risky test clip, remove the vehicle with the
    /// largest β-weighted α from every frame and score again, against removing a random other
    /// vehicle the model kept; reports how often the first lowers the risk more, and the mean
    /// drops.
    #[arg(long)]
    faithfulness: bool,
    /// Leave out the pixel baseline's row (a CNN + LSTM on bird's-eye rasters, trained once per
    /// split: the slowest baseline).
    #[arg(long)]
    no_pixel: bool,
    /// Also write every table's reliability diagram of the model rows as SVG here (with several
    /// `--test-on` sets, one file each, numbered from 1 before the extension).
    #[arg(long, value_name = "PATH")]
    reliability_svg: Option<PathBuf>,
    /// Where to write the run summary (JSON).
    #[arg(long, default_value = "eval-summary.json")]
    summary: PathBuf,
    /// Worker processes to share the training runs (each takes every N-th run; burn's autodiff is
    /// not safe to drive from two threads). The results and the output do not depend on it.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    jobs: u64,
    /// Internal: run as worker K of `--jobs`, training only the runs `i` with `i % jobs == K`.
    #[arg(long, hide = true, requires = "worker_out")]
    worker: Option<u64>,
    /// Internal: where a worker writes its results (JSON).
    #[arg(long, hide = true, requires = "worker")]
    worker_out: Option<PathBuf>,
    #[command(flatten)]
    graph: GraphArgs,
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    train: TrainArgs,
}

/// What `--data` must allow: the stratified split keeps one clip of each class on either side
/// once the class has two.
const SPLITS: &str = "splitting into training and test clips with both classes on either side";

/// Labelled clips as a dataset, with each clip's value of every threshold baseline and its
/// graph and kinematic summaries for the learned ones.
pub(crate) struct Labelled {
    pub clips: Vec<Clip>,
    pub data: Dataset,
    pub baselines: [Vec<f64>; 2],
    pub summaries: [Vec<Vec<f64>>; 2],
}

impl Labelled {
    /// One labelled set of every clip of `sets`, in order, and the range of each set's clips in it.
    fn concat(sets: Vec<Self>) -> (Self, Vec<std::ops::Range<usize>>) {
        let mut ranges = Vec::with_capacity(sets.len());
        let mut all = Self {
            clips: Vec::new(),
            data: Dataset::default(),
            baselines: [Vec::new(), Vec::new()],
            summaries: [Vec::new(), Vec::new()],
        };
        for set in sets {
            let start = all.clips.len();
            all.clips.extend(set.clips);
            let mut ratings = set.data.mean_ratings;
            ratings.resize(set.data.labels.len(), None);
            all.data.mean_ratings.extend(ratings);
            all.data.clips.extend(set.data.clips);
            all.data.labels.extend(set.data.labels);
            all.data.mirrored.extend(set.data.mirrored);
            for (into, from) in all.baselines.iter_mut().zip(set.baselines) {
                into.extend(from);
            }
            for (into, from) in all.summaries.iter_mut().zip(set.summaries) {
                into.extend(from);
            }
            ranges.push(start..all.clips.len());
        }
        (all, ranges)
    }

    /// The labelled clips of `path`; with `--rule-labels`, labelled by that rule instead. Their
    /// labels must hold `min` clips of each class, as `purpose` needs.
    fn load(
        path: &std::path::Path,
        (graph, mirror): (&GraphConfig, bool),
        args: &Args,
        (min, purpose): (usize, &str),
    ) -> anyhow::Result<Self> {
        let (clips, mut data) = labelled(path, graph, mirror)?;
        let gaps = clips.iter().map(min_corridor_gap_m).collect();
        let closest = |vehicles| -> Vec<f64> {
            data.clips
                .iter()
                .map(|g| closest_relation_m(g, graph, vehicles))
                .collect()
        };
        let relations = closest(Vehicles::SharingALane);
        if let Some(metres) = args.rule_labels {
            let rule = if args.rule_any_lane {
                closest(Vehicles::All)
            } else {
                relations.clone()
            };
            data.labels = rule.iter().map(|&v| u8::from(v <= metres)).collect();
            // The raters' ratings are not about these labels.
            data.mean_ratings.clear();
            let risky = data.labels.iter().filter(|&&l| l == 1).count();
            eprintln!(
                "{}: rule labels: {risky} of {} clips risky",
                path.display(),
                data.labels.len()
            );
        }
        let purpose = match args.rule_labels {
            Some(metres) => format!("{purpose}, with the labels of --rule-labels {metres},"),
            None => purpose.to_owned(),
        };
        require_both_classes(path, &data.labels, min, &purpose)?;
        let graphs = data.clips.iter().map(|g| relation_profile(g)).collect();
        let kinematics = clips.iter().map(clip_statistics).collect();
        Ok(Self {
            clips,
            data,
            baselines: [gaps, relations],
            summaries: [graphs, kinematics],
        })
    }

    /// What `values_of` gives for these clips (one value per clip), and their labels, at
    /// `indices`.
    pub(crate) fn pick<T: Clone>(&self, values_of: impl Fn(&Self) -> &[T], indices: &[usize]) -> (Vec<T>, Vec<u8>) {
        let values = values_of(self);
        indices
            .iter()
            .map(|&i| (values[i].clone(), self.data.labels[i]))
            .unzip()
    }
}

/// One table of `eval`: the baselines and the model rows on one test set.
struct Report<'a> {
    args: &'a Args,
    rows: &'a [(String, ModelConfig)],
    /// Every split's training indices and its test indices in this table's test set.
    splits: &'a [(Vec<usize>, Vec<usize>)],
    train_set: &'a Labelled,
    test_set: &'a Labelled,
    /// The pixel baseline's settings (with the first split's seed), unless `--no-pixel`; its runs follow the rows'.
    pixel: Option<scenerisk_core::baseline::pixel::PixelConfig>,
}

impl Report<'_> {
    /// Prints every split's line and the table, from the runs' `outcomes` (in run order, their
    /// risks over every test clip) restricted to the test clips at `range`; the rows.
    fn table(&self, outcomes: &[RunResult], range: std::ops::Range<usize>) -> Vec<RowResult> {
        let (splits, train_set, test_set) = (self.splits, self.train_set, self.test_set);
        let mut results: Vec<RowResult> = (0..BASELINES.len())
            .map(|b| baseline_row(b, splits, train_set, test_set))
            .collect();
        for b in 0..LEARNED_BASELINES.len() {
            results.push(learned_baseline_row(b, splits, train_set, test_set));
        }
        results.push(boosted_baseline_row(splits, train_set, test_set));
        if let Some(config) = &self.pixel {
            let tests: Vec<Vec<u8>> = splits
                .iter()
                .map(|(_, t)| test_set.pick(|s| &s.data.labels, t).0)
                .collect();
            let first = self.rows.len() * splits.len();
            results.push(pixel_row(&outcomes[first..], &tests, range.start, config.clone()));
        }
        for (r, (name, config)) in self.rows.iter().enumerate() {
            let mut row = empty_row(name, Some(config.clone()));
            let mut drops = Vec::new();
            let (mut pooled_labels, mut pooled_risks) = (Vec::new(), Vec::new());
            for (split, (_, test)) in splits.iter().enumerate() {
                let outcome = &outcomes[r * splits.len() + split];
                // A split's risks cover its test clips (`range` starts at 0); a transfer run's
                // cover every test set's, this one's from `range.start`.
                let offset = range.start;
                let risk = &outcome.risk[offset..offset + test.len()];
                let in_part = |(k, _): &&(usize, RemovalDrop)| (offset..offset + test.len()).contains(k);
                drops.extend(outcome.drops.iter().filter(in_part).map(|(_, d)| d.clone()));
                let labels: Vec<u8> = test.iter().map(|&i| test_set.data.labels[i]).collect();
                let m = Metrics::of(&labels, risk);
                let ece = expected_calibration_error(&reliability(&labels, risk, BINS));
                print_split(name, split, &m, &format!("epoch {}, ece {ece:.3}", outcome.best_epoch));
                row.splits.push(m);
                row.ece.push(ece);
                row.best_epochs.push(outcome.best_epoch);
                pooled_labels.extend(labels);
                pooled_risks.extend_from_slice(risk);
            }
            row.reliability = reliability(&pooled_labels, &pooled_risks, BINS);
            if self.args.faithfulness {
                let f = Faithfulness::of(&drops);
                outln!(
                    "{name} | faithfulness over {} risky test clips: removing the top-α vehicle lowers the risk more than removing a random kept one in {:.1} %; mean drop {:.3} against {:.3}",
                    f.clips,
                    100.0 * f.top_lowers_more,
                    f.mean_top_drop,
                    f.mean_random_drop
                );
                row.faithfulness = Some(f);
            }
            results.push(row);
        }
        outln!(
            "\n| Model | Accuracy | ROC AUC | F1 | MCC | Balanced acc. | ECE ({BINS} bins) |\n|---|---|---|---|---|---|---|"
        );
        for row in &results {
            let s = &row.splits;
            let ece = if row.ece.is_empty() {
                "—".to_owned()
            } else {
                let (mean, sd) = mean_sd(&row.ece);
                format!("{mean:.3}±{sd:.3}")
            };
            outln!(
                "| {} | {} | {} | {} | {} | {} | {ece} |",
                row.name,
                cell(s, |m| m.accuracy),
                cell(s, |m| m.auc),
                cell(s, |m| m.f1),
                cell(s, |m| m.mcc),
                cell(s, |m| m.balanced_accuracy)
            );
        }
        for row in results.iter().filter(|r| !r.reliability.is_empty()) {
            print_table(&row.name, &row.reliability);
        }
        results
    }
}

/// Trains on `train` and predicts `test` (whose clips are `test_clips`, for `--faithfulness`); a
/// worker process reports the run on stderr as it ends.
fn train_and_predict(
    (config, trees, graph): (&ModelConfig, usize, &GraphConfig),
    args: &Args,
    train_config: &TrainConfig,
    (train, test): (&Dataset, &Dataset),
    test_clips: &[&Clip],
    label: &str,
) -> anyhow::Result<RunResult> {
    let show_bar = args.worker.is_none();
    let (trained, _, _) = fit(
        (config, trees),
        train_config,
        &args.train,
        train,
        Some(test),
        label,
        show_bar,
    );
    let clips: Vec<&[GraphTensors]> = test.clips.iter().map(Vec::as_slice).collect();
    let risk = trained
        .model
        .risks(&clips, train_config.batch_size, &device::inference_device());
    if !show_bar {
        let m = Metrics::of(&test.labels, &risk);
        let line = format!(
            "{label}: done, epoch {} selected, test acc {:.3} auc {:.3}\n",
            trained.best_epoch, m.accuracy, m.auc
        );
        // One write of the whole line: `eprintln!` writes its pieces one by one to the unbuffered
        // stderr, so the lines of several worker processes could interleave mid-line.
        let _ = std::io::Write::write_all(&mut std::io::stderr(), line.as_bytes());
    }
    let mut drops = Vec::new();
    if args.faithfulness {
        let risky = test_clips
            .iter()
            .zip(&test.labels)
            .enumerate()
            .filter(|(_, (_, label))| **label == 1);
        for (k, (clip, _)) in risky {
            let seed = train_config.seed ^ (k as u64).wrapping_mul(0x9E37_79B9);
            let device = device::inference_device();
            let drop = trained.model.removal_drop(clip, graph, seed, &device);
            drops.extend(drop?.map(|d| (k, d)));
        }
    }
    Ok(RunResult {
        risk,
        best_epoch: trained.best_epoch,
        drops,
    })
}

/// Runs the baseline and every requested configuration and prints per-split lines and the summary.
pub fn run(args: &Args) -> anyhow::Result<ExitCode> {
    let configs = args.graph.configs(&args.model, &args.train)?;
    let (graph, best, train_config, trees) = (configs.graph, configs.model, configs.train, configs.trees);
    let loading = (&graph, train_config.mirror);
    let rows = if args.ablation {
        best.ablation()
    } else {
        vec![("model".into(), best)]
    };
    let (train_set, transfer) = match (&args.data, &args.train_on) {
        (Some(d), _) => (Labelled::load(d, loading, args, (2, SPLITS))?, None),
        (None, Some(a)) => {
            let purpose = (1, "a test set (for its ROC AUC)");
            let tests = args
                .test_on
                .iter()
                .map(|b| Labelled::load(b, (&graph, false), args, purpose))
                .collect::<Result<Vec<_>, _>>()?;
            (
                Labelled::load(a, loading, args, (1, "training"))?,
                Some(Labelled::concat(tests)),
            )
        }
        _ => bail!("give --data, or --train-on and --test-on"),
    };
    let data = &train_set.data;
    // Every split's (train, test) indices (transfer: every training clip, every test clip).
    let splits: Vec<(Vec<usize>, Vec<usize>)> = (0..args.splits)
        .map(|split| match &transfer {
            Some((test, _)) => ((0..data.len()).collect(), (0..test.data.len()).collect()),
            None => stratified_split(
                &data.labels,
                args.test_frac,
                &mut Rng::new(args.train.seed + split as u64),
            ),
        })
        .collect();
    let test_set = transfer.as_ref().map_or(&train_set, |(t, _)| t);
    let test_data = &test_set.data;
    // Every training run: model row `r` on split `split` is run `r * splits + split`; then the
    // pixel baseline's, as row `rows.len()`.
    let pixel = !args.no_pixel;
    let runs: Vec<(usize, usize)> = (0..rows.len() + usize::from(pixel))
        .flat_map(|r| (0..args.splits).map(move |split| (r, split)))
        .collect();
    let run = |i: usize| {
        let (r, split) = runs[i];
        let (train, test) = &splits[split];
        let seed = args.train.seed + split as u64;
        let test_clips: Vec<&Clip> = test.iter().map(|&i| &test_set.clips[i]).collect();
        let Some((name, config)) = rows.get(r) else {
            let label = format!("pixel baseline split {}/{}", split + 1, args.splits);
            let (train_clips, labels) = train_set.pick(|s| &s.clips, train);
            let train_clips: Vec<&Clip> = train_clips.iter().collect();
            let test_labels = test_set.pick(|s| &s.data.labels, test).0;
            let config = (&pixel_config(&train_config, seed), &args.train);
            let sets = ((&train_clips[..], &labels[..]), (&test_clips[..], &test_labels[..]));
            return Ok(crate::pixel_row::train_and_predict(sets.0, sets.1, config, &label));
        };
        let label = format!("{name} split {}/{}", split + 1, args.splits);
        let seeded = TrainConfig {
            seed,
            ..train_config.clone()
        };
        let sets = (&data.subset(train), &test_data.subset(test));
        train_and_predict((config, trees, &graph), args, &seeded, sets, &test_clips, &label)
    };
    let jobs = args.jobs as usize;
    if let (Some(worker), Some(out)) = (args.worker, &args.worker_out) {
        let mine = runs_of(worker as usize, jobs, runs.len())
            .map(run)
            .collect::<anyhow::Result<Vec<RunResult>>>()?;
        write_worker_results(out, &mine)?;
        return Ok(ExitCode::SUCCESS);
    }
    let outcomes = match jobs {
        1 => (0..runs.len()).map(run).collect::<Result<Vec<_>, _>>()?,
        _ => run_in_workers(jobs, runs.len())?,
    };
    // The test sets a table each: the one test set of the splits, or every `--test-on` set.
    let parts = match &transfer {
        Some((_, ranges)) => ranges.clone(),
        None => std::iter::once(0..test_data.len()).collect(),
    };
    let mut tables = Vec::new();
    for (p, range) in parts.iter().enumerate() {
        if let Some(path) = args.test_on.get(p).filter(|_| parts.len() > 1) {
            outln!("\n## tested on {}\n", path.display());
        }
        let part_splits: Vec<(Vec<usize>, Vec<usize>)> = splits
            .iter()
            .map(|(train, test)| {
                (
                    train.clone(),
                    test.iter().copied().filter(|i| range.contains(i)).collect(),
                )
            })
            .collect();
        let report = Report {
            args,
            rows: &rows,
            splits: &part_splits,
            train_set: &train_set,
            test_set,
            pixel: pixel.then(|| pixel_config(&train_config, args.train.seed)),
        };
        let rows = report.table(&outcomes, range.clone());
        if let Some(path) = &args.reliability_svg {
            let path = svg_path(path, p, parts.len());
            let title = args
                .test_on
                .get(p)
                .map_or("test splits".into(), |t| t.display().to_string());
            let model_rows: Vec<(String, Vec<ReliabilityBin>)> = rows
                .iter()
                .filter(|r| !r.reliability.is_empty())
                .map(|r| (r.name.clone(), r.reliability.clone()))
                .collect();
            crate::output::write_atomic(&path, &svg(&title, &model_rows))?;
        }
        tables.push(rows);
    }
    let mut summary = serde_json::json!({
        "splits": args.splits,
        "test_frac": args.test_frac,
        "transfer": transfer.is_some(),
        "rule_labels_m": args.rule_labels,
        "rule_any_lane": args.rule_any_lane,
        "selection": if args.train.paper_selection { "test-loss (paper)" } else { "validation-loss" },
        "train": train_config,
    });
    if tables.len() == 1 {
        summary["rows"] = serde_json::to_value(tables.remove(0))?;
    } else {
        let sets: Vec<_> = args
            .test_on
            .iter()
            .zip(tables)
            .map(|(path, rows)| serde_json::json!({"test_on": path, "rows": rows}))
            .collect();
        summary["test_sets"] = sets.into();
    }
    let text = serde_json::to_string_pretty(&summary)?;
    std::fs::write(&args.summary, text).with_context(|| args.summary.display().to_string())?;
    Ok(ExitCode::SUCCESS)
}
