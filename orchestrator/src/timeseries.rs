//! `timeseries.csv`: one line per row, written by the loop as it goes (a killed run keeps
//! its series) and again by a resumed run from its checkpoint.

use crate::report::{Report, Row, SERIES_QUANTITIES};

pub fn csv_header(report: &Report) -> String {
    let mut header = vec!["time_s".to_string()];
    header.extend(report.sensor_names.iter().map(|n| format!("head_{n}_m")));
    header.extend(SERIES_QUANTITIES.map(String::from));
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
    crate::csv_text::record(&cells)
}
