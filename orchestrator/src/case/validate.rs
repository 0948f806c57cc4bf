//! The checks of a case's values, each error naming its key: numbers in range, a grid, a
//! dam, sensors and obstacles that agree with each other, a step that divides the run, and
//! roles and components that exist.

use super::error::CaseError;
use super::params::ROLES;
use super::schema::{toml_number, Case};
use schemas::roles::{FLUID, INFLOW};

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

impl Case {
    pub(super) fn validate(&self) -> Result<(), CaseError> {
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
        self.validate_inflow()?;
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

/// A number for a message: 1e-300 in full would be 300 digits.
fn number(v: f64) -> String {
    if v != 0.0 && !(1e-4..1e9).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl Case {
    /// The optional inflow role: a component of the user's (this project has none), and
    /// the discharge from it or from `fluid.hydrograph`, not both.
    fn validate_inflow(&self) -> Result<(), CaseError> {
        let bad = |key: &str, message: &str| {
            Err(CaseError::Invalid {
                key: key.into(),
                message: message.into(),
            })
        };
        let Some(launch) = self.components.get(INFLOW) else {
            if self.inflow.is_some() {
                return bad(
                    INFLOW,
                    "this project has no inflow component: name one in [components.inflow] \
                     (`fmu` or `command`)",
                );
            }
            return Ok(());
        };
        if launch.fmu.is_none() && launch.command.is_none() && !launch.attach {
            return bad(
                "components.inflow",
                "this project has no inflow component: give `fmu`, `command` or `attach`",
            );
        }
        if self
            .fluid
            .as_ref()
            .is_some_and(|f| f.contains_key("hydrograph"))
        {
            return bad(
                "fluid.hydrograph",
                "the discharge comes from [components.inflow]: remove the hydrograph, or the \
                 inflow component",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::case::parse;
    use crate::case::tests::MINIMAL;
    use std::path::Path;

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
}
