//! CSV tables read row by row with the `csv` crate; bad rows are reported as `file:line: column: message`.

use serde::de::DeserializeOwned;

use crate::import::{RowError, Rows};

/// A typed row that can say which of its numbers is not finite.
pub trait Checked {
    /// The name of the first non-finite number, if any.
    fn non_finite(&self) -> Option<&'static str>;
}

/// Reads every row of a CSV text with a header line as `(line, row)`, each passing `check`; bad
/// rows follow `rows`, in file order.
pub fn read<T: DeserializeOwned + Checked>(
    file: &str,
    text: &str,
    rows: &mut Rows,
    check: impl Fn(&T) -> Result<(), String>,
) -> Result<Vec<(usize, T)>, RowError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| RowError::new(file, 1, format!("cannot read the header line: {e}")))?
        .clone();
    let mut out = Vec::new();
    for record in reader.records() {
        let record = match record {
            Ok(record) => record,
            Err(err) => {
                let line = err.position().map_or(0, |p| p.line() as usize);
                rows.bad(RowError::new(file, line, csv_message(&err, &headers)))?;
                continue;
            }
        };
        let line = record.position().map_or(0, |p| p.line() as usize);
        let row = record
            .deserialize::<T>(Some(&headers))
            .map_err(|err| csv_message(&err, &headers))
            .and_then(|row| match row.non_finite() {
                Some(column) => Err(format!("{column}: not a finite number")),
                None => check(&row).map(|()| row),
            });
        if let Some(row) = rows.keep(row.map_err(|m| RowError::new(file, line, m)))? {
            out.push((line, row));
        }
    }
    Ok(out)
}

/// A csv error as "column: message" without the crate's position prefix.
fn csv_message(err: &csv::Error, headers: &csv::StringRecord) -> String {
    match err.kind() {
        csv::ErrorKind::Deserialize { err, .. } => {
            let column = err.field().and_then(|i| headers.get(i as usize));
            let message = match err.kind() {
                csv::DeserializeErrorKind::Message(m) | csv::DeserializeErrorKind::Unsupported(m) => m.clone(),
                kind => kind.to_string(),
            };
            match column {
                Some(column) => format!("{column}: {message}"),
                None => message,
            }
        }
        csv::ErrorKind::UnequalLengths { expected_len, len, .. } => {
            format!("expected {expected_len} fields like the header, got {len}")
        }
        _ => err.to_string(),
    }
}
