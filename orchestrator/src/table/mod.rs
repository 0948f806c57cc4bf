//! `orchestrator table`: many cases, one table. Each row is read from a run's `summary.json`
//! (just written, or already there with `--from-existing`), with the case's discharge and
//! its published sensors taken from the case file. Printed aligned, and written as CSV and
//! markdown.

use crate::case::Case;
use crate::runner::{self, RunSettings};
use crate::summary::{SensorHead, Summary};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

mod render;
use render::one_line;
pub use render::{
    csv_number, render_csv, render_markdown, render_text, runs_table, sensor_columns, write_table,
    Cell, Column, Table,
};

#[derive(Debug, thiserror::Error)]
pub enum TableError {
    #[error("no case files in {0} (give them: orchestrator table CASE.toml ...)")]
    NoCases(PathBuf),
    #[error("listing {path}: {cause}")]
    List {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("writing {path}: {cause}")]
    Write {
        path: PathBuf,
        cause: std::io::Error,
    },
}

/// What the table takes from a case file.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseFacts {
    pub name: String,
    /// The largest discharge of the hydrograph, whole flume [L/s].
    pub discharge_l_s: Option<f64>,
    /// The sensors shown: the published ones, or all of the case's when it marks none.
    pub sensors: Vec<String>,
    /// True when the case marks no sensor `published` and all are shown.
    pub all_sensors: bool,
}

impl CaseFacts {
    pub fn of(case: &Case) -> Self {
        let published: Vec<String> = case
            .sensors
            .iter()
            .filter(|s| s.published)
            .map(|s| s.name.clone())
            .collect();
        let all_sensors = published.is_empty();
        CaseFacts {
            name: case.case.name.clone(),
            discharge_l_s: peak_discharge_l_s(case),
            sensors: if all_sensors {
                case.sensors.iter().map(|s| s.name.clone()).collect()
            } else {
                published
            },
            all_sensors,
        }
    }
}

/// The largest Q of `fluid.hydrograph` (rows `[t s, Q m3/s]`, whole flume), in L/s rounded
/// to 1e-6 L/s (so that 0.00593 m3/s reads 5.93); None when the fluid section has no
/// hydrograph.
pub fn peak_discharge_l_s(case: &Case) -> Option<f64> {
    crate::hydrograph::hydrograph(case)
        .into_iter()
        .map(|(_, q)| q)
        .fold(None, |m: Option<f64>, q| Some(m.map_or(q, |m| m.max(q))))
        .map(|q| (q * 1e9).round() / 1e6)
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// Stopped at the steady state of `[steady]`.
    Steady,
    /// Ran to `case.end_time`.
    EndTime,
}

impl Stop {
    pub fn as_str(self) -> &'static str {
        match self {
            Stop::Steady => "steady",
            Stop::EndTime => "end_time",
        }
    }
}

/// One row: one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    pub case: String,
    pub discharge_l_s: Option<f64>,
    /// "completed", "failed", or "missing" (`--from-existing` without a summary).
    pub status: String,
    pub stop: Option<Stop>,
    pub sim_time_s: Option<f64>,
    /// B \[m\]; None for a run without a solid that reports it.
    pub advance_of_failure_m: Option<f64>,
    /// The case's table sensors and their steady head (mean over the last window) \[m\].
    pub heads: Vec<(String, Option<f64>)>,
    pub water_balance_error: Option<f64>,
    pub fluid_steps: Option<u64>,
    pub solid_steps: Option<u64>,
    pub wall_time_s: Option<f64>,
    pub error: Option<String>,
    /// See [`CaseFacts::all_sensors`].
    pub all_sensors: bool,
}

impl RunRow {
    pub fn from_summary(facts: &CaseFacts, s: &Summary) -> Self {
        let completed = s.status == "completed";
        RunRow {
            case: facts.name.clone(),
            discharge_l_s: facts.discharge_l_s,
            status: s.status.clone(),
            stop: completed.then_some(if s.steady {
                Stop::Steady
            } else {
                Stop::EndTime
            }),
            sim_time_s: Some(s.sim_time_s),
            advance_of_failure_m: s.advance_of_failure_m,
            heads: facts
                .sensors
                .iter()
                .map(|n| {
                    let h = s
                        .sensors
                        .iter()
                        .find(|r| &r.name == n)
                        .and_then(SensorHead::reported_head);
                    (n.clone(), h)
                })
                .collect(),
            water_balance_error: s.water_balance.relative_error,
            fluid_steps: Some(s.coupling.fluid_steps),
            solid_steps: Some(s.coupling.solid_steps),
            wall_time_s: Some(s.wall_time_s),
            error: s.error.clone(),
            all_sensors: facts.all_sensors,
        }
    }

    /// A row for a case that has no result: `status` with the reason.
    pub fn without_result(facts: &CaseFacts, status: &str, error: String) -> Self {
        RunRow {
            case: facts.name.clone(),
            discharge_l_s: facts.discharge_l_s,
            status: status.into(),
            stop: None,
            sim_time_s: None,
            advance_of_failure_m: None,
            heads: facts.sensors.iter().map(|n| (n.clone(), None)).collect(),
            water_balance_error: None,
            fluid_steps: None,
            solid_steps: None,
            wall_time_s: None,
            error: Some(error),
            all_sensors: facts.all_sensors,
        }
    }

    pub fn completed(&self) -> bool {
        self.status == "completed"
    }

    /// Fluid steps per solid step.
    pub fn step_ratio(&self) -> Option<f64> {
        match (self.fluid_steps, self.solid_steps) {
            (Some(f), Some(s)) if s > 0 => Some(f as f64 / s as f64),
            _ => None,
        }
    }

    pub fn head(&self, sensor: &str) -> Option<Option<f64>> {
        self.heads
            .iter()
            .find(|(n, _)| n == sensor)
            .map(|(_, h)| *h)
    }
}

/// Every `*.toml` of `dir`, sorted.
pub fn case_files_in(dir: &Path) -> Result<Vec<PathBuf>, TableError> {
    let entries = std::fs::read_dir(dir).map_err(|cause| TableError::List {
        path: dir.to_path_buf(),
        cause,
    })?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().and_then(|e| e.to_str()) == Some("toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(TableError::NoCases(dir.to_path_buf()));
    }
    Ok(files)
}

/// The facts of a case file that did not load: its file stem for a name.
fn facts_of_unloadable(path: &Path) -> CaseFacts {
    CaseFacts {
        name: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| path.display().to_string()),
        discharge_l_s: None,
        sensors: Vec::new(),
        all_sensors: false,
    }
}

/// One row from a summary file.
pub fn row_from_summary_file(facts: &CaseFacts, path: &Path) -> RunRow {
    let text = match crate::bounded::read_text(path, crate::bounded::SUMMARY_LIMIT, "summary") {
        Ok(t) => t,
        Err(e) => {
            return RunRow::without_result(
                facts,
                "missing",
                format!("no summary: {e}: run the case first"),
            )
        }
    };
    match serde_json::from_str::<Summary>(&text) {
        Ok(s) => RunRow::from_summary(facts, &s),
        Err(e) => RunRow::without_result(
            facts,
            "failed",
            format!("{} is not a run summary: {e}", path.display()),
        ),
    }
}

/// What `table` and `study` do with a run's folder that already holds outputs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Existing {
    /// Run every case again (the folder's outputs are replaced).
    Rerun,
    /// Run nothing: read each folder's summary.json (`table --from-existing`).
    Read,
    /// Keep a run whose summary says it completed, run the others (`--keep-completed`): an
    /// interrupted table or study goes on where it stopped, losing no finished run.
    KeepCompleted,
}

/// Whether `dir` holds the summary of a completed run (a failed, interrupted or unreadable
/// one does not count).
pub fn holds_completed_run(dir: &Path) -> bool {
    crate::bounded::read_text(
        &dir.join("summary.json"),
        crate::bounded::SUMMARY_LIMIT,
        "summary",
    )
    .ok()
    .and_then(|t| serde_json::from_str::<Summary>(&t).ok())
    .is_some_and(|s| s.status == "completed")
}

/// Run (or read, as `existing` says) one case into `out_dir`; whatever happens, a row.
pub fn case_row(
    case: Result<Case, String>,
    path: &Path,
    out_dir: impl FnOnce(&Case) -> PathBuf,
    settings: &RunSettings,
    existing: Existing,
) -> RunRow {
    let case = match case {
        Ok(c) => c,
        Err(e) => return RunRow::without_result(&facts_of_unloadable(path), "failed", e),
    };
    let facts = CaseFacts::of(&case);
    let dir = out_dir(&case);
    let keep = existing == Existing::KeepCompleted && holds_completed_run(&dir);
    if existing == Existing::Read || keep {
        return row_from_summary_file(&facts, &dir.join("summary.json"));
    }
    match runner::run_loaded_case(case, path, dir, settings) {
        Ok(done) => RunRow::from_summary(&facts, &done.summary),
        Err(e) => RunRow::without_result(&facts, "failed", e.to_string()),
    }
}

/// The progress line of a finished row.
pub fn row_line(r: &RunRow) -> String {
    let mut s = format!("{}: {}", r.case, r.status);
    if let Some(stop) = r.stop {
        s.push_str(&format!(" ({})", stop.as_str()));
    }
    if let Some(t) = r.sim_time_s {
        s.push_str(&format!(" at t = {t:.1} s"));
    }
    if let Some(w) = r.wall_time_s {
        s.push_str(&format!(", {w:.1} s wall"));
    }
    if let Some(e) = &r.error {
        s.push_str(&format!(": {}", one_line(e)));
    }
    s
}

/// `orchestrator table`: every case into `root/<case name>/`, one row each, in order.
/// Cases not reached because the user interrupted get a failed row.
pub fn run_cases(
    paths: &[PathBuf],
    root: &Path,
    settings: &RunSettings,
    existing: Existing,
) -> Vec<RunRow> {
    let n = paths.len();
    let mut rows = Vec::new();
    for (i, path) in paths.iter().enumerate() {
        let case = crate::case::load(path, &settings.overrides).map_err(|e| e.to_string());
        if settings.interrupted.load(Ordering::SeqCst) {
            let facts = match &case {
                Ok(c) => CaseFacts::of(c),
                Err(_) => facts_of_unloadable(path),
            };
            rows.push(RunRow::without_result(
                &facts,
                "failed",
                "not run: interrupted by the user".into(),
            ));
            continue;
        }
        let name = case
            .as_ref()
            .map(|c| c.case.name.clone())
            .unwrap_or_else(|_| facts_of_unloadable(path).name);
        eprintln!(
            "[{}/{n}] {name}: {} {}",
            i + 1,
            match existing {
                Existing::Read => "reading",
                Existing::KeepCompleted
                    if case
                        .as_ref()
                        .is_ok_and(|c| holds_completed_run(&root.join(&c.case.name))) =>
                {
                    "keeping the completed run of"
                }
                _ => "running",
            },
            path.display()
        );
        let row = case_row(case, path, |c| root.join(&c.case.name), settings, existing);
        eprintln!("[{}/{n}] {}", i + 1, row_line(&row));
        rows.push(row);
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(json: &str) -> Summary {
        serde_json::from_str(json).unwrap()
    }

    const A1: &str = r#"{"case":"a1","status":"completed","error":null,"failed_role":null,
        "sim_time_s":112.375,"wall_time_s":245.678,
        "coupling":{"ratio":10,"fluid_steps":11230,"solid_steps":1123,"fluid_substeps":20000},
        "water_balance":{"inflow_m3":1.0,"outflow_m3":0.9,"stored_m3":0.1,"relative_error":1.234e-7},
        "advance_of_failure_m":0.0,
        "sensors":[{"name":"x1.90","x_m":1.9,"head_m":0.41},{"name":"x2.20","x_m":2.2,"head_m":0.31234},
                   {"name":"x2.70","x_m":2.7,"head_m":0.1}],
        "steady":true,"run_id":"r","components":{}}"#;

    const B1A_FAILED: &str = r#"{"case":"b1a","status":"failed","error":"the `fluid` process exited\nwith code 1, at x, z","failed_role":"fluid",
        "sim_time_s":3.5,"wall_time_s":2.0,
        "coupling":{"ratio":10,"fluid_steps":35,"solid_steps":0,"fluid_substeps":35},
        "water_balance":{"inflow_m3":null,"outflow_m3":null,"stored_m3":null,"relative_error":null},
        "advance_of_failure_m":null,
        "sensors":[{"name":"x0.00","x_m":0.0,"head_m":null},{"name":"x0.10","x_m":0.1,"head_m":0.02}],
        "steady":false,"run_id":"r","components":{}}"#;

    fn a1_facts() -> CaseFacts {
        CaseFacts {
            name: "a1".into(),
            discharge_l_s: Some(25.46),
            sensors: vec!["x2.20".into(), "x2.70".into()],
            all_sensors: false,
        }
    }

    fn b1a_facts() -> CaseFacts {
        CaseFacts {
            name: "b1a".into(),
            discharge_l_s: Some(5.93),
            sensors: vec!["x0.00".into(), "x0.10".into()],
            all_sensors: true,
        }
    }

    fn rows() -> Vec<RunRow> {
        vec![
            RunRow::from_summary(&a1_facts(), &summary(A1)),
            RunRow::from_summary(&b1a_facts(), &summary(B1A_FAILED)),
        ]
    }

    #[test]
    fn csv_has_full_precision_and_empty_cells_for_missing_values() {
        let csv = render_csv(&runs_table(&rows(), None));
        assert_eq!(
            csv,
            "case,Q_L_per_s,status,stop,sim_time_s,B_m,head_x2.20_m,head_x2.70_m,head_x0.00_m,head_x0.10_m,water_balance_error,fluid_steps,solid_steps,fluid_per_solid_step,wall_time_s,error\n\
             a1,25.46,completed,steady,112.375,0,0.31234,0.1,,,1.234e-7,11230,1123,10,245.678,\n\
             b1a,5.93,failed,,3.5,,,,,0.02,,35,0,,2,\"the `fluid` process exited with code 1, at x, z\"\n"
        );
    }

    #[test]
    fn printed_table_is_aligned_rounded_and_notes_cases_without_published_sensors() {
        let text = render_text(&runs_table(&rows(), None));
        let expected = "\
case  Q [L/s]  status     stop    t [s]  B [m]  h x2.20 [m]  h x2.70 [m]  h x0.00 [m]  h x0.10 [m]  water balance error  fluid steps  solid steps  fluid/solid  wall [s]  error
----  -------  ---------  ------  -----  -----  -----------  -----------  -----------  -----------  -------------------  -----------  -----------  -----------  --------  -----------------------------------------------
a1      25.46  completed  steady  112.4  0.000        0.312        0.100                                        1.23e-7        11230         1123         10.0     245.7
b1a      5.93  failed               3.5      -                                      -        0.020                    -           35            0            -       2.0  the `fluid` process exited with code 1, at x, z
note: b1a: the case file marks no sensor `published` (docs/CASES.md publishes none for this dam), so all 2 of its sensors are shown
";
        assert_eq!(text, expected);
    }

    #[test]
    fn markdown_table_right_aligns_numbers_and_escapes_pipes() {
        let mut r = rows();
        r[1].error = Some("a | b".into());
        let md = render_markdown(&runs_table(&r[1..], Some(("phi", &["38".to_string()]))));
        assert_eq!(
            md,
            "| phi | case | Q [L/s] | status | stop | t [s] | B [m] | h x0.00 [m] | h x0.10 [m] | water balance error | fluid steps | solid steps | fluid/solid | wall [s] | error |\n\
             |---|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n\
             | 38 | b1a | 5.93 | failed |  | 3.5 | - | - | 0.020 | - | 35 | 0 | - | 2.0 | a \\| b |\n\
             \n\
             - b1a: the case file marks no sensor `published` (docs/CASES.md publishes none for this dam), so all 2 of its sensors are shown\n"
        );
    }

    #[test]
    fn a_missing_summary_gives_a_missing_row_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let r = row_from_summary_file(&a1_facts(), &dir.path().join("summary.json"));
        assert_eq!(r.status, "missing");
        assert!(r.error.as_deref().unwrap().contains("summary.json"));
        assert_eq!(
            r.heads,
            vec![("x2.20".into(), None), ("x2.70".into(), None)]
        );
        std::fs::write(dir.path().join("summary.json"), A1).unwrap();
        let r = row_from_summary_file(&a1_facts(), &dir.path().join("summary.json"));
        assert_eq!(r.head("x2.20"), Some(Some(0.31234)));
        assert_eq!(r.stop, Some(Stop::Steady));
        assert_eq!(r.step_ratio(), Some(10.0));
    }

    #[test]
    fn only_a_completed_summary_is_kept_by_keep_completed() {
        let dir = tempfile::tempdir().unwrap();
        let summary = dir.path().join("summary.json");
        assert!(!holds_completed_run(dir.path()), "no summary");
        std::fs::write(&summary, B1A_FAILED).unwrap();
        assert!(
            !holds_completed_run(dir.path()),
            "a failed run is run again"
        );
        std::fs::write(&summary, &A1[..A1.len() / 2]).unwrap();
        assert!(
            !holds_completed_run(dir.path()),
            "a cut summary is run again"
        );
        std::fs::write(&summary, A1).unwrap();
        assert!(holds_completed_run(dir.path()));
    }

    #[test]
    fn the_table_shows_the_window_mean_head_when_the_summary_has_one() {
        let with_mean = A1.replace(
            r#""head_m":0.31234}"#,
            r#""head_m":0.31234,"head_mean_m":0.3001,"head_fluctuation_m":0.02}"#,
        );
        assert_ne!(with_mean, A1);
        let r = RunRow::from_summary(&a1_facts(), &summary(&with_mean));
        assert_eq!(r.head("x2.20"), Some(Some(0.3001)));
    }

    #[test]
    fn discharge_is_the_largest_of_the_hydrograph_in_litres_per_second() {
        let text = r#"
connections = []
[case]
name = "h"
end_time = 1.0
[fluid]
hydrograph = [[0.0, 0.02546], [200.0, 0.05175], [400.0, 0.03]]
[[sensors]]
name = "s1"
x = 1.0
[[sensors]]
name = "s2"
x = 2.0
published = true
"#;
        let case = crate::case::parse(text, Path::new("h.toml"), &[]).unwrap();
        let f = CaseFacts::of(&case);
        assert_eq!(f.discharge_l_s, Some(51.75));
        assert_eq!(f.sensors, vec!["s2".to_string()]);
        assert!(!f.all_sensors);
        let case = crate::case::parse(
            &text.replace("published = true", ""),
            Path::new("h.toml"),
            &[],
        )
        .unwrap();
        let f = CaseFacts::of(&case);
        assert_eq!(f.sensors, vec!["s1".to_string(), "s2".to_string()]);
        assert!(f.all_sensors);
    }
}
