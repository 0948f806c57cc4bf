//! `summary.json`: what a run ended with, written whatever happens.

use crate::case::Case;
use crate::report::{Report, Row};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

// `serde(default)` here and below: a summary.json written before a key existed still reads
// (`table --from-existing`).
#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(default)]
pub struct CouplingSummary {
    pub ratio: u32,
    pub fluid_steps: u64,
    pub solid_steps: u64,
    pub fluid_substeps: u64,
    /// Solid steps (or pieces of them) that took the lagged-yield-stress fallback.
    pub solid_fallbacks: u64,
    /// Solid steps that were halved into implicit sub-steps (each sub-step's answer a
    /// solution of its equations).
    pub solid_halved_steps: u64,
    /// The implicit sub-steps of those halved steps, all of them.
    pub solid_substeps: u64,
    /// Solid steps by the nonlinear attempt that answered them ("ldlt", "exact", "newton",
    /// "adaptive", "continuation"; "lagged", "picard" for lagged answers).
    pub solid_answers: BTreeMap<String, u64>,
}

/// What one role's calls cost, in seconds of the master's wall clock (this session of a
/// resumed run). `transport_s` and the split need the component's timing beside its replies
/// (every built-in component sends it; docs: schemas/WIRE.md "Timing").
#[derive(Debug, Clone, Serialize, Deserialize, Default, PartialEq)]
#[serde(default)]
pub struct RoleCallTime {
    /// Calls of the contract, each call of a batch counted.
    pub calls: u64,
    /// Messages sent and answered (a batch of calls is one).
    pub round_trips: u64,
    /// Round trips whose reply came with the component's timing.
    pub timed_calls: u64,
    /// From sending each message to holding its reply, all round trips.
    pub round_trip_s: f64,
    /// In the component's model (timed calls).
    pub work_s: f64,
    /// The component's decoding and encoding (timed calls).
    pub component_codec_s: f64,
    /// The master's encoding and decoding.
    pub master_codec_s: f64,
    /// The timed round trips less the component's time: what the transport adds.
    pub transport_s: f64,
}

/// What the bus cost the run: by role, and as shares of the wall time.
#[derive(Debug, Clone, Serialize, Deserialize, Default, PartialEq)]
#[serde(default)]
pub struct BusSummary {
    pub roles: BTreeMap<String, RoleCallTime>,
    /// The transport's time over the run's wall time.
    pub transport_share: Option<f64>,
    /// Transport plus encoding and decoding on both sides, over the wall time: what the
    /// process-per-component design costs beside the models.
    pub bus_share: Option<f64>,
    /// Round trips of all roles per coupling step, over this session's coupling steps
    /// (None before the first).
    pub round_trips_per_coupling_step: Option<f64>,
}

impl BusSummary {
    pub fn new(stats: &BTreeMap<String, schemas::bus::CallStats>) -> Self {
        let roles = stats
            .iter()
            .map(|(role, s)| {
                let t = RoleCallTime {
                    calls: s.calls,
                    round_trips: s.round_trips,
                    timed_calls: s.timed_calls,
                    round_trip_s: s.round_trip_s,
                    work_s: s.work_s,
                    component_codec_s: s.component_codec_s,
                    master_codec_s: s.master_codec_s,
                    transport_s: s.transport_s(),
                };
                (role.clone(), t)
            })
            .collect();
        BusSummary {
            roles,
            transport_share: None,
            bus_share: None,
            round_trips_per_coupling_step: None,
        }
    }

    /// The shares of `wall_time_s` (None before any timed call, or with no wall time).
    pub fn set_shares(&mut self, wall_time_s: f64) {
        if wall_time_s <= 0.0 || self.roles.values().all(|r| r.timed_calls == 0) {
            return;
        }
        let transport: f64 = self.roles.values().map(|r| r.transport_s).sum();
        let codec: f64 = self
            .roles
            .values()
            .map(|r| r.component_codec_s + r.master_codec_s)
            .sum();
        self.transport_share = Some(transport / wall_time_s);
        self.bus_share = Some((transport + codec) / wall_time_s);
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, Default)]
#[serde(default)]
pub struct WaterBalance {
    pub inflow_m3: Option<f64>,
    pub outflow_m3: Option<f64>,
    pub stored_m3: Option<f64>,
    pub relative_error: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SensorHead {
    pub name: String,
    #[serde(default)]
    pub x_m: f64,
    /// The sensor's line across the flume \[m\] (3D cases only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_m: Option<f64>,
    /// The head of the last row \[m\].
    pub head_m: Option<f64>,
    /// Mean head over the last `head_window_s` of the run \[m\]: the steady head reported in
    /// tables (a single sample of a head that fluctuates is not). None for a run shorter
    /// than the window.
    pub head_mean_m: Option<f64>,
    /// Standard deviation of the head about its trend over that window \[m\].
    pub head_fluctuation_m: Option<f64>,
}

impl SensorHead {
    /// The head a table shows: the window mean, or the last sample when there is none.
    pub fn reported_head(&self) -> Option<f64> {
        self.head_mean_m.or(self.head_m)
    }
}

/// `summary.json` (keys of docs/ARCHITECTURE.md; volumes per metre of width in 2D).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    pub case: String,
    pub status: String,
    #[serde(default)]
    pub error: Option<String>,
    /// Role at fault when the run failed because of one component.
    #[serde(default)]
    pub failed_role: Option<String>,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub coupling: CouplingSummary,
    pub water_balance: WaterBalance,
    pub advance_of_failure_m: Option<f64>,
    /// The first time B > 0 \[s\]: when the failure began. None for a run without a failure
    /// (or without a solid that reports one).
    pub failure_onset_s: Option<f64>,
    /// The failure's measurements at the end (the last row): depth normal to the initial
    /// face \[m\], area that moved [m2/m], the toe's runout \[m\].
    pub failure_depth_m: Option<f64>,
    pub failed_area_m2: Option<f64>,
    pub toe_advance_m: Option<f64>,
    /// When the failure stopped \[s\]: the time of the last row at which B or the number of
    /// failed nodes changed, if they did not change again until the end; None without a
    /// failure or when they still changed at the last row (the failure had not stopped).
    pub failure_stopped_s: Option<f64>,
    #[serde(default)]
    pub sensors: Vec<SensorHead>,
    /// The window of `head_mean_m` and `head_fluctuation_m` \[s\].
    #[serde(default)]
    pub head_window_s: f64,
    /// Largest kinetic energy of the solid over that window, ending at the last row [J/m]:
    /// how firmly the body rests where the run stopped (`[steady] kinetic_energy_j`).
    pub solid_kinetic_energy_max_j: Option<f64>,
    /// The solid's kinetic energy at the last row over its smallest in that window: above
    /// 1 the body was speeding up where the run stopped (`[steady] kinetic_energy_growth`).
    pub solid_kinetic_energy_growth: Option<f64>,
    #[serde(default)]
    pub steady: bool,
    #[serde(default)]
    pub run_id: String,
    #[serde(default)]
    pub components: BTreeMap<String, String>,
    /// What the bus cost, by role (this session of a resumed run).
    #[serde(default)]
    pub bus: BusSummary,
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
            failure_onset_s: None,
            failure_depth_m: None,
            failed_area_m2: None,
            toe_advance_m: None,
            failure_stopped_s: None,
            head_window_s: case.steady.window_s,
            solid_kinetic_energy_max_j: None,
            solid_kinetic_energy_growth: None,
            sensors: case
                .sensors
                .iter()
                .map(|s| SensorHead {
                    name: s.name.clone(),
                    x_m: s.x,
                    y_m: s.y,
                    head_m: None,
                    head_mean_m: None,
                    head_fluctuation_m: None,
                })
                .collect(),
            steady: false,
            run_id: String::new(),
            components: BTreeMap::new(),
            bus: BusSummary::default(),
            report: None,
        }
    }

    fn absorb(&mut self, report: Report) {
        self.coupling.fluid_steps = report.fluid_steps;
        self.coupling.solid_steps = report.solid_steps;
        self.coupling.fluid_substeps = report.fluid_substeps;
        self.coupling.solid_fallbacks = report.solid_fallbacks;
        self.coupling.solid_halved_steps = report.solid_halved_steps;
        self.coupling.solid_substeps = report.solid_substeps;
        self.coupling.solid_answers = report.solid_answers.clone();
        self.steady = report.steady;
        self.bus = BusSummary::new(&report.call_stats);
        if let Some(last) = report.rows.last() {
            self.sim_time_s = last.time;
            self.water_balance = WaterBalance {
                inflow_m3: last.inflow,
                outflow_m3: last.outflow,
                stored_m3: last.stored,
                relative_error: last.balance_error,
            };
            self.advance_of_failure_m = last.advance_of_failure;
            self.failure_onset_s = report
                .rows
                .iter()
                .find(|r| r.advance_of_failure.is_some_and(|b| b > 0.0))
                .map(|r| r.time);
            self.failure_depth_m = last.failure_depth;
            self.failed_area_m2 = last.failed_area;
            self.toe_advance_m = last.toe_advance;
            self.failure_stopped_s = failure_stopped(&report.rows);
            let since = last.time - report.head_window_s - 1e-9;
            let ke = report.kinetic_energy_window(since);
            self.solid_kinetic_energy_max_j = ke.map(|k| k.max_j);
            // JSON has no infinity: growth from exact rest is reported as null.
            self.solid_kinetic_energy_growth = ke.map(|k| k.growth).filter(|g| g.is_finite());
            if let Some(h) = &last.heads {
                for (s, v) in self.sensors.iter_mut().zip(h) {
                    s.head_m = Some(*v);
                }
            }
            if let Some(trends) = report.window_trends(last.time) {
                for (s, h) in self.sensors.iter_mut().zip(trends) {
                    s.head_mean_m = Some(h.mean_m);
                    s.head_fluctuation_m = Some(h.fluctuation_m);
                }
            }
        }
        self.report = Some(report);
    }

    pub fn complete(&mut self, report: Report) {
        self.status = "completed".into();
        self.absorb(report);
    }

    /// A run that stopped on `error`, the fault of `role` when one component's.
    pub fn fail(&mut self, error: String, role: Option<String>, report: Option<Report>) {
        self.status = "failed".into();
        self.error = Some(error);
        self.failed_role = role;
        if let Some(r) = report {
            self.absorb(r);
        }
    }
}

/// When the failure stopped: the time of the last row at which B or the failed-node count
/// changed, provided that was not the last row; None without a failure (no row with failed
/// nodes or B > 0) or while it still changes at the end.
fn failure_stopped(rows: &[Row]) -> Option<f64> {
    let state = |r: &Row| (r.advance_of_failure, r.failed_nodes);
    let failed = |r: &Row| {
        r.failed_nodes.is_some_and(|n| n > 0.0) || r.advance_of_failure.is_some_and(|b| b > 0.0)
    };
    rows.iter().find(|r| failed(r))?;
    let last_change = rows
        .windows(2)
        .rposition(|w| state(&w[0]) != state(&w[1]))
        .map(|i| i + 1)?;
    (last_change + 1 < rows.len()).then(|| rows[last_change].time)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::test_rows::{report_until, with_rows};

    /// The onset is the first row with B > 0, not the last change of B, and a run whose
    /// B stays 0 (or that has no solid to report one) has none.
    #[test]
    fn the_summary_gives_when_the_failure_began() {
        let case: Case = toml::from_str(include_str!("../../cases/a2_1.toml")).unwrap();
        let with_b = |b: &dyn Fn(f64) -> Option<f64>| {
            let mut s = Summary::new(&case);
            s.complete(with_rows(|row| row.advance_of_failure = b(row.time)));
            s
        };
        // Rows every 0.1 s: the first with B > 0 is at 3.7 s, B grows again from 12 s.
        let s = with_b(&|t| {
            Some(if t < 3.65 {
                0.0
            } else if t < 12.0 {
                0.2
            } else {
                0.5
            })
        });
        assert!((s.failure_onset_s.unwrap() - 3.7).abs() < 1e-9, "{s:?}");
        assert_eq!(s.advance_of_failure_m, Some(0.5));
        assert_eq!(with_b(&|_| Some(0.0)).failure_onset_s, None);
        assert_eq!(with_b(&|_| None).failure_onset_s, None);
    }

    /// When a failure stopped: the last row at which B or the failed-node count changed.
    /// A failure from t = 5 s whose nodes keep failing until t = 12 s stopped at 12 s (B
    /// itself stops earlier, at 8 s); one still growing at the last row has not stopped; a
    /// run without failed nodes has no failure to stop; the summary carries the last row's
    /// measurements.
    #[test]
    fn the_failure_stopped_when_b_and_its_nodes_last_changed() {
        let case: Case = toml::from_str(include_str!("../../cases/a2_1.toml")).unwrap();
        let failing = |until: f64| {
            with_rows(move |row| {
                let t = row.time.min(until);
                row.advance_of_failure = Some(if t < 5.0 { 0.0 } else { 0.5 + 0.1 * t.min(8.0) });
                row.failed_nodes = Some(if t < 5.0 { 0.0 } else { (10.0 * t).round() });
                row.failure_depth = Some(0.07);
                row.failed_area = Some(0.02);
                row.toe_advance = Some(0.15);
            })
        };
        let mut s = Summary::new(&case);
        s.complete(failing(12.0));
        let stopped = s.failure_stopped_s.unwrap();
        assert!((stopped - 12.0).abs() < 1e-9, "{stopped}");
        assert_eq!(
            (s.failure_depth_m, s.failed_area_m2, s.toe_advance_m),
            (Some(0.07), Some(0.02), Some(0.15))
        );
        let mut s = Summary::new(&case);
        s.complete(failing(30.0));
        assert_eq!(s.failure_stopped_s, None);
        let mut s = Summary::new(&case);
        s.complete(with_rows(|row| {
            row.advance_of_failure = Some(0.0);
            row.failed_nodes = Some(0.0);
        }));
        assert_eq!(s.failure_stopped_s, None);
    }

    #[test]
    fn a_run_shorter_than_the_window_has_no_mean_and_plots_its_last_sample() {
        // 0-5 s of a filling flume: the head rises 0 -> 0.5 m; the window is 10 s.
        let r = report_until(5.0, |t| 0.1 * t);
        assert_eq!(r.window_trends(5.0), None);
        let p = r.step_profiles();
        assert_eq!(p.len(), 1);
        assert!((p[0].heads[0].mean_m - 0.5).abs() < 1e-12, "{p:?}");
        assert_eq!(p[0].heads[0].fluctuation_m, 0.0);
        let case: Case = toml::from_str(include_str!("../../cases/a1.toml")).unwrap();
        let mut one_sensor = r.clone();
        for row in &mut one_sensor.rows {
            let h = row.heads.as_ref().unwrap()[0];
            row.heads = Some(vec![h; case.sensors.len()]);
        }
        let mut s = Summary::new(&case);
        s.complete(one_sensor);
        assert_eq!(s.sensors[0].head_mean_m, None);
        assert!((s.sensors[0].head_m.unwrap() - 0.5).abs() < 1e-12);
    }
}
