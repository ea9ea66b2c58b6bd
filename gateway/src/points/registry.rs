//! Registry CSVs in the manner of VOLTTRON's: a header row naming the columns, a point a row.

use std::io::Read;

use super::{At, PointMapError, Problem};

/// Reads a registry CSV into rows and their line numbers. Blank lines and lines starting with
/// `#` are skipped; a row that does not parse is a problem naming its line and column.
pub(super) fn read_csv<T: serde::de::DeserializeOwned>(
    reader: impl Read,
) -> Result<(Vec<T>, Vec<u64>), PointMapError> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(reader);
    let headers = match rdr.headers() {
        Ok(h) => h.clone(),
        Err(e) => {
            return Err(PointMapError {
                file: None,
                problems: vec![Problem {
                    at: At::File,
                    point: None,
                    field: None,
                    message: format!("cannot read the header row: {e}"),
                }],
            });
        }
    };
    let name_column = headers
        .iter()
        .position(|h| matches!(h, "Point Name" | "Volttron Point Name" | "name"));
    let mut rows = Vec::new();
    let mut lines = Vec::new();
    let mut problems = Vec::new();
    for record in rdr.records() {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                let line = e.position().map(|p| p.line()).unwrap_or(0);
                problems.push(Problem {
                    at: At::Line(line),
                    point: None,
                    field: None,
                    message: format!("not a CSV row: {e}"),
                });
                continue;
            }
        };
        let line = record.position().map(|p| p.line()).unwrap_or(0);
        match record.deserialize::<T>(Some(&headers)) {
            Ok(row) => {
                rows.push(row);
                lines.push(line);
            }
            Err(e) => {
                let field = match e.kind() {
                    csv::ErrorKind::Deserialize { err, .. } => err
                        .field()
                        .and_then(|f| headers.get(f as usize))
                        .map(|h| format!("`{h}`")),
                    _ => None,
                };
                let message = match e.kind() {
                    csv::ErrorKind::Deserialize { err, .. } => err.kind().to_string(),
                    _ => e.to_string(),
                };
                problems.push(Problem {
                    at: At::Line(line),
                    point: name_column
                        .and_then(|i| record.get(i))
                        .map(str::to_string)
                        .filter(|s| !s.is_empty()),
                    field,
                    message,
                });
            }
        }
    }
    if problems.is_empty() {
        Ok((rows, lines))
    } else {
        Err(PointMapError {
            file: None,
            problems,
        })
    }
}
