//! Case files: parsing, `--set` overrides, validation with errors that name the key.

use schemas::roles::{FLUID, INFLOW, MAPPER, SOLID};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    // `cause`, not `source`: a source would be printed a second time by the binary's
    // error chain.
    #[error("cannot read case file: {0}")]
    Read(crate::bounded::BoundedError),
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("--set {arg}: {message}")]
    Override { arg: String, message: String },
    #[error("case key `{key}`: {message}")]
    Invalid { key: String, message: String },
}

/// Longest timeout a case may set \[s\]: one day. A wait longer than that is a mistake (a
/// `do_step` of the cases takes well under a second), and beyond about 1.8e19 s the wait
/// cannot even be represented (`std::time::Duration`).
pub const MAX_TIMEOUT_S: f64 = 86_400.0;

/// Most coupling steps a run may take: 1e8. The fastest coupled step measured (two ODE
/// components over the bus) takes about a millisecond, so 1e8 steps is more than a day of
/// wall time; a count beyond it is a mistake in `solid_dt` or the times (1e-300 s).
pub const MAX_SOLID_STEPS: f64 = 1e8;

/// Most fluid steps a run may take (coupling steps times `coupling.ratio`): 1e9, for the
/// same reason.
pub const MAX_FLUID_STEPS: f64 = 1e9;

/// How far from a whole number the run's span over `solid_dt` may be and still count as
/// whole (in steps): the rounding of a decimal step such as 0.1, far under a step.
const WHOLE_STEPS_SLACK: f64 = 1e-6;

/// The roles the staggered loop knows: the fluid steps R times per coupling step, the solid
/// once, the mapper only transfers, the optional inflow once (its discharge feeds the
/// fluid's next coupling step).
pub const ROLES: [&str; 4] = schemas::roles::ALL_WITH_OPTIONAL;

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

/// One transfer of the coupling loop: `from = "role.variable"` to `to = "role.variable"`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Connection {
    /// "before_fluid" (steps 1 of docs/MODEL.md 3) or "before_solid" (steps 3 and 4).
    pub phase: Phase,
    pub from: String,
    pub to: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    BeforeFluid,
    BeforeSolid,
}

impl Connection {
    pub fn endpoints(&self) -> Result<(RoleVar<'_>, RoleVar<'_>), CaseError> {
        Ok((
            split_endpoint(&self.from, "from")?,
            split_endpoint(&self.to, "to")?,
        ))
    }
}

/// `(role, variable)` of one end of a connection.
pub type RoleVar<'a> = (&'a str, &'a str);

fn split_endpoint<'a>(s: &'a str, key: &str) -> Result<RoleVar<'a>, CaseError> {
    s.split_once('.').ok_or_else(|| CaseError::Invalid {
        key: format!("connections.{key}"),
        message: format!("`{s}` must be `role.variable`"),
    })
}

/// The inflow's discharge to the fluid, before its steps: the value at the coupling step's
/// start, held over the step.
pub fn inflow_connection() -> Connection {
    use schemas::vars::{fluid, inflow};
    Connection {
        phase: Phase::BeforeFluid,
        from: format!("{INFLOW}.{}", inflow::DISCHARGE),
        to: format!("{FLUID}.{}", fluid::INFLOW_DISCHARGE),
    }
}

/// The loop of docs/MODEL.md section 3, for the fluid, mapper and solid of this project,
/// in `dimension` 2 (triangles) or 3 (tetrahedra).
pub fn default_connections(dimension: usize) -> Vec<Connection> {
    use schemas::vars::{fluid, mapper, solid};
    let c = |phase, (from_role, from): (&str, &str), (to_role, to): (&str, &str)| Connection {
        phase,
        from: format!("{from_role}.{from}"),
        to: format!("{to_role}.{to}"),
    };
    use Phase::*;
    vec![
        c(
            BeforeFluid,
            (SOLID, solid::NODES),
            (MAPPER, mapper::SOLID_NODES),
        ),
        if dimension == 3 {
            c(
                BeforeFluid,
                (SOLID, solid::TETRAHEDRA),
                (MAPPER, mapper::SOLID_TETRAHEDRA),
            )
        } else {
            c(
                BeforeFluid,
                (SOLID, solid::TRIANGLES),
                (MAPPER, mapper::SOLID_TRIANGLES),
            )
        },
        c(
            BeforeFluid,
            (MAPPER, mapper::POROSITY),
            (FLUID, fluid::POROSITY),
        ),
        c(
            BeforeSolid,
            (FLUID, fluid::PRESSURE),
            (MAPPER, mapper::FLUID_PRESSURE),
        ),
        c(
            BeforeSolid,
            (FLUID, fluid::DARCY_FORCE),
            (MAPPER, mapper::FLUID_DARCY_FORCE),
        ),
        c(
            BeforeSolid,
            (MAPPER, mapper::NODE_PRESSURE),
            (SOLID, solid::NODE_PRESSURE),
        ),
        c(
            BeforeSolid,
            (MAPPER, mapper::NODE_DARCY_FORCE),
            (SOLID, solid::NODE_DARCY_FORCE),
        ),
    ]
}

impl Case {
    pub fn roles(&self) -> Vec<&'static str> {
        ROLES
            .iter()
            .copied()
            .filter(|r| self.section(r).is_some() || self.components.contains_key(*r))
            .collect()
    }

    fn grid_params(&self) -> Option<schemas::grid::GridParams> {
        self.grid.clone()?.try_into().ok()
    }

    /// The fluid grid of `[grid]`, when the case has a valid 2D one.
    pub fn grid2(&self) -> Option<schemas::grid::Grid2> {
        self.grid_params()?.to_grid().ok()
    }

    /// The fluid grid of `[grid]`, when the case has a valid 3D one (`y_min`, `y_max`, `ny`).
    pub fn grid3(&self) -> Option<schemas::grid::Grid3> {
        self.grid_params()?.to_grid3().ok()
    }

    /// 3 for a case whose grid has y, else 2.
    pub fn dimension(&self) -> usize {
        self.grid_params()
            .and_then(|p| p.dimension().ok())
            .unwrap_or(2)
    }

    pub fn section(&self, role: &str) -> Option<&toml::Table> {
        match role {
            FLUID => self.fluid.as_ref(),
            SOLID => self.solid.as_ref(),
            MAPPER => self.mapper.as_ref(),
            INFLOW => self.inflow.as_ref(),
            _ => None,
        }
    }

    pub fn connections(&self) -> Vec<Connection> {
        self.connections.clone().unwrap_or_else(|| {
            let mut c = default_connections(self.dimension());
            if self.components.contains_key(INFLOW) {
                c.push(inflow_connection());
            }
            c
        })
    }

    /// The parameters sent to a role's `instantiate`: its section plus the shared pieces.
    pub fn params(&self, role: &str) -> serde_json::Value {
        let mut table = self.section(role).cloned().unwrap_or_default();
        if role == INFLOW {
            // Not a component of this project: its section only.
            return serde_json::to_value(&table).unwrap_or(serde_json::Value::Null);
        }
        if let Some(g) = &self.grid {
            if role != SOLID {
                table.insert("grid".into(), g.clone());
            }
        }
        if let Some(o) = &self.obstacles {
            table.insert("obstacles".into(), o.clone());
        }
        if role == FLUID && !self.sensors.is_empty() {
            let sensors = self
                .sensors
                .iter()
                .map(|s| {
                    let mut t = toml::Table::new();
                    t.insert("name".into(), toml::Value::String(s.name.clone()));
                    t.insert("x".into(), toml::Value::Float(s.x));
                    if let Some(y) = s.y {
                        t.insert("y".into(), toml::Value::Float(y));
                    }
                    toml::Value::Table(t)
                })
                .collect();
            table.insert("sensors".into(), toml::Value::Array(sensors));
        }
        serde_json::to_value(&table).unwrap_or(serde_json::Value::Null)
    }

    fn validate(&self) -> Result<(), CaseError> {
        let bad = |key: &str, message: String| {
            Err(CaseError::Invalid {
                key: key.into(),
                message,
            })
        };
        if self.case.name.is_empty() || !schemas::keys::is_valid_chunk(&self.case.name) {
            return bad("case.name", "must be letters, digits, '-' or '_'".into());
        }
        if !(self.case.end_time.is_finite() && self.case.end_time > self.case.start_time) {
            return bad(
                "case.end_time",
                format!(
                    "{} must be after case.start_time {}",
                    self.case.end_time, self.case.start_time
                ),
            );
        }
        let c = &self.coupling;
        if !(c.solid_dt.is_finite() && c.solid_dt > 0.0) {
            return bad("coupling.solid_dt", format!("{} s must be > 0", c.solid_dt));
        }
        if c.ratio == 0 {
            return bad("coupling.ratio", "must be at least 1".into());
        }
        for (key, v) in [
            ("coupling.step_timeout_s", c.step_timeout_s),
            ("coupling.call_timeout_s", c.call_timeout_s),
            ("coupling.start_timeout_s", c.start_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= MAX_TIMEOUT_S) {
                // 1e300 in full would be 301 digits.
                let shown = if v.abs() >= 1e9 {
                    format!("{v:e}")
                } else {
                    format!("{v}")
                };
                return bad(
                    key,
                    format!("{shown} s must be > 0 and at most {MAX_TIMEOUT_S} s (one day)"),
                );
            }
        }
        if !(self.steady.window_s.is_finite() && self.steady.window_s > 0.0) {
            return bad(
                "steady.window_s",
                format!("{} must be > 0", self.steady.window_s),
            );
        }
        for (key, v) in [
            ("output.foxglove_every_s", self.output.foxglove_every_s),
            ("output.vtk_every_s", self.output.vtk_every_s),
            ("output.checkpoint_every_s", self.output.checkpoint_every_s),
            ("steady.min_time_s", self.steady.min_time_s),
            ("steady.head_tolerance_m", self.steady.head_tolerance_m),
            ("steady.flow_tolerance", self.steady.flow_tolerance),
            ("steady.kinetic_energy_j", self.steady.kinetic_energy_j),
            ("steady.failure_advance_m", self.steady.failure_advance_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, format!("{v} must be >= 0"));
            }
        }
        let growth = self.steady.kinetic_energy_growth;
        if !(growth.is_finite() && growth >= 1.0) {
            return bad(
                "steady.kinetic_energy_growth",
                format!("{growth} must be >= 1 (a ratio of kinetic energies)"),
            );
        }
        for (i, s) in self.sensors.iter().enumerate() {
            if !s.x.is_finite() {
                return bad(
                    &format!("sensors[{i}].x"),
                    format!("{} is not a number", s.x),
                );
            }
        }
        // The extents first, each axis by its keys; then what else a grid must be.
        self.validate_geometry()?;
        self.validate_grid_counts()?;
        if let Some(p) = self.grid_params() {
            if let (Some(y0), Some(y1)) = (p.y_min, p.y_max) {
                if y1.partial_cmp(&y0) != Some(std::cmp::Ordering::Greater) {
                    return bad("grid", format!("y_min {y0} < y_max {y1} needed"));
                }
            }
            let checked = match p.dimension() {
                Ok(3) => p.to_grid3().map(|_| ()),
                Ok(_) => p.to_grid().map(|_| ()),
                Err(e) => Err(e),
            };
            if let Err(e) = checked {
                return bad("grid", e.to_string());
            }
        }
        self.validate_sensor_lines()?;
        self.validate_extrusion()?;
        self.validate_steps()?;
        self.validate_sensor_names()?;
        self.validate_obstacles_and_inlet()?;
        for role in self.components.keys() {
            if !ROLES.contains(&role.as_str()) {
                let near = schemas::nearest(role, &ROLES);
                return bad(
                    &format!("components.{role}"),
                    format!(
                        "unknown role{}",
                        near.map(|n| format!(" (did you mean `{n}`?)"))
                            .unwrap_or_default()
                    ),
                );
            }
        }
        let roles = self.roles();
        if !roles.contains(&FLUID) {
            return bad(FLUID, "a case needs a fluid component".into());
        }
        if self.inflow.is_some() && !self.components.contains_key(INFLOW) {
            return bad(
                INFLOW,
                "this project has no inflow component: name one in [components.inflow] \
                 (`fmu` or `command`)"
                    .into(),
            );
        }
        if let Some(l) = self.components.get(INFLOW) {
            if l.fmu.is_none() && l.command.is_none() && !l.attach {
                return bad(
                    "components.inflow",
                    "this project has no inflow component: give `fmu`, `command` or `attach`"
                        .into(),
                );
            }
        }
        if self.components.contains_key(INFLOW)
            && self
                .fluid
                .as_ref()
                .is_some_and(|f| f.contains_key("hydrograph"))
        {
            return bad(
                "fluid.hydrograph",
                "the discharge comes from [components.inflow]: remove the hydrograph, or the \
                 inflow component"
                    .into(),
            );
        }
        for (i, conn) in self.connections().iter().enumerate() {
            let ((fr, _), (tr, _)) = conn.endpoints()?;
            for r in [fr, tr] {
                if !roles.contains(&r) {
                    return bad(
                        &format!("connections[{i}]"),
                        format!("role `{r}` has no section and no [components.{r}] in this case"),
                    );
                }
            }
        }
        for (role, l) in &self.components {
            if l.attach && l.command.is_some() {
                return bad(
                    &format!("components.{role}"),
                    "either `command` or `attach`, not both".into(),
                );
            }
            if l.fmu.is_some() && (l.attach || l.command.is_some()) {
                return bad(
                    &format!("components.{role}.fmu"),
                    "an FMU is served by the orchestrator: no `command` or `attach` with it".into(),
                );
            }
            if l.fmu.is_none() && !l.variables.is_empty() {
                return bad(
                    &format!("components.{role}.variables"),
                    "maps the role's variables to an FMU's: needs `fmu`".into(),
                );
            }
            if let Some(cmd) = &l.command {
                if cmd.is_empty() {
                    return bad(&format!("components.{role}.command"), "is empty".into());
                }
            }
        }
        Ok(())
    }
}

impl Case {
    /// In 3D every sensor has a `y` inside the grid's `[y_min, y_max]`; in 2D none has one.
    fn validate_sensor_lines(&self) -> Result<(), CaseError> {
        let y_range = self.grid_params().and_then(|p| Some((p.y_min?, p.y_max?)));
        for (i, s) in self.sensors.iter().enumerate() {
            let key = format!("sensors[{i}].y");
            let message = match (s.y, y_range) {
                (None, None) => continue,
                (Some(y), Some((y0, y1))) if y >= y0 && y <= y1 => continue,
                (Some(y), Some((y0, y1))) => format!(
                    "sensor `{}` at y = {y} m lies outside the fluid grid (y {y0} .. {y1} m)",
                    s.name
                ),
                (None, Some(_)) => format!(
                    "sensor `{}` needs a `y` (its line across the flume) in a 3D case",
                    s.name
                ),
                (Some(_), None) => format!(
                    "sensor `{}` has a `y`, but the grid is 2D (no `y_min`, `y_max`, `ny`)",
                    s.name
                ),
            };
            return Err(CaseError::Invalid { key, message });
        }
        Ok(())
    }

    /// A 3D case's rockfill is extruded across the flume inside the grid's width (the mapper
    /// would not see a part outside it); a 2D case has no extrusion.
    fn validate_extrusion(&self) -> Result<(), CaseError> {
        let Some(solid) = &self.solid else {
            return Ok(());
        };
        let y_range = self.grid_params().and_then(|p| Some((p.y_min?, p.y_max?)));
        let extrusion = solid.get("extrusion").and_then(toml::Value::as_table);
        let num = |t: &toml::Table, k: &str| {
            t.get(k)
                .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        };
        let bad = |key: &str, message: String| {
            Err(CaseError::Invalid {
                key: key.into(),
                message,
            })
        };
        match (extrusion, y_range) {
            (None, None) => Ok(()),
            (Some(_), None) => bad(
                "solid.extrusion",
                "given, but the grid is 2D (no `y_min`, `y_max`, `ny`)".into(),
            ),
            (None, Some(_)) => bad(
                "solid.extrusion",
                "a 3D case needs `extrusion = { y_min, y_max, layers }`: the dam section across the flume".into(),
            ),
            (Some(e), Some((y0, y1))) => {
                let slack = 1e-9 * (y1 - y0).abs().max(1.0);
                for key in ["y_min", "y_max"] {
                    // A missing or malformed value is the solid's to refuse, by its name.
                    let Some(y) = num(e, key) else { continue };
                    if !(y >= y0 - slack && y <= y1 + slack) {
                        return bad(
                            &format!("solid.extrusion.{key}"),
                            format!("{y} m lies outside the fluid grid (y {y0} .. {y1} m): the water would not see that part of the dam"),
                        );
                    }
                }
                Ok(())
            }
        }
    }

    /// The fluid grid's rectangle `[x_min, x_max, z_min, z_max]` [m], when the case has one.
    fn grid_box(&self) -> Option<[f64; 4]> {
        let g = self.grid.as_ref()?.as_table()?;
        let num = |k: &str| {
            g.get(k)
                .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        };
        Some([num("x_min")?, num("x_max")?, num("z_min")?, num("z_max")?])
    }

    /// Sensors and the dam inside the fluid grid: outside it a sensor reads nothing and a
    /// dam is not seen by the water (a run would "complete" with no dam in the fluid).
    fn validate_geometry(&self) -> Result<(), CaseError> {
        let Some([x0, x1, z0, z1]) = self.grid_box() else {
            return Ok(());
        };
        if !(x1 > x0 && z1 > z0) {
            return Err(CaseError::Invalid {
                key: "grid".into(),
                message: format!("x_min {x0} < x_max {x1} and z_min {z0} < z_max {z1} needed"),
            });
        }
        let slack = 1e-9 * (x1 - x0).max(z1 - z0);
        let extent = format!("x {x0} .. {x1} m, z {z0} .. {z1} m");
        for (i, s) in self.sensors.iter().enumerate() {
            if !(s.x >= x0 - slack && s.x <= x1 + slack) {
                return Err(CaseError::Invalid {
                    key: format!("sensors[{i}].x"),
                    message: format!(
                        "sensor `{}` at x = {} m lies outside the fluid grid ({extent})",
                        s.name, s.x
                    ),
                });
            }
        }
        let polygons = [
            (
                "solid.polygon",
                self.solid.as_ref().and_then(|t| t.get("polygon")),
            ),
            (
                "fluid.rigid_dam.polygon",
                self.fluid
                    .as_ref()
                    .and_then(|t| t.get("rigid_dam"))
                    .and_then(|d| d.get("polygon")),
            ),
        ];
        for (key, polygon) in polygons {
            let Some(vertices) = polygon.and_then(toml::Value::as_array) else {
                continue;
            };
            for (i, v) in vertices.iter().enumerate() {
                let xz: Vec<f64> = v
                    .as_array()
                    .map(|a| {
                        a.iter()
                            .filter_map(|c| {
                                c.as_float().or_else(|| c.as_integer().map(|i| i as f64))
                            })
                            .collect()
                    })
                    .unwrap_or_default();
                // A malformed vertex is the component's to refuse, with its own message.
                let &[x, z] = xz.as_slice() else { continue };
                let inside =
                    x >= x0 - slack && x <= x1 + slack && z >= z0 - slack && z <= z1 + slack;
                if !inside {
                    return Err(CaseError::Invalid {
                        key: format!("{key}[{i}]"),
                        message: format!(
                            "the dam vertex ({x}, {z}) m lies outside the fluid grid ({extent}): the water would not see that part of the dam"
                        ),
                    });
                }
            }
        }
        Ok(())
    }
}

/// Checks that the case can take effect: what is typed right but would run to nothing.
impl Case {
    /// The cell counts of `[grid]` are whole numbers, by their key (serde would say
    /// "expected usize" with no key).
    fn validate_grid_counts(&self) -> Result<(), CaseError> {
        let Some(g) = self.grid.as_ref().and_then(toml::Value::as_table) else {
            return Ok(());
        };
        for key in ["nx", "ny", "nz"] {
            let Some(v) = g.get(key) else { continue };
            // 0 is refused below, with the grid's own message.
            let ok = v.as_integer().is_some_and(|n| n >= 0);
            if !ok {
                return Err(CaseError::Invalid {
                    key: format!("grid.{key}"),
                    message: format!("{v} must be a whole number of cells >= 1"),
                });
            }
        }
        Ok(())
    }

    /// The coupling step divides the run's span, is no longer than it, and the run's step
    /// counts are under [`MAX_SOLID_STEPS`] and [`MAX_FLUID_STEPS`].
    fn validate_steps(&self) -> Result<(), CaseError> {
        let c = &self.coupling;
        let span = self.case.end_time - self.case.start_time;
        let n = span / c.solid_dt;
        let bad = |message: String| {
            Err(CaseError::Invalid {
                key: "coupling.solid_dt".into(),
                message,
            })
        };
        if n > MAX_SOLID_STEPS {
            return bad(format!(
                "{} s makes {n:.3e} coupling steps over the run's {span} s, more than the {MAX_SOLID_STEPS:e} a run may take",
                number(c.solid_dt)
            ));
        }
        let fluid_steps = n * f64::from(c.ratio);
        if fluid_steps > MAX_FLUID_STEPS {
            return Err(CaseError::Invalid {
                key: "coupling.ratio".into(),
                message: format!(
                    "{} fluid steps per coupling step make {fluid_steps:.3e} fluid steps over the run, more than the {MAX_FLUID_STEPS:e} a run may take",
                    c.ratio
                ),
            });
        }
        if n < 1.0 - WHOLE_STEPS_SLACK {
            return bad(format!(
                "{} s is longer than the run's span, {span} s (case.end_time - case.start_time): not one step would fit",
                c.solid_dt
            ));
        }
        let whole = n.round();
        if (n - whole).abs() > WHOLE_STEPS_SLACK {
            let k = n.ceil();
            return bad(format!(
                "{} s does not divide the run's span, {span} s ({n:.4} steps): the last step would end after case.end_time; take the span over a whole number of steps, e.g. {} s ({k} steps)",
                c.solid_dt,
                span / k
            ));
        }
        Ok(())
    }

    /// Every sensor has a name of its own (the time series and summaries are by name).
    fn validate_sensor_names(&self) -> Result<(), CaseError> {
        for (j, s) in self.sensors.iter().enumerate() {
            if let Some(i) = self.sensors[..j].iter().position(|o| o.name == s.name) {
                return Err(CaseError::Invalid {
                    key: format!("sensors[{j}].name"),
                    message: format!("`{}` is also the name of sensors[{i}]", s.name),
                });
            }
        }
        Ok(())
    }

    /// Every obstacle overlaps the fluid grid, together they leave water room, and an inflow
    /// of the hydrograph reaches the grid through the inlet on the upstream wall, not
    /// blocked by an obstacle.
    fn validate_obstacles_and_inlet(&self) -> Result<(), CaseError> {
        let Some([x0, x1, z0, z1]) = self.grid_box() else {
            return Ok(());
        };
        let Some(p) = self.grid_params() else {
            return Ok(());
        };
        let extent = format!("x {x0} .. {x1} m, z {z0} .. {z1} m");
        let num = |t: &toml::Table, k: &str| t.get(k).and_then(toml_number);
        let mut rects: Vec<[f64; 4]> = Vec::new();
        let list = self
            .obstacles
            .as_ref()
            .and_then(toml::Value::as_array)
            .cloned()
            .unwrap_or_default();
        for (i, o) in list.iter().enumerate() {
            // A malformed obstacle is the fluid's to refuse, with its own message.
            let Some(t) = o.as_table() else { continue };
            let (Some(a), Some(b), Some(c), Some(d)) = (
                num(t, "x_min"),
                num(t, "x_max"),
                num(t, "z_min"),
                num(t, "z_max"),
            ) else {
                continue;
            };
            let key = format!("obstacles[{i}]");
            if !(b > a && d > c) {
                return Err(CaseError::Invalid {
                    key,
                    message: format!("x_min {a} < x_max {b} and z_min {c} < z_max {d} needed"),
                });
            }
            if b <= x0 || a >= x1 || d <= z0 || c >= z1 {
                return Err(CaseError::Invalid {
                    key,
                    message: format!(
                        "x {a} .. {b} m, z {c} .. {d} m lies wholly outside the fluid grid ({extent}): it would block nothing"
                    ),
                });
            }
            rects.push([a, b, c, d]);
        }
        let (nx, nz) = (p.nx.max(1), p.nz.max(1));
        let (dx, dz) = ((x1 - x0) / nx as f64, (z1 - z0) / nz as f64);
        let solid = |x: f64, z: f64| {
            rects
                .iter()
                .any(|r| x >= r[0] && x <= r[1] && z >= r[2] && z <= r[3])
        };
        // Cell centres, as the fluid rasterises (a grid of more than 1e8 cells is not
        // scanned: the fluid would not run it here anyway).
        if !rects.is_empty() && (nx as f64) * (nz as f64) <= 1e8 {
            let open = (0..nx).any(|i| {
                (0..nz).any(|k| !solid(x0 + (i as f64 + 0.5) * dx, z0 + (k as f64 + 0.5) * dz))
            });
            if !open {
                return Err(CaseError::Invalid {
                    key: "obstacles".into(),
                    message: format!(
                        "together they cover every cell of the fluid grid ({extent}): there is no room for water"
                    ),
                });
            }
        }
        // The inlet matters only when the hydrograph lets water in.
        let Some(fluid) = &self.fluid else {
            return Ok(());
        };
        let inflow = fluid
            .get("hydrograph")
            .and_then(toml::Value::as_array)
            .is_some_and(|rows| {
                rows.iter().any(|r| {
                    r.as_array()
                        .and_then(|r| r.get(1))
                        .and_then(toml_number)
                        .is_some_and(|q| q > 0.0)
                })
            });
        if !inflow {
            return Ok(());
        }
        // The fluid's default inlet: z 0 .. 0.30 m (Case A).
        let inlet = fluid.get("inlet").and_then(toml::Value::as_table);
        let (a, b) = match inlet {
            Some(t) => match (num(t, "z_min"), num(t, "z_max")) {
                (Some(a), Some(b)) => (a, b),
                _ => return Ok(()),
            },
            None => (0.0, 0.30),
        };
        let bad = |message: String| {
            Err(CaseError::Invalid {
                key: "fluid.inlet".into(),
                message,
            })
        };
        if b <= a {
            return bad(format!("z_min {a} < z_max {b} needed"));
        }
        if b <= z0 || a >= z1 {
            return bad(format!(
                "z {a} .. {b} m on the upstream wall lies outside the fluid grid (z {z0} .. {z1} m): the hydrograph's water would never enter"
            ));
        }
        let x_first = x0 + 0.5 * dx;
        let open = (0..nz)
            .map(|k| z0 + (k as f64 + 0.5) * dz)
            .filter(|&z| z >= a && z <= b)
            .any(|z| !solid(x_first, z));
        let covered = (0..nz)
            .map(|k| z0 + (k as f64 + 0.5) * dz)
            .any(|z| z >= a && z <= b);
        if covered && !open {
            return bad(format!(
                "every grid cell along the inlet (z {a} .. {b} m on the upstream wall x = {x0} m) lies inside an obstacle: the hydrograph's water would never enter"
            ));
        }
        Ok(())
    }
}

/// The first number of `value` that is NaN or infinite, by its dotted key (TOML has `nan`
/// and `inf`; JSON, which carries the parameters to the components, has neither and would
/// turn them into null).
fn non_finite_key(value: &toml::Value, key: &str) -> Option<(String, f64)> {
    match value {
        toml::Value::Float(f) if !f.is_finite() => Some((key.to_string(), *f)),
        toml::Value::Table(t) => t.iter().find_map(|(k, v)| {
            let sub = if key.is_empty() {
                k.clone()
            } else {
                format!("{key}.{k}")
            };
            non_finite_key(v, &sub)
        }),
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, v)| non_finite_key(v, &format!("{key}[{i}]"))),
        _ => None,
    }
}

/// Read a case file, apply `--set key=value` overrides, validate.
pub fn load(path: &Path, overrides: &[String]) -> Result<Case, CaseError> {
    // A regular file of at most CASE_FILE_LIMIT bytes: a FIFO or /dev/zero is refused
    // before it is opened.
    let text = crate::bounded::read_text(path, crate::bounded::CASE_FILE_LIMIT, "case file")
        .map_err(CaseError::Read)?;
    parse(&text, path, overrides)
}

pub fn parse(text: &str, path: &Path, overrides: &[String]) -> Result<Case, CaseError> {
    let mut doc: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| CaseError::Parse {
            path: path.into(),
            message: e.to_string(),
        })?;
    for arg in overrides {
        apply_override(&mut doc, arg)?;
    }
    if let Some((key, v)) = doc.iter().find_map(|(k, v)| non_finite_key(v, k)) {
        return Err(CaseError::Invalid {
            key,
            message: format!("{v} is not a finite number"),
        });
    }
    let case: Case = toml::Value::Table(doc.clone())
        .try_into()
        .map_err(|e: toml::de::Error| CaseError::Parse {
            path: path.into(),
            message: with_suggestion(&e.to_string()),
        })?;
    case.validate()?;
    Ok(case)
}

/// serde says "unknown field `x`, expected one of `a`, `b`": add the nearest one.
pub fn with_suggestion(message: &str) -> String {
    let Some(rest) = message.split("unknown field `").nth(1) else {
        return message.to_string();
    };
    let Some((field, tail)) = rest.split_once('`') else {
        return message.to_string();
    };
    let expected: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
    match schemas::nearest(field, &expected) {
        Some(n) => format!("{message} (did you mean `{n}`?)"),
        None => message.to_string(),
    }
}

/// `a.b.c=VALUE`, VALUE in TOML (a bare word is taken as a string).
pub fn apply_override(doc: &mut toml::Table, arg: &str) -> Result<(), CaseError> {
    let err = |message: String| CaseError::Override {
        arg: arg.into(),
        message,
    };
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| err("expected KEY=VALUE".into()))?;
    let key = key.trim();
    let value: toml::Value = match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.trim().into()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(err(format!("`{key}` is not a dotted key")));
    }
    let mut table = doc;
    for part in &parts[..parts.len() - 1] {
        let entry = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
        table = entry
            .as_table_mut()
            .ok_or_else(|| err(format!("`{part}` is not a table")))?;
    }
    let last = parts[parts.len() - 1];
    // A value of another kind than the case's own at this key is a mistake the component
    // would refuse without naming the key (`fluid.cfl="0.4"`: "invalid type: string").
    if let Some(old) = table.get(last) {
        let (was, is) = (kind(old), kind(&value));
        if was != is {
            return Err(err(format!(
                "`{key}` is {was} in the case ({}), and this value is {is}",
                shown(old)
            )));
        }
    }
    table.insert(last.to_string(), value);
    Ok(())
}

/// A TOML value's kind, in words (an integer and a float are both numbers).
fn kind(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) | toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "an array",
        toml::Value::Table(_) => "a table",
    }
}

/// A number for a message: 1e-300 in full would be 300 digits.
fn number(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A value for a message, cut to 60 characters.
fn shown(v: &toml::Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 60 {
        format!("{}...", s.chars().take(60).collect::<String>())
    } else {
        s
    }
}

/// A TOML number as f64 (an integer too: `nx = 100` and `cfl = 1` are numbers).
pub fn toml_number(v: &toml::Value) -> Option<f64> {
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fluid alone, with no data moved (the default connections need all three roles).
    const MINIMAL: &str = r#"
connections = []
[case]
name = "t"
end_time = 1.0
[fluid]
a = 1.0
"#;

    #[test]
    fn typo_in_a_case_key_names_the_nearest_one() {
        let text = MINIMAL.replace("[fluid]", "[coupling]\nsolid_dtt = 0.1\n[fluid]");
        let e = parse(&text, Path::new("t.toml"), &[])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("solid_dtt") && e.contains("did you mean `solid_dt`"),
            "{e}"
        );
    }

    #[test]
    fn impossible_value_names_the_key() {
        let e = parse(MINIMAL, Path::new("t.toml"), &["coupling.ratio=0".into()]).unwrap_err();
        assert!(e.to_string().contains("coupling.ratio"), "{e}");
        let e = parse(MINIMAL, Path::new("t.toml"), &["case.end_time=-1".into()]).unwrap_err();
        assert!(e.to_string().contains("case.end_time"), "{e}");
        // A growth below 1 would call every body with the least motion unsteady.
        let e = parse(
            MINIMAL,
            Path::new("t.toml"),
            &["steady.kinetic_energy_growth=0.9".into()],
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("steady.kinetic_energy_growth"),
            "{e}"
        );
        let e = parse(
            MINIMAL,
            Path::new("t.toml"),
            &["steady.kinetic_energy_j=-1e-6".into()],
        )
        .unwrap_err();
        assert!(e.to_string().contains("steady.kinetic_energy_j"), "{e}");
    }

    #[test]
    fn set_overrides_dotted_keys_with_toml_values() {
        let case = parse(
            MINIMAL,
            Path::new("t.toml"),
            &[
                "coupling.ratio=4".into(),
                "fluid.a=2.5".into(),
                "fluid.law=\"ergun\"".into(),
                "fluid.b=word".into(),
            ],
        )
        .unwrap();
        assert_eq!(case.coupling.ratio, 4);
        let p = case.params("fluid");
        assert_eq!(p["a"], 2.5);
        assert_eq!(p["law"], "ergun");
        assert_eq!(p["b"], "word");
    }

    #[test]
    fn connection_to_a_missing_role_is_an_error() {
        let text = MINIMAL.replace("connections = []", "");
        let e = parse(&text, Path::new("t.toml"), &[]).unwrap_err();
        assert!(e.to_string().contains("role `solid`"), "{e}");
    }

    #[test]
    fn unknown_component_role_suggests() {
        let text = format!("{MINIMAL}\n[components.flud]\nattach = true\n");
        let e = parse(&text, Path::new("t.toml"), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("did you mean `fluid`"), "{e}");
    }

    #[test]
    fn a_3d_case_sends_the_sensor_lines_and_moves_tetrahedra() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/a1_3d.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let case = parse(&text, &path, &[]).unwrap();
        assert_eq!(case.dimension(), 3);
        assert_eq!(case.grid3().unwrap().cells, [163, 62, 40]);
        assert!(case.grid2().is_none());
        let sensors = &case.params(FLUID)["sensors"];
        assert_eq!(sensors.as_array().unwrap().len(), 48);
        assert_eq!(sensors[16]["y"], 1.23);
        let moved: Vec<String> = case.connections().iter().map(|c| c.to.clone()).collect();
        assert!(
            moved.contains(&"mapper.solid_tetrahedra".to_string()),
            "{moved:?}"
        );
        assert!(!moved.iter().any(|m| m.contains("triangles")), "{moved:?}");
        let a1 = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/a1.toml");
        let case2 = parse(&std::fs::read_to_string(&a1).unwrap(), &a1, &[]).unwrap();
        assert_eq!(case2.dimension(), 2);
        assert!(case2.params(FLUID)["sensors"][0].get("y").is_none());
        let err = |set: &[&str]| {
            let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
            parse(&text, &path, &set).unwrap_err().to_string()
        };
        let off = text.replacen("y = 0.04\n", "y = 3.0\n", 1);
        let e = parse(&off, &path, &[]).unwrap_err().to_string();
        assert!(e.contains("sensors[0].y") && e.contains("outside"), "{e}");
        let none = text.replacen("y = 0.04\n", "", 1);
        let e = parse(&none, &path, &[]).unwrap_err().to_string();
        assert!(
            e.contains("sensors[0].y") && e.contains("needs a `y`"),
            "{e}"
        );
        let e = err(&["solid.extrusion.y_max=2.6"]);
        assert!(e.contains("solid.extrusion.y_max"), "{e}");
        let e = err(&["grid.ny=0"]);
        assert!(e.contains("grid") && e.contains("at least 1 cell"), "{e}");
        let no_y = text.replace("y_min = 0.0\ny_max = 2.46\n", "");
        let e = parse(&no_y, &path, &[]).unwrap_err().to_string();
        assert!(e.contains("`y_min` is missing"), "{e}");
    }
}
