//! The answer of a JSON Lines import (clips or predictions): what was stored and every bad line.

use serde::{Deserialize, Serialize};

/// What to do when some lines of a clip import are bad (`?mode=`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ImportMode {
    /// Import nothing unless every line is good (default).
    #[default]
    Atomic,
    /// Import the good lines, report the bad ones.
    Skip,
}

/// One rejected line.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LineError {
    /// 1-based line number in the request body.
    pub line: usize,
    /// What is wrong, with the field path.
    pub message: String,
}

/// `POST /campaigns/{id}/clips` and `/predictions`: 200 with what was imported, or 422 when
/// bad lines kept everything out.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ImportReport {
    /// The clip import's mode (absent for predictions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode: Option<ImportMode>,
    /// Lines stored.
    pub imported: usize,
    /// Every bad line, in line order.
    pub errors: Vec<LineError>,
    /// Why nothing was imported (only on a 422).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
}
