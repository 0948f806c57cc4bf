//! `orchestrator study`: one case swept over one parameter. The parameter is a dotted case
//! key (anything `--set` takes) or a named parameter that sets the keys that must move
//! together. Every value is checked before the first run.

use crate::case::toml_number;
use crate::case::{self, Case};
use crate::table::RunRow;
use plotters::prelude::*;
use schemas::roles::{FLUID, MAPPER, SOLID};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("unknown parameter `{name}`{hint}: the named parameters are porosity, d50, phi, m, resolution; any other must be a dotted case key such as fluid.cfl")]
    UnknownParameter { name: String, hint: String },
    #[error("--values: `{value}` is not a number, and {param} takes numbers ({range})")]
    NotANumber {
        param: String,
        value: String,
        range: &'static str,
    },
    #[error("--values: {param} = {value} is out of range: {range}")]
    OutOfRange {
        param: String,
        value: String,
        range: &'static str,
    },
    #[error("--values is empty")]
    NoValues,
    #[error("--values: `{0}` is given twice")]
    Duplicate(String),
    #[error("{param} = {value}: {message}")]
    NotApplicable {
        param: String,
        value: String,
        message: String,
    },
    #[error("{param} = {value}: {cause}")]
    Case {
        param: String,
        value: String,
        cause: case::CaseError,
    },
    #[error("{param} = {value}: the `{role}` component refuses its parameters: {message}")]
    Component {
        param: String,
        value: String,
        role: String,
        message: String,
    },
    #[error("{param} = {value}: {message}")]
    Check {
        param: String,
        value: String,
        message: String,
    },
    #[error("writing {path}: {message}")]
    Write { path: PathBuf, message: String },
}

/// A parameter that sets several case keys consistently.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Named {
    /// n of the rockfill: `mapper.solid_porosity`, `solid.material.porosity`, and the fluid's
    /// `rigid_dam.porosity` when the fluid section has a rigid dam.
    Porosity,
    /// D50 of the Ergun law \[m\]: `fluid.resistance.d50`.
    D50,
    /// phi' \[degree\]: `solid.material.friction_angle_deg`.
    Phi,
    /// The regularisation m \[s\]: `solid.material.m`.
    M,
    /// The fluid cell size dx \[m\]: `grid.nx`, `grid.nz` from the grid's extent, and
    /// `solid.target_triangles` scaled by (0.02 / dx)^2 (the cases' 2 cm reference).
    Resolution,
}

pub const NAMED: [(&str, Named); 5] = [
    ("porosity", Named::Porosity),
    ("d50", Named::D50),
    ("phi", Named::Phi),
    ("m", Named::M),
    ("resolution", Named::Resolution),
];

/// The cell size the case files' `target_triangles` go with \[m\] (2 cm cells, docs/CASES.md).
pub const REFERENCE_CELL_M: f64 = 0.02;

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Parameter {
    Named(Named),
    /// A dotted case key, `section.key...`.
    Key(String),
}

impl Parameter {
    pub fn parse(name: &str) -> Result<Self, StudyError> {
        if let Some((_, n)) = NAMED.iter().find(|(s, _)| *s == name) {
            return Ok(Parameter::Named(*n));
        }
        let dotted = name.contains('.')
            && name
                .split('.')
                .all(|p| !p.is_empty() && p.chars().all(|c| c.is_alphanumeric() || c == '_'));
        if dotted {
            return Ok(Parameter::Key(name.to_string()));
        }
        let names: Vec<&str> = NAMED.iter().map(|(s, _)| *s).collect();
        Err(StudyError::UnknownParameter {
            name: name.into(),
            hint: schemas::nearest(name, &names)
                .map(|n| format!(" (did you mean `{n}`?)"))
                .unwrap_or_default(),
        })
    }

    /// How it is written in folder names and tables.
    pub fn label(&self) -> String {
        match self {
            Parameter::Named(n) => NAMED
                .iter()
                .find(|(_, m)| m == n)
                .map(|(s, _)| s.to_string())
                .unwrap_or_default(),
            Parameter::Key(k) => k.clone(),
        }
    }

    fn range(&self) -> &'static str {
        match self {
            Parameter::Named(Named::Porosity) => "0 < n < 1",
            Parameter::Named(Named::D50) => "D50 > 0 m",
            Parameter::Named(Named::Phi) => "0 < phi' < 90 degrees",
            Parameter::Named(Named::M) => "m > 0 s",
            Parameter::Named(Named::Resolution) => "cell size > 0 m",
            Parameter::Key(_) => "a TOML value",
        }
    }
}

/// A named parameter's value: a finite number in its range.
pub fn parse_value(param: &Parameter, raw: &str) -> Result<f64, StudyError> {
    let v: f64 = raw.trim().parse().map_err(|_| StudyError::NotANumber {
        param: param.label(),
        value: raw.into(),
        range: param.range(),
    })?;
    let ok = v.is_finite()
        && match param {
            Parameter::Named(Named::Porosity) => v > 0.0 && v < 1.0,
            Parameter::Named(Named::Phi) => v > 0.0 && v < 90.0,
            _ => v > 0.0,
        };
    if !ok {
        return Err(StudyError::OutOfRange {
            param: param.label(),
            value: raw.into(),
            range: param.range(),
        });
    }
    Ok(v)
}

/// `--values A,B,C`: the values, trimmed, none empty or repeated.
pub fn split_values(raw: &str) -> Result<Vec<String>, StudyError> {
    let values: Vec<String> = raw
        .split(',')
        .map(|v| v.trim().to_string())
        .filter(|v| !v.is_empty())
        .collect();
    if values.is_empty() {
        return Err(StudyError::NoValues);
    }
    for (i, v) in values.iter().enumerate() {
        if values[..i].contains(v) {
            return Err(StudyError::Duplicate(v.clone()));
        }
    }
    Ok(values)
}

fn float(v: f64) -> toml::Value {
    toml::Value::Float(v)
}

fn section_has(case: &Case, path: &[&str]) -> bool {
    let Some(first) = (match path.first() {
        Some(&FLUID) => case.fluid.as_ref(),
        Some(&SOLID) => case.solid.as_ref(),
        Some(&MAPPER) => case.mapper.as_ref(),
        _ => None,
    }) else {
        return false;
    };
    let mut table = first;
    for (i, p) in path[1..].iter().enumerate() {
        match table.get(*p) {
            Some(toml::Value::Table(t)) => table = t,
            Some(_) => return i + 2 == path.len(),
            None => return false,
        }
    }
    true
}

/// The case keys and values one value of a named parameter sets, for `case` (the case as
/// loaded with the user's own `--set`s).
pub fn expand(named: Named, value: f64, case: &Case) -> Result<Vec<(String, toml::Value)>, String> {
    let mut keys = Vec::new();
    match named {
        Named::Porosity => {
            if case.mapper.is_some() {
                keys.push(("mapper.solid_porosity".to_string(), float(value)));
            }
            if case.solid.is_some() {
                keys.push(("solid.material.porosity".to_string(), float(value)));
            }
            if section_has(case, &[FLUID, "rigid_dam"]) {
                keys.push(("fluid.rigid_dam.porosity".to_string(), float(value)));
            }
            if keys.is_empty() {
                return Err(
                    "the case has no mapper, solid or fluid.rigid_dam to give a porosity".into(),
                );
            }
        }
        Named::D50 => {
            let law = case
                .fluid
                .as_ref()
                .and_then(|f| f.get("resistance"))
                .and_then(|r| r.get("law"))
                .and_then(|l| l.as_str());
            match law {
                Some("ergun") => {}
                // The fluid's default resistance is Ergun; name the law with D50.
                None => keys.push((
                    "fluid.resistance.law".to_string(),
                    toml::Value::String("ergun".into()),
                )),
                Some(other) => {
                    return Err(format!(
                    "D50 enters the Ergun law, and the case's fluid.resistance.law is \"{other}\""
                ))
                }
            }
            keys.push(("fluid.resistance.d50".to_string(), float(value)));
        }
        Named::Phi => {
            keys.push((
                "solid.material.friction_angle_deg".to_string(),
                float(value),
            ));
        }
        Named::M => keys.push(("solid.material.m".to_string(), float(value))),
        Named::Resolution => {
            let grid = case
                .grid
                .as_ref()
                .and_then(|g| g.as_table())
                .ok_or("the case has no [grid]")?;
            let get = |k: &str| {
                grid.get(k)
                    .and_then(toml_number)
                    .ok_or(format!("grid.{k} is missing or not a number"))
            };
            let (x0, x1, z0, z1) = (get("x_min")?, get("x_max")?, get("z_min")?, get("z_max")?);
            let nx = ((x1 - x0) / value).round();
            let nz = ((z1 - z0) / value).round();
            if nx < 1.0 || nz < 1.0 {
                return Err(format!(
                    "cells of {value} m do not fit the grid ({} x {} m)",
                    x1 - x0,
                    z1 - z0
                ));
            }
            keys.push(("grid.nx".to_string(), toml::Value::Integer(nx as i64)));
            keys.push(("grid.nz".to_string(), toml::Value::Integer(nz as i64)));
            if let Some(solid) = &case.solid {
                let scale = REFERENCE_CELL_M / value;
                if let Some(t) = solid.get("target_triangles").and_then(toml_number) {
                    let n = (t * scale * scale).round();
                    if n < 1.0 {
                        return Err(format!("solid.target_triangles {t} scales to {n}"));
                    }
                    keys.push((
                        "solid.target_triangles".to_string(),
                        toml::Value::Integer(n as i64),
                    ));
                } else if let Some(h) = solid.get("element_size").and_then(toml_number) {
                    keys.push(("solid.element_size".to_string(), float(h / scale)));
                } else {
                    return Err(
                        "the solid section has neither target_triangles nor element_size to scale"
                            .into(),
                    );
                }
            }
        }
    }
    Ok(keys)
}

/// One run of a study.
pub struct StudyRun {
    /// The value as given.
    pub value: String,
    /// The `--set`s of this run after the user's own, as `key=value`.
    pub sets: Vec<String>,
    pub case: Case,
    pub out_dir: PathBuf,
}

/// `ROOT/study_<case>_<param>`.
pub fn study_dir(root: &Path, case_name: &str, param: &Parameter) -> PathBuf {
    root.join(format!("study_{case_name}_{}", param.label()))
}

/// A value as a folder-name piece.
fn dir_piece(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c == '/' || c == '\\' || c.is_whitespace() {
                '_'
            } else {
                c
            }
        })
        .collect()
}

/// Every run of the study, each case loaded and checked by the orchestrator before anything
/// runs (the components check their parameters in [`check_components`]).
pub fn plan(
    path: &Path,
    param: &Parameter,
    values: &[String],
    user_sets: &[String],
    root: &Path,
) -> Result<(PathBuf, Vec<StudyRun>), StudyError> {
    let base = case::load(path, user_sets).map_err(|cause| StudyError::Case {
        param: param.label(),
        value: "(the case itself)".into(),
        cause,
    })?;
    let dir = study_dir(root, &base.case.name, param);
    let mut runs = Vec::new();
    for value in values {
        let sets: Vec<String> = match param {
            Parameter::Named(n) => {
                let v = parse_value(param, value)?;
                expand(*n, v, &base)
                    .map_err(|message| StudyError::NotApplicable {
                        param: param.label(),
                        value: value.clone(),
                        message,
                    })?
                    .into_iter()
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect()
            }
            Parameter::Key(k) => vec![format!("{k}={value}")],
        };
        let mut all = user_sets.to_vec();
        all.extend(sets.iter().cloned());
        let case = case::load(path, &all).map_err(|cause| StudyError::Case {
            param: param.label(),
            value: value.clone(),
            cause,
        })?;
        runs.push(StudyRun {
            value: value.clone(),
            sets,
            out_dir: dir.join(format!("{}={}", param.label(), dir_piece(value))),
            case,
        });
    }
    Ok((dir, runs))
}

/// Have the components of every run check their parameters (an `instantiate` over the
/// contract, [`crate::param_check`]), so that a value a component refuses stops the study
/// before anything runs. `path` is the case file (its folder resolves relative commands).
pub fn check_components(
    path: &Path,
    param: &Parameter,
    runs: &[StudyRun],
) -> Result<(), StudyError> {
    let case_dir = crate::session::case_dir(path);
    for run in runs {
        crate::param_check::check_parameters(&run.case, &case_dir).map_err(|e| match e {
            crate::param_check::ParamCheckError::Refused { role, message } => {
                StudyError::Component {
                    param: param.label(),
                    value: run.value.clone(),
                    role,
                    message,
                }
            }
            other => StudyError::Check {
                param: param.label(),
                value: run.value.clone(),
                message: other.to_string(),
            },
        })?;
    }
    Ok(())
}

/// study.svg: B and the heads at the table sensors against the parameter. The x axis is the
/// value when every value is a number, else the run's position in `--values`.
pub fn write_plot(
    path: &Path,
    case_name: &str,
    param: &str,
    values: &[String],
    rows: &[RunRow],
) -> Result<(), StudyError> {
    // plotters' ab_glyph text needs its font registered.
    crate::fonts::register_fonts();
    let err = |e: String| StudyError::Write {
        path: path.to_path_buf(),
        message: e,
    };
    let numeric: Option<Vec<f64>> = values.iter().map(|v| v.trim().parse().ok()).collect();
    let (xs, x_desc) = match numeric {
        Some(x) => (x, param.to_string()),
        None => (
            (0..values.len()).map(|i| i as f64).collect(),
            format!("run: {} = {}", param, values.join(", ")),
        ),
    };
    let mut series: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    let b: Vec<(f64, f64)> = xs
        .iter()
        .zip(rows)
        .filter_map(|(x, r)| r.advance_of_failure_m.map(|b| (*x, b)))
        .collect();
    if !b.is_empty() {
        series.push(("B".into(), b));
    }
    for s in crate::table::sensor_columns(rows) {
        let pts: Vec<(f64, f64)> = xs
            .iter()
            .zip(rows)
            .filter_map(|(x, r)| r.head(&s).flatten().map(|h| (*x, h)))
            .collect();
        if !pts.is_empty() {
            series.push((format!("head at {s}"), pts));
        }
    }
    let range = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        if lo > hi {
            (0.0, 1.0)
        } else {
            let pad = ((hi - lo) * 0.08).max(1e-3 * hi.abs().max(1.0));
            (lo - pad, hi + pad)
        }
    };
    let (x0, x1) = range(&mut xs.iter().copied());
    let (y0, y1) = range(
        &mut series
            .iter()
            .flat_map(|(_, p)| p.iter().map(|q| q.1))
            .chain([0.0]),
    );
    let root = SVGBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{case_name}: B and bottom pressure heads against {param}"),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("[m]")
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for (k, (name, pts)) in series.into_iter().enumerate() {
        let colour = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        chart
            .draw_series(pts.iter().map(|p| Circle::new(*p, 3, colour.filled())))
            .map_err(|e| err(e.to_string()))?;
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn a1() -> Case {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/a1.toml");
        case::load(&path, &[]).unwrap()
    }

    fn b1a() -> Case {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/b1a.toml");
        case::load(&path, &[]).unwrap()
    }

    fn sets(keys: Vec<(String, toml::Value)>) -> Vec<String> {
        keys.into_iter().map(|(k, v)| format!("{k}={v}")).collect()
    }

    #[test]
    fn porosity_sets_the_mapper_and_the_solid_together() {
        let keys = expand(Named::Porosity, 0.38, &a1()).unwrap();
        assert_eq!(
            sets(keys),
            vec!["mapper.solid_porosity=0.38", "solid.material.porosity=0.38"]
        );
        // A fluid with its own rigid dam gets it too.
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/a1.toml");
        let c = case::load(
            &path,
            &["fluid.rigid_dam={polygon=[[0.0,0.0],[1.0,0.0],[0.0,1.0]], porosity=0.41}".into()],
        )
        .unwrap();
        let keys = sets(expand(Named::Porosity, 0.45, &c).unwrap());
        assert_eq!(keys.last().unwrap(), "fluid.rigid_dam.porosity=0.45");
        assert_eq!(keys.len(), 3);
    }

    #[test]
    fn resolution_computes_cells_from_the_extent_and_scales_the_triangles() {
        // Case A: 6.5 m x 1.6 m; 5 cm cells: 130 x 32; 3400 (0.02/0.05)^2 = 544 triangles.
        assert_eq!(
            sets(expand(Named::Resolution, 0.05, &a1()).unwrap()),
            vec!["grid.nx=130", "grid.nz=32", "solid.target_triangles=544"]
        );
        // 1 cm: 650 x 160, 13600 triangles.
        assert_eq!(
            sets(expand(Named::Resolution, 0.01, &a1()).unwrap()),
            vec!["grid.nx=650", "grid.nz=160", "solid.target_triangles=13600"]
        );
        // Case B: 4.6 m x 1.5 m at 3 cm: 153.3 -> 153, 50; 8000 (2/3)^2 = 3555.6 -> 3556.
        assert_eq!(
            sets(expand(Named::Resolution, 0.03, &b1a()).unwrap()),
            vec!["grid.nx=153", "grid.nz=50", "solid.target_triangles=3556"]
        );
        assert!(expand(Named::Resolution, 5.0, &a1())
            .unwrap_err()
            .contains("do not fit"));
    }

    #[test]
    fn d50_phi_and_m_set_their_keys() {
        assert_eq!(
            sets(expand(Named::D50, 0.02, &a1()).unwrap()),
            vec!["fluid.resistance.d50=0.02"]
        );
        assert_eq!(
            sets(expand(Named::Phi, 38.0, &a1()).unwrap()),
            vec!["solid.material.friction_angle_deg=38.0"]
        );
        assert_eq!(
            sets(expand(Named::M, 1000.0, &a1()).unwrap()),
            vec!["solid.material.m=1000.0"]
        );
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/a1.toml");
        let quadratic = case::load(
            &path,
            &["fluid.resistance={law=\"quadratic\", alpha=1.0, beta=1.0}".into()],
        )
        .unwrap();
        assert!(expand(Named::D50, 0.02, &quadratic)
            .unwrap_err()
            .contains("quadratic"));
    }

    #[test]
    fn unknown_parameters_and_bad_values_are_named() {
        let e = Parameter::parse("porosty").unwrap_err().to_string();
        assert!(
            e.contains("`porosty`") && e.contains("did you mean `porosity`"),
            "{e}"
        );
        assert_eq!(
            Parameter::parse("fluid.cfl").unwrap(),
            Parameter::Key("fluid.cfl".into())
        );
        assert!(Parameter::parse("fluid.").is_err());
        let p = Parameter::parse("porosity").unwrap();
        let e = parse_value(&p, "0.4x").unwrap_err().to_string();
        assert!(e.contains("`0.4x`") && e.contains("porosity"), "{e}");
        let e = parse_value(&p, "1.2").unwrap_err().to_string();
        assert!(e.contains("out of range") && e.contains("1.2"), "{e}");
        assert_eq!(parse_value(&p, " 0.38 ").unwrap(), 0.38);
        assert!(matches!(
            split_values("0.3,,0.3"),
            Err(StudyError::Duplicate(_))
        ));
        assert_eq!(split_values("1, 2").unwrap(), vec!["1", "2"]);
    }

    #[test]
    fn plan_refuses_a_value_before_any_run_and_names_it() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/a1.toml");
        let root = Path::new("/nonexistent-root");
        let p = Parameter::parse("porosity").unwrap();
        let e = plan(&path, &p, &["0.4".into(), "zero".into()], &[], root)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("`zero`"), "{e}");
        // A key of a component's section is the component's to check (check_components).
        let p = Parameter::parse("fluid.cfl").unwrap();
        let (dir, runs) = plan(&path, &p, &["0.3".into(), "0.2".into()], &[], root).unwrap();
        assert_eq!(dir, root.join("study_a1_fluid.cfl"));
        assert_eq!(
            runs[1].out_dir,
            root.join("study_a1_fluid.cfl/fluid.cfl=0.2")
        );
        assert_eq!(runs[1].case.params("fluid")["cfl"], 0.2);
    }
}
