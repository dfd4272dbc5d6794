//! Where a participant stands in a crowd study: the quota, the time limit, the completion code
//! (`GET /api/v1/me`, and `next` once nothing is left). The code is given only to an annotator that
//! is not paused and has rated the campaign's `quota` clips or been told nothing is left. A
//! campaign's consent text is accepted or declined once (`POST /api/v1/consent`), before any clip.

use axum::Json;
use axum::extract::State;
use scenerisk_core::wire::{ConsentAnswer, Me, StudyState};

use crate::AppState;
use crate::auth::Caller;
use crate::campaigns::{self, Campaign};
use crate::db::{IntFlag, now_ms};
use crate::error::{ApiError, ApiJson, ApiResult};

/// What the database says of one annotator's progress.
#[derive(sqlx::FromRow)]
struct Standing {
    name: String,
    #[sqlx(try_from = "IntFlag")]
    paused: bool,
    external_id: Option<String>,
    #[sqlx(rename = "created_at")]
    started_at: i64,
    completed_at: Option<i64>,
    code_shown_at: Option<i64>,
    consented_at: Option<i64>,
    declined_at: Option<i64>,
    /// From the annotator's assignments (a second query).
    #[sqlx(skip)]
    rated: i64,
    /// From the annotator's assignments (a second query).
    #[sqlx(skip)]
    open_leases: i64,
}

/// Reads the annotator's progress.
async fn standing(state: &AppState, annotator: i64, now: i64) -> ApiResult<Standing> {
    let pool = &state.db().pool;
    let standing: Standing = sqlx::query_as(
        "SELECT name, paused, external_id, created_at, completed_at, code_shown_at, consented_at, declined_at \
         FROM annotators WHERE id = $1",
    )
    .bind(annotator)
    .fetch_one(pool)
    .await?;
    let (rated, open_leases): (i64, i64) = sqlx::query_as(
        "SELECT COALESCE(SUM(CASE WHEN completed_at IS NOT NULL THEN 1 ELSE 0 END), 0), \
         COALESCE(SUM(CASE WHEN completed_at IS NULL AND expires_at > $2 THEN 1 ELSE 0 END), 0) \
         FROM assignments WHERE annotator_id = $1",
    )
    .bind(annotator)
    .bind(now)
    .fetch_one(pool)
    .await?;
    Ok(Standing {
        rated,
        open_leases,
        ..standing
    })
}

/// Whether a campaign runs as a crowd study (a quota or a completion code), so that running out
/// of clips finishes a participant; other campaigns keep their annotators rating new imports.
fn is_study(campaign: &Campaign) -> bool {
    campaign.quota.is_some() || campaign.completion_code.is_some()
}

/// The study state of `standing` at `now`.
fn study_state(campaign: &Campaign, standing: &Standing, now: i64) -> StudyState {
    let time_up = campaign
        .time_limit_minutes
        .is_some_and(|m| now >= standing.started_at.saturating_add(m.saturating_mul(60_000)));
    if standing.paused {
        StudyState::ScreenedOut
    } else if standing.declined_at.is_some() {
        StudyState::Declined
    } else if campaign.consent_text.is_some() && standing.consented_at.is_none() {
        StudyState::Consent
    } else if standing.completed_at.is_some() || campaign.quota.is_some_and(|q| standing.rated >= q) {
        StudyState::Finished
    } else if time_up {
        StudyState::TimeUp
    } else {
        StudyState::Rating
    }
}

/// What the participant is told in `state`.
fn message(campaign: &Campaign, state: StudyState) -> Option<String> {
    match state {
        StudyState::Rating | StudyState::Consent => None,
        StudyState::Declined => {
            Some("You declined the consent, so this study has ended for you; nothing was recorded. Thank you.".into())
        }
        StudyState::Finished => Some("You have finished this study: thank you.".into()),
        StudyState::ScreenedOut => Some(campaign.screened_out_message.clone().unwrap_or_else(|| {
            "Thank you for your time. Your ratings of the check clips did not match their answers, so this \
             study has ended for you."
                .into()
        })),
        StudyState::TimeUp => Some("The time for this study is up; thank you.".into()),
    }
}

/// Sets one of the annotator's time columns (`completed_at`, `code_shown_at`) unless set, in a
/// transaction that goes through the ledger (the campaign's version moves, so kept reports and
/// other servers see it).
async fn stamp(state: &AppState, campaign_id: i64, annotator: i64, column: &str, now: i64) -> ApiResult<()> {
    let mut ledger = state.write_lock().await;
    let mut tx = state.db().pool.begin().await?;
    ledger.changing(&mut tx, campaign_id).await?;
    sqlx::query(&format!(
        "UPDATE annotators SET {column} = $1 WHERE id = $2 AND {column} IS NULL"
    ))
    .bind(now)
    .bind(annotator)
    .execute(&mut *tx)
    .await?;
    tx.commit().await?;
    ledger.committed(campaign_id);
    Ok(())
}

/// `next` had no clip for the annotator: in a crowd study that holds no open lease and is still
/// rating, it has finished (the campaign has nothing left for it). The study state and message.
pub async fn nothing_left(
    state: &AppState,
    annotator: i64,
    campaign_id: i64,
) -> ApiResult<(StudyState, Option<String>)> {
    let campaign = campaigns::load(state, campaign_id).await?;
    let now = now_ms();
    let standing = standing(state, annotator, now).await?;
    let mut study = study_state(&campaign, &standing, now);
    let finished_now = study == StudyState::Finished && standing.completed_at.is_none();
    let ran_out = study == StudyState::Rating && standing.open_leases == 0 && is_study(&campaign);
    if finished_now || ran_out {
        stamp(state, campaign_id, annotator, "completed_at", now).await?;
        study = StudyState::Finished;
    }
    Ok((study, message(&campaign, study)))
}

/// `GET /api/v1/me` for an annotator; the first time it carries the code, that is stored.
pub async fn me(state: &AppState, annotator: i64, campaign_id: i64) -> ApiResult<Me> {
    let campaign = campaigns::load(state, campaign_id).await?;
    let now = now_ms();
    let standing = standing(state, annotator, now).await?;
    let study = study_state(&campaign, &standing, now);
    let finished = study == StudyState::Finished;
    if finished && standing.completed_at.is_none() {
        stamp(state, campaign_id, annotator, "completed_at", now).await?;
    }
    if finished && campaign.completion_code.is_some() && standing.code_shown_at.is_none() {
        stamp(state, campaign_id, annotator, "code_shown_at", now).await?;
    }
    Ok(Me {
        role: "annotator".into(),
        annotator_id: annotator,
        campaign_id,
        name: standing.name,
        paused: standing.paused,
        external_id: standing.external_id,
        rated: standing.rated,
        quota: campaign.quota,
        state: study,
        completion_code: campaign.completion_code.clone().filter(|_| finished),
        completion_url: campaign.completion_url.clone().filter(|_| finished),
        redirect_seconds: campaign
            .completion_redirect_seconds
            .filter(|_| finished && campaign.completion_url.is_some()),
        message: message(&campaign, study),
        consented_at: standing.consented_at,
        returned_url: campaign
            .returned_url
            .clone()
            .filter(|_| matches!(study, StudyState::Declined | StudyState::ScreenedOut)),
    })
}

/// `POST /api/v1/consent` (annotator): accepts or declines the campaign's consent text, stored
/// with the time; the first answer stands. Answers with `GET /me`'s body.
pub async fn consent(
    State(state): State<AppState>,
    caller: Caller,
    ApiJson(answer): ApiJson<ConsentAnswer>,
) -> ApiResult<Json<Me>> {
    let (annotator, campaign_id) = caller.annotator()?;
    let campaign = campaigns::load(&state, campaign_id).await?;
    if campaign.consent_text.is_none() {
        return Err(ApiError::conflict("this campaign asks for no consent"));
    }
    let column = if answer.accept { "consented_at" } else { "declined_at" };
    let mut ledger = state.write_lock().await;
    let mut tx = state.db().pool.begin().await?;
    ledger.changing(&mut tx, campaign_id).await?;
    let answered = sqlx::query(&format!(
        "UPDATE annotators SET {column} = $1 WHERE id = $2 AND consented_at IS NULL AND declined_at IS NULL"
    ))
    .bind(now_ms())
    .bind(annotator)
    .execute(&mut *tx)
    .await?;
    tx.commit().await?;
    ledger.committed(campaign_id);
    if answered.rows_affected() == 1 {
        ledger.set_consent(campaign_id, annotator, answer.accept);
    }
    drop(ledger);
    Ok(Json(me(&state, annotator, campaign_id).await?))
}
