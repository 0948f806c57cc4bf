//! What a run reports, as the loop gathers it: the rows of the time series and the run's
//! counters. A leaf of the outputs: the steady criterion, the summary and every writer
//! (CSV, plots, VTK, Foxglove) read it; it reads only the case.

use crate::case::Case;
use schemas::grid::{Grid2, Grid3};
use schemas::Value;
use serde::Serialize;
use std::collections::BTreeMap;

/// One row of the time series, read after each coupling step (kept in checkpoints).
#[derive(Debug, Clone, Default, Serialize, serde::Deserialize)]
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
    /// The failure's own measurements (the solid's `failure_depth` \[m\], `failed_area`
    /// [m2/m], `toe_advance` \[m\], `failed_nodes`).
    pub failure_depth: Option<f64>,
    pub failed_area: Option<f64>,
    pub toe_advance: Option<f64>,
    pub failed_nodes: Option<f64>,
    /// The inflow component's discharge at this time [m3/s], handed to the fluid for the
    /// next coupling step (cases with an inflow role).
    pub inflow_discharge: Option<f64>,
}

impl Row {
    /// The `/report/timeseries` message of this row (keys of `foxglove::timeseries_schema`).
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
            ("failure_depth_m", self.failure_depth),
            ("failed_area_m2", self.failed_area),
            ("toe_advance_m", self.toe_advance),
            ("failed_nodes", self.failed_nodes),
            (INFLOW_DISCHARGE_COLUMN, self.inflow_discharge),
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
    /// The grid of a 2D case.
    pub grid: Option<Grid2>,
    /// The grid of a 3D case (then `grid` is None).
    pub grid3: Option<Grid3>,
    pub fluid: BTreeMap<String, Value>,
    pub solid: BTreeMap<String, Value>,
}

/// What the loop gathers.
#[derive(Debug, Clone, Default)]
pub struct Report {
    pub sensor_names: Vec<String>,
    pub sensor_x: Vec<f64>,
    /// Each sensor's line across the flume \[m\] (3D cases).
    pub sensor_y: Vec<Option<f64>>,
    pub reference_heads: Vec<Option<f64>>,
    pub rows: Vec<Row>,
    pub fluid_steps: u64,
    pub fluid_substeps: u64,
    pub solid_steps: u64,
    /// Solid steps whose nonlinear solve needed the lagged-yield-stress fallback (the sum
    /// of the solid's `fallbacks` after each step).
    pub solid_fallbacks: u64,
    /// Solid steps that were halved (`substeps` > 1 in the solid's reply).
    pub solid_halved_steps: u64,
    /// The implicit sub-steps of the halved solid steps (the sum of their `substeps`).
    pub solid_substeps: u64,
    /// Solid steps by the nonlinear attempt that answered them (`answered_by`, named by
    /// `schemas::vars::solid::ANSWER_NAMES`).
    pub solid_answers: BTreeMap<String, u64>,
    pub steady: bool,
    pub end_fields: Option<EndFields>,
    /// The window of the steady-state test \[s\]: the summary's mean heads are over it.
    pub head_window_s: f64,
    /// The case's hydrograph, rows (time \[s\], Q [m3/s]) for the whole flume, piecewise linear.
    pub hydrograph: Vec<(f64, f64)>,
    /// Whether the discharge comes from an inflow component (then the time series has its
    /// column [`INFLOW_DISCHARGE_COLUMN`]).
    pub has_inflow: bool,
    /// Displacement at which a solid node counts as failed \[m\] (the failure map's).
    pub failure_threshold: f64,
    /// The solid's initial downstream toe \[m\], where B is measured from.
    pub x_toe: Option<f64>,
    /// What each role's calls cost, from its proxy, read when the loop ends.
    pub call_stats: BTreeMap<String, schemas::bus::CallStats>,
}

impl Report {
    pub fn new(case: &Case) -> Self {
        Report {
            sensor_names: case.sensors.iter().map(|s| s.name.clone()).collect(),
            sensor_x: case.sensors.iter().map(|s| s.x).collect(),
            sensor_y: case.sensors.iter().map(|s| s.y).collect(),
            reference_heads: case.sensors.iter().map(|s| s.reference_head).collect(),
            head_window_s: case.steady.window_s,
            hydrograph: crate::hydrograph::hydrograph(case),
            failure_threshold: failure_threshold(case),
            x_toe: crate::hydrograph::x_toe(case),
            ..Default::default()
        }
    }

    pub fn push(&mut self, row: Row) {
        self.rows.push(row);
    }
}

/// The displacement at which a solid node counts as failed \[m\]: the case's
/// `solid.failure_threshold`, else the solid's default (one definition, in `schemas`).
pub fn failure_threshold(case: &Case) -> f64 {
    crate::hydrograph::solid_number(case, "failure_threshold")
        .unwrap_or(schemas::DEFAULT_FAILURE_THRESHOLD_M)
}

/// The quantities of a time-series row after the sensor heads, in their order.
pub const SERIES_QUANTITIES: [&str; 11] = [
    "advance_of_failure_m",
    "inflow_m3",
    "outflow_m3",
    "stored_m3",
    "water_balance_error",
    "solid_kinetic_energy_j",
    "failed_anywhere_m",
    "failure_depth_m",
    "failed_area_m2",
    "toe_advance_m",
    "failed_nodes",
];

/// The time series' column of the inflow component's discharge [m3/s], after
/// [`SERIES_QUANTITIES`], in cases with an inflow role.
pub const INFLOW_DISCHARGE_COLUMN: &str = "inflow_discharge_m3_s";

/// Rows for the tests of the modules that read a report.
#[cfg(test)]
pub(crate) mod test_rows {
    use super::*;

    /// Rows every 0.1 s over [0, 20] s, one sensor, no other quantity reported.
    pub(crate) fn report(head: impl Fn(f64) -> f64) -> Report {
        report_until(20.0, head)
    }

    /// Rows every 0.1 s over [0, end] s, one sensor, a 10 s window.
    pub(crate) fn report_until(end: f64, head: impl Fn(f64) -> f64) -> Report {
        let mut r = Report {
            head_window_s: 10.0,
            ..Default::default()
        };
        for k in 0..=(end * 10.0).round() as usize {
            let t = k as f64 * 0.1;
            r.push(Row {
                time: t,
                heads: Some(vec![head(t)]),
                ..Default::default()
            });
        }
        r
    }

    /// [`report`] with steady heads, each row then edited by `edit`.
    pub(crate) fn with_rows(edit: impl Fn(&mut Row)) -> Report {
        let mut r = report(|_| 0.3);
        r.rows.iter_mut().for_each(edit);
        r
    }
}
