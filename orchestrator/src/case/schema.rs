//! The schema of a case file: its sections as serde types, each section's defaults, and
//! the open sections (`fluid`, `solid`, `mapper`, `grid`) kept as TOML for the components.

use super::connections::Connection;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A case file. Sections `fluid`, `solid`, `mapper` are passed to the components as their
/// parameters (with `grid`, `obstacles`, `sensors` added where the case has them); the
/// components validate them.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    pub case: CaseInfo,
    #[serde(default)]
    pub coupling: Coupling,
    #[serde(default)]
    pub steady: Steady,
    #[serde(default)]
    pub output: Output,
    #[serde(default)]
    pub grid: Option<toml::Value>,
    #[serde(default)]
    pub obstacles: Option<toml::Value>,
    #[serde(default)]
    pub sensors: Vec<Sensor>,
    #[serde(default)]
    pub fluid: Option<toml::Table>,
    #[serde(default)]
    pub solid: Option<toml::Table>,
    #[serde(default)]
    pub mapper: Option<toml::Table>,
    /// The inflow component's parameters (with `[components.inflow]`).
    #[serde(default)]
    pub inflow: Option<toml::Table>,
    /// How each role's component is started (default: the sibling binary).
    #[serde(default)]
    pub components: BTreeMap<String, Launch>,
    /// The data moved between components. Default: the loop of docs/MODEL.md section 3.
    #[serde(default)]
    pub connections: Option<Vec<Connection>>,
    /// Where the orchestrator's bus listens, and its TLS certificates (README "Across hosts").
    #[serde(default, skip_serializing_if = "Bus::is_default")]
    pub bus: Bus,
}

/// `[bus]`: the orchestrator's endpoints, and the certificates of its TLS ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Bus {
    /// Endpoints the orchestrator listens on. `tcp/127.0.0.1:0` is the free loopback port
    /// its own components connect to (always open); any endpoint off loopback must be
    /// `tls/HOST:PORT`.
    pub listen: Vec<String>,
    /// PEM files (relative to the case file): the run's CA, and the orchestrator's
    /// certificate and private key (`orchestrator certs DIR` makes them).
    pub ca: Option<std::path::PathBuf>,
    pub certificate: Option<std::path::PathBuf>,
    pub key: Option<std::path::PathBuf>,
    /// A component connecting over TLS must show a certificate signed by `ca`.
    pub mutual_tls: bool,
}

/// The loopback endpoint of the components the orchestrator starts.
pub const OWN_ENDPOINT: &str = "tcp/127.0.0.1:0";

impl Default for Bus {
    fn default() -> Self {
        Bus {
            listen: vec![OWN_ENDPOINT.into()],
            ca: None,
            certificate: None,
            key: None,
            mutual_tls: true,
        }
    }
}

impl Bus {
    fn is_default(&self) -> bool {
        *self == Bus::default()
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseInfo {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// \[s\]
    #[serde(default)]
    pub start_time: f64,
    /// \[s\]
    pub end_time: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Coupling {
    /// Solid (coupling) step dt_s \[s\].
    pub solid_dt: f64,
    /// Fluid steps per solid step R; dt_f = dt_s / R.
    pub ratio: u32,
    /// Longest wait for one `do_step` reply \[s\].
    pub step_timeout_s: f64,
    /// Longest wait for any other reply \[s\].
    pub call_timeout_s: f64,
    /// Longest wait for a component to appear on the bus \[s\].
    pub start_timeout_s: f64,
}

impl Default for Coupling {
    fn default() -> Self {
        Coupling {
            solid_dt: 0.1,
            ratio: 10,
            step_timeout_s: 600.0,
            call_timeout_s: 60.0,
            start_timeout_s: 30.0,
        }
    }
}

/// When a run may stop before its end time.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Steady {
    pub enabled: bool,
    /// Earliest time a run may be declared steady \[s\].
    pub min_time_s: f64,
    /// The sensor heads, water balance and kinetic energy are compared over this window \[s\].
    pub window_s: f64,
    /// Largest drift of any sensor head over the window, beyond twice the drift's standard
    /// error from the head's fluctuation \[m\] (`Report::is_steady`, steady.rs).
    pub head_tolerance_m: f64,
    /// Largest |inflow rate - outflow rate| / inflow rate over the window.
    pub flow_tolerance: f64,
    /// Largest kinetic energy of the solid [J/m]. The default, 5e-6, is a few times that of
    /// the cases' bodies at rest (1e-8 to 1.4e-6) and under the creep bursts that came
    /// before a late slide (1e-5 to 5e-5, README.md "Outputs").
    pub kinetic_energy_j: f64,
    /// Largest ratio of the solid's kinetic energy at the end of the window to its smallest
    /// in the window. A body whose motion speeds up is not at rest, however small its
    /// energy: before A1's ravel at a 31.25 Pa cohesion its energy rose from its rest level,
    /// 6e-7 J/m, to 2.1e-6 and 4.4e-6 J/m over two 10 s windows, under `kinetic_energy_j`.
    /// The cases' steady stops had 1.00 to 1.05.
    pub kinetic_energy_growth: f64,
    /// Largest change of the advance of failure B over the window \[m\]; 0: B must not
    /// change. A failure still advancing is no steady state, however quietly it creeps: A1
    /// with a 37.5 Pa cohesion ravelled from 0.13 to 0.34 m over 35 s with the solid's
    /// kinetic energy at 1e-6 to 3e-6 J/m, under `kinetic_energy_j` and not growing.
    pub failure_advance_m: f64,
}

impl Default for Steady {
    fn default() -> Self {
        Steady {
            enabled: true,
            min_time_s: 0.0,
            window_s: 10.0,
            head_tolerance_m: 2e-3,
            flow_tolerance: 0.02,
            kinetic_energy_j: 5e-6,
            kinetic_energy_growth: 1.5,
            failure_advance_m: 0.0,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// Write VTK fields every this many seconds of simulated time (0: only at the end).
    pub vtk_every_s: f64,
    /// Write the derived Foxglove channels (`/foxglove/fluid`, `/foxglove/solid`) every this
    /// many seconds of simulated time \[s\]; 0: every coupling step. The first and the last
    /// state of a run are always written.
    pub foxglove_every_s: f64,
    /// Save a checkpoint every this many seconds of simulated time \[s\] (0: none), that
    /// `run --resume` continues from. 5 s: B2a.3, the slowest case, takes up to 70 s of
    /// wall time per simulated second, so a crash loses at most about 6 minutes.
    pub checkpoint_every_s: f64,
}

impl Default for Output {
    fn default() -> Self {
        Output {
            vtk_every_s: 0.0,
            foxglove_every_s: 0.5,
            checkpoint_every_s: 5.0,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensor {
    pub name: String,
    /// \[m\]
    pub x: f64,
    /// Across the flume \[m\]: 3D cases only (the sensor's line, docs/VARIABLES.md "3D").
    #[serde(default)]
    pub y: Option<f64>,
    /// Published steady head, drawn in the plots when given \[m\].
    #[serde(default)]
    pub reference_head: Option<f64>,
    /// One of the sensors the publication reports (docs/CASES.md); `orchestrator table` and
    /// `study` show these, or every sensor of a case that marks none.
    #[serde(default)]
    pub published: bool,
}

/// How a role's component comes to the bus.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Launch {
    /// A command (program and arguments); `--run RUN --role ROLE --connect EP` are appended.
    #[serde(default)]
    pub command: Option<Vec<String>>,
    /// Attach to a component already on the bus under this role (with `run` and `connect`).
    #[serde(default)]
    pub attach: bool,
    /// Run id of the component to attach to.
    #[serde(default)]
    pub run: Option<String>,
    /// Endpoints to connect to for an attached component, e.g. `tcp/127.0.0.1:7447`.
    #[serde(default)]
    pub connect: Vec<String>,
    /// An FMI 3.0 Co-Simulation FMU to serve as this role (relative to the case's folder).
    #[serde(default)]
    pub fmu: Option<std::path::PathBuf>,
    /// With `fmu`: the role's variable names mapped to the FMU's, where they differ.
    #[serde(default)]
    pub variables: BTreeMap<String, String>,
}

/// A TOML number as f64 (an integer too: `nx = 100` and `cfl = 1` are numbers).
pub fn toml_number(v: &toml::Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}
