//! Gold clips: per-annotator gold scores and the optional auto-pause. Attention checks are gold
//! clips the owner marked as such: scored apart ([`attention`]), never in the gold score.

use std::collections::BTreeMap;

use crate::campaigns::Campaign;
use crate::error::ApiResult;

/// Gold ratings needed before an annotator can be paused.
pub const MIN_GOLD_FOR_PAUSE: usize = 3;

/// Gold results of one annotator: (gold clips rated, within tolerance).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GoldScore {
    /// Gold clips rated (current blind ratings).
    pub rated: usize,
    /// Of those, how many were within the tolerance of the gold value.
    pub passed: usize,
}

impl GoldScore {
    /// passed / rated, `None` before the first gold rating.
    pub fn fraction(self) -> Option<f64> {
        (self.rated > 0).then(|| self.passed as f64 / self.rated as f64)
    }
}

/// Gold scores of every annotator of a campaign who rated a gold clip (attention checks left
/// out), by annotator id.
pub async fn scores<'e>(
    exec: impl sqlx::Executor<'e, Database = sqlx::Any>,
    campaign_id: i64,
) -> ApiResult<BTreeMap<i64, GoldScore>> {
    scores_of(exec, campaign_id, false).await
}

/// Attention-check results of every annotator who rated one, by annotator id.
pub async fn attention<'e>(
    exec: impl sqlx::Executor<'e, Database = sqlx::Any>,
    campaign_id: i64,
) -> ApiResult<BTreeMap<i64, GoldScore>> {
    scores_of(exec, campaign_id, true).await
}

/// Scores on the campaign's gold clips that are (`attention`) or are not attention checks.
async fn scores_of<'e>(
    exec: impl sqlx::Executor<'e, Database = sqlx::Any>,
    campaign_id: i64,
    attention: bool,
) -> ApiResult<BTreeMap<i64, GoldScore>> {
    let rows: Vec<(i64, i64, i64, i64)> = sqlx::query_as(
        "SELECT r.annotator_id, r.value, c.gold_value, c.gold_tolerance FROM ratings r \
         JOIN clips c ON c.campaign_id = r.campaign_id AND c.clip_id = r.clip_id \
         WHERE r.campaign_id = $1 AND r.phase = 'blind' AND c.gold_value IS NOT NULL AND c.attention = $2 \
         AND NOT EXISTS (SELECT 1 FROM ratings s WHERE s.supersedes = r.id)",
    )
    .bind(campaign_id)
    .bind(i64::from(attention))
    .fetch_all(exec)
    .await?;
    let mut scores: BTreeMap<i64, GoldScore> = BTreeMap::new();
    for (annotator, value, gold, tolerance) in rows {
        let score = scores.entry(annotator).or_default();
        score.rated += 1;
        score.passed += usize::from((value - gold).abs() <= tolerance);
    }
    Ok(scores)
}

/// Whether the annotator should now be paused: it failed the campaign's `attention_fail_limit`
/// of attention checks, or the campaign has a gold threshold, the annotator has at least
/// [`MIN_GOLD_FOR_PAUSE`] gold ratings and scores below it.
pub async fn should_pause(
    tx: &mut sqlx::Transaction<'static, sqlx::Any>,
    campaign: &Campaign,
    annotator: i64,
) -> ApiResult<bool> {
    if let Some(limit) = campaign.attention_fail_limit {
        let checks = attention(&mut **tx, campaign.id)
            .await?
            .get(&annotator)
            .copied()
            .unwrap_or_default();
        if (checks.rated - checks.passed) as i64 >= limit {
            return Ok(true);
        }
    }
    let Some(threshold) = campaign.gold_pause_below else {
        return Ok(false);
    };
    let score = scores(&mut **tx, campaign.id)
        .await?
        .get(&annotator)
        .copied()
        .unwrap_or_default();
    Ok(score.rated >= MIN_GOLD_FOR_PAUSE && score.fraction().is_some_and(|f| f < threshold))
}
