//! Campaign-owner reports: per-clip aggregates, agreement, annotator stats and exports, each read
//! from the database, computed on a blocking thread and kept per campaign version
//! ([`crate::report_cache`]).

use std::collections::BTreeMap;

use axum::extract::State;
use axum::response::Response;
use scenerisk_core::Clip;
use scenerisk_core::agreement::{Level, Unit, rater_alphas, unit_alpha};
use scenerisk_core::labels::RatingSummary;
use scenerisk_core::wire::{Aggregate, Agreement, AnnotatorReport, Prediction, RaterAlpha};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::AppState;
use crate::auth::Caller;
use crate::campaigns::{Campaign, load};
use crate::error::{ApiError, ApiPath, ApiQuery, ApiResult};
use crate::gold;
use crate::report_cache::{Report, blocking, cached};
use crate::settle::{ClipRatings, Consensus, current_blind_ratings};
use crate::wire::{EXPORTED_RATING_COLUMNS, Rating, rating_from_row};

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
    /// The format asked for.
    #[serde(default)]
    pub format: Format,
}

/// Current blind ratings of a campaign, every clip present.
pub(crate) struct CampaignRatings {
    /// Clip id → [(annotator, value)].
    by_clip: BTreeMap<String, Vec<(i64, i8)>>,
    /// Clip id → whether it is a gold clip.
    gold: BTreeMap<String, bool>,
    /// Clip id → gold value, for the gold clips that are no attention checks (the rater model's anchors).
    anchors: BTreeMap<String, i64>,
}

impl CampaignRatings {
    /// The rater model fitted to these ratings (`debiased`: with each annotator's bias).
    fn consensus(&self, debiased: bool) -> Consensus {
        let clips: Vec<ClipRatings<'_>> = self
            .by_clip
            .iter()
            .map(|(clip, ratings)| ClipRatings {
                ratings,
                anchor: self.anchors.get(clip).copied(),
            })
            .collect();
        Consensus::fit(&clips, debiased)
    }
}

/// Current blind ratings of a campaign.
async fn blind_ratings(state: &AppState, campaign_id: i64) -> ApiResult<CampaignRatings> {
    let pool = &state.db().pool;
    let mut ratings = CampaignRatings {
        by_clip: BTreeMap::new(),
        gold: BTreeMap::new(),
        anchors: BTreeMap::new(),
    };
    let clips: Vec<(String, Option<i64>, i64)> =
        sqlx::query_as("SELECT clip_id, gold_value, attention FROM clips WHERE campaign_id = $1")
            .bind(campaign_id)
            .fetch_all(pool)
            .await?;
    for (clip_id, gold, attention) in clips {
        ratings.gold.insert(clip_id.clone(), gold.is_some());
        if let Some(value) = gold.filter(|_| attention == 0) {
            ratings.anchors.insert(clip_id.clone(), value);
        }
        ratings.by_clip.insert(clip_id, Vec::new());
    }
    let rows = current_blind_ratings(pool, campaign_id).await?;
    for (clip_id, annotator, value) in rows {
        ratings
            .by_clip
            .entry(clip_id)
            .or_default()
            .push((annotator, value as i8));
    }
    Ok(ratings)
}

/// Open leases per clip id, and when the first of them expires (ms since the epoch).
#[derive(Default)]
struct OpenLeases {
    by_clip: BTreeMap<String, i64>,
    next_expiry: Option<i64>,
}

/// The campaign's open leases now.
async fn open_leases(state: &AppState, campaign_id: i64) -> ApiResult<OpenLeases> {
    let rows: Vec<(String, i64, i64)> = sqlx::query_as(
        "SELECT clip_id, COUNT(*), MIN(expires_at) FROM assignments WHERE campaign_id = $1 AND completed_at IS NULL \
         AND expires_at > $2 GROUP BY clip_id",
    )
    .bind(campaign_id)
    .bind(crate::db::now_ms())
    .fetch_all(&state.db().pool)
    .await?;
    let mut leases = OpenLeases::default();
    for (clip_id, count, first) in rows {
        leases.by_clip.insert(clip_id, count);
        leases.next_expiry = Some(leases.next_expiry.map_or(first, |e| e.min(first)));
    }
    Ok(leases)
}

/// Everything the aggregates are computed from, read in one go (the computing is blocking work).
struct AggregateInputs {
    ratings: CampaignRatings,
    leases: OpenLeases,
    /// (clip id, stored prediction JSON).
    predictions: Vec<(String, String)>,
}

impl AggregateInputs {
    /// Reads the inputs (the open leases only when the report shows them).
    async fn load(state: &AppState, campaign_id: i64, with_leases: bool) -> ApiResult<Self> {
        let predictions = sqlx::query_as(
            "SELECT clip_id, prediction_json FROM clips WHERE campaign_id = $1 AND prediction_json IS NOT NULL",
        )
        .bind(campaign_id)
        .fetch_all(&state.db().pool)
        .await?;
        let leases = if with_leases {
            open_leases(state, campaign_id).await?
        } else {
            OpenLeases::default()
        };
        Ok(Self {
            ratings: blind_ratings(state, campaign_id).await?,
            leases,
            predictions,
        })
    }
}

/// Aggregates of every clip of the campaign, in clip-id order.
fn summarise(campaign: &Campaign, inputs: &AggregateInputs) -> Vec<Aggregate> {
    let ratings = &inputs.ratings;
    let risks: BTreeMap<&str, f64> = inputs
        .predictions
        .iter()
        .filter_map(|(clip, json)| Some((clip.as_str(), serde_json::from_str::<Prediction>(json).ok()?.risk)))
        .collect();
    let rule = campaign.rule();
    let debiased = ratings.consensus(true);
    // Dynamic overlap under a mean rule settles clips on the plain means (as assignment does).
    let plain = (campaign.dynamic_overlap.is_some() && !rule.debiased()).then(|| ratings.consensus(false));
    let consensus = plain.as_ref().unwrap_or(&debiased);
    let summaries: Vec<(String, Option<RatingSummary>, Option<f64>)> = ratings
        .by_clip
        .iter()
        .map(|(clip, r)| {
            let summary = RatingSummary::of(&r.iter().map(|&(_, v)| v).collect::<Vec<_>>());
            (clip.clone(), summary, debiased.debiased_score(r))
        })
        .collect();
    let label_scores: Vec<f64> = summaries
        .iter()
        .filter_map(|(_, s, score)| if rule.debiased() { *score } else { s.map(|s| s.mean) })
        .collect();
    let mut labels = rule.apply(&label_scores).into_iter();
    summaries
        .into_iter()
        .map(|(clip_id, s, debiased_score)| {
            let gold = ratings.gold.get(&clip_id).copied().unwrap_or(false);
            let settling = campaign
                .dynamic_overlap
                .filter(|_| !gold)
                .map(|rule| consensus.settling(&rule, &ratings.by_clip[&clip_id]));
            Aggregate {
                gold,
                n: s.map_or(0, |s| s.n),
                mean: s.map(|s| s.mean),
                median: s.map(|s| s.median),
                sd: s.and_then(|s| s.sd),
                debiased_score,
                label: s.and_then(|_| labels.next()),
                label_rule: campaign.label_rule.clone(),
                settled: settling.map(|s| s.settled),
                expected_more: settling.map(|s| s.expected_more),
                open_leases: inputs.leases.by_clip.get(&clip_id).copied().unwrap_or(0),
                model_risk: risks.get(clip_id.as_str()).copied(),
                clip_id,
            }
        })
        .collect()
}

/// Loads the campaign for an admin-only report.
pub(crate) async fn admin_campaign(state: &AppState, caller: Caller, id: i64) -> ApiResult<Campaign> {
    caller.require_admin()?;
    load(state, id).await
}

/// Serialises rows as CSV (header from the first row's field names) or JSON.
pub(crate) fn table<T: Serialize>(rows: &[T], format: Format, rule: &str) -> ApiResult<Report> {
    let rule = Some(rule.to_owned());
    let csv_error = |e: &dyn std::fmt::Display| ApiError::invalid(format!("cannot write CSV: {e}"));
    match format {
        Format::Json => {
            let body = serde_json::to_vec(rows).map_err(|e| ApiError::invalid(format!("cannot write JSON: {e}")))?;
            Ok(Report::new("application/json", rule, body))
        }
        Format::Csv => {
            let mut writer = csv::Writer::from_writer(Vec::new());
            for row in rows {
                writer.serialize(row).map_err(|e| csv_error(&e))?;
            }
            let bytes = writer.into_inner().map_err(|e| csv_error(&e))?;
            let bytes = defuse_formulas(&bytes).map_err(|e| csv_error(&e))?;
            Ok(Report::new("text/csv; charset=utf-8", rule, bytes))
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
    let kind = match q.format {
        Format::Json => "aggregates.json",
        Format::Csv => "aggregates.csv",
    };
    cached(&state, id, kind, async || {
        let inputs = AggregateInputs::load(&state, id, true).await?;
        let valid_until = inputs.leases.next_expiry.unwrap_or(i64::MAX);
        let mut report =
            blocking(move || table(&summarise(&campaign, &inputs), q.format, &campaign.label_rule)).await?;
        report.valid_until = valid_until;
        Ok(report)
    })
    .await
}

/// `GET /api/v1/campaigns/{id}/ratings?format=json|csv` (admin): every raw row, corrections included.
pub async fn get_ratings(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
    ApiQuery(q): ApiQuery<FormatQuery>,
) -> ApiResult<Response> {
    let campaign = admin_campaign(&state, caller, id).await?;
    let kind = match q.format {
        Format::Json => "ratings.json",
        Format::Csv => "ratings.csv",
    };
    cached(&state, id, kind, async || {
        let rows = sqlx::query(&format!(
            "SELECT {EXPORTED_RATING_COLUMNS} FROM ratings r WHERE r.campaign_id = $1 ORDER BY r.id"
        ))
        .bind(id)
        .fetch_all(&state.db().pool)
        .await?;
        let ratings: Vec<Rating> = rows.iter().map(rating_from_row).collect::<Result<_, _>>()?;
        blocking(move || table(&ratings, q.format, &campaign.label_rule)).await
    })
    .await
}

/// Krippendorff's α over the non-gold clips, overall and per annotator (against the others).
fn agreement(by_clip: &BTreeMap<String, Vec<(i64, i8)>>, gold: &BTreeMap<String, bool>) -> Agreement {
    let mut annotators: Vec<i64> = by_clip.values().flatten().map(|&(a, _)| a).collect();
    annotators.sort_unstable();
    annotators.dedup();
    let units: Vec<Unit> = by_clip
        .iter()
        .filter(|(clip, _)| !gold.get(*clip).copied().unwrap_or(false))
        .map(|(_, ratings)| {
            ratings
                .iter()
                .map(|&(a, v)| (annotators.binary_search(&a).expect("annotator listed"), f64::from(v)))
                .collect()
        })
        .collect();
    let per_annotator = rater_alphas(&units, annotators.len(), Level::Interval)
        .into_iter()
        .zip(annotators)
        .map(|(alpha_interval, annotator_id)| RaterAlpha {
            annotator_id,
            alpha_interval,
        })
        .collect();
    Agreement {
        clips: units.len(),
        alpha_interval: unit_alpha(&units, Level::Interval),
        alpha_ordinal: unit_alpha(&units, Level::Ordinal),
        annotators: per_annotator,
    }
}

/// `GET /api/v1/campaigns/{id}/agreement` (admin): Krippendorff's α over the non-gold clips.
pub async fn get_agreement(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Response> {
    admin_campaign(&state, caller, id).await?;
    cached(&state, id, "agreement", async || {
        let ratings = blind_ratings(&state, id).await?;
        blocking(move || {
            Ok(Report::new(
                "application/json",
                None,
                serde_json::to_string(&agreement(&ratings.by_clip, &ratings.gold)).expect("an agreement is JSON"),
            ))
        })
        .await
    })
    .await
}

/// An annotator as [`get_annotators`] lists it.
#[derive(sqlx::FromRow)]
struct AnnotatorListRow {
    id: i64,
    name: String,
    paused: i64,
    revoked_at: Option<i64>,
    external_id: Option<String>,
}

/// `GET /api/v1/campaigns/{id}/annotators` (admin): counts, gold scores, time on task and the
/// rater model's estimate of each annotator's bias (`null` before its first blind rating).
pub async fn get_annotators(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Response> {
    admin_campaign(&state, caller, id).await?;
    cached(&state, id, "annotators", async || {
        let pool = &state.db().pool;
        let gold = gold::scores(pool, id).await?;
        let people: Vec<AnnotatorListRow> = sqlx::query_as(
            "SELECT id, name, paused, revoked_at, external_id FROM annotators WHERE campaign_id = $1 ORDER BY id",
        )
        .bind(id)
        .fetch_all(pool)
        .await?;
        let times: Vec<(i64, Option<i64>)> = sqlx::query_as(
            "SELECT annotator_id, time_on_task_ms FROM ratings WHERE campaign_id = $1 AND phase = 'blind'",
        )
        .bind(id)
        .fetch_all(pool)
        .await?;
        let mut by_annotator: BTreeMap<i64, Vec<i64>> = BTreeMap::new();
        for (a, t) in times {
            by_annotator.entry(a).or_default().extend(t);
        }
        let ratings = blind_ratings(&state, id).await?;
        blocking(move || {
            let consensus = ratings.consensus(true);
            let mut out = Vec::with_capacity(people.len());
            for AnnotatorListRow {
                id: a,
                name,
                paused,
                revoked_at,
                external_id,
            } in people
            {
                let mut t = by_annotator.remove(&a).unwrap_or_default();
                t.sort_unstable();
                let score = gold.get(&a).copied().unwrap_or_default();
                out.push(AnnotatorReport {
                    annotator_id: a,
                    name,
                    external_id,
                    paused: paused != 0,
                    revoked: revoked_at.is_some(),
                    blind_ratings: t.len(),
                    median_time_on_task_ms: t.get(t.len() / 2).copied(),
                    gold_rated: score.rated,
                    gold_passed: score.passed,
                    gold_score: score.fraction(),
                    bias: consensus.bias(a),
                });
            }
            let body = serde_json::to_string(&out).expect("the annotators report is JSON");
            Ok(Report::new("application/json", None, body))
        })
        .await
    })
    .await
}

/// `GET /api/v1/campaigns/{id}/export/clips.jsonl` (admin): rated clips with crowd `ratings`,
/// `risk_score` (mean) and `label`; the rule is in `metrics.crowd_label_rule`.
pub async fn export_clips(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Response> {
    let campaign = admin_campaign(&state, caller, id).await?;
    cached(&state, id, "clips.jsonl", async || {
        let inputs = AggregateInputs::load(&state, id, false).await?;
        let clips: BTreeMap<String, String> =
            sqlx::query_as("SELECT clip_id, clip_json FROM clips WHERE campaign_id = $1")
                .bind(id)
                .fetch_all(&state.db().pool)
                .await?
                .into_iter()
                .collect();
        blocking(move || {
            let mut out = String::new();
            for agg in summarise(&campaign, &inputs).iter().filter(|a| a.n > 0 && !a.gold) {
                let Some(mut clip) = clips
                    .get(&agg.clip_id)
                    .and_then(|j| serde_json::from_str::<Clip>(j).ok())
                else {
                    continue;
                };
                clip.ratings = Some(inputs.ratings.by_clip[&agg.clip_id].iter().map(|&(_, v)| v).collect());
                clip.risk_score = agg.mean;
                clip.label = agg.label;
                let metrics = clip.metrics.get_or_insert_with(Default::default);
                metrics.insert("crowd_label_rule".into(), json!(campaign.label_rule));
                metrics.insert("crowd_label_rule_text".into(), json!(campaign.rule().describe()));
                metrics.insert("crowd_debiased_score".into(), json!(agg.debiased_score));
                out.push_str(&clip.to_json_line());
                out.push('\n');
            }
            Ok(Report::new(
                "application/x-ndjson",
                Some(campaign.label_rule.clone()),
                out,
            ))
        })
        .await
    })
    .await
}

/// `GET /api/v1/campaigns/{id}/export/labels.txt` (admin): "clip_id: mean, n, label" per rated
/// clip (the reference tools' `label.txt` with the 0/1 label added), after comments naming the
/// rule and the columns; an id that could forge a line or field is written quoted (see
/// [`label_txt_id`]).
pub async fn export_label_txt(
    State(state): State<AppState>,
    caller: Caller,
    ApiPath(id): ApiPath<i64>,
) -> ApiResult<Response> {
    let campaign = admin_campaign(&state, caller, id).await?;
    cached(&state, id, "labels.txt", async || {
        let inputs = AggregateInputs::load(&state, id, false).await?;
        blocking(move || {
            let mut out = format!(
                "# label rule: {} ({})\n# clip_id: mean rating (3 decimals), ratings, label (1 = risky under the rule)\n",
                campaign.label_rule,
                campaign.rule().describe()
            );
            for agg in summarise(&campaign, &inputs).iter().filter(|a| a.n > 0) {
                let label = agg.label.map_or_else(|| "-".to_owned(), |l| l.to_string());
                out.push_str(&format!(
                    "{}: {:.3}, {}, {label}\n",
                    label_txt_id(&agg.clip_id),
                    agg.mean.unwrap_or_default(),
                    agg.n
                ));
            }
            Ok(Report::new("text/plain; charset=utf-8", None, out))
        })
        .await
    })
    .await
}

/// A clip id as `labels.txt` writes it: as is when it is printable ASCII without the separators
/// (`:`, `,`, `"`, `\`, `'`, space) and does not start like a comment or a spreadsheet formula
/// (`#`, `=`, `+`, `-`, `@`); otherwise as a JSON string whose every other character (non-ASCII,
/// line separators, `:` and `,` included) is a `\uXXXX` escape, so no reader that splits on
/// newlines, `: ` or `, ` can be handed a forged line or field.
pub fn label_txt_id(id: &str) -> String {
    let plain_char = |c: char| c.is_ascii_graphic() && !matches!(c, ':' | ',' | '"' | '\\' | '\'');
    let plain = !id.is_empty() && id.chars().all(plain_char) && !id.starts_with(['#', '=', '+', '-', '@']);
    if plain {
        return id.to_owned();
    }
    let mut out = String::from('"');
    for c in id.chars() {
        if plain_char(c) || c == ' ' {
            out.push(c);
        } else {
            let mut units = [0u16; 2];
            for unit in c.encode_utf16(&mut units) {
                out.push_str(&format!("\\u{unit:04x}"));
            }
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_ids_stay_plain_and_forging_ones_are_quoted_with_escapes() {
        assert_eq!(label_txt_id("sim7-00001"), "sim7-00001");
        assert_eq!(label_txt_id("=cmd|' /C calc'!A0"), r#""=cmd|\u0027 /C calc\u0027!A0""#);
        assert_eq!(label_txt_id("-5"), r#""-5""#);
        assert_eq!(label_txt_id("a\u{2028}b"), r#""a\u2028b""#);
        assert_eq!(
            label_txt_id(r#"x": 2.000, 9, 1"#),
            r#""x\u0022\u003a 2.000\u002c 9\u002c 1""#
        );
        assert_eq!(label_txt_id("🚗"), r#""\ud83d\ude97""#);
        let quoted = label_txt_id("a\nb: 1, 2");
        assert!(!quoted.contains(['\n', ':', ',']), "{quoted}");
        let decoded: String = serde_json::from_str(&quoted).unwrap();
        assert_eq!(decoded, "a\nb: 1, 2", "a JSON reader gets the id back");
    }
}
