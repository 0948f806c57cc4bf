//! The solid's parameters as a case file gives them (`instantiate`), their defaults and
//! checks, and the body they build ([`body_from_params`]).

use crate::body::{Body, BodyConfig, DragExchange, Rect};
use crate::fem::Numerics;
use crate::mesh::{self, polygon_area};
use crate::rheology::Rheology;
use schemas::ModelError;
use serde::Deserialize;

/// Which rockfill model the case asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    #[default]
    Pfem,
    Rigid,
}

/// Material of the rockfill (docs/MODEL.md sections 2 and 5).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialParams {
    /// Dry bulk density rho_s [kg/m3].
    #[serde(default = "d_density")]
    pub density: f64,
    /// Porosity n \[1\].
    #[serde(default = "d_porosity")]
    pub porosity: f64,
    /// Internal friction angle phi' \[degrees\].
    #[serde(default = "d_phi")]
    pub friction_angle_deg: f64,
    /// Fluidised viscosity mu_s [Pa s].
    #[serde(default = "d_mu_s")]
    pub mu_s: f64,
    /// Papanastasiou regularisation m \[s\].
    #[serde(default = "d_m")]
    pub m: f64,
    /// The slope of the yield stress tau_0 = p'_s k: `tan_phi` (docs/MODEL.md, k = tan(phi'),
    /// default) or `sin_phi` (k = sin(phi')). The flow is incompressible and non-dilatant,
    /// so on a slip plane the yield condition acts as a Coulomb friction coefficient k: with
    /// `tan_phi` the body slides on its slip planes at phi' (the infinite slope's factor of
    /// safety is tan(phi') / tan(beta)), with `sin_phi` at atan(sin(phi')).
    #[serde(default)]
    pub yield_slope: YieldSlope,
    /// Cohesion c \[Pa\] added to the yield stress, tau_0 = p'_s k + c. docs/MODEL.md's rockfill is
    /// cohesionless (0, the default); a small c stands for the interlocking of the stones at
    /// the face, which a continuum without a length scale does not have.
    #[serde(default)]
    pub cohesion: f64,
    /// A friction angle that falls with the normal stress (see
    /// [`crate::material_laws::BartonKjaernsliParams`]); none: `friction_angle_deg`.
    #[serde(default)]
    pub barton_kjaernsli: Option<crate::material_laws::BartonKjaernsliParams>,
    /// The mu(I) rate-dependent friction of the flowing rockfill (see
    /// [`crate::material_laws::MuIParams`]); none: the constant `mu_s` alone.
    #[serde(default)]
    pub mu_i: Option<crate::material_laws::MuIParams>,
}

/// See [`MaterialParams::yield_slope`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum YieldSlope {
    #[default]
    TanPhi,
    SinPhi,
}

fn d_density() -> f64 {
    1490.0
}
fn d_porosity() -> f64 {
    0.41
}
fn d_phi() -> f64 {
    41.0
}
fn d_mu_s() -> f64 {
    50.0
}
fn d_m() -> f64 {
    1.0e4
}
fn d_fluid_density() -> f64 {
    1000.0
}
fn d_gravity() -> f64 {
    9.81
}
fn d_threshold() -> f64 {
    0.03
}
fn d_vtk_every() -> u64 {
    10
}

impl Default for MaterialParams {
    fn default() -> Self {
        MaterialParams {
            density: d_density(),
            porosity: d_porosity(),
            friction_angle_deg: d_phi(),
            mu_s: d_mu_s(),
            m: d_m(),
            yield_slope: YieldSlope::TanPhi,
            cohesion: 0.0,
            barton_kjaernsli: None,
            mu_i: None,
        }
    }
}

/// The component's section of the case.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolidParams {
    #[serde(default)]
    pub model: ModelKind,
    #[serde(default)]
    pub material: MaterialParams,
    /// Water density rho_f [kg/m3].
    #[serde(default = "d_fluid_density")]
    pub fluid_density: f64,
    /// g [m/s2], along -z.
    #[serde(default = "d_gravity")]
    pub gravity: f64,
    /// The dam section as a simple polygon of (x, z) vertices \[m\], either orientation.
    pub polygon: Vec<[f64; 2]>,
    /// Wanted number of triangles of the initial mesh (default 3,400, Case A's resolution).
    #[serde(default)]
    pub target_triangles: Option<usize>,
    /// Alternatively the element size h \[m\] (side of an equilateral triangle).
    #[serde(default)]
    pub element_size: Option<f64>,
    /// Height of the flume bottom \[m\].
    #[serde(default)]
    pub bottom_z: f64,
    /// Nodes leaving it are removed (default: the polygon's box widened by its size on each side).
    #[serde(default)]
    pub bounding_box: Option<Rect>,
    /// Displacement beyond which a node has failed \[m\] (docs/MODEL.md section 4).
    #[serde(default = "d_threshold")]
    pub failure_threshold: f64,
    /// The failed region that B measures starts within this distance of the initial toe
    /// \[m\]: failed nodes connected to a failed node this close to (x_toe, bottom_z).
    /// Default: a third of the body's height.
    #[serde(default)]
    pub failure_toe_radius: Option<f64>,
    /// x of the initial downstream toe \[m\] (default: the largest x of the polygon on the bottom).
    #[serde(default)]
    pub x_toe: Option<f64>,
    /// Shared: fixed impermeable obstacles (slip on their faces).
    #[serde(default)]
    pub obstacles: Vec<Rect>,
    /// A named set of modelling choices: `default` (docs/MODEL.md as decided) or
    /// `as_printed` (the source's printed form where it differs: `drag_exchange = "source"`).
    #[serde(default, deserialize_with = "formulation_by_name")]
    pub formulation: Formulation,
    /// The drag the solid receives (default: the formulation's, `momentum_consistent` for
    /// `default`); an explicit value that contradicts `formulation` is an error.
    #[serde(default, deserialize_with = "drag_exchange_by_name")]
    pub drag_exchange: Option<DragExchange>,
    /// The `[solid.numerics]` keys, straight into the solver's settings.
    #[serde(default)]
    pub numerics: Numerics,
    /// Directory for `.vtu` snapshots of the body (none: no VTK output); created if missing.
    #[serde(default)]
    pub vtk_dir: Option<String>,
    /// Write a snapshot every this many steps (and at the initial state).
    #[serde(default = "d_vtk_every")]
    pub vtk_every: u64,
    /// Shared pieces the orchestrator may inject; accepted and not used by the solid.
    #[serde(default)]
    pub grid: Option<serde_json::Value>,
    #[serde(default)]
    pub sensors: Option<serde_json::Value>,
    /// `{ y_min, y_max, layers }`: the section extruded across the flume, a 3D body (see
    /// [`Extrusion`]); none: the 2D body. Checked by [`extrusion_from_params`], which names
    /// each key (serde's messages would not say `extrusion.`).
    #[serde(default)]
    pub extrusion: Option<serde_json::Value>,
}

/// The most layers an extrusion may have: the 4 cm grid of the 2.46 m flume has 62, and
/// past a few hundred the tetrahedra are slivers across y for any section this solver meshes.
pub const MAX_LAYERS: usize = 1000;

/// The most tetrahedra of a 3D body (about 0.5 kB each with the rigid body's matrix).
pub const MAX_TETRAHEDRA: usize = 20_000_000;

/// The section extruded across the flume (docs/VARIABLES.md, "3D"): y from `y_min` to
/// `y_max` \[m\] in `layers` layers of prisms, three tetrahedra each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extrusion {
    pub y_min: f64,
    pub y_max: f64,
    pub layers: usize,
}

/// The checked `extrusion` of the parameters (none: a 2D body). Only the rigid model is 3D.
pub fn extrusion_from_params(p: &SolidParams) -> Result<Option<Extrusion>, ModelError> {
    let Some(v) = &p.extrusion else {
        return Ok(None);
    };
    let bad = |m: String| ModelError::BadParameter(m);
    let map = v.as_object().ok_or_else(|| {
        bad(format!(
            "`extrusion` must be a table {{ y_min, y_max, layers }}, got {v}"
        ))
    })?;
    if let Some(k) = map
        .keys()
        .find(|k| !["y_min", "y_max", "layers"].contains(&k.as_str()))
    {
        return Err(bad(format!(
            "`extrusion.{k}` is not a key of `extrusion` (y_min, y_max, layers)"
        )));
    }
    let number = |k: &str| -> Result<f64, ModelError> {
        let x = map
            .get(k)
            .ok_or_else(|| bad(format!("`extrusion.{k}` is missing")))?;
        match x.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(bad(format!(
                "`extrusion.{k}` must be a finite number [m], got {x}"
            ))),
        }
    };
    let (y_min, y_max) = (number("y_min")?, number("y_max")?);
    if !(y_max > y_min) {
        return Err(bad(format!(
            "`extrusion.y_max` ({y_max} m) must be greater than `extrusion.y_min` ({y_min} m)"
        )));
    }
    if !(y_max - y_min).is_finite() {
        return Err(bad(format!(
            "`extrusion.y_max` - `extrusion.y_min` overflows ({y_min:e} m to {y_max:e} m)"
        )));
    }
    let layers = map
        .get("layers")
        .ok_or_else(|| bad("`extrusion.layers` is missing".into()))?;
    let layers = match layers.as_u64() {
        Some(n) if (1..=MAX_LAYERS as u64).contains(&n) => n as usize,
        _ => {
            return Err(bad(format!(
                "`extrusion.layers` must be an integer in [1, {MAX_LAYERS}], got {layers}"
            )))
        }
    };
    if p.model != ModelKind::Rigid {
        return Err(bad(
            "`extrusion` with `model` = \"pfem\": the PFEM rockfill is 2D only; a 3D case holds the rockfill rigid (`model` = \"rigid\")".into(),
        ));
    }
    Ok(Some(Extrusion {
        y_min,
        y_max,
        layers,
    }))
}

/// See [`SolidParams::formulation`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Formulation {
    /// The decided defaults of docs/MODEL.md; every key may be set on its own.
    #[default]
    Default,
    /// The source's printed equations where they differ from the defaults: the solid
    /// receives D, not n D (`drag_exchange = "source"`). The printed shear rate
    /// sqrt(eps:eps / 2) is not part of it: docs/MODEL.md takes it as a misprint.
    AsPrinted,
}

impl Formulation {
    /// The drag exchange this formulation prescribes.
    pub fn drag_exchange(self) -> DragExchange {
        match self {
            Formulation::Default => DragExchange::MomentumConsistent,
            Formulation::AsPrinted => DragExchange::Source,
        }
    }
}

fn formulation_by_name<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Formulation, D::Error> {
    let name = String::deserialize(d)?;
    match name.as_str() {
        "default" => Ok(Formulation::Default),
        "as_printed" => Ok(Formulation::AsPrinted),
        other => Err(serde::de::Error::custom(format!(
            "`formulation` must be \"default\" or \"as_printed\", got {other:?}"
        ))),
    }
}

fn drag_exchange_by_name<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<Option<DragExchange>, D::Error> {
    let name = String::deserialize(d)?;
    match name.as_str() {
        "momentum_consistent" => Ok(Some(DragExchange::MomentumConsistent)),
        "source" => Ok(Some(DragExchange::Source)),
        other => Err(serde::de::Error::custom(format!(
            "`drag_exchange` must be \"momentum_consistent\" or \"source\", got {other:?}"
        ))),
    }
}

fn drag_exchange_name(d: DragExchange) -> &'static str {
    match d {
        DragExchange::MomentumConsistent => "momentum_consistent",
        DragExchange::Source => "source",
    }
}

/// The drag exchange of the parameters: the formulation's, or the explicit `drag_exchange`
/// when it agrees with the formulation (any value under `default`).
fn resolved_drag_exchange(p: &SolidParams) -> Result<DragExchange, ModelError> {
    let preset = p.formulation.drag_exchange();
    match (p.formulation, p.drag_exchange) {
        (_, None) => Ok(preset),
        (Formulation::Default, Some(explicit)) => Ok(explicit),
        (Formulation::AsPrinted, Some(explicit)) if explicit == preset => Ok(explicit),
        (Formulation::AsPrinted, Some(explicit)) => Err(ModelError::BadParameter(format!(
            "`drag_exchange` = \"{}\" contradicts `formulation` = \"as_printed\", which sets \"source\": give one of the two",
            drag_exchange_name(explicit)
        ))),
    }
}

fn positive(name: &str, v: f64) -> Result<(), ModelError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ModelError::BadParameter(format!(
            "`{name}` must be finite and > 0, got {v}"
        )))
    }
}

/// Build the body from validated parameters (also used by examples and tests).
pub fn body_from_params(p: &SolidParams) -> Result<Body, ModelError> {
    let m = &p.material;
    positive("material.density", m.density)?;
    positive("material.mu_s", m.mu_s)?;
    positive("material.m", m.m)?;
    positive("fluid_density", p.fluid_density)?;
    positive("gravity", p.gravity)?;
    positive("failure_threshold", p.failure_threshold)?;
    if let Some(r) = p.failure_toe_radius {
        positive("failure_toe_radius", r)?;
    }
    positive("numerics.alpha_shape", p.numerics.alpha_shape)?;
    positive("numerics.picard_tolerance", p.numerics.picard_tolerance)?;
    if !(m.porosity > 0.0 && m.porosity < 1.0) {
        return Err(ModelError::BadParameter(format!(
            "`material.porosity` must be in (0, 1), got {}",
            m.porosity
        )));
    }
    if !(m.friction_angle_deg >= 0.0 && m.friction_angle_deg < 90.0) {
        return Err(ModelError::BadParameter(format!(
            "`material.friction_angle_deg` must be in [0, 90), got {}",
            m.friction_angle_deg
        )));
    }
    if !(p.numerics.bossak_alpha <= 0.0 && p.numerics.bossak_alpha >= -1.0 / 3.0) {
        return Err(ModelError::BadParameter(format!(
            "`numerics.bossak_alpha` must be in [-1/3, 0], got {}",
            p.numerics.bossak_alpha
        )));
    }
    if !(m.cohesion.is_finite() && m.cohesion >= 0.0) {
        return Err(ModelError::BadParameter(format!(
            "`material.cohesion` must be finite and >= 0 Pa, got {}",
            m.cohesion
        )));
    }
    if p.numerics.picard_max_iterations == 0 {
        return Err(ModelError::BadParameter(
            "`numerics.picard_max_iterations` must be >= 1".into(),
        ));
    }
    let area = polygon_area(&p.polygon).abs();
    let target = match (p.target_triangles, p.element_size) {
        (Some(_), Some(_)) => {
            return Err(ModelError::BadParameter(
                "give either `target_triangles` or `element_size`, not both".into(),
            ))
        }
        (Some(n), None) if n >= 2 => n,
        (Some(n), None) => {
            return Err(ModelError::BadParameter(format!(
                "`target_triangles` must be >= 2, got {n}"
            )))
        }
        (None, Some(h)) => {
            positive("element_size", h)?;
            ((area / (3f64.sqrt() / 4.0 * h * h)).round() as usize).max(2)
        }
        (None, None) => 3400,
    };
    if target > 2_000_000 {
        return Err(ModelError::BadParameter(format!(
            "{target} triangles is more than this solver is meant for (2e6)"
        )));
    }
    let mesh = mesh::mesh_polygon(&p.polygon, target)
        .map_err(|e| ModelError::BadParameter(format!("`polygon`: {e}")))?;
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for v in &p.polygon {
        for c in 0..2 {
            lo[c] = lo[c].min(v[c]);
            hi[c] = hi[c].max(v[c]);
        }
    }
    let size = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let bounding_box = p.bounding_box.unwrap_or(Rect {
        x_min: lo[0] - size,
        x_max: hi[0] + size,
        z_min: p.bottom_z - 0.1 * size,
        z_max: hi[1] + size,
    });
    if !p.polygon.iter().all(|&v| bounding_box.contains(v)) {
        return Err(ModelError::BadParameter(
            "`bounding_box` does not contain the dam polygon".into(),
        ));
    }
    let tol = 1e-9 * size.max(1.0);
    let x_toe = match p.x_toe {
        Some(x) => x,
        None => p
            .polygon
            .iter()
            .filter(|v| (v[1] - p.bottom_z).abs() <= tol)
            .map(|v| v[0])
            .fold(f64::NEG_INFINITY, f64::max),
    };
    if !x_toe.is_finite() {
        return Err(ModelError::BadParameter(
            "no polygon vertex lies on the bottom: give `x_toe`".into(),
        ));
    }
    let config = BodyConfig {
        density: m.density,
        porosity: m.porosity,
        rheology: Rheology {
            fluidised_viscosity: m.mu_s,
            regularisation: m.m,
            tan_friction: match m.yield_slope {
                YieldSlope::TanPhi => m.friction_angle_deg.to_radians().tan(),
                YieldSlope::SinPhi => m.friction_angle_deg.to_radians().sin(),
            },
            cohesion: m.cohesion,
            laws: crate::material_laws::laws(
                m.barton_kjaernsli.as_ref(),
                m.mu_i.as_ref(),
                m.yield_slope == YieldSlope::SinPhi,
            )?,
        },
        fluid_density: p.fluid_density,
        gravity: p.gravity,
        drag_exchange: resolved_drag_exchange(p)?,
        bottom_z: p.bottom_z,
        obstacles: p.obstacles.clone(),
        bounding_box,
        alpha: p.numerics.alpha_shape,
        remesh_quality: p.numerics.remesh_quality,
        numerics: p.numerics,
        max_step_halvings: p.numerics.max_step_halvings,
        failure_threshold: p.failure_threshold,
        failure_toe_radius: p.failure_toe_radius,
        x_toe,
        area_correction: p.numerics.area_correction,
    };
    Body::new(mesh, config).map_err(|e| ModelError::BadParameter(e.to_string()))
}
