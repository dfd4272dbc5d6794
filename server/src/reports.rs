//! Campaign-owner reports: per-clip aggregates, agreement, annotator stats and exports.

use std::collections::BTreeMap;

use axum::Json;
use axum::extract::State;
use axum::http::{HeaderName, header};
use axum::response::{IntoResponse, Response};
use scenerisk_core::Clip;
use scenerisk_core::agreement::{Level, krippendorff_alpha, rater_alpha};
use scenerisk_core::labels::RatingSummary;
use scenerisk_core::wire::{Aggregate, Prediction};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use sqlx::Row;

use crate::AppState;
use crate::auth::Caller;
use crate::campaigns::{Campaign, load};
use crate::error::{ApiError, ApiPath, ApiQuery, ApiResult};
use crate::gold;
use crate::wire::{RATING_COLUMNS, Rating, rating_from_row};

/// Response header naming the campaign's label rule.
const LABEL_RULE_HEADER: HeaderName = HeaderName::from_static("x-scenerisk-label-rule");

/// Output format of a report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// JSON (default).
    #[default]
    Json,
    /// CSV with a header row.
    Csv,
}

/// `?format=json|csv`.
#[derive(Deserialize)]
pub struct FormatQuery {
    #[serde(default)]
    format: Format,
}

/// Current blind ratings of a campaign: clip id → [(annotator, value)] (every clip present), and
/// clip id → whether it is a gold clip.
type CampaignRatings = (BTreeMap<String, Vec<(i64, i8)>>, BTreeMap<String, bool>);

/// Current blind ratings of a campaign: clip id → [(annotator, value)], every clip present.
async fn blind_ratings(state: &AppState, campaign_id: i64) -> ApiResult<CampaignRatings> {
    let pool = &state.db().pool;
    let mut by_clip = BTreeMap::new();
    let mut gold = BTreeMap::new();
    for row in sqlx::query("SELECT clip_id, gold_value FROM clips WHERE campaign_id = $1")
        .bind(campaign_id)
        .fetch_all(pool)
        .await?
    {
        let clip_id: String = row.try_get(0)?;
        gold.insert(clip_id.clone(), row.try_get::<Option<i64>, _>(1)?.is_some());
        by_clip.insert(clip_id, Vec::new());
    }
    let rows = sqlx::query(
        "SELECT r.clip_id, r.annotator_id, r.value FROM ratings r WHERE r.campaign_id = $1 AND r.phase = 'blind' \
         AND NOT EXISTS (SELECT 1 FROM ratings s WHERE s.supersedes = r.id) ORDER BY r.id",
    )
    .bind(campaign_id)
    .fetch_all(pool)
    .await?;
    for row in rows {
        let (clip_id, annotator, value): (String, i64, i64) = (row.try_get(0)?, row.try_get(1)?, row.try_get(2)?);
        by_clip.entry(clip_id).or_default().push((annotator, value as i8));
    }
    Ok((by_clip, gold))
}

/// Aggregates of every clip of the campaign, in clip-id order.
pub async fn aggregates(state: &AppState, campaign: &Campaign) -> ApiResult<Vec<Aggregate>> {
    let ratings = blind_ratings(state, campaign.id).await?;
    summarise(state, campaign, &ratings).await
}

/// Aggregates of already loaded current blind ratings (clip id → ratings, clip id → gold).
async fn summarise(
    state: &AppState,
    campaign: &Campaign,
    (by_clip, gold): &CampaignRatings,
) -> ApiResult<Vec<Aggregate>> {
    let leases = sqlx::query(
        "SELECT clip_id, COUNT(*) FROM assignments WHERE campaign_id = $1 AND completed_at IS NULL AND expires_at > $2 GROUP BY clip_id",
    )
    .bind(campaign.id)
    .bind(crate::db::now_ms())
    .fetch_all(&state.db().pool)
    .await?;
    let leases: BTreeMap<String, i64> = leases
        .iter()
        .map(|r| Ok((r.try_get(0)?, r.try_get(1)?)))
        .collect::<Result<_, sqlx::Error>>()?;
    let predictions = model_risks(state, campaign.id).await?;
    let summaries: Vec<(String, Option<RatingSummary>)> = by_clip
        .iter()
        .map(|(clip, ratings)| {
            (
                clip.clone(),
                RatingSummary::of(&ratings.iter().map(|&(_, v)| v).collect::<Vec<_>>()),
            )
        })
        .collect();
    let rated_means: Vec<f64> = summaries.iter().filter_map(|(_, s)| s.map(|s| s.mean)).collect();
    let mut labels = campaign.rule().apply(&rated_means).into_iter();
    Ok(summaries
        .into_iter()
        .map(|(clip_id, s)| Aggregate {
            gold: gold.get(&clip_id).copied().unwrap_or(false),
            n: s.map_or(0, |s| s.n),
            mean: s.map(|s| s.mean),
            median: s.map(|s| s.median),
            sd: s.and_then(|s| s.sd),
            label: s.and_then(|_| labels.next()),
            label_rule: campaign.label_rule.clone(),
            open_leases: leases.get(&clip_id).copied().unwrap_or(0),
            model_risk: predictions.get(&clip_id).copied(),
            clip_id,
        })
        .collect())
}

/// Clip id → the `risk` of its stored model prediction.
async fn model_risks(state: &AppState, campaign_id: i64) -> ApiResult<BTreeMap<String, f64>> {
    let rows = sqlx::query(
        "SELECT clip_id, prediction_json FROM clips WHERE campaign_id = $1 AND prediction_json IS NOT NULL",
    )
    .bind(campaign_id)
    .fetch_all(&state.db().pool)
    .await?;
    let mut out = BTreeMap::new();
    for row in rows {
        let (clip_id, json): (String, String) = (row.try_get(0)?, row.try_get(1)?);
        let risk = serde_json::from_str::<Prediction>(&json).ok().map(|p| p.risk);
        out.extend(risk.map(|r| (clip_id, r)));
    }
    Ok(out)
}

/// Loads the campaign for an admin-only report.
async fn admin_campaign(state: &AppState, caller: Caller, id: i64) -> ApiResult<Campaign> {
    caller.require_admin()?;
    load(state, id).await
}

/// Serialises rows as CSV (header from the first row's field names) or JSON.
fn table<T: Serialize>(rows: &[T], format: Format, rule: &str) -> ApiResult<Response> {
    let rule_header = (LABEL_RULE_HEADER, rule.to_owned());
    match format {
        Format::Json => Ok(([rule_header], Json(rows)).into_response()),
        Format::Csv => {
            let mut writer = csv::Writer::from_writer(Vec::new());
            for row in rows {
                writer
                    .serialize(row)
                    .map_err(|e| ApiError::invalid(format!("cannot write CSV: {e}")))?;
            }
            let bytes = writer
                .into_inner()
                .map_err(|e| ApiError::invalid(format!("cannot write CSV: {e}")))?;
            let bytes = defuse_formulas(&bytes).map_err(|e| ApiError::invalid(format!("cannot write CSV: {e}")))?;
            Ok((
                [
                    (header::CONTENT_TYPE, "text/csv; charset=utf-8".to_owned()),
                    rule_header,
                ],
                bytes,
            )
                .into_response())
        }
    }
}

/// Whether a spreadsheet would evaluate this cell as a formula (OWASP's list; numbers such as
/// `-0.5` are numbers, not formulas).
fn is_formula(cell: &str) -> bool {
    cell.starts_with(['=', '+', '-', '@', '\t', '\r']) && cell.parse::<f64>().is_err()
}

/// The CSV with every formula-like text cell prefixed by `'`, so a spreadsheet shows it as text.
fn defuse_formulas(csv_bytes: &[u8]) -> Result<Vec<u8>, csv::Error> {
    let mut reader = csv::ReaderBuilder::new().has_headers(false).from_reader(csv_bytes);
    let mut writer = csv::Writer::from_writer(Vec::new());
    for record in reader.records() {
        let record = record?;
        writer.write_record(record.iter().map(|cell| {
            if is_formula(cell) {
                format!("'{cell}")
            } else {
                cell.to_owned()
            }
        }))?;
    }
    writer.into_inner().map_err(|e| e.into_error().into())
}

/// `GET /api/v1/campaigns/{id}/aggregates?format=json|csv` (admin).
pub async fn get_aggregates(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<FormatQuery>,
) -> ApiResult<Response> {
    let campaign = admin_campaign(&state, caller, id).await?;
    table(&aggregates(&state, &campaign).await?, q.format, &campaign.label_rule)
}

/// `GET /api/v1/campaigns/{id}/ratings?format=json|csv` (admin): every raw row, corrections included.
pub async fn get_ratings(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<FormatQuery>,
) -> ApiResult<Response> {
    let campaign = admin_campaign(&state, caller, id).await?;
    let rows = sqlx::query(&format!(
        "SELECT {RATING_COLUMNS} FROM ratings WHERE campaign_id = $1 ORDER BY id"
    ))
    .bind(id)
    .fetch_all(&state.db().pool)
    .await?;
    let ratings: Vec<Rating> = rows.iter().map(rating_from_row).collect::<Result<_, _>>()?;
    table(&ratings, q.format, &campaign.label_rule)
}

/// `GET /api/v1/campaigns/{id}/agreement` (admin): Krippendorff's α over the non-gold clips.
pub async fn get_agreement(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Json<Value>> {
    admin_campaign(&state, caller, id).await?;
    let (by_clip, gold) = blind_ratings(&state, id).await?;
    let mut annotators: Vec<i64> = by_clip.values().flatten().map(|&(a, _)| a).collect();
    annotators.sort_unstable();
    annotators.dedup();
    let table: Vec<Vec<Option<f64>>> = by_clip
        .iter()
        .filter(|(clip, _)| !gold.get(*clip).copied().unwrap_or(false))
        .map(|(_, ratings)| {
            let mut row = vec![None; annotators.len()];
            for &(a, v) in ratings {
                let column = annotators.binary_search(&a).expect("annotator listed");
                row[column] = Some(f64::from(v));
            }
            row
        })
        .collect();
    let per_annotator: Vec<Value> = annotators
        .iter()
        .enumerate()
        .map(|(i, a)| json!({"annotator_id": a, "alpha_interval": rater_alpha(&table, i, Level::Interval)}))
        .collect();
    Ok(Json(json!({
        "clips": table.len(),
        "alpha_interval": krippendorff_alpha(&table, Level::Interval),
        "alpha_ordinal": krippendorff_alpha(&table, Level::Ordinal),
        "annotators": per_annotator,
    })))
}

/// `GET /api/v1/campaigns/{id}/annotators` (admin): counts, gold scores, time on task.
pub async fn get_annotators(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Json<Value>> {
    admin_campaign(&state, caller, id).await?;
    let gold = gold::scores(&state.db().pool, id).await?;
    let pool = &state.db().pool;
    let people = sqlx::query("SELECT id, name, paused FROM annotators WHERE campaign_id = $1 ORDER BY id")
        .bind(id)
        .fetch_all(pool)
        .await?;
    let times =
        sqlx::query("SELECT annotator_id, time_on_task_ms FROM ratings WHERE campaign_id = $1 AND phase = 'blind'")
            .bind(id)
            .fetch_all(pool)
            .await?;
    let mut by_annotator: BTreeMap<i64, Vec<i64>> = BTreeMap::new();
    for row in times {
        let (a, t): (i64, Option<i64>) = (row.try_get(0)?, row.try_get(1)?);
        by_annotator.entry(a).or_default().extend(t);
    }
    let mut out = Vec::new();
    for row in people {
        let (a, name, paused): (i64, String, i64) = (row.try_get(0)?, row.try_get(1)?, row.try_get(2)?);
        let mut t = by_annotator.remove(&a).unwrap_or_default();
        t.sort_unstable();
        let score = gold.get(&a).copied().unwrap_or_default();
        out.push(json!({
            "annotator_id": a, "name": name, "paused": paused != 0, "blind_ratings": t.len(),
            "median_time_on_task_ms": t.get(t.len() / 2), "gold_rated": score.rated, "gold_passed": score.passed,
            "gold_score": score.fraction(),
        }));
    }
    Ok(Json(Value::Array(out)))
}

/// `GET /api/v1/campaigns/{id}/export/clips.jsonl` (admin): rated clips with crowd `ratings`,
/// `risk_score` (mean) and `label`; the rule is in `metrics.crowd_label_rule`.
pub async fn export_clips(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Response> {
    let campaign = admin_campaign(&state, caller, id).await?;
    let ratings = blind_ratings(&state, id).await?;
    let aggregates = summarise(&state, &campaign, &ratings).await?;
    let by_clip = &ratings.0;
    let rows = sqlx::query("SELECT clip_id, clip_json FROM clips WHERE campaign_id = $1")
        .bind(id)
        .fetch_all(&state.db().pool)
        .await?;
    let clips: BTreeMap<String, String> = rows
        .iter()
        .map(|r| Ok((r.try_get(0)?, r.try_get(1)?)))
        .collect::<Result<_, sqlx::Error>>()?;
    let mut out = String::new();
    for agg in aggregates.iter().filter(|a| a.n > 0 && !a.gold) {
        let Some(mut clip) = clips
            .get(&agg.clip_id)
            .and_then(|j| serde_json::from_str::<Clip>(j).ok())
        else {
            continue;
        };
        clip.ratings = Some(by_clip[&agg.clip_id].iter().map(|&(_, v)| v).collect());
        clip.risk_score = agg.mean;
        clip.label = agg.label;
        let metrics = clip.metrics.get_or_insert_with(Default::default);
        metrics.insert("crowd_label_rule".into(), json!(campaign.label_rule));
        metrics.insert("crowd_label_rule_text".into(), json!(campaign.rule().describe()));
        out.push_str(&clip.to_json_line());
        out.push('\n');
    }
    let headers = [
        (header::CONTENT_TYPE, "application/x-ndjson".to_owned()),
        (LABEL_RULE_HEADER, campaign.label_rule.clone()),
    ];
    Ok((headers, out).into_response())
}

/// `GET /api/v1/campaigns/{id}/export/labels.txt` (admin): "clip_id: mean, n, label" per rated
/// clip (the reference tools' `label.txt` with the 0/1 label added), after comments naming the
/// rule and the columns.
pub async fn export_label_txt(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Response> {
    let campaign = admin_campaign(&state, caller, id).await?;
    let mut out = format!(
        "# label rule: {} ({})\n# clip_id: mean rating (3 decimals), ratings, label (1 = risky under the rule)\n",
        campaign.label_rule,
        campaign.rule().describe()
    );
    for agg in aggregates(&state, &campaign).await?.iter().filter(|a| a.n > 0) {
        let label = agg.label.map_or_else(|| "-".to_owned(), |l| l.to_string());
        out.push_str(&format!(
            "{}: {:.3}, {}, {label}\n",
            agg.clip_id,
            agg.mean.unwrap_or_default(),
            agg.n
        ));
    }
    Ok(([(header::CONTENT_TYPE, "text/plain; charset=utf-8")], out).into_response())
}
