//! The infinite slope, as a tilted box, through the component's public API: a layer of
//! rockfill of thickness T on a rough (no-slip) base inclined at beta, long (L = 20 T)
//! between two slip walls, in a frame whose x runs down the slope and z normal to it.
//!
//! The frame is tilted by loading, not by geometry: the component's gravity acts along -z,
//! so it gets g cos(beta), and the down-slope part of the skeleton's weight, rho_s g
//! sin(beta), enters through the drag input, divided by the exchange factor n (the solid's
//! loads are linear in the drag, which it receives as n D). Far from the walls the layer is
//! then an infinite slope.
//!
//! Water: the seepage exit of docs/MODEL.md section 3, horizontal seepage leaving the face,
//! the phreatic surface on it. The equipotentials are vertical, so the head is the
//! elevation of the face above the point, the pressure is gamma_w times the vertical depth,
//! p = gamma_w (T - z) / cos(beta) in the tilted frame, and the fluid's drag is the
//! horizontal seepage force j = gamma_w tan(beta): D = gamma_w (sin beta, sin beta tan beta)
//! in the tilted frame. The skeleton's load is then gamma_sat sin(beta) down the slope and
//! (gamma_sub - gamma_w tan^2 beta) cos(beta) into it, so that the limit-equilibrium factor
//! of safety on a slope-parallel plane, with the friction coefficient mu, is
//!
//!     FS = ((gamma_sub - gamma_w tan^2 beta) / gamma_sat) mu / tan(beta)
//!
//! (dry: FS = mu / tan(beta)).
//!
//! The friction coefficient is the yield slope itself, mu = k (docs/MODEL.md section 2).
//! The law's flow is incompressible and non-dilatant and its deviatoric stress coaxial with
//! the strain rate; in the shear of an infinite slope that makes sigma_xx = sigma_zz, so the
//! Mohr circle's radius (the equivalent stress the yield condition limits) is the shear
//! stress on the slope-parallel planes and its centre p' the normal stress on them: the
//! yield condition there reads tau <= k sigma'_n. That is Davis's (1968) slip-plane
//! friction of a non-dilatant Mohr-Coulomb material, tan(phi*) = sin(phi_MC) with
//! sin(phi_MC) = k. The tests below read the model's own stress field and check it; the
//! Mohr-circle reading, mu = tan(asin(k)) (60.4 degrees at phi' = 41 under `tan_phi`),
//! overstates the model's factor of safety 1.39 to 3.7 times here.

use schemas::{Field, Location, Model, Value};
use serde_json::json;
use solid_node::SolidModel;

const RHO_S: f64 = 1490.0;
const RHO_F: f64 = 1000.0;
const N: f64 = 0.41;
const G: f64 = 9.81;
const THICKNESS: f64 = 0.2;
const LENGTH: f64 = 8.0;
/// Triangles of the layer: 0.2 m thick and 8 m long, elements about 5 cm across.
const TRIANGLES: usize = 1600;
const M: f64 = 1.0e4;
const DURATION: f64 = 20.0;
const DT: f64 = 0.1;
const FAILURE_THRESHOLD: f64 = 0.03;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Water {
    Dry,
    SeepageExit,
}

impl Water {
    /// The slope of each check: the dams' 1.5H:1V dry, and 3H:1V (the B1b and B1c
    /// downstream slope) with the seepage exit, where FS = 1 needs phi' = 38.8 degrees with
    /// mu = tan(phi') (at 1.5H:1V it needs 70.2, where k > 1 lets the yield condition hold
    /// tension and the solver fails to converge).
    fn beta(self) -> f64 {
        match self {
            Water::Dry => (1.0f64 / 1.5).atan(),
            Water::SeepageExit => (1.0f64 / 3.0).atan(),
        }
    }
}

/// FS of the infinite slope with friction coefficient `mu` (docs/MODEL.md section 3).
fn factor_of_safety(water: Water, mu: f64) -> f64 {
    let beta = water.beta();
    match water {
        Water::Dry => mu / beta.tan(),
        Water::SeepageExit => {
            let gamma_w = RHO_F * G;
            let gamma_sat = (RHO_S + N * RHO_F) * G;
            let gamma_sub = gamma_sat - gamma_w;
            (gamma_sub - gamma_w * beta.tan().powi(2)) / gamma_sat * mu / beta.tan()
        }
    }
}

fn tilted_box(
    phi_deg: f64,
    yield_slope: &str,
    water: Water,
    triangles: usize,
    walls: bool,
) -> SolidModel {
    let beta = water.beta();
    let obstacles = if walls {
        json!([
            { "x_min": -0.2, "x_max": 0.0, "z_min": 0.0, "z_max": 1.0 },
            { "x_min": LENGTH, "x_max": LENGTH + 0.2, "z_min": 0.0, "z_max": 1.0 }
        ])
    } else {
        json!([])
    };
    let params = json!({
        "model": "pfem",
        "material": {
            "density": RHO_S, "porosity": N, "friction_angle_deg": phi_deg,
            "yield_slope": yield_slope, "m": M, "mu_s": 50.0
        },
        "fluid_density": RHO_F,
        "gravity": G * beta.cos(),
        "polygon": [[0.0, 0.0], [LENGTH, 0.0], [LENGTH, THICKNESS], [0.0, THICKNESS]],
        "target_triangles": triangles,
        "obstacles": obstacles,
        "bounding_box": { "x_min": -2.0, "x_max": LENGTH + 2.0, "z_min": -0.1, "z_max": 1.0 },
        "x_toe": LENGTH,
        "failure_threshold": FAILURE_THRESHOLD
    });
    let mut m = SolidModel::new();
    m.instantiate(&params).expect("instantiate");
    m
}

/// Set the water's fields (and the down-slope weight) at the current nodes.
fn load(m: &mut SolidModel, water: Water) {
    let beta = water.beta();
    let gamma_w = RHO_F * G;
    let f = m.get("nodes").expect("nodes").into_field().expect("field");
    let version = f.mesh_version;
    let nodes: Vec<[f64; 2]> = f.data.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let (p, d): (Vec<f64>, [f64; 2]) = match water {
        Water::Dry => (vec![0.0; nodes.len()], [0.0, 0.0]),
        Water::SeepageExit => (
            nodes
                .iter()
                .map(|x| gamma_w * (THICKNESS - x[1]) / beta.cos())
                .collect(),
            [gamma_w * beta.sin(), gamma_w * beta.sin() * beta.tan()],
        ),
    };
    let downslope_weight = RHO_S * G * beta.sin() / N;
    let drag: Vec<f64> = nodes
        .iter()
        .flat_map(|_| [d[0] + downslope_weight, d[1]])
        .collect();
    m.set(
        "node_pressure",
        Value::Field(Field::scalar(Location::SolidNodes, version, p)),
    )
    .expect("pressure");
    m.set(
        "node_darcy_force",
        Value::Field(Field::vector(Location::SolidNodes, version, 2, drag)),
    )
    .expect("drag");
}

/// Largest displacement of the nodes that started in the middle third of the layer [m]:
/// the part of it that is an infinite slope (the walls hold the ends: arching against the
/// downhill wall, an active zone pulling away from the uphill one).
fn middle_displacement(m: &mut SolidModel) -> f64 {
    let field = |m: &mut SolidModel, name: &str| {
        m.get(name).expect(name).into_field().expect("a field").data
    };
    let x = field(m, "nodes");
    let d = field(m, "displacement");
    x.chunks_exact(2)
        .zip(d.chunks_exact(2))
        .filter(|(x, d)| {
            let x0 = x[0] - d[0];
            x0 > LENGTH / 3.0 && x0 < 2.0 * LENGTH / 3.0
        })
        .map(|(_, d)| d[0].hypot(d[1]))
        .fold(0.0, f64::max)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Verdict {
    Stands,
    Slides,
    Neither,
}

/// Creep below yield moves the layer at most ln(100) T t / m (see `dry_slope.rs`).
fn creep_bound() -> f64 {
    100f64.ln() * THICKNESS * DURATION / M
}

fn verdict(
    phi_deg: f64,
    yield_slope: &str,
    water: Water,
    triangles: usize,
    walls: bool,
) -> (Verdict, f64, f64) {
    let mut m = tilted_box(phi_deg, yield_slope, water, triangles, walls);
    m.enter_initialization(0.0, DURATION).expect("enter");
    load(&mut m, water);
    m.exit_initialization().expect("exit");
    let steps = (DURATION / DT).round() as usize;
    let mut t = 0.0;
    for _ in 0..steps {
        load(&mut m, water);
        m.do_step(t, DT)
            .unwrap_or_else(|e| panic!("phi' {phi_deg}: step at {t} s: {e}"));
        t += DT;
        if middle_displacement(&mut m) > FAILURE_THRESHOLD {
            return (Verdict::Slides, middle_displacement(&mut m), t);
        }
    }
    let d = middle_displacement(&mut m);
    let v = if d < creep_bound() {
        Verdict::Stands
    } else {
        Verdict::Neither
    };
    (v, d, t)
}

/// The model's stress field in the middle third of the layer, below half its thickness:
/// area-weighted means over the triangles of the shear stress on slope-parallel planes
/// tau = s_xz, the effective normal stress on them sigma'_n = p' - s_zz, the difference
/// s_xx - s_zz, and the model's own factor of safety k p' / tau_eq (the yield stress over
/// the equivalent stress, tau_eq = mu_app gamma_dot, the radius of the Mohr circle).
struct MiddleStress {
    tau: f64,
    sigma_n: f64,
    normal_difference: f64,
    own_factor_of_safety: f64,
}

fn middle_stress(m: &mut SolidModel, k: f64) -> MiddleStress {
    use solid_node::fem;
    let field = |m: &mut SolidModel, name: &str| {
        m.get(name).expect(name).into_field().expect("a field").data
    };
    let x: Vec<[f64; 2]> = field(m, "nodes")
        .chunks_exact(2)
        .map(|c| [c[0], c[1]])
        .collect();
    let u: Vec<[f64; 2]> = field(m, "velocity")
        .chunks_exact(2)
        .map(|c| [c[0], c[1]])
        .collect();
    let p = field(m, "effective_pressure");
    let mu = field(m, "apparent_viscosity");
    let tris: Vec<[usize; 3]> = m
        .get("triangles")
        .expect("triangles")
        .as_indices()
        .expect("indices")
        .data
        .chunks_exact(3)
        .map(|c| [c[0] as usize, c[1] as usize, c[2] as usize])
        .collect();
    let (mut a_sum, mut tau, mut sn, mut diff, mut fs) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (e, t) in tris.iter().enumerate() {
        let c = [
            (x[t[0]][0] + x[t[1]][0] + x[t[2]][0]) / 3.0,
            (x[t[0]][1] + x[t[1]][1] + x[t[2]][1]) / 3.0,
        ];
        if !(c[0] > LENGTH / 3.0 && c[0] < 2.0 * LENGTH / 3.0 && c[1] < THICKNESS / 2.0) {
            continue;
        }
        let Some(el) = fem::element(&x, *t) else {
            continue;
        };
        let [exx, ezz, exz] = fem::strain_rate(&el, *t, &u);
        let pe = (p[t[0]] + p[t[1]] + p[t[2]]) / 3.0;
        let (sxx, szz, sxz) = (2.0 * mu[e] * exx, 2.0 * mu[e] * ezz, 2.0 * mu[e] * exz);
        let tau_eq = (0.25 * (sxx - szz).powi(2) + sxz * sxz).sqrt();
        a_sum += el.measure;
        tau += el.measure * sxz;
        sn += el.measure * (pe - szz);
        diff += el.measure * (sxx - szz);
        fs += el.measure * k * pe / tau_eq;
    }
    MiddleStress {
        tau: tau / a_sum,
        sigma_n: sn / a_sum,
        normal_difference: diff / a_sum,
        own_factor_of_safety: fs / a_sum,
    }
}

/// The layer standing at FS = 1.05 and 1.2 of the formula with mu = k, dry at 1.5H:1V and
/// with the seepage exit at 3H:1V (`tan_phi`), and dry at FS = 1.2 with `sin_phi` (phi' =
/// 53.13 degrees, k = sin(phi') = 0.8: the slip planes mobilise atan(sin(phi'))), after 5
/// steps (0.5 s; the creeping state is established in the first and does not change after).
/// In the middle third, below half the thickness:
/// - equilibrium with the loads: tau / sigma'_n = F_t / F_n, the ratio of the skeleton's
///   load along and into the slope (the seepage force included), within 1 %;
/// - coaxial shear: |s_xx - s_zz| under 1 % of sigma'_n;
/// - the model's own factor of safety, the yield stress over the equivalent stress
///   k p' / tau_eq, is the formula with mu = k (dry: k / tan(beta)) within 1 %;
/// - and the Mohr-circle reading, mu = tan(asin k), overstates it more than 1.2 times.
///
/// Measured (1,600 triangles, L = 40 T): the equilibrium ratio within 0.05 %, |s_xx - s_zz|
/// 0.01-0.12 % of sigma'_n, the own factor of safety 1.0509, 1.2001, 1.0513, 1.2002 and
/// 1.2001 (within 0.01-0.12 %). The tolerances are
/// what the middle third of a box of this length allows: the end walls carry a little of the
/// load (in a box half as long, 20 T, the own factor of safety was 1 % above the formula at
/// FS = 1.05, with s_xx - s_zz at 1 % of sigma'_n: arching against the downhill wall).
/// The Mohr-circle reading gives 1.47, 2.00, 1.95, 4.48 and 2.00.
#[test]
fn the_model_s_own_factor_of_safety_is_k_over_tan_beta() {
    let cases = [
        (Water::Dry, "tan_phi", 1.05),
        (Water::Dry, "tan_phi", 1.2),
        (Water::SeepageExit, "tan_phi", 1.05),
        (Water::SeepageExit, "tan_phi", 1.2),
        (Water::Dry, "sin_phi", 1.2),
    ];
    for (water, yield_slope, fs) in cases {
        let k = fs / factor_of_safety(water, 1.0);
        let phi = match yield_slope {
            "tan_phi" => k.atan(),
            _ => k.asin(),
        }
        .to_degrees();
        let mut m = tilted_box(phi, yield_slope, water, TRIANGLES, true);
        m.enter_initialization(0.0, DURATION).expect("enter");
        load(&mut m, water);
        m.exit_initialization().expect("exit");
        for s in 0..5 {
            load(&mut m, water);
            m.do_step(s as f64 * DT, DT).expect("step");
        }
        let ms = middle_stress(&mut m, k);
        let load_ratio = 1.0 / factor_of_safety(water, 1.0);
        let mohr_circle = factor_of_safety(water, k.asin().tan());
        eprintln!(
            "{water:?} {yield_slope} phi' {phi:.2} FS(mu = k) {fs}: tau/sigma_n {:.4} against F_t/F_n \
             {load_ratio:.4}, (s_xx - s_zz)/sigma_n {:.4}, k p'/tau_eq {:.4}; FS(mu = tan(asin k)) \
             {mohr_circle:.4}",
            ms.tau / ms.sigma_n,
            ms.normal_difference / ms.sigma_n,
            ms.own_factor_of_safety
        );
        let what = format!("{water:?} {yield_slope} FS {fs}");
        assert!(
            (ms.tau / ms.sigma_n / load_ratio - 1.0).abs() < 0.01,
            "{what}: tau/sigma_n {}",
            ms.tau / ms.sigma_n
        );
        assert!(
            (ms.normal_difference / ms.sigma_n).abs() < 0.01,
            "{what}: (s_xx - s_zz)/sigma_n {}",
            ms.normal_difference / ms.sigma_n
        );
        assert!(
            (ms.own_factor_of_safety / fs - 1.0).abs() < 0.01,
            "{what}: own FS {}",
            ms.own_factor_of_safety
        );
        assert!(mohr_circle / ms.own_factor_of_safety > 1.2, "{what}");
    }
}

/// And it fails where mu = k says: the dry layer at FS = 0.9 of that formula (phi' = 30.96
/// degrees under `tan_phi`, where the Mohr-circle reading gives FS = 1.125) slides, its
/// middle more than 3 cm within 20 s; at FS = 1.05 (Mohr-circle reading: 1.47) it stands,
/// under the creep bound of 1.8 mm over 20 s. Between the two (0.95) it creeps faster than
/// the bound without sliding: the walls that hold the ends also support the middle (the
/// incompressible layer can only move down the slope by piling up against the downhill
/// wall), so the flip of this finite box brackets the infinite slope's FS = 1 from the
/// strong side. Measured: 3.8 cm at 0.7 s; 1.2 mm; between them 1.3 cm at FS = 0.95 and
/// 3.4 mm at 0.98 (neither), 1.6 mm at 1.02 (stands).
#[test]
fn the_dry_layer_slides_below_the_factor_of_safety_of_mu_equal_to_k() {
    let k_at = |fs: f64| fs / factor_of_safety(Water::Dry, 1.0);
    for (fs, expected) in [(0.9, Verdict::Slides), (1.05, Verdict::Stands)] {
        let (v, d, t) = verdict(
            k_at(fs).atan().to_degrees(),
            "tan_phi",
            Water::Dry,
            TRIANGLES,
            true,
        );
        eprintln!("FS(mu = k) {fs}: {v:?}, middle {d:.3e} m at {t:.1} s");
        assert_eq!(v, expected, "FS(mu = k) {fs}: middle {d} m at {t} s");
    }
}
