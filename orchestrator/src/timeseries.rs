//! `timeseries.csv`: one line per row, written as the run goes (a killed run keeps its
//! series) and again by a resumed run from its checkpoint's rows.

use crate::report::{Report, Row, SERIES_QUANTITIES};
use std::io::Write;
use std::path::Path;

/// A run's `timeseries.csv`, the only writer of the file: the header before the first row,
/// each row appended and flushed at once.
pub struct SeriesFile {
    out: std::io::BufWriter<std::fs::File>,
}

impl SeriesFile {
    /// A new file holding the rows `report` has already: none for a new run, a resumed
    /// run's up to its checkpoint.
    pub fn create(path: &Path, report: &Report) -> std::io::Result<Self> {
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        if !report.rows.is_empty() {
            writeln!(out, "{}", csv_header(report))?;
            for row in &report.rows {
                writeln!(out, "{}", csv_line(report, row))?;
            }
        }
        out.flush()?;
        Ok(SeriesFile { out })
    }

    /// Append `row`, the next after `report`'s rows (the header first when it has none).
    pub fn append(&mut self, report: &Report, row: &Row) -> std::io::Result<()> {
        if report.rows.is_empty() {
            writeln!(self.out, "{}", csv_header(report))?;
        }
        writeln!(self.out, "{}", csv_line(report, row))?;
        self.out.flush()
    }
}

pub fn csv_header(report: &Report) -> String {
    let mut header = vec!["time_s".to_string()];
    header.extend(report.sensor_names.iter().map(|n| format!("head_{n}_m")));
    header.extend(SERIES_QUANTITIES.map(String::from));
    if report.has_inflow {
        header.push(crate::report::INFLOW_DISCHARGE_COLUMN.into());
    }
    crate::csv_text::record(&header)
}

pub fn csv_line(report: &Report, r: &Row) -> String {
    let fmt = |v: Option<f64>| v.map(|x| format!("{x:.9e}")).unwrap_or_default();
    let mut cells = vec![format!("{:.6}", r.time)];
    for i in 0..report.sensor_names.len() {
        cells.push(fmt(r.heads.as_ref().and_then(|h| h.get(i).copied())));
    }
    for v in [
        r.advance_of_failure,
        r.inflow,
        r.outflow,
        r.stored,
        r.balance_error,
        r.kinetic_energy,
        r.failed_anywhere,
        r.failure_depth,
        r.failed_area,
        r.toe_advance,
        r.failed_nodes,
    ] {
        cells.push(fmt(v));
    }
    if report.has_inflow {
        // Shortest text that reads back to the same f64: the series is the inflow
        // component's output, to the bit.
        cells.push(
            r.inflow_discharge
                .map(|q| format!("{q:e}"))
                .unwrap_or_default(),
        );
    }
    crate::csv_text::record(&cells)
}
