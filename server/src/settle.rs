//! A campaign's consensus: the rater model (`scenerisk_core::consensus`) fitted to its current
//! blind ratings, each clip's label score (plain mean or debiased score) and, under dynamic
//! overlap, whether it is settled. The ledger (assignment) and the reports both read it.

use std::collections::BTreeMap;

use scenerisk_core::consensus::{self, DynamicOverlap, RaterFit, Settling};
use sqlx::AnyPool;

/// Every current blind rating of a campaign (superseded ones left out), oldest first, as
/// (clip id, annotator id, value): what the rater model is fitted to.
pub async fn current_blind_ratings(pool: &AnyPool, campaign_id: i64) -> Result<Vec<(String, i64, i64)>, sqlx::Error> {
    sqlx::query_as(
        "SELECT r.clip_id, r.annotator_id, r.value FROM ratings r WHERE r.campaign_id = $1 AND r.phase = 'blind' \
         AND NOT EXISTS (SELECT 1 FROM ratings s WHERE s.supersedes = r.id) ORDER BY r.id",
    )
    .bind(campaign_id)
    .fetch_all(pool)
    .await
}

/// One clip's current blind ratings and, for a gold clip that is no attention check, its gold value.
#[derive(Debug, Clone, Copy)]
pub struct ClipRatings<'a> {
    /// (annotator id, value) of every current blind rating.
    pub ratings: &'a [(i64, i8)],
    /// The gold value that anchors the scale, if any.
    pub anchor: Option<i64>,
}

/// The fitted rater model of a campaign, with its annotators' ids.
#[derive(Debug, Clone)]
pub struct Consensus {
    fit: RaterFit,
    /// Rater index by annotator id.
    raters: BTreeMap<i64, usize>,
    debiased: bool,
    /// Blind ratings the fit saw.
    pub ratings: usize,
}

impl Consensus {
    /// Fits the rater model to the clips' ratings (in clip order); `debiased` estimates each
    /// annotator's bias, otherwise every bias is 0.
    pub fn fit(clips: &[ClipRatings<'_>], debiased: bool) -> Self {
        let mut raters = BTreeMap::new();
        for clip in clips {
            for &(annotator, _) in clip.ratings {
                let next = raters.len();
                raters.entry(annotator).or_insert(next);
            }
        }
        let ratings: Vec<consensus::Rating> = clips
            .iter()
            .enumerate()
            .flat_map(|(c, clip)| {
                let raters = &raters;
                clip.ratings.iter().map(move |&(a, v)| consensus::Rating {
                    clip: c,
                    rater: raters[&a],
                    value: f64::from(v),
                })
            })
            .collect();
        let anchors: Vec<Option<f64>> = clips.iter().map(|c| c.anchor.map(|v| v as f64)).collect();
        let fit = consensus::fit(clips.len(), raters.len(), &ratings, &anchors, debiased);
        Self {
            fit,
            raters,
            debiased,
            ratings: ratings.len(),
        }
    }

    /// The annotator's estimated bias (0 without debiasing; `None` before its first blind rating).
    pub fn bias(&self, annotator: i64) -> Option<f64> {
        self.raters.get(&annotator).map(|&r| self.fit.biases[r])
    }

    /// A clip's ratings with each annotator's bias removed.
    fn debiased(&self, ratings: &[(i64, i8)]) -> Vec<f64> {
        ratings
            .iter()
            .map(|&(a, v)| f64::from(v) - self.bias(a).unwrap_or(0.0))
            .collect()
    }

    /// The clip's debiased score (the mean of its debiased ratings; `None` without ratings).
    pub fn debiased_score(&self, ratings: &[(i64, i8)]) -> Option<f64> {
        let values = self.debiased(ratings);
        (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
    }

    /// The score the campaign's label reads: the debiased score under `gt0-debiased`, else the mean.
    pub fn label_score(&self, ratings: &[(i64, i8)]) -> Option<f64> {
        if self.debiased {
            return self.debiased_score(ratings);
        }
        (!ratings.is_empty()).then(|| ratings.iter().map(|&(_, v)| f64::from(v)).sum::<f64>() / ratings.len() as f64)
    }

    /// Where a clip with these ratings stands under the campaign's dynamic overlap.
    pub fn settling(&self, rule: &DynamicOverlap, ratings: &[(i64, i8)]) -> Settling {
        rule.settling(&self.debiased(ratings), self.label_score(ratings), &self.fit)
    }

    /// Whether a clip with these ratings is settled (what assignment asks, per candidate clip).
    pub fn settled(&self, rule: &DynamicOverlap, ratings: &[(i64, i8)]) -> bool {
        rule.settled(&self.debiased(ratings), self.label_score(ratings), &self.fit)
    }

    /// Whether the fit is stale: the campaign now has `ratings` blind ratings, and a fit is
    /// redone after 5 % more of them (at least 5), so assignment's cost per rating stays flat.
    pub fn stale(&self, ratings: usize) -> bool {
        ratings.abs_diff(self.ratings) >= (self.ratings / 20).max(5)
    }
}
