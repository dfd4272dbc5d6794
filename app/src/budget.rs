//! The new-campaign form's rating-budget settings as typed and sent: dynamic overlap (fewer
//! ratings where the label is settled early) and model-aware order (see docs/api.md, "Dynamic
//! overlap"), and how the dashboard lists them.

use scenerisk_core::consensus::{DEFAULT_CONFIDENCE, DynamicOverlap};
use serde_json::{Map, Value, json};

/// The budget settings as typed; an empty `min` keeps the fixed overlap.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetDraft {
    /// Dynamic overlap's least ratings per clip (empty: fixed overlap).
    pub min: String,
    /// Dynamic overlap's most ratings per clip.
    pub max: String,
    /// The posterior probability that settles a clip.
    pub confidence: String,
    /// Hand out the clips the model is least sure of first.
    pub model_aware_order: bool,
}

impl Default for BudgetDraft {
    fn default() -> Self {
        Self {
            min: String::new(),
            max: "9".into(),
            confidence: DEFAULT_CONFIDENCE.to_string(),
            model_aware_order: false,
        }
    }
}

/// A whole number or a number typed into `field`, or what is wrong with it.
fn parsed<T: std::str::FromStr>(field: &str, text: &str, what: &str) -> Result<T, String> {
    text.trim()
        .parse()
        .map_err(|_| format!("{field}: expected {what}, got {:?}", text.trim()))
}

impl BudgetDraft {
    /// Adds the settings to `body`: `dynamic_overlap` in place of `overlap` when `min` is set.
    pub fn add_to(&self, body: &mut Map<String, Value>) -> Result<(), String> {
        if !self.min.trim().is_empty() {
            body.remove("overlap");
            let rule = DynamicOverlap {
                min: parsed("dynamic_overlap.min", &self.min, "a whole number")?,
                max: parsed("dynamic_overlap.max", &self.max, "a whole number")?,
                confidence: parsed("dynamic_overlap.confidence", &self.confidence, "a probability")?,
            };
            body.insert("dynamic_overlap".into(), json!(rule));
        }
        if self.model_aware_order {
            body.insert("model_aware_order".into(), json!(true));
        }
        Ok(())
    }
}

/// The settings rows of a campaign's budget, for the dashboard.
pub fn settings(dynamic: Option<DynamicOverlap>, model_aware_order: bool) -> Vec<(&'static str, String)> {
    let mut rows = Vec::new();
    if let Some(rule) = dynamic {
        rows.push((
            "dynamic overlap",
            format!(
                "{} to {} ratings per clip, settled at {:.0} % confidence",
                rule.min,
                rule.max,
                100.0 * rule.confidence
            ),
        ));
    }
    if model_aware_order {
        rows.push(("order", "the clips the model is least sure of first".into()));
    }
    rows
}
