//! Streaming JSON Lines reader for clips, with errors that name file, line, clip and field.
//!
//! JSON itself has no NaN or infinity, but common writers (Python's `json.dumps`) emit `NaN`,
//! `Infinity` and `-Infinity`, and a literal such as `1e999` overflows `f64`. Before decoding, such
//! tokens outside strings are replaced by a marker string, which `finite` turns into the error
//! "not a finite number" at the right field path.

use std::borrow::Cow;
use std::fmt;
use std::io::BufRead;

use serde::Deserialize;

use crate::clip::Clip;
use crate::validate::{Problem, Problems, validate_clip};

/// Marker that stands in for a non-finite number literal while decoding (never leaves this file).
const NON_FINITE_MARKER: &str = "__scenerisk_non_finite_number__";

/// Where a clip came from: file name, 1-based line number and clip id when known.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// File name as given by the caller (or `<stdin>`, `<input>` ...).
    pub file: String,
    /// 1-based line number.
    pub line: usize,
    /// The clip's id, when the line was readable far enough to find it.
    pub clip_id: Option<String>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.file, self.line)?;
        if let Some(id) = &self.clip_id {
            write!(f, " (clip {id})")?;
        }
        Ok(())
    }
}

/// Everything wrong with one line of a clip file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct ClipError {
    /// The line the problems were found on.
    pub location: Location,
    /// The problems, each with its field path; never empty.
    pub problems: Vec<Problem>,
}

impl fmt::Display for ClipError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, problem) in self.problems.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{}: {problem}", self.location)?;
        }
        Ok(())
    }
}

/// Parses and validates one JSON line holding a clip.
pub fn parse_clip_line(file: &str, line_number: usize, line: &str) -> Result<Clip, ClipError> {
    let text = mark_non_finite(line);
    let mut location = Location {
        file: file.to_owned(),
        line: line_number,
        clip_id: read_clip_id(&text),
    };
    let fail = |location: Location, problems| Err(ClipError { location, problems });
    let mut decoder = serde_json::Deserializer::from_str(&text);
    let clip: Clip = match serde_path_to_error::deserialize(&mut decoder) {
        Ok(clip) => clip,
        Err(err) => return fail(location, vec![decode_problem(err)]),
    };
    if let Err(err) = decoder.end() {
        return fail(
            location,
            vec![Problem::new("", format!("trailing characters after the clip: {err}"))],
        );
    }
    location.clip_id = Some(clip.clip_id.clone()).filter(|id| id != NON_FINITE_MARKER);
    let mut problems = match text {
        Cow::Owned(_) => marked_fields(&clip),
        Cow::Borrowed(_) => Vec::new(),
    };
    problems.extend(validate_clip(&clip));
    if problems.is_empty() {
        Ok(clip)
    } else {
        fail(location, problems)
    }
}

/// Turns a decoding error into a problem at its field path, hiding the internal marker.
fn decode_problem(err: serde_path_to_error::Error<serde_json::Error>) -> Problem {
    let path = err.path().to_string();
    let path = if path == "." || path == "?" {
        String::new()
    } else {
        path
    };
    let inner = err.into_inner();
    let message = inner.to_string();
    let message = if message.contains(NON_FINITE_MARKER) {
        "not a finite number".to_owned()
    } else if inner.is_syntax() || inner.is_eof() {
        format!("invalid JSON: {message}")
    } else {
        // serde_json appends " at line 1 column N"; the path already says where.
        message.split(" at line ").next().unwrap_or(&message).to_owned()
    };
    Problem::new(path, message)
}

/// The fields of a decoded clip that hold the marker (text and free-form fields decode it as a
/// string), each a problem at its field path, capped as `validate_clip`'s are.
fn marked_fields(clip: &Clip) -> Vec<Problem> {
    let mut paths = Vec::new();
    if let Ok(value) = serde_json::to_value(clip) {
        find_marker(&value, &mut String::new(), &mut paths);
    }
    let mut problems = Problems::default();
    for path in paths {
        let message = if path.starts_with("metrics") {
            "not a finite number"
        } else {
            "expected a string, found a non-finite number"
        };
        problems.push(path, message);
    }
    problems.finish()
}

/// Collects the paths (`frames[3].objects[2].id`, as the decoder writes them) holding the marker.
fn find_marker(value: &serde_json::Value, path: &mut String, found: &mut Vec<String>) {
    use serde_json::Value;
    let start = path.len();
    match value {
        Value::String(text) if text == NON_FINITE_MARKER => found.push(path.clone()),
        Value::Array(items) => {
            for (index, item) in items.iter().enumerate() {
                path.push_str(&format!("[{index}]"));
                find_marker(item, path, found);
                path.truncate(start);
            }
        }
        Value::Object(fields) => {
            for (key, item) in fields {
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(key);
                find_marker(item, path, found);
                path.truncate(start);
            }
        }
        _ => {}
    }
}

/// Reads just the clip id of a line, for error messages; `None` if unreadable.
fn read_clip_id(text: &str) -> Option<String> {
    #[derive(Deserialize)]
    struct IdOnly {
        clip_id: String,
    }
    serde_json::from_str::<IdOnly>(text)
        .ok()
        .map(|c| c.clip_id)
        .filter(|id| id != NON_FINITE_MARKER)
}

/// Replaces `NaN`, `Infinity`, `-Infinity` and overflowing number literals outside strings by a
/// marker string, so that decoding reports them at their field path.
fn mark_non_finite(line: &str) -> Cow<'_, str> {
    let bytes = line.as_bytes();
    let mut out: Option<String> = None;
    let mut copied = 0;
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'"' => i = skip_string(bytes, i),
            b'-' | b'0'..=b'9' | b'N' | b'I' => {
                let end = token_end(bytes, i);
                let token = &line[i..end];
                let non_finite = matches!(token, "NaN" | "Infinity" | "-Infinity")
                    || (token.bytes().any(|b| b.is_ascii_digit())
                        && token.parse::<f64>().is_ok_and(|v| !v.is_finite()));
                if non_finite {
                    let buf = out.get_or_insert_with(|| String::with_capacity(line.len() + 16));
                    buf.push_str(&line[copied..i]);
                    buf.push('"');
                    buf.push_str(NON_FINITE_MARKER);
                    buf.push('"');
                    copied = end;
                }
                i = end.max(i + 1);
            }
            _ => i += 1,
        }
    }
    match out {
        Some(mut buf) => {
            buf.push_str(&line[copied..]);
            Cow::Owned(buf)
        }
        None => Cow::Borrowed(line),
    }
}

/// Index just past the string literal that starts at `start` (an opening quote).
fn skip_string(bytes: &[u8], start: usize) -> usize {
    let mut i = start + 1;
    while i < bytes.len() {
        match bytes[i] {
            b'\\' => i += 2,
            b'"' => return i + 1,
            _ => i += 1,
        }
    }
    bytes.len()
}

/// Index just past a bare token (number or identifier) starting at `start`.
fn token_end(bytes: &[u8], start: usize) -> usize {
    let mut i = start;
    while i < bytes.len() && matches!(bytes[i], b'-' | b'+' | b'.' | b'0'..=b'9' | b'a'..=b'z' | b'A'..=b'Z') {
        i += 1;
    }
    i
}

/// Why reading a clip file stopped or skipped a line.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The underlying reader failed (the file vanished, invalid UTF-8 ...).
    #[error("{file}:{line}: cannot read: {source}")]
    Io {
        /// File name.
        file: String,
        /// 1-based line number.
        line: usize,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The line was read but holds a bad clip.
    #[error(transparent)]
    Clip(#[from] ClipError),
}

/// Streams the clips of a JSON Lines source, one `Result` per non-blank line.
pub struct ClipReader<R> {
    file: String,
    lines: std::io::Lines<R>,
    line_number: usize,
}

impl<R: BufRead> ClipReader<R> {
    /// Wraps `reader`; `file` is the name used in error messages.
    pub fn new(file: impl Into<String>, reader: R) -> Self {
        Self {
            file: file.into(),
            lines: reader.lines(),
            line_number: 0,
        }
    }

    /// The 1-based number of the line read last (0 before the first).
    pub fn line_number(&self) -> usize {
        self.line_number
    }
}

impl<R: BufRead> Iterator for ClipReader<R> {
    type Item = Result<Clip, ReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let line = self.lines.next()?;
            self.line_number += 1;
            let line = match line {
                Ok(line) => line,
                Err(source) => {
                    return Some(Err(ReadError::Io {
                        file: self.file.clone(),
                        line: self.line_number,
                        source,
                    }));
                }
            };
            if line.trim().is_empty() {
                continue;
            }
            return Some(parse_clip_line(&self.file, self.line_number, &line).map_err(ReadError::from));
        }
    }
}

/// Parses every clip of an in-memory JSON Lines text; stops at the first bad line.
pub fn parse_clips(file: &str, text: &str) -> Result<Vec<Clip>, ReadError> {
    ClipReader::new(file, text.as_bytes()).collect()
}
