//! Importers for the reference tools' formats, and the row-error handling they share with the
//! detection parsers: every bad row is reported as `file:line: message`, then skipped or fatal.

pub mod carla;
pub mod highd;
pub mod table;

use std::fmt;

/// What to do with a bad row.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnError {
    /// Report it and stop at the first one.
    #[default]
    Stop,
    /// Report it, leave the row out and go on.
    Skip,
}

/// One bad row (or record, or file) of an input.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct RowError {
    /// File name as given by the caller.
    pub file: String,
    /// 1-based line number; 0 when the problem concerns the whole file.
    pub line: usize,
    /// What is wrong, with the field name first where there is one.
    pub message: String,
}

impl RowError {
    /// A problem at `file:line`.
    pub fn new(file: &str, line: usize, message: impl Into<String>) -> Self {
        Self {
            file: file.to_owned(),
            line,
            message: message.into(),
        }
    }
}

impl fmt::Display for RowError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}: {}", self.file, self.message)
        } else {
            write!(f, "{}:{}: {}", self.file, self.line, self.message)
        }
    }
}

/// Collects skipped rows, or turns the first bad row into an error, as [`OnError`] says.
#[derive(Debug, Default)]
pub struct Rows {
    /// The policy.
    pub on_error: OnError,
    /// Every row skipped so far (only with [`OnError::Skip`]).
    pub skipped: Vec<RowError>,
}

impl Rows {
    /// A collector with the given policy.
    pub fn new(on_error: OnError) -> Self {
        Self {
            on_error,
            skipped: Vec::new(),
        }
    }

    /// Records a bad row: `Err` when stopping, `Ok` (row skipped) otherwise.
    pub fn bad(&mut self, err: RowError) -> Result<(), RowError> {
        match self.on_error {
            OnError::Stop => Err(err),
            OnError::Skip => {
                self.skipped.push(err);
                Ok(())
            }
        }
    }

    /// Passes `Ok` values through; records an `Err` and yields `None` when skipping.
    pub fn keep<T>(&mut self, result: Result<T, RowError>) -> Result<Option<T>, RowError> {
        match result {
            Ok(value) => Ok(Some(value)),
            Err(err) => self.bad(err).map(|()| None),
        }
    }
}

/// The 1-based line of byte `offset` in `text`.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The byte offset of a raw JSON value borrowed from `text`.
pub(crate) fn offset_in(text: &str, raw: &serde_json::value::RawValue) -> usize {
    (raw.get().as_ptr() as usize).saturating_sub(text.as_ptr() as usize)
}

/// Decodes a raw JSON value into `T`, naming the field path and the file line on failure.
pub(crate) fn decode<'a, T: serde::Deserialize<'a>>(
    file: &str,
    text: &str,
    raw: &'a serde_json::value::RawValue,
) -> Result<T, RowError> {
    let start = line_of(text, offset_in(text, raw));
    let mut de = serde_json::Deserializer::from_str(raw.get());
    serde_path_to_error::deserialize(&mut de).map_err(|err| {
        let path = err.path().to_string();
        let inner = err.into_inner();
        let line = start + inner.line().saturating_sub(1);
        let message = inner.to_string();
        let message = message.split(" at line ").next().unwrap_or(&message).to_owned();
        let message = if path == "." {
            message
        } else {
            format!("{path}: {message}")
        };
        RowError::new(file, line, message)
    })
}

/// Splits a JSON text into raw values of a top-level array or object; a syntax error is fatal.
pub(crate) fn parse_json<'a, T: serde::Deserialize<'a>>(file: &str, text: &'a str) -> Result<T, RowError> {
    serde_json::from_str(text).map_err(|err| {
        let message = err.to_string();
        let message = message.split(" at line ").next().unwrap_or(&message).to_owned();
        RowError::new(file, err.line(), format!("invalid JSON: {message}"))
    })
}

/// A finite number, or an error naming `field`.
pub(crate) fn finite(field: &str, value: f64) -> Result<f64, String> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(format!("{field}: not a finite number"))
    }
}
