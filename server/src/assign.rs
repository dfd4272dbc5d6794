//! Choosing an annotator's next clip inside a group-commit batch: fair assignment with leases and
//! interleaved gold clips (`GET /api/v1/next` is `annotate::next`).
//!
//! Rules (see `ledger::CampaignState::choose`), applied under the write lock so concurrent requests
//! cannot over-fill a clip:
//! 1. An annotator holds at most `ledger::MAX_OPEN_LEASES` open leases (current clip + prefetched
//!    one); an open lease not listed in `?skip=` is handed out again.
//! 2. Assignment number `seq` is a gold turn when `seq < 3`, or when the annotator's seeded hash of
//!    `seq` falls below the campaign's gold rate; gold clips are given in the annotator's order.
//! 3. Nothing more once the annotator's rated plus held clips reach the campaign's `quota`, or
//!    its `time_limit_minutes` since joining passed.
//! 4. Otherwise the candidates are non-gold clips the annotator never had whose completed blind
//!    ratings plus open leases are below the overlap k; the clip closest to completion wins, ties
//!    in the annotator's seeded random order.
//! 5. Under dynamic overlap k is its `max`, and a clip is a candidate only while it is unsettled
//!    (`settle`), with at most `min` ratings plus leases at once and, beyond `min`, one open
//!    lease at a time.
//! 6. With model-aware order, all but `ledger::RANDOM_ORDER_SHARE` of the assignments (a seeded
//!    coin per assignment) go to the candidate whose stored model risk is nearest 0.5.

use crate::AppState;
use crate::db::now_ms;
use crate::error::{ApiError, ApiResult};
use crate::ledger::{Assignment, Choice, Ledger};
use crate::writes::{Deferred, LeaseRow};

/// Chooses and (if new) records the annotator's next clip inside the group-commit transaction;
/// `None` when nothing is left to rate.
pub async fn lease(
    state: &AppState,
    deferred: &mut Deferred,
    ledger: &mut Ledger,
    annotator: i64,
    campaign_id: i64,
    skip: &[String],
) -> ApiResult<Option<(String, i64)>> {
    let campaign = ledger.campaign(&state.db().pool, campaign_id).await?;
    campaign.refuse_paused(annotator)?;
    campaign.refuse_without_consent(annotator)?;
    campaign.rank_clips(annotator);
    campaign.refresh_consensus();
    let now = now_ms();
    if campaign.time_is_up(annotator, now) {
        return Ok(None);
    }
    let skip: Vec<&str> = skip.iter().map(String::as_str).collect();
    let (clip, expires_at) = match campaign.choose(annotator, now, &skip) {
        Choice::Existing(clip, expires) => (clip, expires),
        Choice::TooManyLeases => {
            return Err(ApiError::conflict(
                "rate or release the clips you hold before asking for more",
            ));
        }
        Choice::Done => return Ok(None),
        Choice::New(clip) => {
            let seq = campaign
                .annotators
                .get(&annotator)
                .map_or(0, |a| a.assigned.len() as i64);
            // Saturating: a lease can never wrap into the past (the bound on `lease_seconds` is checked at
            // creation, but rows may predate it).
            let expires_at = now.saturating_add(campaign.campaign.lease_seconds.saturating_mul(1000));
            deferred.lease(LeaseRow {
                annotator,
                campaign_id,
                clip_id: campaign.clips[clip].clip_id.clone(),
                seq,
                issued_at: now,
                expires_at,
            });
            campaign.record_assignment(
                annotator,
                clip,
                Assignment {
                    seq,
                    expires_at,
                    completed: false,
                },
            );
            (clip, expires_at)
        }
    };
    Ok(Some((campaign.clips[clip].clip_id.clone(), expires_at)))
}
