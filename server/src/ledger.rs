//! The in-memory assignment ledger: per campaign, each clip's completed ratings and open leases and
//! each annotator's assignments, plus the set of stored submission ids. It mirrors the
//! `assignments` table and the `ratings.submission_id` column, is loaded lazily from them, is only
//! changed under the server's write lock together with the database, and is dropped (to be
//! reloaded) whenever a commit fails or clips, gold marks or annotators change.
//!
//! On a database several servers share (PostgreSQL), each group commit first takes the touched
//! campaigns' advisory locks and reads their `ledger_version`, which every change to a campaign's
//! assignments, clips or annotators bumps: a campaign whose version moved since this process last
//! committed is reloaded. The database alone decides assignment, leases and k; with one server the
//! cache stays valid from batch to batch.

use std::collections::{HashMap, HashSet};

use sqlx::AnyPool;

use crate::campaigns::{self, Campaign};
use crate::error::{ApiError, ApiResult};
use crate::settle::{ClipRatings, Consensus, current_blind_ratings};

/// A stable 64-bit mix of the annotator's seed and a key (FNV-1a then SplitMix64 finaliser).
pub fn seeded_rank(seed: i64, key: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325 ^ seed as u64;
    for b in key.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^ (h >> 31)
}

/// The error code of a blind rating refused because its lease expired and the clip's slots
/// went to others (the app shows it as "given to someone else" and drops it from its outbox).
pub const LEASE_REASSIGNED: &str = "lease_reassigned";

/// The error code of `next` before the annotator accepted the campaign's consent text.
pub const CONSENT_REQUIRED: &str = "consent_required";

/// Leases an annotator may hold at once (current clip + the prefetched one).
pub const MAX_OPEN_LEASES: usize = 2;

/// With model-aware order: the share of assignments that keep the plain order (a seeded coin
/// per assignment), so every clip keeps a chance and the ratings stay a fair sample.
pub const RANDOM_ORDER_SHARE: f64 = 0.25;

/// One clip's progress.
#[derive(Debug, Clone)]
pub struct ClipState {
    /// Clip id.
    pub clip_id: String,
    /// Whether it is a gold clip.
    pub gold: bool,
    /// Completed blind ratings.
    pub done: i64,
    /// Uncompleted assignments: (annotator, lease expiry in ms).
    pub leases: Vec<(i64, i64)>,
    /// Under dynamic overlap: the current blind ratings, (annotator, value) (empty otherwise).
    pub ratings: Vec<(i64, i8)>,
    /// Under dynamic overlap: the gold value that anchors the rater model (gold, no attention check).
    pub anchor: Option<i64>,
    /// With model-aware order: the stored prediction's risk.
    pub model_risk: Option<f64>,
}

/// One assignment of a clip to an annotator.
#[derive(Debug, Clone, Copy)]
pub struct Assignment {
    /// Position in the annotator's sequence.
    pub seq: i64,
    /// Lease expiry (ms since the epoch).
    pub expires_at: i64,
    /// Whether the blind rating is stored.
    pub completed: bool,
}

/// One annotator's state.
#[derive(Debug, Clone, Default)]
pub struct AnnotatorState {
    /// Seed of the annotator's random clip order.
    pub seed: i64,
    /// Paused for a low gold score.
    pub paused: bool,
    /// When it joined (ms since the epoch; the campaign's time limit counts from it).
    pub started_at: i64,
    /// Whether it accepted the campaign's consent text.
    pub consented: bool,
    /// Whether it declined it (the study ended for it).
    pub declined: bool,
    /// Assignments by clip index.
    pub assigned: HashMap<usize, Assignment>,
    /// The annotator's seeded rank of every clip, by clip index: computed on the annotator's first
    /// `next` ([`CampaignState::rank_clips`]), so loading a campaign or a join costs nothing per clip.
    pub ranks: Vec<u64>,
}

/// The ledger of one campaign.
#[derive(Debug, Clone)]
pub struct CampaignState {
    /// The campaign's settings.
    pub campaign: Campaign,
    /// Clips in clip-id order.
    pub clips: Vec<ClipState>,
    /// Clip index by clip id.
    pub index: HashMap<String, usize>,
    /// Annotators by id.
    pub annotators: HashMap<i64, AnnotatorState>,
    /// Under dynamic overlap: the rater model, refitted as ratings come in ([`Self::refresh_consensus`]).
    pub consensus: Option<Consensus>,
}

/// What `next` should hand out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    /// An open lease the client does not have yet: (clip index, expiry).
    Existing(usize, i64),
    /// A new assignment of this clip index.
    New(usize),
    /// The annotator already holds [`MAX_OPEN_LEASES`] leases.
    TooManyLeases,
    /// Nothing left to rate.
    Done,
}

/// All loaded campaigns and the stored submission ids.
#[derive(Debug, Default)]
pub struct Ledger {
    campaigns: HashMap<i64, CampaignState>,
    /// Every stored rating's submission id (16 bytes each plus table overhead), so a new submission needs no read.
    submissions: Option<HashSet<uuid::Uuid>>,
    /// Other processes may write the database (see the module docs).
    shared: bool,
    /// On a shared database: each loaded campaign's `ledger_version` as of this process's last commit.
    versions: HashMap<i64, i64>,
}

impl Ledger {
    /// A ledger for a database only this process writes (`shared = false`, SQLite) or one several
    /// servers share (PostgreSQL).
    pub fn new(shared: bool) -> Self {
        Self {
            shared,
            ..Self::default()
        }
    }

    /// Whether other processes may write the database.
    pub fn is_shared(&self) -> bool {
        self.shared
    }

    /// On a shared database, with the campaign's lock held: forgets the campaign if another
    /// process changed it since (`version` is its stored `ledger_version`).
    pub fn sync(&mut self, id: i64, version: i64) {
        if self.versions.get(&id) != Some(&version) {
            self.forget(id);
            self.versions.insert(id, version);
        }
    }

    /// Inside a transaction that changes campaign `id`'s clips, gold marks, predictions or
    /// annotators: bumps its version (so kept reports and other servers' ledgers go stale); on a
    /// shared database first takes the campaign's lock and forgets the campaign if another server
    /// changed it. After the commit, call [`Self::forget`] or [`Self::committed`].
    pub async fn changing(
        &mut self,
        tx: &mut sqlx::Transaction<'static, sqlx::Any>,
        id: i64,
    ) -> Result<(), sqlx::Error> {
        if self.shared {
            let version = crate::db::lock_campaign(tx, id).await?;
            self.sync(id, version);
        }
        crate::db::bump_ledger_version(tx, id).await
    }

    /// After this process committed `ledger_version + 1` for the campaign: the cache is current.
    pub fn committed(&mut self, id: i64) {
        if let Some(version) = self.versions.get_mut(&id) {
            *version += 1;
        }
    }

    /// The campaign's ledger, loaded from the database on first use.
    pub async fn campaign(&mut self, pool: &AnyPool, id: i64) -> ApiResult<&mut CampaignState> {
        if let std::collections::hash_map::Entry::Vacant(slot) = self.campaigns.entry(id) {
            slot.insert(CampaignState::load(pool, id).await?);
        }
        Ok(self.campaigns.get_mut(&id).expect("loaded above"))
    }

    /// After a committed join: a loaded campaign gains the annotator (no reload).
    pub fn add_annotator(&mut self, campaign_id: i64, annotator: i64, seed: i64, started_at: i64) {
        if let Some(state) = self.campaigns.get_mut(&campaign_id) {
            let fresh = AnnotatorState {
                seed,
                started_at,
                ..AnnotatorState::default()
            };
            state.annotators.insert(annotator, fresh);
        }
    }

    /// After a committed consent answer: a loaded campaign's annotator has accepted or declined.
    pub fn set_consent(&mut self, campaign_id: i64, annotator: i64, accepted: bool) {
        if let Some(a) = self
            .campaigns
            .get_mut(&campaign_id)
            .and_then(|c| c.annotators.get_mut(&annotator))
        {
            a.consented = accepted;
            a.declined = !accepted;
        }
    }

    /// Drops a campaign's ledger after its clips or annotators changed.
    pub fn forget(&mut self, id: i64) {
        self.campaigns.remove(&id);
        self.versions.remove(&id);
    }

    /// Whether nothing is loaded (for tests of what clears the ledger).
    #[cfg(test)]
    pub(crate) fn is_empty(&self) -> bool {
        self.campaigns.is_empty() && self.versions.is_empty() && self.submissions.is_none()
    }

    /// Drops everything (after a failed commit).
    pub fn clear(&mut self) {
        self.campaigns.clear();
        self.versions.clear();
        self.submissions = None;
    }

    /// Whether a rating with this submission id is stored (or written earlier in this batch).
    pub async fn knows_submission(&mut self, pool: &AnyPool, id: &uuid::Uuid) -> ApiResult<bool> {
        if self.shared {
            // Filled for this batch by `prefetch_submissions` (other servers write too).
            return Ok(self.submissions.as_ref().is_some_and(|known| known.contains(id)));
        }
        self.warm(pool).await?;
        Ok(self.submissions.as_ref().is_some_and(|known| known.contains(id)))
    }

    /// On a database only this process writes: reads every stored submission id unless they are
    /// in memory (at start, so the first ratings after a start do not wait for it; and again
    /// after a failed batch cleared the ledger). Nothing to read on a shared database.
    pub async fn warm(&mut self, pool: &AnyPool) -> ApiResult<()> {
        if self.shared || self.submissions.is_some() {
            return Ok(());
        }
        let mut known = HashSet::new();
        let stored: Vec<String> = sqlx::query_scalar("SELECT submission_id FROM ratings")
            .fetch_all(pool)
            .await?;
        for text in stored {
            let id = uuid::Uuid::parse_str(&text)
                .map_err(|e| sqlx::Error::Decode(format!("ratings.submission_id {text:?}: {e}").into()))?;
            known.insert(id);
        }
        self.submissions = Some(known);
        Ok(())
    }

    /// On a shared database, with the batch's campaign locks held: learns which of the batch's
    /// submission ids are already stored, in one read (stored ratings are never deleted, so what is
    /// known stays true).
    pub async fn prefetch_submissions(&mut self, pool: &AnyPool, ids: &[uuid::Uuid]) -> ApiResult<()> {
        let known = self.submissions.get_or_insert_default();
        let unknown: Vec<String> = ids
            .iter()
            .filter(|id| !known.contains(id))
            .map(|id| id.hyphenated().to_string())
            .collect();
        if unknown.is_empty() {
            return Ok(());
        }
        let placeholders: Vec<String> = (1..=unknown.len()).map(|i| format!("${i}")).collect();
        let sql = format!(
            "SELECT submission_id FROM ratings WHERE submission_id IN ({})",
            placeholders.join(", ")
        );
        let mut query = sqlx::query_scalar(&sql);
        for id in &unknown {
            query = query.bind(id);
        }
        let stored: Vec<String> = query.fetch_all(pool).await?;
        for text in stored {
            if let Ok(id) = uuid::Uuid::parse_str(&text) {
                known.insert(id);
            }
        }
        Ok(())
    }

    /// Records a submission id written in the current batch (call after [`Self::knows_submission`]).
    pub fn note_submission(&mut self, id: uuid::Uuid) {
        if let Some(known) = &mut self.submissions {
            known.insert(id);
        }
    }
}

/// An annotator's columns that [`CampaignState::load`] reads.
#[derive(sqlx::FromRow)]
struct AnnotatorRow {
    id: i64,
    seed: i64,
    paused: i64,
    created_at: i64,
    consented_at: Option<i64>,
    declined_at: Option<i64>,
}

impl CampaignState {
    /// Loads the campaign's clips, annotators and assignments.
    async fn load(pool: &AnyPool, id: i64) -> ApiResult<Self> {
        let campaign = campaigns::load_from(pool, id).await?;
        let model_aware = campaign.model_aware_order;
        let rows: Vec<(String, Option<i64>, i64, Option<String>)> = sqlx::query_as(
            "SELECT clip_id, gold_value, attention, CASE WHEN $2 = 1 THEN prediction_json END FROM clips \
             WHERE campaign_id = $1 ORDER BY clip_id",
        )
        .bind(id)
        .bind(i64::from(model_aware))
        .fetch_all(pool)
        .await?;
        let mut clips = Vec::with_capacity(rows.len());
        for (clip_id, gold, attention, prediction) in rows {
            clips.push(ClipState {
                clip_id,
                gold: gold.is_some(),
                done: 0,
                leases: Vec::new(),
                ratings: Vec::new(),
                anchor: gold.filter(|_| attention == 0),
                model_risk: prediction
                    .and_then(|json| serde_json::from_str::<scenerisk_core::wire::Prediction>(&json).ok())
                    .map(|p| p.risk),
            });
        }
        let index = clips.iter().enumerate().map(|(i, c)| (c.clip_id.clone(), i)).collect();
        let mut state = Self {
            campaign,
            clips,
            index,
            annotators: HashMap::new(),
            consensus: None,
        };
        let annotators: Vec<AnnotatorRow> = sqlx::query_as(
            "SELECT id, seed, paused, created_at, consented_at, declined_at FROM annotators WHERE campaign_id = $1",
        )
        .bind(id)
        .fetch_all(pool)
        .await?;
        for row in annotators {
            let annotator = AnnotatorState {
                seed: row.seed,
                paused: row.paused != 0,
                started_at: row.created_at,
                consented: row.consented_at.is_some(),
                declined: row.declined_at.is_some(),
                assigned: HashMap::new(),
                ranks: Vec::new(),
            };
            state.annotators.insert(row.id, annotator);
        }
        let rows: Vec<(i64, String, i64, i64, Option<i64>)> = sqlx::query_as(
            "SELECT annotator_id, clip_id, seq, expires_at, completed_at FROM assignments WHERE campaign_id = $1",
        )
        .bind(id)
        .fetch_all(pool)
        .await?;
        for (annotator_id, clip_id, seq, expires_at, completed_at) in rows {
            let assignment = Assignment {
                seq,
                expires_at,
                completed: completed_at.is_some(),
            };
            if let Some(&clip) = state.index.get(&clip_id) {
                state.record_assignment(annotator_id, clip, assignment);
            }
        }
        if state.campaign.dynamic_overlap.is_some() {
            state.load_ratings(pool).await?;
        }
        Ok(state)
    }

    /// Under dynamic overlap: reads every clip's current blind ratings.
    async fn load_ratings(&mut self, pool: &AnyPool) -> ApiResult<()> {
        let rows = current_blind_ratings(pool, self.campaign.id).await?;
        for (clip_id, annotator, value) in rows {
            if let Some(&clip) = self.index.get(&clip_id) {
                self.clips[clip].ratings.push((annotator, value as i8));
            }
        }
        Ok(())
    }

    /// Under dynamic overlap: refits the rater model when it is missing or stale.
    pub fn refresh_consensus(&mut self) {
        if self.campaign.dynamic_overlap.is_none() {
            return;
        }
        let ratings: usize = self.clips.iter().map(|c| c.ratings.len()).sum();
        if self.consensus.as_ref().is_some_and(|c| !c.stale(ratings)) {
            return;
        }
        let clips: Vec<ClipRatings<'_>> = self
            .clips
            .iter()
            .map(|c| ClipRatings {
                ratings: &c.ratings,
                anchor: c.anchor,
            })
            .collect();
        self.consensus = Some(Consensus::fit(&clips, self.campaign.rule().debiased()));
    }

    /// Under dynamic overlap: whether the clip needs no more ratings (always false otherwise:
    /// fixed overlap counts slots instead).
    pub fn settled(&self, clip: usize) -> bool {
        match (&self.campaign.dynamic_overlap, &self.consensus) {
            (Some(rule), Some(consensus)) => consensus.settled(rule, &self.clips[clip].ratings),
            _ => false,
        }
    }

    /// Computes the annotator's seeded clip ranks if it has none yet (before its first `choose`).
    pub fn rank_clips(&mut self, annotator: i64) {
        let clips = &self.clips;
        if let Some(me) = self.annotators.get_mut(&annotator)
            && me.ranks.len() != clips.len()
        {
            me.ranks = clips.iter().map(|c| seeded_rank(me.seed, &c.clip_id)).collect();
        }
    }

    /// A 403 when the annotator is paused for a low gold score (no new clips, no new ratings).
    pub fn refuse_paused(&self, annotator: i64) -> ApiResult<()> {
        if self.annotators.get(&annotator).is_some_and(|a| a.paused) {
            return Err(ApiError::forbidden(
                "paused: your gold score is below the campaign's threshold; contact the campaign owner",
            ));
        }
        Ok(())
    }

    /// A 403 `consent_required` while the campaign has consent text the annotator has not
    /// accepted (a declined annotator gets no clips either).
    pub fn refuse_without_consent(&self, annotator: i64) -> ApiResult<()> {
        if self.campaign.consent_text.is_none() {
            return Ok(());
        }
        match self.annotators.get(&annotator) {
            Some(a) if a.consented => Ok(()),
            Some(a) if a.declined => Err(ApiError::new(
                axum::http::StatusCode::FORBIDDEN,
                CONSENT_REQUIRED,
                "you declined the consent for this study, so it has ended for you",
            )),
            _ => Err(ApiError::new(
                axum::http::StatusCode::FORBIDDEN,
                CONSENT_REQUIRED,
                "accept the study's consent first (POST /api/v1/consent)",
            )),
        }
    }

    /// Adds an assignment to the clip and annotator views.
    pub fn record_assignment(&mut self, annotator: i64, clip: usize, assignment: Assignment) {
        if assignment.completed {
            self.clips[clip].done += 1;
        } else {
            self.clips[clip].leases.push((annotator, assignment.expires_at));
        }
        self.annotators
            .entry(annotator)
            .or_default()
            .assigned
            .insert(clip, assignment);
    }

    /// Whether a blind rating of `clip_id` by `annotator` would be its first one on an assigned,
    /// non-gold clip: one that needs no database read beyond its submission id.
    pub fn first_plain_rating(&self, annotator: i64, clip_id: &str) -> bool {
        let Some(&clip) = self.index.get(clip_id) else {
            return false;
        };
        !self.clips[clip].gold
            && self
                .annotators
                .get(&annotator)
                .and_then(|a| a.assigned.get(&clip))
                .is_some_and(|a| !a.completed)
    }

    /// A blind rating on the annotator's *expired* lease of `clip`: accepted only while the clip
    /// still has a free slot (completed ratings plus others' valid leases below k), so k holds
    /// however late a rating arrives; otherwise a 409 `lease_reassigned`. Gold clips have no k.
    pub fn refuse_late_rating(&self, annotator: i64, clip: usize, now: i64) -> ApiResult<()> {
        let state = &self.clips[clip];
        if state.gold {
            return Ok(());
        }
        let others = state
            .leases
            .iter()
            .filter(|&&(holder, expires)| holder != annotator && expires > now)
            .count() as i64;
        if state.done + others < self.campaign.overlap {
            return Ok(());
        }
        Err(ApiError::new(
            axum::http::StatusCode::CONFLICT,
            LEASE_REASSIGNED,
            "your lease on this clip expired and the clip was given to someone else; thank you — \
             this rating is not needed, please take the next clip",
        ))
    }

    /// Marks the annotator's assignment of `clip` completed with blind rating `value`.
    pub fn complete(&mut self, annotator: i64, clip: usize, value: i8) {
        let Some(a) = self
            .annotators
            .get_mut(&annotator)
            .and_then(|s| s.assigned.get_mut(&clip))
        else {
            return;
        };
        if !a.completed {
            a.completed = true;
            let state = &mut self.clips[clip];
            state.done += 1;
            state.leases.retain(|&(holder, _)| holder != annotator);
            if self.campaign.dynamic_overlap.is_some() {
                state.ratings.push((annotator, value));
            }
        }
    }

    /// Under dynamic overlap: the annotator's blind rating of `clip` is now `value` (a correction).
    pub fn correct(&mut self, annotator: i64, clip: usize, value: i8) {
        if let Some(rating) = self.clips[clip].ratings.iter_mut().find(|(a, _)| *a == annotator) {
            rating.1 = value;
        }
    }

    /// Whether the campaign's time limit for the annotator has passed at `now`.
    pub fn time_is_up(&self, annotator: i64, now: i64) -> bool {
        let started = self.annotators.get(&annotator).map_or(now, |a| a.started_at);
        self.campaign
            .time_limit_minutes
            .is_some_and(|minutes| now >= started.saturating_add(minutes.saturating_mul(60_000)))
    }

    /// Picks the annotator's next clip (rules in `assign`'s module docs).
    pub fn choose(&self, annotator: i64, now: i64, skip: &[&str]) -> Choice {
        let Some(me) = self.annotators.get(&annotator) else {
            return Choice::Done;
        };
        let mut open: Vec<(i64, usize, i64)> = me
            .assigned
            .iter()
            .filter(|(_, a)| !a.completed && a.expires_at > now)
            .map(|(&c, a)| (a.seq, c, a.expires_at))
            .collect();
        open.sort_unstable();
        if let Some(&(_, clip, expires)) = open
            .iter()
            .find(|(_, c, _)| !skip.contains(&self.clips[*c].clip_id.as_str()))
        {
            return Choice::Existing(clip, expires);
        }
        let rated = me.assigned.values().filter(|a| a.completed).count();
        if self
            .campaign
            .quota
            .is_some_and(|quota| (rated + open.len()) as i64 >= quota)
        {
            // Its quota is rated or held: nothing more (held leases were handed out above).
            return Choice::Done;
        }
        if open.len() >= MAX_OPEN_LEASES {
            return Choice::TooManyLeases;
        }
        let seq = me.assigned.len() as i64;
        let rank = |clip: usize| {
            me.ranks
                .get(clip)
                .copied()
                .unwrap_or_else(|| seeded_rank(me.seed, &self.clips[clip].clip_id))
        };
        let unseen = |clip: &usize| !me.assigned.contains_key(clip);
        let gold_turn = seq < 3
            || (seeded_rank(me.seed, &format!("gold-turn-{seq}")) % 10_000)
                < (self.campaign.gold_rate * 10_000.0) as u64;
        if gold_turn
            && let Some(clip) = (0..self.clips.len())
                .filter(|&c| self.clips[c].gold)
                .filter(unseen)
                .min_by_key(|&c| rank(c))
        {
            return Choice::New(clip);
        }
        let open_leases = |c: &ClipState| c.leases.iter().filter(|&&(_, e)| e > now).count() as i64;
        let wanted = |c: &usize| {
            let (clip, leases) = (&self.clips[*c], open_leases(&self.clips[*c]));
            match self.campaign.dynamic_overlap {
                None => clip.done + leases < self.campaign.overlap,
                // Up to `min` at once; beyond it, one more at a time while the clip is unsettled.
                Some(rule) => {
                    clip.done + leases < self.campaign.overlap
                        && (clip.done + leases < rule.min as i64 || leases == 0)
                        && !self.settled(*c)
                }
            }
        };
        // With model-aware order, all but a seeded share of the turns go to the clip the model is
        // least sure of; clips without a stored prediction come after those with one.
        let model_turn = self.campaign.model_aware_order
            && (seeded_rank(me.seed, &format!("model-turn-{seq}")) % 10_000) as f64 >= RANDOM_ORDER_SHARE * 10_000.0;
        let doubt = |c: usize| {
            if !model_turn {
                return 0;
            }
            self.clips[c]
                .model_risk
                .map_or(u32::MAX, |r| ((r - 0.5).abs() * 1e6) as u32)
        };
        (0..self.clips.len())
            .filter(|&c| !self.clips[c].gold)
            .filter(unseen)
            .filter(wanted)
            .min_by_key(|&c| (doubt(c), -self.clips[c].done, rank(c)))
            .map_or(Choice::Done, Choice::New)
    }
}

#[cfg(test)]
mod tests;
