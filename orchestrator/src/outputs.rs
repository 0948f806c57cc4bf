//! What a run reports: `summary.json`, `timeseries.csv`, the plots and the VTK fields.

use crate::case::{Case, Steady};
use schemas::Value;
use serde::Serialize;
use std::collections::BTreeMap;

pub use crate::hydrograph::{discharge_at, discharge_step_ends, hydrograph, solid_number, x_toe};
pub use crate::summary::{CouplingSummary, SensorHead, Summary, WaterBalance};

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
            ("failure_depth_m", self.failure_depth),
            ("failed_area_m2", self.failed_area),
            ("toe_advance_m", self.toe_advance),
            ("failed_nodes", self.failed_nodes),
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
    /// Solid steps whose nonlinear solve needed the lagged-yield-stress fallback (the sum
    /// of the solid's `fallbacks` after each step).
    pub solid_fallbacks: u64,
    /// Solid steps that were halved (`substeps` > 1 in the solid's reply).
    pub solid_halved_steps: u64,
    pub steady: bool,
    pub end_fields: Option<EndFields>,
    /// The window of the steady-state test \[s\]: the summary's mean heads are over it.
    pub head_window_s: f64,
    /// The case's hydrograph, rows (time \[s\], Q [m3/s]) for the whole flume, piecewise linear.
    pub hydrograph: Vec<(f64, f64)>,
    /// Displacement at which a solid node counts as failed \[m\] (the failure map's).
    pub failure_threshold: f64,
    /// The solid's initial downstream toe \[m\], where B is measured from.
    pub x_toe: Option<f64>,
}

impl Report {
    pub fn new(case: &Case) -> Self {
        Report {
            sensor_names: case.sensors.iter().map(|s| s.name.clone()).collect(),
            sensor_x: case.sensors.iter().map(|s| s.x).collect(),
            reference_heads: case.sensors.iter().map(|s| s.reference_head).collect(),
            head_window_s: case.steady.window_s,
            hydrograph: hydrograph(case),
            failure_threshold: solid_number(case, "failure_threshold")
                .unwrap_or(schemas::DEFAULT_FAILURE_THRESHOLD_M),
            x_toe: x_toe(case),
            ..Default::default()
        }
    }

    pub fn push(&mut self, row: Row) {
        self.rows.push(row);
    }

    /// The stated steady-state criterion, over the last `window_s`:
    /// - every sensor head shows no drift: the least-squares trend of its samples, times the
    ///   window, is within `head_tolerance_m` plus twice the trend's standard error
    ///   ([`HeadTrend`]). A smooth head is held to `head_tolerance_m`; a head that fluctuates
    ///   (under a plunging jet, say) is held to what its fluctuation lets one detect, instead
    ///   of passing or failing on two single samples;
    /// - outflow matched inflow within `flow_tolerance`;
    /// - the solid's kinetic energy stayed below `kinetic_energy_j` and did not grow by more
    ///   than `kinetic_energy_growth` (its last value over its smallest in the window);
    /// - the advance of failure B changed by at most `failure_advance_m`.
    ///
    /// A quantity a run does not report is not checked; a run that reports none is never steady.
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
        if let Some(trends) = self.head_trends(first.time) {
            checked += 1;
            if trends
                .iter()
                .any(|h| h.drift_m.abs() > c.head_tolerance_m + 2.0 * h.drift_error_m)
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
        if let Some(b) = self.window_extent(first.time, |r| r.advance_of_failure) {
            checked += 1;
            if b.max - b.min > c.failure_advance_m {
                return false;
            }
        }
        if let Some(ke) = self.kinetic_energy_window(first.time) {
            checked += 1;
            if ke.max_j > c.kinetic_energy_j || ke.growth > c.kinetic_energy_growth {
                return false;
            }
        }
        checked > 0
    }

    /// The solid's kinetic energy over the rows from `since` to the last one; `None` when
    /// they carry none (a rigid rockfill).
    pub fn kinetic_energy_window(&self, since: f64) -> Option<KineticEnergyWindow> {
        let e = self.window_extent(since, |r| r.kinetic_energy)?;
        // From exact rest, any motion is growth; a body that stays at exact rest has none.
        let growth = if e.min > 0.0 {
            e.last / e.min
        } else if e.last > 0.0 {
            f64::INFINITY
        } else {
            1.0
        };
        Some(KineticEnergyWindow {
            max_j: e.max,
            growth,
        })
    }

    /// The smallest, largest and last value of one quantity over the rows from `since` to
    /// the last one; `None` when none of them carries it.
    fn window_extent(&self, since: f64, quantity: impl Fn(&Row) -> Option<f64>) -> Option<Extent> {
        let mut values = self
            .rows
            .iter()
            .filter(|r| r.time >= since)
            .filter_map(quantity);
        let first = values.next()?;
        Some(values.fold(
            Extent {
                min: first,
                max: first,
                last: first,
            },
            |e, v| Extent {
                min: e.min.min(v),
                max: e.max.max(v),
                last: v,
            },
        ))
    }
}

struct Extent {
    min: f64,
    max: f64,
    last: f64,
}

/// The solid's kinetic energy over a window of rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KineticEnergyWindow {
    /// The largest [J/m].
    pub max_j: f64,
    /// The last one over the smallest: above 1, the body speeds up.
    pub growth: f64,
}

impl Report {
    /// The trend and mean of every sensor head over the rows from `since` to the last one;
    /// `None` when the rows carry no heads or there are fewer than three of them.
    pub fn head_trends(&self, since: f64) -> Option<Vec<HeadTrend>> {
        self.head_trends_between(since, f64::INFINITY)
    }

    /// [`Report::head_trends_between`] over the whole window of `head_window_s` that ends at
    /// `end`; `None` when the rows do not reach back that far (a run shorter than the window:
    /// a mean over part of it, the filling flume included, is no steady head).
    pub fn window_trends(&self, end: f64) -> Option<Vec<HeadTrend>> {
        let since = end - self.head_window_s;
        let covered = self.rows.first().is_some_and(|r| r.time <= since + 1e-9);
        covered
            .then(|| self.head_trends_between(since, end))
            .flatten()
    }

    /// The heads of the last row at or before `end`, as trends of one sample (no
    /// fluctuation, no drift).
    fn sampled_heads(&self, end: f64) -> Option<Vec<HeadTrend>> {
        let row = self.rows.iter().rev().find(|r| r.time <= end + 1e-9)?;
        Some(
            row.heads
                .as_ref()?
                .iter()
                .map(|&h| HeadTrend {
                    mean_m: h,
                    fluctuation_m: 0.0,
                    drift_m: 0.0,
                    drift_error_m: 0.0,
                })
                .collect(),
        )
    }

    /// [`Report::head_trends`] over the rows from `since` to `until`.
    pub fn head_trends_between(&self, since: f64, until: f64) -> Option<Vec<HeadTrend>> {
        // From the end: the steady test asks this at every coupling step, of the last rows.
        let mut window: Vec<(f64, &[f64])> = self
            .rows
            .iter()
            .rev()
            .skip_while(|r| r.time > until + 1e-9)
            .take_while(|r| r.time >= since - 1e-9)
            .filter_map(|r| r.heads.as_deref().map(|h| (r.time, h)))
            .collect();
        window.reverse();
        let sensors = window.first()?.1.len();
        if window.len() < 3 || window.iter().any(|(_, h)| h.len() != sensors) {
            return None;
        }
        let times: Vec<f64> = window.iter().map(|(t, _)| *t).collect();
        Some(
            (0..sensors)
                .map(|i| {
                    let heads: Vec<f64> = window.iter().map(|(_, h)| h[i]).collect();
                    HeadTrend::fit(&times, &heads)
                })
                .collect(),
        )
    }
}

/// The bottom head profile at the end of a discharge step (or of the run).
#[derive(Debug, Clone, PartialEq)]
pub struct StepProfile {
    /// End of the step \[s\].
    pub time: f64,
    /// Discharge at `time`, whole flume [m3/s]; None when the case gives no hydrograph.
    pub discharge: Option<f64>,
    /// Each sensor's mean and fluctuation over the `head_window_s` before `time`.
    pub heads: Vec<HeadTrend>,
}

impl Report {
    /// One profile per discharge step the run reached the end of, and one at the run's end
    /// when it stopped inside a step (at its steady state, say). Each is the window mean
    /// ([`Report::window_trends`]), or the last sample when the run is shorter than the window.
    pub fn step_profiles(&self) -> Vec<StepProfile> {
        let Some(last) = self.rows.last() else {
            return Vec::new();
        };
        let eps = 1e-9;
        let mut profiles = Vec::new();
        for (t, q) in discharge_step_ends(&self.hydrograph) {
            if t > last.time + eps {
                break;
            }
            let end = self.rows.iter().rev().find(|r| r.time <= t + eps);
            if let Some(end) = end.map(|r| r.time) {
                if let Some(heads) = self.window_trends(end).or_else(|| self.sampled_heads(end)) {
                    profiles.push(StepProfile {
                        time: end,
                        discharge: Some(q),
                        heads,
                    });
                }
            }
        }
        let ended_inside = profiles.last().is_none_or(|p| p.time < last.time - eps);
        if ended_inside {
            let heads = self
                .window_trends(last.time)
                .or_else(|| self.sampled_heads(last.time));
            if let Some(heads) = heads {
                profiles.push(StepProfile {
                    time: last.time,
                    discharge: discharge_at(&self.hydrograph, last.time),
                    heads,
                });
            }
        }
        profiles
    }
}

/// A sensor head over a window: its mean, fluctuation, and least-squares linear trend.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HeadTrend {
    /// Mean over the window \[m\]: the steady head a piezometer would read.
    pub mean_m: f64,
    /// Standard deviation of the samples about the trend line \[m\].
    pub fluctuation_m: f64,
    /// Change of the trend line over the window (slope times window) \[m\].
    pub drift_m: f64,
    /// Standard error of `drift_m` \[m\]. The samples are correlated (one per coupling step,
    /// far closer than the fluctuations' time scale), so the count of independent samples
    /// is taken from the lag-one autocorrelation r of the residuals: n (1 - r) / (1 + r).
    pub drift_error_m: f64,
}

impl HeadTrend {
    /// Fit `heads` against `times` (at least three samples, times increasing).
    pub fn fit(times: &[f64], heads: &[f64]) -> HeadTrend {
        let n = times.len() as f64;
        let t_mean = times.iter().sum::<f64>() / n;
        let h_mean = heads.iter().sum::<f64>() / n;
        let stt: f64 = times.iter().map(|t| (t - t_mean).powi(2)).sum();
        let sth: f64 = times
            .iter()
            .zip(heads)
            .map(|(t, h)| (t - t_mean) * (h - h_mean))
            .sum();
        let slope = if stt > 0.0 { sth / stt } else { 0.0 };
        let residuals: Vec<f64> = times
            .iter()
            .zip(heads)
            .map(|(t, h)| h - h_mean - slope * (t - t_mean))
            .collect();
        let srr: f64 = residuals.iter().map(|r| r * r).sum();
        let lag1: f64 = residuals.windows(2).map(|w| w[0] * w[1]).sum();
        // Negative correlation would claim more independent samples than there are.
        let r = if srr > 0.0 {
            (lag1 / srr).clamp(0.0, 0.99)
        } else {
            0.0
        };
        let independent = (n * (1.0 - r) / (1.0 + r)).max(3.0);
        let variance = srr / (n - 2.0);
        let span = times[times.len() - 1] - times[0];
        // Var(slope) = sigma^2 / stt for independent samples, scaled by n / n_independent.
        let slope_error = if stt > 0.0 {
            (variance / stt * n / independent).sqrt()
        } else {
            0.0
        };
        HeadTrend {
            mean_m: h_mean,
            fluctuation_m: (srr / n).sqrt(),
            drift_m: slope * span,
            drift_error_m: slope_error * span,
        }
    }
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
        r.failure_depth,
        r.failed_area,
        r.toe_advance,
        r.failed_nodes,
    ] {
        cells.push(fmt(v));
    }
    cells.join(",")
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Rows every 0.1 s over [0, 20] s, one sensor, no other quantity reported.
    fn report(head: impl Fn(f64) -> f64) -> Report {
        report_until(20.0, head)
    }

    /// Rows every 0.1 s over [0, end] s, one sensor, a 10 s window.
    fn report_until(end: f64, head: impl Fn(f64) -> f64) -> Report {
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

    /// Steady heads and the solid's kinetic energy `ke(t)` [J/m].
    fn with_ke(ke: impl Fn(f64) -> f64) -> Report {
        with_rows(|row| row.kinetic_energy = Some(ke(row.time)))
    }

    fn criterion() -> Steady {
        Steady {
            window_s: 10.0,
            head_tolerance_m: 2e-3,
            ..Default::default()
        }
    }

    /// A deterministic stand-in for the head under a plunging jet: several incommensurate
    /// periods of 0.3-1.7 s, about 5 cm in all.
    fn jet_noise(t: f64) -> f64 {
        0.03 * (7.3 * t).sin() + 0.02 * (11.9 * t + 1.0).sin() + 0.015 * (3.7 * t + 2.0).sin()
    }

    #[test]
    fn a_linear_head_has_its_slope_times_the_window_as_drift_and_no_error() {
        let r = report(|t| 0.3 + 1e-3 * t);
        let h = r.head_trends(10.0).unwrap()[0];
        assert!((h.drift_m - 0.01).abs() < 1e-12, "{h:?}");
        assert!((h.mean_m - 0.315).abs() < 1e-12, "{h:?}");
        assert!(h.fluctuation_m < 1e-12 && h.drift_error_m < 1e-12, "{h:?}");
    }

    #[test]
    fn a_smooth_head_is_held_to_the_tolerance() {
        // 1.5 mm over the window passes, 2.5 mm does not (tolerance 2 mm).
        assert!(report(|t| 0.3 + 1.5e-4 * t).is_steady(&criterion(), 20.0));
        assert!(!report(|t| 0.3 + 2.5e-4 * t).is_steady(&criterion(), 20.0));
        assert!(!report(|t| 0.3 - 2.5e-4 * t).is_steady(&criterion(), 20.0));
    }

    #[test]
    fn a_fluctuating_head_without_drift_is_steady_and_with_drift_is_not() {
        let flat = report(|t| 0.35 + jet_noise(t));
        let rows = &flat.rows;
        // The two samples the window's ends hold differ by far more than the tolerance:
        // a two-sample test would call this flow unsteady for as long as it runs.
        assert!(
            (rows[100].heads.as_ref().unwrap()[0] - rows[200].heads.as_ref().unwrap()[0]).abs()
                > 0.02
        );
        let h = flat.head_trends(10.0).unwrap()[0];
        assert!((h.mean_m - 0.35).abs() < 0.005, "{h:?}");
        assert!(h.fluctuation_m > 0.02 && h.fluctuation_m < 0.05, "{h:?}");
        assert!(flat.is_steady(&criterion(), 20.0), "{h:?}");
        // A 0.2 m rise over the window under the same fluctuation is detected.
        let rising = report(|t| 0.35 + 0.02 * t + jet_noise(t));
        let h = rising.head_trends(10.0).unwrap()[0];
        assert!((h.drift_m - 0.2).abs() < 0.05, "{h:?}");
        assert!(!rising.is_steady(&criterion(), 20.0), "{h:?}");
    }

    /// B2a.1 at c = 25 Pa (README.md "Outputs"): creep bursts of 1e-5 to 5e-5 J/m came
    /// before a late slide. The default criterion does not call them steady; a body at
    /// rest (1.4e-6 J/m, A2.1's final window) is. The summary gives the
    /// window's largest kinetic energy, not an earlier one.
    #[test]
    fn creep_bursts_are_not_steady_and_the_summary_gives_the_window_kinetic_energy() {
        let case: Case = toml::from_str(include_str!("../../cases/b2a_1.toml")).unwrap();
        let steady = Steady::default();
        assert_eq!(case.steady.kinetic_energy_j, steady.kinetic_energy_j);
        let bursts = with_ke(|t| {
            if (t * 10.0).round() as i64 % 30 == 0 {
                1e-5
            } else {
                1e-6
            }
        });
        assert!(!bursts.is_steady(&steady, 20.0));
        let at_rest = with_ke(|t| if t < 9.5 { 0.3 } else { 1.4e-6 });
        assert!(at_rest.is_steady(&steady, 20.0));
        let mut s = Summary::new(&case);
        s.complete(at_rest);
        assert_eq!(s.solid_kinetic_energy_max_j, Some(1.4e-6));
    }

    /// A1 with a 31.25 Pa cohesion: before its ravel the energy rose from its rest level,
    /// 6e-7 J/m, by a factor 3.5 over 10 s, under `kinetic_energy_j`. Here a rise by 1/0.6
    /// (A1 at 37.5 Pa: 6.0e-7 to 1.0e-6 J/m, a run that stopped as steady there) is not
    /// steady by the growth test (1.67 > 1.5). The body at rest, its energy creeping up by
    /// 1 % over the window as the cases' bodies do (1.00 to 1.05 at their stops), and the
    /// body coming to rest after a slide, are steady.
    #[test]
    fn a_body_speeding_up_under_the_energy_threshold_is_not_steady() {
        let case: Case = toml::from_str(include_str!("../../cases/a1.toml")).unwrap();
        let steady = Steady::default();
        assert_eq!(
            case.steady.kinetic_energy_growth,
            steady.kinetic_energy_growth
        );
        // Linear in time across the window [10, 20] s.
        let speeding_up = with_ke(|t| 6.0e-7 + 4.0e-7 * ((t - 10.0) / 10.0).max(0.0));
        let ke = speeding_up.kinetic_energy_window(10.0).unwrap();
        assert!((ke.growth - 1.0 / 0.6).abs() < 1e-9, "{ke:?}");
        assert!(ke.max_j < steady.kinetic_energy_j);
        assert!(!speeding_up.is_steady(&steady, 20.0));
        let at_rest = with_ke(|t| 5.9e-7 * (1.0 + 1e-3 * t));
        assert!(at_rest.is_steady(&steady, 20.0));
        let coming_to_rest = with_ke(|t| 4e-6 * (-0.2 * t).exp() + 6e-7);
        assert!(coming_to_rest.is_steady(&steady, 20.0));
        // Motion from exact rest is growth without bound; exact rest all along is none.
        let from_rest = with_ke(|t| if t < 19.0 { 0.0 } else { 1e-9 });
        assert_eq!(
            from_rest.kinetic_energy_window(10.0).unwrap().growth,
            f64::INFINITY
        );
        assert!(!from_rest.is_steady(&steady, 20.0));
        assert!(with_ke(|_| 0.0).is_steady(&steady, 20.0));
        let mut s = Summary::new(&case);
        s.complete(speeding_up);
        let g = s.solid_kinetic_energy_growth.unwrap();
        assert!((g - 1.0 / 0.6).abs() < 1e-9, "{g}");
    }

    /// B2a.3 with a 50 Pa cohesion stopped as steady at 53.4 s while B went from 0.737 to
    /// 0.750 m over its last 10 s (its kinetic energy under the threshold): a failure still
    /// advancing is not steady. B unchanged over the window is, also at B > 0.
    #[test]
    fn a_failure_still_advancing_is_not_steady() {
        let case: Case = toml::from_str(include_str!("../../cases/b2a_3.toml")).unwrap();
        let steady = Steady::default();
        assert_eq!(case.steady.failure_advance_m, steady.failure_advance_m);
        let with_b = |b: &dyn Fn(f64) -> f64| {
            with_rows(|row| {
                row.kinetic_energy = Some(1e-6);
                row.advance_of_failure = Some(b(row.time));
            })
        };
        assert!(with_ke(|_| 1e-6).is_steady(&steady, 20.0));
        let advancing = with_b(&|t| if t < 15.0 { 0.737 } else { 0.750 });
        assert!(!advancing.is_steady(&steady, 20.0));
        let tolerant = Steady {
            failure_advance_m: 0.02,
            ..Steady::default()
        };
        assert!(advancing.is_steady(&tolerant, 20.0));
        // The advance before the window does not count.
        let stopped = with_b(&|t| if t < 9.0 { 0.737 } else { 0.750 });
        assert!(stopped.is_steady(&steady, 20.0));
    }

    #[test]
    fn the_summary_reports_the_window_mean_and_fluctuation() {
        let case: Case = toml::from_str(include_str!("../../cases/a1.toml")).unwrap();
        let mut r = report(|t| 0.35 + jet_noise(t));
        for row in &mut r.rows {
            let h = row.heads.as_ref().unwrap()[0];
            row.heads = Some(vec![h; case.sensors.len()]);
        }
        let mut s = Summary::new(&case);
        s.complete(r);
        let first = &s.sensors[0];
        let last_sample = 0.35 + jet_noise(20.0);
        assert_eq!(first.head_m, Some(last_sample));
        let mean = first.head_mean_m.unwrap();
        assert!(
            (mean - 0.35).abs() < 0.005 && (mean - last_sample).abs() > 0.005,
            "{mean}"
        );
        assert!(first.head_fluctuation_m.unwrap() > 0.02);
    }

    #[test]
    fn the_hydrograph_case_has_three_discharge_steps_ending_at_200_400_and_600_s() {
        let case: Case = toml::from_str(include_str!("../../cases/a_hydrograph.toml")).unwrap();
        let h = hydrograph(&case);
        assert_eq!(
            discharge_step_ends(&h),
            vec![(200.0, 0.02546), (400.0, 0.05175), (600.0, 0.06907)]
        );
        // Halfway up the ramp 200 -> 205 s, and held after the last row.
        assert!((discharge_at(&h, 202.5).unwrap() - 0.038605).abs() < 1e-12);
        assert_eq!(discharge_at(&h, 700.0), Some(0.06907));
        // A constant discharge has no step end: its one profile is the run's end.
        let a1: Case = toml::from_str(include_str!("../../cases/a1.toml")).unwrap();
        assert!(discharge_step_ends(&hydrograph(&a1)).is_empty());
    }

    #[test]
    fn a_profile_is_drawn_at_each_step_end_reached_and_at_a_run_end_inside_a_step() {
        // Head 0.1 m during the first step (to 200 s), 0.3 m from the second step on; the
        // run stops at 250 s, inside the second step.
        let mut r = Report {
            head_window_s: 10.0,
            hydrograph: vec![(0.0, 0.01), (200.0, 0.01), (205.0, 0.02), (400.0, 0.02)],
            ..Default::default()
        };
        for k in 0..=2500 {
            let t = k as f64 * 0.1;
            let h = if t <= 200.0 + 1e-9 { 0.1 } else { 0.3 };
            r.push(Row {
                time: t,
                heads: Some(vec![h, 2.0 * h]),
                ..Default::default()
            });
        }
        let p = r.step_profiles();
        assert_eq!(p.len(), 2, "{p:?}");
        assert!((p[0].time - 200.0).abs() < 1e-9 && p[0].discharge == Some(0.01));
        assert!((p[0].heads[0].mean_m - 0.1).abs() < 1e-12);
        assert!((p[0].heads[1].mean_m - 0.2).abs() < 1e-12);
        assert!((p[1].time - 250.0).abs() < 1e-9 && p[1].discharge == Some(0.02));
        assert!((p[1].heads[0].mean_m - 0.3).abs() < 1e-12);
        // The plot's numbers: one CSV row per profile and sensor.
        r.sensor_names = vec!["x1".into(), "x2".into()];
        r.sensor_x = vec![1.0, 2.0];
        r.reference_heads = vec![None, None];
        let case: Case = toml::from_str(include_str!("../../cases/a1.toml")).unwrap();
        let dir = tempfile::tempdir().unwrap();
        crate::plots::write_plots(dir.path(), &r, &Summary::new(&case)).unwrap();
        let csv = std::fs::read_to_string(dir.path().join("pressure_head_profiles.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 5, "{csv}");
        assert!(
            lines[2].starts_with("200.000000,10.000000,x2,2,2.000000000e-1"),
            "{csv}"
        );
        assert!(
            lines[3].starts_with("250.000000,20.000000,x1,1,3.000000000e-1"),
            "{csv}"
        );
        assert!(dir.path().join("pressure_head_profile.svg").exists());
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
