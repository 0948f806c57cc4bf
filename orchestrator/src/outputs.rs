//! What a run reports: `summary.json`, `timeseries.csv`, the plots and the VTK fields.

use crate::case::{Case, Steady};
use schemas::Value;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// One row of the time series, read after each coupling step.
#[derive(Debug, Clone, Default)]
pub struct Row {
    pub time: f64,
    pub heads: Option<Vec<f64>>,
    pub inflow: Option<f64>,
    pub outflow: Option<f64>,
    pub stored: Option<f64>,
    pub balance_error: Option<f64>,
    pub advance_of_failure: Option<f64>,
    pub kinetic_energy: Option<f64>,
    /// B from the highest failed node, connected to the toe's failed region or not.
    pub failed_anywhere: Option<f64>,
}

impl Row {
    /// The `/report/timeseries` message of this row (keys of [`crate::foxglove::timeseries_schema`]).
    pub fn to_json(&self, sensor_names: &[String]) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        m.insert("time_s".into(), self.time.into());
        if let Some(h) = &self.heads {
            for (name, v) in sensor_names.iter().zip(h) {
                m.insert(format!("head_{name}_m"), (*v).into());
            }
        }
        // A quantity the run does not report is left out (a null is no point on a plot).
        for (key, v) in [
            ("advance_of_failure_m", self.advance_of_failure),
            ("inflow_m3", self.inflow),
            ("outflow_m3", self.outflow),
            ("stored_m3", self.stored),
            ("water_balance_error", self.balance_error),
            ("solid_kinetic_energy_j", self.kinetic_energy),
            ("failed_anywhere_m", self.failed_anywhere),
        ] {
            if let Some(v) = v {
                m.insert(key.into(), v.into());
            }
        }
        serde_json::Value::Object(m)
    }
}

/// Fields read at the end of a run.
#[derive(Debug, Clone, Default)]
pub struct EndFields {
    pub grid: Option<crate::vtk::GridSpec>,
    pub fluid: BTreeMap<String, Value>,
    pub solid: BTreeMap<String, Value>,
}

/// What the loop gathers.
#[derive(Debug, Clone, Default)]
pub struct Report {
    pub sensor_names: Vec<String>,
    pub sensor_x: Vec<f64>,
    pub reference_heads: Vec<Option<f64>>,
    pub rows: Vec<Row>,
    pub fluid_steps: u64,
    pub fluid_substeps: u64,
    pub solid_steps: u64,
    pub steady: bool,
    pub end_fields: Option<EndFields>,
}

impl Report {
    pub fn new(case: &Case) -> Self {
        Report {
            sensor_names: case.sensors.iter().map(|s| s.name.clone()).collect(),
            sensor_x: case.sensors.iter().map(|s| s.x).collect(),
            reference_heads: case.sensors.iter().map(|s| s.reference_head).collect(),
            ..Default::default()
        }
    }

    pub fn push(&mut self, row: Row) {
        self.rows.push(row);
    }

    /// The stated steady-state criterion: over the last `window_s`, no sensor head moved more
    /// than `head_tolerance_m`, outflow matched inflow within `flow_tolerance`, and the
    /// solid's kinetic energy stayed below `kinetic_energy_j`. A quantity a run does not
    /// report is not checked; a run that reports none is never steady.
    pub fn is_steady(&self, c: &Steady, elapsed: f64) -> bool {
        if elapsed < c.min_time_s.max(c.window_s) {
            return false;
        }
        let Some(last) = self.rows.last() else {
            return false;
        };
        let Some(first) = self
            .rows
            .iter()
            .rev()
            .find(|r| last.time - r.time >= c.window_s - 1e-9)
        else {
            return false;
        };
        let mut checked = 0;
        if let (Some(a), Some(b)) = (&first.heads, &last.heads) {
            checked += 1;
            if a.iter()
                .zip(b)
                .any(|(x, y)| (x - y).abs() > c.head_tolerance_m)
            {
                return false;
            }
        }
        if let (Some(i0), Some(i1), Some(o0), Some(o1)) =
            (first.inflow, last.inflow, first.outflow, last.outflow)
        {
            checked += 1;
            let inflow = i1 - i0;
            let outflow = o1 - o0;
            if inflow <= 0.0 || ((inflow - outflow) / inflow).abs() > c.flow_tolerance {
                return false;
            }
        }
        let window = self.rows.iter().filter(|r| r.time >= first.time);
        let ke_max = window
            .filter_map(|r| r.kinetic_energy)
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
        if let Some(ke) = ke_max {
            checked += 1;
            if ke > c.kinetic_energy_j {
                return false;
            }
        }
        checked > 0
    }
}

#[derive(Debug, Clone, Serialize, Default)]
pub struct CouplingSummary {
    pub ratio: u32,
    pub fluid_steps: u64,
    pub solid_steps: u64,
    pub fluid_substeps: u64,
}

#[derive(Debug, Clone, Serialize, Default)]
pub struct WaterBalance {
    pub inflow_m3: Option<f64>,
    pub outflow_m3: Option<f64>,
    pub stored_m3: Option<f64>,
    pub relative_error: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct SensorHead {
    pub name: String,
    pub x_m: f64,
    pub head_m: Option<f64>,
}

/// `summary.json` (keys of ARCHITECTURE.md; volumes per metre of width in 2D).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub case: String,
    pub status: String,
    pub error: Option<String>,
    /// Role at fault when the run failed because of one component.
    pub failed_role: Option<String>,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub coupling: CouplingSummary,
    pub water_balance: WaterBalance,
    pub advance_of_failure_m: Option<f64>,
    pub sensors: Vec<SensorHead>,
    pub steady: bool,
    pub run_id: String,
    pub components: BTreeMap<String, String>,
    #[serde(skip)]
    pub report: Option<Report>,
}

impl Summary {
    pub fn new(case: &Case) -> Self {
        Summary {
            case: case.case.name.clone(),
            status: "failed".into(),
            error: None,
            failed_role: None,
            sim_time_s: case.case.start_time,
            wall_time_s: 0.0,
            coupling: CouplingSummary {
                ratio: case.coupling.ratio,
                ..Default::default()
            },
            water_balance: WaterBalance::default(),
            advance_of_failure_m: None,
            sensors: case
                .sensors
                .iter()
                .map(|s| SensorHead {
                    name: s.name.clone(),
                    x_m: s.x,
                    head_m: None,
                })
                .collect(),
            steady: false,
            run_id: String::new(),
            components: BTreeMap::new(),
            report: None,
        }
    }

    fn absorb(&mut self, report: Report) {
        self.coupling.fluid_steps = report.fluid_steps;
        self.coupling.solid_steps = report.solid_steps;
        self.coupling.fluid_substeps = report.fluid_substeps;
        self.steady = report.steady;
        if let Some(last) = report.rows.last() {
            self.sim_time_s = last.time;
            self.water_balance = WaterBalance {
                inflow_m3: last.inflow,
                outflow_m3: last.outflow,
                stored_m3: last.stored,
                relative_error: last.balance_error,
            };
            self.advance_of_failure_m = last.advance_of_failure;
            if let Some(h) = &last.heads {
                for (s, v) in self.sensors.iter_mut().zip(h) {
                    s.head_m = Some(*v);
                }
            }
        }
        self.report = Some(report);
    }

    pub fn complete(&mut self, report: Report) {
        self.status = "completed".into();
        self.absorb(report);
    }

    pub fn fail(&mut self, error: &crate::master::RunError, report: Option<Report>) {
        self.status = "failed".into();
        self.error = Some(error.to_string());
        self.failed_role = error.role();
        if let Some(r) = report {
            self.absorb(r);
        }
    }

    /// Write every output file of the run into `dir`.
    pub fn write_all(&self, dir: &Path) -> Result<(), String> {
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        std::fs::write(dir.join("summary.json"), text + "\n")
            .map_err(|e| format!("summary.json: {e}"))?;
        if let Some(report) = &self.report {
            crate::plots::write_plots(&dir.join("plots"), report, self)
                .map_err(|e| format!("plots: {e}"))?;
            if let Some(f) = &report.end_fields {
                crate::vtk::write_end_fields(&dir.join("vtk"), f, self.sim_time_s)
                    .map_err(|e| format!("vtk: {e}"))?;
            }
        }
        Ok(())
    }
}

/// The quantities of a time-series row after the sensor heads, in their order.
pub const SERIES_QUANTITIES: [&str; 7] = [
    "advance_of_failure_m",
    "inflow_m3",
    "outflow_m3",
    "stored_m3",
    "water_balance_error",
    "solid_kinetic_energy_j",
    "failed_anywhere_m",
];

pub fn csv_header(report: &Report) -> String {
    let mut header = vec!["time_s".to_string()];
    header.extend(report.sensor_names.iter().map(|n| format!("head_{n}_m")));
    header.extend(SERIES_QUANTITIES.map(String::from));
    header.join(",")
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
    ] {
        cells.push(fmt(v));
    }
    cells.join(",")
}
