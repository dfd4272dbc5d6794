//! The campaign reports' rows.

use serde::{Deserialize, Serialize};

/// Aggregate of one clip's current blind ratings (`GET /campaigns/{id}/aggregates`, one row).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Aggregate {
    /// Clip id.
    pub clip_id: String,
    /// Whether it is a gold clip.
    pub gold: bool,
    /// Number of current blind ratings.
    pub n: usize,
    /// Mean rating.
    pub mean: Option<f64>,
    /// Median rating.
    #[serde(default)]
    pub median: Option<f64>,
    /// Sample standard deviation.
    pub sd: Option<f64>,
    /// Label under the campaign's rule (only for rated clips).
    #[serde(default)]
    pub label: Option<u8>,
    /// The rule's name, e.g. `gt0`.
    #[serde(default)]
    pub label_rule: String,
    /// Open leases right now.
    pub open_leases: i64,
    /// The stored model prediction's `risk` (POST predictions), if any.
    #[serde(default)]
    pub model_risk: Option<f64>,
    /// The clip's score with each annotator's estimated bias removed (`gt0-debiased` labels by it).
    #[serde(default)]
    pub debiased_score: Option<f64>,
    /// Under dynamic overlap: whether the clip needs no more ratings (`None` for fixed overlap and gold clips).
    #[serde(default)]
    pub settled: Option<bool>,
    /// Under dynamic overlap: the expected further ratings before the clip settles.
    #[serde(default)]
    pub expected_more: Option<f64>,
}

/// One annotator of `GET /campaigns/{id}/annotators`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AnnotatorReport {
    /// Annotator id.
    pub annotator_id: i64,
    /// Display name.
    pub name: String,
    /// The platform id it joined with.
    pub external_id: Option<String>,
    /// Paused for a low gold or attention score.
    pub paused: bool,
    /// Its access revoked by the owner.
    pub revoked: bool,
    /// Current blind ratings, gold clips included.
    pub blind_ratings: usize,
    /// Median time on task of the blind ratings, ms.
    pub median_time_on_task_ms: Option<i64>,
    /// Gold clips rated.
    pub gold_rated: usize,
    /// Of those, within tolerance.
    pub gold_passed: usize,
    /// gold_passed / gold_rated.
    pub gold_score: Option<f64>,
    /// Its bias under the campaign's rater model (rating = clip score + bias + noise).
    pub bias: Option<f64>,
}

/// `GET /campaigns/{id}/agreement`: Krippendorff's α over the non-gold clips.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Agreement {
    /// Clips with ratings counted.
    pub clips: usize,
    /// α on the interval scale.
    pub alpha_interval: Option<f64>,
    /// α on the ordinal scale.
    pub alpha_ordinal: Option<f64>,
    /// Each annotator's α against the others.
    pub annotators: Vec<RaterAlpha>,
}

/// One annotator's interval α against the others.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RaterAlpha {
    /// Annotator id.
    pub annotator_id: i64,
    /// Its α, `None` where it cannot be computed.
    pub alpha_interval: Option<f64>,
}
