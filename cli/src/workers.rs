//! `scenerisk eval --jobs N`: training runs in worker processes of this binary. burn's autodiff
//! is not safe to drive from two threads (tracel-ai/burn#5573: one thread's backward pass can
//! free the graph steps another is building), so the runs go to processes instead.

use std::path::Path;
use std::process::{Command, Stdio};

use anyhow::{Context, anyhow};
use scenerisk_core::model::faithfulness::RemovalDrop;
use serde::{Deserialize, Serialize};

/// What one training run gives: the test clips' risks and the selected epoch.
#[derive(Serialize, Deserialize)]
pub struct RunResult {
    /// Risk of every test clip, in test order.
    pub risk: Vec<f32>,
    /// The epoch that model selection picked.
    pub best_epoch: usize,
    /// With `eval --faithfulness`: every risky test clip's removal drops, by test position.
    #[serde(default)]
    pub drops: Vec<(usize, RemovalDrop)>,
}

/// The runs of `0..runs` that worker `worker` of `jobs` trains: every run `i` with
/// `i % jobs == worker`, in order.
pub fn runs_of(worker: usize, jobs: usize, runs: usize) -> impl Iterator<Item = usize> {
    (worker..runs).step_by(jobs)
}

/// Runs the training runs `0..runs` in `jobs` worker processes of this binary (worker `k` trains
/// [`runs_of`] `k`, as `eval --worker k`); their results in run order.
pub fn run_in_workers(jobs: usize, runs: usize) -> anyhow::Result<Vec<RunResult>> {
    let exe = std::env::current_exe().context("cannot find the scenerisk binary")?;
    let out = |k: usize| std::env::temp_dir().join(format!("scenerisk-eval-{}-{k}.json", std::process::id()));
    eprintln!(
        "eval: {runs} training runs in {jobs} worker processes; each reports the runs it ends, the results print when all are done"
    );
    let mut children = Vec::with_capacity(jobs);
    for k in 0..jobs {
        let child = Command::new(&exe)
            .args(std::env::args_os().skip(1))
            .arg("--worker")
            .arg(k.to_string())
            .arg("--worker-out")
            .arg(out(k))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .spawn()
            .with_context(|| format!("cannot start eval worker {k}"))?;
        children.push(child);
    }
    // Poll rather than wait in order, so the first worker to fail stops the others at once.
    let mut finished: Vec<Option<Vec<RunResult>>> = (0..jobs).map(|_| None).collect();
    while finished.iter().any(Option::is_none) {
        for (k, child) in children.iter_mut().enumerate() {
            if finished[k].is_some() {
                continue;
            }
            let outcome = match child.try_wait() {
                Ok(None) => continue,
                Ok(Some(status)) if status.success() => read_worker_results(&out(k)),
                Ok(Some(status)) => Err(anyhow!("eval worker {k} failed ({status}); its messages are above")),
                Err(e) => Err(e).with_context(|| format!("eval worker {k}")),
            };
            match outcome {
                Ok(results) => finished[k] = Some(results),
                Err(e) => {
                    for other in &mut children {
                        // Best effort: a worker that has already exited cannot be killed.
                        let _ = other.kill();
                        let _ = other.wait();
                    }
                    return Err(e);
                }
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let mut by_run: Vec<Option<RunResult>> = (0..runs).map(|_| None).collect();
    for (k, results) in finished.into_iter().flatten().enumerate() {
        for (i, result) in runs_of(k, jobs, runs).zip(results) {
            by_run[i] = Some(result);
        }
    }
    by_run
        .into_iter()
        .enumerate()
        .map(|(i, r)| r.with_context(|| format!("eval worker {} returned too few runs", i % jobs)))
        .collect()
}

/// A worker's results, read from `path` and the file removed.
fn read_worker_results(path: &Path) -> anyhow::Result<Vec<RunResult>> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    std::fs::remove_file(path).with_context(|| path.display().to_string())?;
    serde_json::from_str(&text).with_context(|| path.display().to_string())
}

/// Writes a worker's results to `path`.
pub fn write_worker_results(path: &Path, results: &[RunResult]) -> anyhow::Result<()> {
    let text = serde_json::to_string(results)?;
    std::fs::write(path, text).with_context(|| path.display().to_string())
}
