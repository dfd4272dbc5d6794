//! The payment report (`GET /api/v1/campaigns/{id}/participants`): per participant, the platform
//! ids, work done, gold score, time on task, study times and a suggested approve/review flag.

use std::collections::BTreeMap;

use axum::extract::State;
use axum::response::Response;
use scenerisk_core::wire::{PaymentRow, Suggestion};

use crate::AppState;
use crate::auth::Caller;
use crate::db::{IntFlag, IsSet};
use crate::error::{ApiPath, ApiQuery, ApiResult};
use crate::gold::{self, GoldScore};
use crate::report_cache::{blocking, cached};
use crate::reports::{Format, FormatQuery, admin_campaign, table};

/// A blind rating given in less than this (ms) is implausibly fast for a clip of a few seconds.
pub const FAST_RATING_MS: i64 = 1_500;
/// Plain-clip ratings needed before one value on all of them counts as straight-lining.
pub const MIN_RATINGS_FOR_STRAIGHT_LINE: usize = 5;
/// A gold score below this suggests a review.
pub const REVIEW_GOLD_BELOW: f64 = 0.7;

/// One current blind rating: its value, time on task and whether its clip is gold.
#[derive(Debug, Clone, Copy)]
pub struct BlindRating {
    /// -2 ..= 2.
    pub value: i64,
    /// As the client reported it.
    pub time_on_task_ms: Option<i64>,
    /// Whether the clip is a gold clip.
    pub gold: bool,
}

/// An annotator row as stored.
#[derive(Debug, Clone, Default, sqlx::FromRow)]
pub struct Person {
    /// Annotator id.
    pub id: i64,
    /// Display name.
    pub name: String,
    /// Platform ids.
    pub external_id: Option<String>,
    /// Platform study id.
    pub study_id: Option<String>,
    /// Platform session id.
    pub session_id: Option<String>,
    /// When it accepted the consent text.
    pub consented_at: Option<i64>,
    /// Whether it declined the consent text.
    #[sqlx(rename = "declined_at", try_from = "IsSet")]
    pub declined: bool,
    /// When it joined.
    #[sqlx(rename = "created_at")]
    pub started_at: i64,
    /// When it finished.
    pub completed_at: Option<i64>,
    /// When the code was first shown.
    pub code_shown_at: Option<i64>,
    /// Paused for its gold score.
    #[sqlx(try_from = "IntFlag")]
    pub paused: bool,
    /// Revoked by the owner.
    #[sqlx(rename = "revoked_at", try_from = "IsSet")]
    pub revoked: bool,
}

/// The report's row of `person`, from its current blind ratings, gold score and attention checks.
pub fn assess(person: Person, ratings: &[BlindRating], score: GoldScore, checks: GoldScore) -> PaymentRow {
    let mut times: Vec<i64> = ratings.iter().filter_map(|r| r.time_on_task_ms).collect();
    times.sort_unstable();
    let fast = times.iter().filter(|&&t| t < FAST_RATING_MS).count();
    let plain: Vec<i64> = ratings.iter().filter(|r| !r.gold).map(|r| r.value).collect();
    let straight = plain.len() >= MIN_RATINGS_FOR_STRAIGHT_LINE && plain.iter().all(|&v| v == plain[0]);
    let mut reasons = Vec::new();
    if person.paused {
        reasons.push("screened out by gold clips".to_owned());
    }
    if person.declined {
        reasons.push("declined the consent".to_owned());
    }
    if person.revoked {
        reasons.push("access revoked".to_owned());
    }
    if score.fraction().is_some_and(|f| f < REVIEW_GOLD_BELOW) {
        reasons.push(format!("gold score below {REVIEW_GOLD_BELOW}"));
    }
    let failed = checks.rated - checks.passed;
    if failed > 0 {
        reasons.push(format!("failed {failed} of {} attention checks", checks.rated));
    }
    if straight {
        reasons.push("the same value on every clip".to_owned());
    }
    if fast * 2 > times.len() && !times.is_empty() {
        reasons.push(format!("most ratings faster than {FAST_RATING_MS} ms"));
    }
    if person.completed_at.is_none() {
        reasons.push("did not finish".to_owned());
    }
    PaymentRow {
        annotator_id: person.id,
        name: person.name,
        external_id: person.external_id,
        study_id: person.study_id,
        session_id: person.session_id,
        blind_ratings: ratings.len(),
        gold_rated: score.rated,
        gold_passed: score.passed,
        gold_score: score.fraction(),
        attention_rated: checks.rated,
        attention_failed: failed,
        median_time_on_task_ms: times.get(times.len() / 2).copied(),
        total_time_on_task_ms: times.iter().sum(),
        fast_ratings: fast,
        straight_lined: straight,
        consented_at: person.consented_at,
        started_at: person.started_at,
        completed_at: person.completed_at,
        code_shown_at: person.code_shown_at,
        paused: person.paused,
        revoked: person.revoked,
        suggestion: if reasons.is_empty() {
            Suggestion::Approve
        } else {
            Suggestion::Review
        },
        reasons: reasons.join("; "),
    }
}

/// `GET /api/v1/campaigns/{id}/participants?format=json|csv` (admin): the payment report.
pub async fn get_participants(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<FormatQuery>,
) -> ApiResult<Response> {
    let campaign = admin_campaign(&state, caller, id).await?;
    let kind = match q.format {
        Format::Json => "participants.json",
        Format::Csv => "participants.csv",
    };
    cached(&state, id, kind, async || {
        let pool = &state.db().pool;
        let scores = gold::scores(pool, id).await?;
        let checks = gold::attention(pool, id).await?;
        let people: Vec<Person> = sqlx::query_as(
            "SELECT id, name, external_id, study_id, session_id, created_at, completed_at, code_shown_at, paused, \
             revoked_at, consented_at, declined_at FROM annotators WHERE campaign_id = $1 ORDER BY id",
        )
        .bind(id)
        .fetch_all(pool)
        .await?;
        let mut ratings: BTreeMap<i64, Vec<BlindRating>> = BTreeMap::new();
        let blind: Vec<(i64, i64, Option<i64>, i64)> = sqlx::query_as(
            "SELECT r.annotator_id, r.value, r.time_on_task_ms, CASE WHEN c.gold_value IS NULL THEN 0 ELSE 1 END \
             FROM ratings r JOIN clips c ON c.campaign_id = r.campaign_id AND c.clip_id = r.clip_id \
             WHERE r.campaign_id = $1 AND r.phase = 'blind' \
             AND NOT EXISTS (SELECT 1 FROM ratings s WHERE s.supersedes = r.id) ORDER BY r.id",
        )
        .bind(id)
        .fetch_all(pool)
        .await?;
        for (annotator, value, time_on_task_ms, gold) in blind {
            ratings.entry(annotator).or_default().push(BlindRating {
                value,
                time_on_task_ms,
                gold: gold != 0,
            });
        }
        blocking(move || {
            let rows: Vec<PaymentRow> = people
                .into_iter()
                .map(|person| {
                    let score = scores.get(&person.id).copied().unwrap_or_default();
                    let check = checks.get(&person.id).copied().unwrap_or_default();
                    let mine = ratings.remove(&person.id).unwrap_or_default();
                    assess(person, &mine, score, check)
                })
                .collect();
            table(&rows, q.format, &campaign.label_rule)
        })
        .await
    })
    .await
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rating(value: i64, ms: i64) -> BlindRating {
        BlindRating {
            value,
            time_on_task_ms: Some(ms),
            gold: false,
        }
    }

    fn finished() -> Person {
        Person {
            completed_at: Some(5),
            ..Person::default()
        }
    }

    #[test]
    fn varied_unhurried_finished_work_is_approved() {
        let ratings: Vec<_> = [-1, 0, 1, 2, 0].iter().map(|&v| rating(v, 4_000)).collect();
        let row = assess(
            finished(),
            &ratings,
            GoldScore { rated: 2, passed: 2 },
            GoldScore::default(),
        );
        assert_eq!((row.suggestion, row.reasons.as_str()), (Suggestion::Approve, ""));
        assert_eq!(
            (row.median_time_on_task_ms, row.total_time_on_task_ms),
            (Some(4_000), 20_000)
        );
    }

    #[test]
    fn straight_lining_fast_clicking_and_low_gold_are_each_named() {
        let ratings: Vec<_> = (0..6).map(|_| rating(1, 800)).collect();
        let row = assess(
            finished(),
            &ratings,
            GoldScore { rated: 3, passed: 1 },
            GoldScore { rated: 2, passed: 1 },
        );
        assert_eq!(row.suggestion, Suggestion::Review);
        assert_eq!(
            row.reasons,
            "gold score below 0.7; failed 1 of 2 attention checks; the same value on every clip; \
             most ratings faster than 1500 ms"
        );
        assert_eq!((row.attention_rated, row.attention_failed), (2, 1));
        assert!(row.straight_lined);
        assert_eq!(row.fast_ratings, 6);
    }

    #[test]
    fn four_equal_ratings_are_too_few_to_call_straight_lining() {
        let ratings: Vec<_> = (0..4).map(|_| rating(0, 3_000)).collect();
        assert!(!assess(finished(), &ratings, GoldScore::default(), GoldScore::default()).straight_lined);
    }

    #[test]
    fn an_unfinished_participant_is_reviewed() {
        let row = assess(Person::default(), &[], GoldScore::default(), GoldScore::default());
        assert_eq!(
            (row.suggestion, row.reasons.as_str()),
            (Suggestion::Review, "did not finish")
        );
    }
}
