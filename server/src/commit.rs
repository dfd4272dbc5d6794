//! Group commit for the hot write path (`next` leases and rating submissions).
//!
//! A request queues its job, then takes the write lock; whoever holds the lock drains the whole
//! queue and runs every queued job in ONE transaction, so concurrent annotators share one fsync.
//! Replies are sent only after the commit succeeded: an acknowledged rating is durable. If the
//! commit fails, every job of the batch gets a 500 (clients retry with the same submission id) and
//! the in-memory ledger is dropped, to be reloaded from the database. New leases and first blind
//! ratings are written late, a few multi-row statements per batch (see [`crate::writes`]).

use axum::http::StatusCode;
use tokio::sync::oneshot;

use crate::AppState;
use crate::error::{ApiError, ApiResult};
use crate::ratings::{Rating, Submission};
use crate::writes::Deferred;
use crate::{assign, ratings};

/// A unit of work for the committer.
pub enum Job {
    /// Hand the annotator a clip (`GET next`), skipping the listed clip ids.
    Next {
        /// Annotator id.
        annotator: i64,
        /// The annotator's campaign.
        campaign_id: i64,
        /// Clip ids the client already holds.
        skip: Vec<String>,
    },
    /// Store a rating.
    Rate {
        /// Annotator id.
        annotator: i64,
        /// The annotator's campaign.
        campaign_id: i64,
        /// The submission.
        submission: Box<Submission>,
    },
}

/// The result of a job.
pub enum Outcome {
    /// The leased clip id and lease expiry, or `None` when nothing is left.
    Next(Option<(String, i64)>),
    /// The stored rating and whether it was new (201) or a replay (200).
    Rate(StatusCode, Box<Rating>),
}

/// A queued job with its reply channel.
pub struct Pending {
    job: Job,
    reply: oneshot::Sender<ApiResult<Outcome>>,
}

/// Runs `job` through the group commit and waits for its outcome.
pub async fn run(state: &AppState, job: Job) -> ApiResult<Outcome> {
    let (reply, answer) = oneshot::channel();
    state
        .queue()
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .push(Pending { job, reply });
    // The batch runs in its own task: a client that disconnects cancels only its wait for the
    // answer, never a batch half way through (which would leave the ledger ahead of the database).
    let leader = state.clone();
    tokio::spawn(async move {
        let mut ledger = ClearOnPanic(leader.write_lock().await);
        let batch = std::mem::take(&mut *leader.queue().lock().unwrap_or_else(|p| p.into_inner()));
        if !batch.is_empty() {
            process(&leader, &mut ledger.0, batch).await;
        }
    });
    answer.await.unwrap_or_else(|_| Err(internal()))
}

/// The ledger for one batch: cleared if the batch panics half way, so the memory can never be
/// ahead of the database (a failed commit clears it too, in [`process`]).
struct ClearOnPanic<'a>(tokio::sync::MutexGuard<'a, crate::ledger::Ledger>);

impl Drop for ClearOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.clear();
        }
    }
}

fn internal() -> ApiError {
    ApiError::new(
        StatusCode::INTERNAL_SERVER_ERROR,
        "internal",
        "the write could not be committed; retry",
    )
}

impl Job {
    /// The campaign the job reads and writes.
    fn campaign_id(&self) -> i64 {
        match self {
            Self::Next { campaign_id, .. } | Self::Rate { campaign_id, .. } => *campaign_id,
        }
    }
}

/// The campaigns a batch touches, ascending (the lock order, so two servers never deadlock).
fn campaigns_of(batch: &[Pending]) -> Vec<i64> {
    let mut campaigns: Vec<i64> = batch.iter().map(|p| p.job.campaign_id()).collect();
    campaigns.sort_unstable();
    campaigns.dedup();
    campaigns
}

/// Opens the batch's transaction; on a shared database it first holds every touched campaign's
/// advisory lock until commit or rollback, and drops the campaigns another server changed.
async fn begin(
    state: &AppState,
    ledger: &mut crate::ledger::Ledger,
    batch: &[Pending],
    campaigns: &[i64],
) -> ApiResult<sqlx::Transaction<'static, sqlx::Any>> {
    let mut tx = state.db().pool.begin().await?;
    if ledger.is_shared() {
        for &id in campaigns {
            let version = crate::db::lock_campaign(&mut tx, id).await?;
            ledger.sync(id, version);
        }
        let submissions: Vec<uuid::Uuid> = batch
            .iter()
            .filter_map(|p| match &p.job {
                Job::Rate { submission, .. } => Some(submission.submission_id()),
                Job::Next { .. } => None,
            })
            .collect();
        ledger.prefetch_submissions(&state.db().pool, &submissions).await?;
    }
    Ok(tx)
}

/// Runs a batch in one transaction and answers every job.
async fn process(state: &AppState, ledger: &mut crate::ledger::Ledger, batch: Vec<Pending>) {
    let campaigns = campaigns_of(&batch);
    let mut tx = match begin(state, ledger, &batch, &campaigns).await {
        Ok(tx) => tx,
        Err(err) => {
            tracing::error!("cannot begin the batch: {}", err.message);
            batch.into_iter().for_each(|p| drop(p.reply.send(Err(internal()))));
            return;
        }
    };
    let mut deferred = Deferred::default();
    let mut results = Vec::with_capacity(batch.len());
    let mut failed = false;
    for (index, pending) in batch.into_iter().enumerate() {
        let result = match pending.job {
            Job::Next {
                annotator,
                campaign_id,
                skip,
            } => assign::lease(state, &mut deferred, ledger, annotator, campaign_id, &skip)
                .await
                .map(|lease| Some(Outcome::Next(lease))),
            Job::Rate {
                annotator,
                campaign_id,
                submission,
            } => {
                let writes = ratings::Writes {
                    tx: &mut tx,
                    deferred: &mut deferred,
                    job: index,
                };
                ratings::record(state, writes, ledger, annotator, campaign_id, *submission)
                    .await
                    .map(|stored| stored.map(|(status, rating)| Outcome::Rate(status, Box::new(rating))))
            }
        };
        failed |= result
            .as_ref()
            .is_err_and(|e| e.status == StatusCode::INTERNAL_SERVER_ERROR);
        results.push((pending.reply, result));
    }
    if !failed && let Err(err) = deferred.flush(&mut tx).await {
        tracing::error!("deferred writes failed: {err}");
        failed = true;
    }
    if !failed && ledger.is_shared() {
        for &id in &campaigns {
            if let Err(err) = crate::db::bump_ledger_version(&mut tx, id).await {
                tracing::error!("cannot bump the ledger version: {err}");
                failed = true;
            }
        }
    }
    for (index, rating) in deferred.stored.drain(..) {
        results[index].1 = Ok(Some(Outcome::Rate(StatusCode::CREATED, Box::new(rating))));
    }
    let committed = if failed {
        Err(sqlx::Error::Protocol("a job of the batch failed".into()))
    } else {
        tx.commit().await
    };
    match committed {
        Ok(()) => {
            if ledger.is_shared() {
                campaigns.iter().for_each(|&id| ledger.committed(id));
            }
            results.into_iter().for_each(|(reply, result)| {
                drop(reply.send(result.and_then(|outcome| outcome.ok_or_else(internal))));
            });
        }
        Err(err) => {
            tracing::error!("group commit failed: {err}");
            ledger.clear();
            results
                .into_iter()
                .for_each(|(reply, _)| drop(reply.send(Err(internal()))));
        }
    }
}
