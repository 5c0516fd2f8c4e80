//! CSV tables: a header and rows of already formatted cells, written atomically.

use super::snapshot::{write_atomic, SnapshotError};
use std::path::Path;

/// Render a CSV table (RFC 4180 as the `csv` crate writes it: a cell with a comma, a quote or a line
/// break in it is quoted, every other cell written as it is; lines end in `\n`).
pub fn to_csv(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut out = csv::WriterBuilder::new()
        .flexible(true)
        .from_writer(Vec::new());
    let written = out
        .write_record(header)
        .and_then(|_| rows.iter().try_for_each(|row| out.write_record(row)));
    // Writing into memory cannot fail, and the cells are strings.
    written.expect("a CSV table is written into memory");
    let bytes = out
        .into_inner()
        .expect("a CSV table is written into memory");
    String::from_utf8(bytes).expect("the cells are strings")
}

/// Write a CSV table atomically.
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<String>]) -> Result<(), SnapshotError> {
    write_atomic(path, to_csv(header, rows).as_bytes())
}

/// Read a CSV file written by [`write_csv`] (or any RFC 4180 table): the header and the rows as strings,
/// blank lines skipped, quoted cells unquoted. A row with more or fewer cells than the header (an
/// unquoted value with a comma in it, or a cut line) is refused with its line named (`InvalidData`): its
/// cells would land in the wrong columns.
pub fn read_csv(path: &Path) -> std::io::Result<(Vec<String>, Vec<Vec<String>>)> {
    let text = std::fs::read_to_string(path)?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let invalid = |message: String| std::io::Error::new(std::io::ErrorKind::InvalidData, message);
    let mut records = reader.records();
    let cells = |r: csv::StringRecord| -> Vec<String> { r.iter().map(str::to_string).collect() };
    let header = match records.next() {
        Some(r) => cells(r.map_err(|e| invalid(e.to_string()))?),
        None => Vec::new(),
    };
    let mut rows = Vec::new();
    for record in records {
        let record = record.map_err(|e| invalid(e.to_string()))?;
        if record.len() != header.len() {
            let line = record.position().map_or(0, |p| p.line());
            return Err(invalid(format!(
                "line {line} has {} cells where the header has {} (a value with a comma in it?)",
                record.len(),
                header.len()
            )));
        }
        rows.push(cells(record));
    }
    Ok((header, rows))
}
