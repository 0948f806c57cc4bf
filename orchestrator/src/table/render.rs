//! The table itself: its columns and cells from the rows, printed aligned, and written as
//! CSV (full precision) and markdown.

use super::{RunRow, Stop, TableError};
use std::path::Path;

/// A column: its title in the printed and markdown tables, its CSV header, and whether it
/// holds numbers (right-aligned).
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub title: String,
    pub csv: String,
    pub numeric: bool,
}

/// A cell: as printed (rounded, "-" for a missing value) and in the CSV (full precision,
/// empty when missing).
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub text: String,
    pub csv: String,
}

impl Cell {
    fn text(s: &str) -> Self {
        Cell {
            text: s.into(),
            csv: s.into(),
        }
    }

    fn number(v: Option<f64>, shown: impl Fn(f64) -> String) -> Self {
        match v {
            Some(v) => Cell {
                text: shown(v),
                csv: csv_number(v),
            },
            None => Cell {
                text: "-".into(),
                csv: String::new(),
            },
        }
    }

    fn count(v: Option<u64>) -> Self {
        Cell::number(v.map(|v| v as f64), |v| format!("{v}"))
    }

    /// Not a quantity of this row (a sensor another case has).
    fn blank() -> Self {
        Cell::text("")
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub columns: Vec<Column>,
    pub rows: Vec<Vec<Cell>>,
    /// Said under the table (the printed and markdown ones).
    pub notes: Vec<String>,
}

/// The sensor columns of a set of rows: each row's table sensors, in order of first
/// appearance.
pub fn sensor_columns(rows: &[RunRow]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for r in rows {
        for (n, _) in &r.heads {
            if !names.contains(n) {
                names.push(n.clone());
            }
        }
    }
    names
}

/// The table of runs; `lead` adds a first column (the study's parameter values).
pub fn runs_table(rows: &[RunRow], lead: Option<(&str, &[String])>) -> Table {
    let col = |title: &str, csv: &str, numeric: bool| Column {
        title: title.into(),
        csv: csv.into(),
        numeric,
    };
    let sensors = sensor_columns(rows);
    let mut columns = Vec::new();
    if let Some((name, _)) = lead {
        columns.push(col(name, name, false));
    }
    columns.extend([
        col("case", "case", false),
        col("Q [L/s]", "Q_L_per_s", true),
        col("status", "status", false),
        col("stop", "stop", false),
        col("t [s]", "sim_time_s", true),
        col("B [m]", "B_m", true),
    ]);
    for s in &sensors {
        columns.push(col(&format!("h {s} [m]"), &format!("head_{s}_m"), true));
    }
    columns.extend([
        col("water balance error", "water_balance_error", true),
        col("fluid steps", "fluid_steps", true),
        col("solid steps", "solid_steps", true),
        col("fluid/solid", "fluid_per_solid_step", true),
        col("wall [s]", "wall_time_s", true),
        col("error", "error", false),
    ]);
    let table_rows = rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut cells = Vec::new();
            if let Some((_, values)) = lead {
                cells.push(Cell::text(values.get(i).map(String::as_str).unwrap_or("")));
            }
            cells.push(Cell::text(&r.case));
            cells.push(Cell::number(r.discharge_l_s, |v| format!("{v:.2}")));
            cells.push(Cell::text(&r.status));
            cells.push(Cell::text(r.stop.map(Stop::as_str).unwrap_or("")));
            cells.push(Cell::number(r.sim_time_s, |v| format!("{v:.1}")));
            cells.push(Cell::number(r.advance_of_failure_m, |v| format!("{v:.3}")));
            for s in &sensors {
                cells.push(match r.head(s) {
                    Some(h) => Cell::number(h, |v| format!("{v:.3}")),
                    None => Cell::blank(),
                });
            }
            cells.push(Cell::number(r.water_balance_error, |v| format!("{v:.2e}")));
            cells.push(Cell::count(r.fluid_steps));
            cells.push(Cell::count(r.solid_steps));
            cells.push(Cell::number(r.step_ratio(), |v| format!("{v:.1}")));
            cells.push(Cell::number(r.wall_time_s, |v| format!("{v:.1}")));
            cells.push(Cell::text(&one_line(r.error.as_deref().unwrap_or(""))));
            cells
        })
        .collect();
    let mut notes = Vec::new();
    let mut seen = Vec::new();
    for r in rows.iter().filter(|r| r.all_sensors && !r.heads.is_empty()) {
        if seen.contains(&r.case) {
            continue;
        }
        seen.push(r.case.clone());
        notes.push(format!(
            "{}: the case file marks no sensor `published` (docs/CASES.md publishes none for this dam), so all {} of its sensors are shown",
            r.case,
            r.heads.len()
        ));
    }
    Table {
        columns,
        rows: table_rows,
        notes,
    }
}

/// Full precision (the shortest text that reads back to the same f64), in exponent form for
/// the very small and very large.
pub fn csv_number(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-4 || v.abs() >= 1e15) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

pub(super) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Aligned columns, two spaces apart; numbers right-aligned; the last column unpadded.
pub fn render_text(t: &Table) -> String {
    let n = t.columns.len();
    let widths: Vec<usize> = (0..n)
        .map(|c| {
            t.rows
                .iter()
                .map(|r| r[c].text.chars().count())
                .chain([t.columns[c].title.chars().count()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let line = |cells: Vec<&str>| -> String {
        let mut parts = Vec::new();
        for (c, text) in cells.iter().enumerate() {
            let pad = widths[c].saturating_sub(text.chars().count());
            let last = c + 1 == n;
            parts.push(if t.columns[c].numeric {
                format!("{}{text}", " ".repeat(pad))
            } else if last {
                text.to_string()
            } else {
                format!("{text}{}", " ".repeat(pad))
            });
        }
        parts.join("  ").trim_end().to_string()
    };
    let mut out = String::new();
    out.push_str(&line(t.columns.iter().map(|c| c.title.as_str()).collect()));
    out.push('\n');
    out.push_str(&line(
        widths
            .iter()
            .map(|w| "-".repeat(*w))
            .collect::<Vec<_>>()
            .iter()
            .map(String::as_str)
            .collect(),
    ));
    out.push('\n');
    for r in &t.rows {
        out.push_str(&line(r.iter().map(|c| c.text.as_str()).collect()));
        out.push('\n');
    }
    for note in &t.notes {
        out.push_str(&format!("note: {note}\n"));
    }
    out
}

pub fn render_markdown(t: &Table) -> String {
    let esc = |s: &str| s.replace('|', "\\|");
    let mut out = String::new();
    let titles: Vec<String> = t.columns.iter().map(|c| esc(&c.title)).collect();
    out.push_str(&format!("| {} |\n", titles.join(" | ")));
    let rule: Vec<&str> = t
        .columns
        .iter()
        .map(|c| if c.numeric { "---:" } else { "---" })
        .collect();
    out.push_str(&format!("|{}|\n", rule.join("|")));
    for r in &t.rows {
        let cells: Vec<String> = r.iter().map(|c| esc(&c.text)).collect();
        out.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    if !t.notes.is_empty() {
        out.push('\n');
        for note in &t.notes {
            out.push_str(&format!("- {note}\n"));
        }
    }
    out
}

/// RFC 4180: a field with a comma, quote or line break is quoted, quotes doubled.
pub fn render_csv(t: &Table) -> String {
    let mut out = String::new();
    let header: Vec<&str> = t.columns.iter().map(|c| c.csv.as_str()).collect();
    out.push_str(&crate::csv_text::record(&header));
    out.push('\n');
    for r in &t.rows {
        let cells: Vec<&str> = r.iter().map(|c| c.csv.as_str()).collect();
        out.push_str(&crate::csv_text::record(&cells));
        out.push('\n');
    }
    out
}

/// Write `stem.csv` and `stem.md` into `dir`.
pub fn write_table(dir: &Path, stem: &str, t: &Table) -> Result<(), TableError> {
    std::fs::create_dir_all(dir).map_err(|cause| TableError::Write {
        path: dir.to_path_buf(),
        cause,
    })?;
    for (ext, text) in [("csv", render_csv(t)), ("md", render_markdown(t))] {
        let path = dir.join(format!("{stem}.{ext}"));
        std::fs::write(&path, text).map_err(|cause| TableError::Write { path, cause })?;
    }
    Ok(())
}
