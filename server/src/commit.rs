//! Group commit for the hot write path (`next` leases, rating submissions and the reveal's answers).
//!
//! A request queues its job, then takes the write lock; whoever holds the lock drains the whole
//! queue and runs every queued job in ONE transaction, so concurrent annotators share one fsync.
//! Replies are sent only after the commit succeeded: an acknowledged rating is durable. If the
//! commit fails, every job of the batch gets a 500 (clients retry with the same submission id) and
//! the in-memory ledger is dropped, to be reloaded from the database. New leases and first blind
//! ratings are written late, a few multi-row statements per batch (see [`crate::writes`]).
//!
//! Data flows one way: the routes (`annotate`) call [`next`], [`rate`] and [`answer`]; a batch
//! calls `assign::lease`, `ratings::record` and `answers::record`, which use the `ledger` and the
//! late `writes`.

use axum::http::StatusCode;
use tokio::sync::oneshot;

use crate::error::{ApiError, ApiResult};
use crate::ledger::Ledger;
use crate::wire::{Answer, Rating, StoredAnswer, Submission};
use crate::writes::Deferred;
use crate::{AppState, answers, assign, ratings};

/// The answer to `next`: the leased clip id and lease expiry, or `None` when nothing is left.
type Lease = Option<(String, i64)>;
/// The answer to a rating: the stored row, new (201) or a replay (200).
type Stored = (StatusCode, Rating);
/// Where a `next` job's answer goes, and the answer.
type LeaseAnswer = (oneshot::Sender<ApiResult<Lease>>, ApiResult<Lease>);
/// Where a rating job's answer goes, and the answer (`None` until its late write is flushed).
type RatingAnswer = (oneshot::Sender<ApiResult<Stored>>, ApiResult<Option<Stored>>);
/// The answer to a reveal's answer: the stored row, new (201) or a replay (200).
type Answered = (StatusCode, StoredAnswer);
/// Where an answer job's reply goes, and the reply.
type AnswerReply = (oneshot::Sender<ApiResult<Answered>>, ApiResult<Answered>);

/// A unit of work for the committer, with the channel its typed answer goes to.
pub enum Job {
    /// Hand the annotator a clip (`GET next`), skipping the listed clip ids.
    Next {
        /// Annotator id.
        annotator: i64,
        /// The annotator's campaign.
        campaign_id: i64,
        /// Clip ids the client already holds.
        skip: Vec<String>,
        /// Where the answer goes.
        reply: oneshot::Sender<ApiResult<Lease>>,
    },
    /// Store a rating.
    Rate {
        /// Annotator id.
        annotator: i64,
        /// The annotator's campaign.
        campaign_id: i64,
        /// The submission.
        submission: Box<Submission>,
        /// Where the answer goes.
        reply: oneshot::Sender<ApiResult<Stored>>,
    },
    /// Store the reveal's answer.
    Answer {
        /// Annotator id.
        annotator: i64,
        /// The annotator's campaign.
        campaign_id: i64,
        /// The answer.
        answer: Answer,
        /// Where the reply goes.
        reply: oneshot::Sender<ApiResult<Answered>>,
    },
}

impl Job {
    /// The campaign the job reads and writes.
    fn campaign_id(&self) -> i64 {
        match self {
            Self::Next { campaign_id, .. } | Self::Rate { campaign_id, .. } | Self::Answer { campaign_id, .. } => {
                *campaign_id
            }
        }
    }
}

/// Leases the annotator's next clip through the group commit.
pub async fn next(state: &AppState, annotator: i64, campaign_id: i64, skip: Vec<String>) -> ApiResult<Lease> {
    let (reply, answer) = oneshot::channel();
    enqueue(
        state,
        Job::Next {
            annotator,
            campaign_id,
            skip,
            reply,
        },
    );
    answer.await.unwrap_or_else(|_| Err(internal()))
}

/// Stores a rating through the group commit.
pub async fn rate(state: &AppState, annotator: i64, campaign_id: i64, submission: Submission) -> ApiResult<Stored> {
    let (reply, answer) = oneshot::channel();
    enqueue(
        state,
        Job::Rate {
            annotator,
            campaign_id,
            submission: Box::new(submission),
            reply,
        },
    );
    answer.await.unwrap_or_else(|_| Err(internal()))
}

/// Stores the reveal's answer through the group commit.
pub async fn answer(state: &AppState, annotator: i64, campaign_id: i64, answer: Answer) -> ApiResult<Answered> {
    let (reply, answered) = oneshot::channel();
    enqueue(
        state,
        Job::Answer {
            annotator,
            campaign_id,
            answer,
            reply,
        },
    );
    answered.await.unwrap_or_else(|_| Err(internal()))
}

/// Queues `job` and makes sure a batch will run it.
fn enqueue(state: &AppState, job: Job) {
    state.queue().lock().unwrap_or_else(|p| p.into_inner()).push(job);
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
}

/// The ledger for one batch: cleared if the batch panics half way, so the memory can never be
/// ahead of the database (a failed commit clears it too, in [`process`]).
struct ClearOnPanic<'a>(tokio::sync::MutexGuard<'a, Ledger>);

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

/// The campaigns a batch touches, ascending (the lock order, so two servers never deadlock).
fn campaigns_of(batch: &[Job]) -> Vec<i64> {
    let mut campaigns: Vec<i64> = batch.iter().map(Job::campaign_id).collect();
    campaigns.sort_unstable();
    campaigns.dedup();
    campaigns
}

/// Opens the batch's transaction; on a shared database it first holds every touched campaign's
/// advisory lock until commit or rollback, drops the campaigns another server changed and learns
/// which of the batch's submission ids are stored.
async fn begin(
    state: &AppState,
    ledger: &mut Ledger,
    batch: &[Job],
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
            .filter_map(|job| match job {
                Job::Rate { submission, .. } => Some(submission.submission_id),
                Job::Next { .. } | Job::Answer { .. } => None,
            })
            .collect();
        ledger.prefetch_submissions(&state.db().pool, &submissions).await?;
    }
    Ok(tx)
}

/// The replies of a batch, sent only once it committed. A rating answered `None` was queued as
/// a late write; the flush fills it in by its index in `ratings`.
#[derive(Default)]
struct Replies {
    leases: Vec<LeaseAnswer>,
    ratings: Vec<RatingAnswer>,
    answers: Vec<AnswerReply>,
}

impl Replies {
    /// Whether a job failed on the server's side (then the whole batch is rolled back).
    fn any_internal(&self) -> bool {
        let internal = |e: &ApiError| e.status == StatusCode::INTERNAL_SERVER_ERROR;
        self.leases.iter().any(|(_, r)| r.as_ref().is_err_and(internal))
            || self.ratings.iter().any(|(_, r)| r.as_ref().is_err_and(internal))
            || self.answers.iter().any(|(_, r)| r.as_ref().is_err_and(internal))
    }

    /// Sends every answer (after the commit).
    fn send(self) {
        for (reply, result) in self.leases {
            drop(reply.send(result));
        }
        for (reply, result) in self.ratings {
            drop(reply.send(result.and_then(|stored| stored.ok_or_else(internal))));
        }
        for (reply, result) in self.answers {
            drop(reply.send(result));
        }
    }

    /// Answers every job with a 500 (the batch was rolled back).
    fn fail(self) {
        self.leases
            .into_iter()
            .for_each(|(reply, _)| drop(reply.send(Err(internal()))));
        self.ratings
            .into_iter()
            .for_each(|(reply, _)| drop(reply.send(Err(internal()))));
        self.answers
            .into_iter()
            .for_each(|(reply, _)| drop(reply.send(Err(internal()))));
    }
}

/// Runs a batch in one transaction and answers every job.
async fn process(state: &AppState, ledger: &mut Ledger, batch: Vec<Job>) {
    let campaigns = campaigns_of(&batch);
    let mut tx = match begin(state, ledger, &batch, &campaigns).await {
        Ok(tx) => tx,
        Err(err) => {
            tracing::error!("cannot begin the batch: {}", err.message);
            let mut replies = Replies::default();
            for job in batch {
                match job {
                    Job::Next { reply, .. } => replies.leases.push((reply, Err(internal()))),
                    Job::Rate { reply, .. } => replies.ratings.push((reply, Err(internal()))),
                    Job::Answer { reply, .. } => replies.answers.push((reply, Err(internal()))),
                }
            }
            replies.fail();
            return;
        }
    };
    let mut deferred = Deferred::default();
    let mut replies = Replies::default();
    for job in batch {
        match job {
            Job::Next {
                annotator,
                campaign_id,
                skip,
                reply,
            } => {
                let lease = assign::lease(state, &mut deferred, ledger, annotator, campaign_id, &skip).await;
                replies.leases.push((reply, lease));
            }
            Job::Rate {
                annotator,
                campaign_id,
                submission,
                reply,
            } => {
                let writes = ratings::Writes {
                    tx: &mut tx,
                    deferred: &mut deferred,
                    job: replies.ratings.len(),
                };
                let stored = ratings::record(state, writes, ledger, annotator, campaign_id, *submission).await;
                replies.ratings.push((reply, stored));
            }
            Job::Answer {
                annotator,
                campaign_id,
                answer,
                reply,
            } => {
                let stored = answers::record(&mut tx, &mut deferred, annotator, campaign_id, answer).await;
                replies.answers.push((reply, stored));
            }
        }
    }
    let mut failed = replies.any_internal();
    if !failed && let Err(err) = deferred.flush(&mut tx).await {
        tracing::error!("deferred writes failed: {err}");
        failed = true;
    }
    if !failed {
        for &id in &campaigns {
            if let Err(err) = crate::db::bump_ledger_version(&mut tx, id).await {
                tracing::error!("cannot bump the ledger version: {err}");
                failed = true;
            }
        }
    }
    for (index, rating) in deferred.stored.drain(..) {
        replies.ratings[index].1 = Ok(Some((StatusCode::CREATED, rating)));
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
            replies.send();
        }
        Err(err) => {
            tracing::error!("group commit failed: {err}");
            ledger.clear();
            replies.fail();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_batch_that_panics_leaves_an_empty_ledger() {
        let lock = std::sync::Arc::new(tokio::sync::Mutex::new(Ledger::new(true)));
        lock.lock().await.sync(1, 5);
        assert!(!lock.lock().await.is_empty());
        let held = std::sync::Arc::clone(&lock);
        let batch = tokio::spawn(async move {
            let _ledger = ClearOnPanic(held.lock().await);
            panic!("a bug half way through a batch");
        });
        assert!(batch.await.is_err(), "the batch panicked");
        assert!(lock.lock().await.is_empty(), "nothing it loaded or changed survives");
    }
}
