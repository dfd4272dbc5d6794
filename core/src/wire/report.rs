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
