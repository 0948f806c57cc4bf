//! A row of the time series after each coupling step: what the roles report, read with the
//! loop's last `get` of each, then handed to the outputs (the `/report/timeseries` channel,
//! the frames, the failure maps, `timeseries.csv`) and kept in the report.

use super::Master;
use crate::foxglove;
use crate::report::Row;
use crate::run_error::RunError;
use schemas::bus;
use schemas::roles::{FLUID, INFLOW, SOLID};
use schemas::vars::{fluid, inflow, solid};
use schemas::Value;
use std::collections::BTreeMap;

impl Master<'_> {
    /// The quantities of `role` that a row of the time series reads (those it has).
    pub(super) fn row_variables(&self, role: &str) -> Vec<&'static str> {
        let vars: &[&'static str] = match role {
            FLUID => &[
                fluid::SENSOR_HEADS,
                fluid::INFLOW_VOLUME,
                fluid::OUTFLOW_VOLUME,
                fluid::STORED_VOLUME,
                fluid::WATER_BALANCE_ERROR,
            ],
            SOLID => &[
                solid::ADVANCE_OF_FAILURE,
                solid::KINETIC_ENERGY,
                solid::FAILED_ANYWHERE,
                solid::FAILURE_DEPTH,
                solid::FAILED_AREA,
                solid::TOE_ADVANCE,
                solid::FAILED_NODES,
                solid::FALLBACKS,
                solid::ANSWERED_BY,
            ],
            INFLOW => &[inflow::DISCHARGE],
            _ => &[],
        };
        vars.iter().copied().filter(|v| self.has(role, v)).collect()
    }

    /// Read what is reported and append a row to the time series (and derived channels);
    /// `ahead` is fetched along for the next phase.
    pub(super) fn record_row(
        &mut self,
        t: f64,
        ahead: &BTreeMap<&str, Vec<&str>>,
    ) -> Result<(), RunError> {
        let mut row = Row {
            time: t,
            ..Default::default()
        };
        let frame = self.frame_due;
        let no_ahead = Vec::new();
        let mut names = self.row_variables(FLUID);
        names.extend(self.frame_names(FLUID, &foxglove::FLUID_VARIABLES, frame));
        let mut frame_fluid = BTreeMap::new();
        if !names.is_empty() {
            let fluid_ahead = ahead.get(FLUID).unwrap_or(&no_ahead);
            let mut v = self.get_ahead(FLUID, &names, fluid_ahead)?;
            row.heads = v
                .get(fluid::SENSOR_HEADS)
                .and_then(|v| v.as_field())
                .map(|f| f.data.clone());
            row.inflow = v.get(fluid::INFLOW_VOLUME).and_then(Value::as_f64);
            row.outflow = v.get(fluid::OUTFLOW_VOLUME).and_then(Value::as_f64);
            row.stored = v.get(fluid::STORED_VOLUME).and_then(Value::as_f64);
            row.balance_error = v.get(fluid::WATER_BALANCE_ERROR).and_then(Value::as_f64);
            if frame {
                frame_fluid = self.frame_values(FLUID, &foxglove::FLUID_VARIABLES, &mut v);
            }
        }
        let mut names = self.row_variables(SOLID);
        names.extend(self.frame_names(SOLID, self.solid_frame_variables, frame));
        let mut frame_solid = BTreeMap::new();
        if !names.is_empty() {
            let solid_ahead = ahead.get(SOLID).unwrap_or(&no_ahead);
            let mut v = self.get_ahead(SOLID, &names, solid_ahead)?;
            row.advance_of_failure = v.get(solid::ADVANCE_OF_FAILURE).and_then(Value::as_f64);
            row.kinetic_energy = v.get(solid::KINETIC_ENERGY).and_then(Value::as_f64);
            row.failed_anywhere = v.get(solid::FAILED_ANYWHERE).and_then(Value::as_f64);
            row.failure_depth = v.get(solid::FAILURE_DEPTH).and_then(Value::as_f64);
            row.failed_area = v.get(solid::FAILED_AREA).and_then(Value::as_f64);
            row.toe_advance = v.get(solid::TOE_ADVANCE).and_then(Value::as_f64);
            row.failed_nodes = v.get(solid::FAILED_NODES).and_then(Value::as_f64);
            if let Some(f) = v.get(solid::FALLBACKS).and_then(Value::as_f64) {
                self.report.solid_fallbacks += f as u64;
            }
            let answered_by = v.get(solid::ANSWERED_BY).and_then(Value::as_f64);
            if let Some(name) = answered_by.and_then(|a| {
                // -1: no step yet (the initial row) or no nonlinear solve (the rigid body).
                (a >= 0.0)
                    .then(|| solid::ANSWER_NAMES.get(a as usize))
                    .flatten()
            }) {
                *self
                    .report
                    .solid_answers
                    .entry(name.to_string())
                    .or_default() += 1;
            }
            if frame {
                frame_solid = self.frame_values(SOLID, self.solid_frame_variables, &mut v);
            }
        }
        let names = self.row_variables(INFLOW);
        if !names.is_empty() {
            let inflow_ahead = ahead.get(INFLOW).unwrap_or(&no_ahead);
            let v = self.get_ahead(INFLOW, &names, inflow_ahead)?;
            row.inflow_discharge = v.get(inflow::DISCHARGE).and_then(Value::as_f64);
        }
        let json = row.to_json(&self.report.sensor_names);
        self.recorder.json(
            "/report/timeseries",
            "dam.Timeseries",
            &self.timeseries_schema,
            bus::now_ns(),
            &json,
        );
        if frame {
            if let Some(maps) = &mut self.maps {
                maps.frame(t, &frame_fluid, &frame_solid, row.advance_of_failure);
            }
            self.write_frame(t, frame_fluid, frame_solid);
        }
        self.last_row_was_frame = frame;
        self.csv
            .append(&self.report, &row)
            .map_err(|e| RunError::Setup(format!("writing timeseries.csv: {e}")))?;
        self.report.push(row);
        Ok(())
    }
}
