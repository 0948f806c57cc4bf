//! CSV lines by the `csv` crate (RFC 4180 quoting), for every CSV file the orchestrator
//! writes (`timeseries.csv`, `table.csv`, `study.csv`): one writer, not one per file.

/// One record as a line without its terminator; cells that need it quoted, quotes doubled.
pub fn record<S: AsRef<str>>(cells: &[S]) -> String {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    // Writing into a Vec cannot fail on I/O; a cell is text already.
    if w.write_record(cells.iter().map(|c| c.as_ref())).is_err() {
        return String::new();
    }
    let mut bytes = w.into_inner().unwrap_or_default();
    if bytes.last() == Some(&b'\n') {
        bytes.pop();
    }
    String::from_utf8(bytes).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::record;

    #[test]
    fn quotes_only_what_needs_it() {
        assert_eq!(record(&["time_s", "1.5e-3", ""]), "time_s,1.5e-3,");
        assert_eq!(
            record(&["a,b", "say \"x\"", "two\nlines", "plain"]),
            "\"a,b\",\"say \"\"x\"\"\",\"two\nlines\",plain"
        );
    }
}
