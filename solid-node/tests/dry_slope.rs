//! A dry cohesionless 1.5H:1V slope (beta = 33.69 degrees, 1 m high, against a vertical
//! wall, on the no-slip flume bottom) through the component's public API: where it flips
//! between standing and sliding as phi' varies, against the angle the yield slope implies.
//!
//! The law's yield condition compares the equivalent shear stress (the radius of the Mohr
//! circle) with p' k, p' its centre. Two limits bracket where a face of angle beta fails:
//!
//! - The associated (Mohr-Coulomb) limit. Plane-strain Mohr-Coulomb of angle phi_MC is
//!   radius = centre x sin(phi_MC), so k acts as sin(phi_MC). Below k = sin(beta) no stress
//!   field in equilibrium with the face's weight stays within the yield condition at the
//!   surface, so the face must slide whatever the flow rule: with `tan_phi` below phi' =
//!   atan(sin beta) = 29.02 degrees, with `sin_phi` below phi' = beta = 33.69 degrees. This is
//!   the limit docs/MODEL.md section 2 names.
//! - The coaxial (zero-dilatancy) limit. The law's flow is incompressible and its deviatoric
//!   stress coaxial with the strain rate, so in the shear flow of an infinite slope
//!   sigma_xx = sigma_zz on the slope-parallel planes and the Mohr circle's radius is the
//!   shear stress on them: the slope slides when tan(beta) > k (Davis's angle for a
//!   non-dilatant material, tan(phi*) = sin(phi_MC)): with `tan_phi` below phi' = beta,
//!   with `sin_phi` below phi' = asin(tan beta) = 41.81 degrees. `infinite_slope.rs` checks
//!   this on the infinite slope itself.
//!
//! A finite slope, held by the wall behind its crest and the no-slip bottom at its toe, can
//! hold a stress field between the two. Measured (`scan_of_the_verdict`, the flip taken
//! between the last angle that slides and the first that stands): k = 0.57-0.60 on 300
//! triangles (`tan_phi` between 30.25 and 31 degrees, `sin_phi` between 35 and 37), k =
//! 0.59-0.61 on 1,200 (`tan_phi` between 30.5 and 31.5, `sin_phi` above 36): above the
//! associated limit k = 0.555 by 1.5-2 degrees of phi', and
//! moving away from it as the mesh is refined, towards the coaxial k = 0.667. So the issue's
//! check, "the verdict flips within one degree of asin(tan phi') = beta", fails
//! (`the_flip_lies_within_a_degree_of_the_associated_limit`, ignored, shows it); what holds is
//! the bracket, checked in the default suite a degree outside each limit.
//!
//! "Stands" and "slides" are defined by what the regularisation allows. Material loaded to a
//! fraction r of its yield stress creeps at a shear rate of about r / m, and the `yielded`
//! flag is raised at m gamma_dot = ln(100) (99 % of the yield stress mobilised). So material
//! that has not yielded shears at most at ln(100) / m, and a body of height H moves at most
//! ln(100) H T / m in a time T: 9.2 mm for H = 1 m, T = 20 s, m = 1e4 s. The slope *stands*
//! when its largest displacement after T stays below that bound; it *slides* when a node moves
//! more than the failure threshold (3 cm) within T. Anything between is neither, and fails
//! the test.

use schemas::Model;
use serde_json::json;
use solid_node::SolidModel;

const BETA_DEG: f64 = 33.690067525979785; // atan(1 / 1.5)
const HEIGHT: f64 = 1.0;
const M: f64 = 1.0e4;
const DURATION: f64 = 20.0;
const DT: f64 = 0.1;
const FAILURE_THRESHOLD: f64 = 0.03;

/// The largest displacement creep below yield can produce over `DURATION` [m].
fn creep_bound() -> f64 {
    100f64.ln() * HEIGHT * DURATION / M
}

fn slope(phi_deg: f64, yield_slope: &str, triangles: usize) -> SolidModel {
    let params = json!({
        "model": "pfem",
        "material": {
            "friction_angle_deg": phi_deg, "yield_slope": yield_slope, "m": M, "mu_s": 50.0
        },
        "polygon": [[0.0, 0.0], [1.5, 0.0], [0.0, HEIGHT]],
        "target_triangles": triangles,
        "obstacles": [{ "x_min": -0.2, "x_max": 0.0, "z_min": 0.0, "z_max": 1.5 }],
        "bounding_box": { "x_min": -0.2, "x_max": 4.0, "z_min": -0.1, "z_max": 1.5 },
        "x_toe": 1.5,
        "failure_threshold": FAILURE_THRESHOLD
    });
    let mut m = SolidModel::new();
    m.instantiate(&params).expect("instantiate");
    m.enter_initialization(0.0, DURATION).expect("enter");
    m.exit_initialization().expect("exit");
    m
}

fn max_displacement(m: &mut SolidModel) -> f64 {
    let d = m
        .get("displacement")
        .expect("displacement")
        .into_field()
        .expect("a field")
        .data;
    d.chunks_exact(2)
        .map(|c| c[0].hypot(c[1]))
        .fold(0.0, f64::max)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Verdict {
    Stands,
    Slides,
    Neither,
}

/// Run for `DURATION` (or until a node has moved more than the failure threshold) and
/// judge. Returns the verdict, the largest displacement and the time reached.
fn verdict(phi_deg: f64, yield_slope: &str, triangles: usize) -> (Verdict, f64, f64) {
    let mut m = slope(phi_deg, yield_slope, triangles);
    let steps = (DURATION / DT).round() as usize;
    let mut t = 0.0;
    for _ in 0..steps {
        m.do_step(t, DT)
            .unwrap_or_else(|e| panic!("phi' {phi_deg} {yield_slope}: step at {t} s: {e}"));
        t += DT;
        if max_displacement(&mut m) > FAILURE_THRESHOLD {
            return (Verdict::Slides, max_displacement(&mut m), t);
        }
    }
    let d = max_displacement(&mut m);
    let v = if d < creep_bound() {
        Verdict::Stands
    } else {
        Verdict::Neither
    };
    (v, d, t)
}

/// phi' [degrees] at which the yield slope's k equals `k`.
fn phi_for_k(yield_slope: &str, k: f64) -> f64 {
    match yield_slope {
        "tan_phi" => k.atan().to_degrees(),
        _ => k.asin().to_degrees(),
    }
}

/// The associated limit: k = sin(beta) (docs/MODEL.md section 2) [degrees of phi'].
fn flip_angle(yield_slope: &str) -> f64 {
    phi_for_k(yield_slope, BETA_DEG.to_radians().sin())
}

/// The coaxial limit: k = tan(beta) [degrees of phi'].
fn coaxial_angle(yield_slope: &str) -> f64 {
    phi_for_k(yield_slope, BETA_DEG.to_radians().tan())
}

fn assert_flips_within(yield_slope: &str, half_width_deg: f64, triangles: usize) {
    let phi_c = flip_angle(yield_slope);
    let above = phi_c + half_width_deg;
    let below = phi_c - half_width_deg;
    let (v_above, d_above, t_above) = verdict(above, yield_slope, triangles);
    let (v_below, d_below, t_below) = verdict(below, yield_slope, triangles);
    eprintln!(
        "{yield_slope}, {triangles} triangles, limit angle {phi_c:.2}: phi' {above:.2} -> {v_above:?} \
         ({d_above:.3e} m at {t_above:.1} s), phi' {below:.2} -> {v_below:?} ({d_below:.3e} m at \
         {t_below:.1} s); creep bound {:.2e} m",
        creep_bound()
    );
    assert_eq!(v_above, Verdict::Stands, "phi' {above}: {d_above} m");
    assert_eq!(v_below, Verdict::Slides, "phi' {below}: {d_below} m");
}

/// The bracket: a degree below the associated limit the face slides, a degree above the
/// coaxial limit it stands, with either yield slope (300 triangles, the mesh of
/// `slope.rs`; the flip measured between them at k = 0.57-0.61, see above).
#[test]
fn the_dry_face_slides_below_the_associated_limit_and_stands_above_the_coaxial_one() {
    for yield_slope in ["tan_phi", "sin_phi"] {
        let below = flip_angle(yield_slope) - 1.0;
        let above = coaxial_angle(yield_slope) + 1.0;
        let (v_below, d_below, t_below) = verdict(below, yield_slope, 300);
        let (v_above, d_above, t_above) = verdict(above, yield_slope, 300);
        eprintln!(
            "{yield_slope}: phi' {below:.2} -> {v_below:?} ({d_below:.3e} m at {t_below:.1} s), \
             phi' {above:.2} -> {v_above:?} ({d_above:.3e} m at {t_above:.1} s); creep bound {:.2e} m",
            creep_bound()
        );
        assert_eq!(
            v_below,
            Verdict::Slides,
            "{yield_slope} phi' {below}: {d_below} m"
        );
        assert_eq!(
            v_above,
            Verdict::Stands,
            "{yield_slope} phi' {above}: {d_above} m"
        );
    }
}

/// The check, as asked: within one degree of the associated limit (29.02 degrees
/// with `tan_phi`, 33.69 with `sin_phi`) the face flips. It fails: at 300 triangles
/// phi' = 30.02 (`tan_phi`) slides, 3.4 cm within 0.2 s, and the flip moves further up on
/// finer meshes (see the module's comment). Kept, ignored, as the evidence.
#[test]
#[ignore]
fn the_flip_lies_within_a_degree_of_the_associated_limit() {
    for yield_slope in ["tan_phi", "sin_phi"] {
        assert_flips_within(yield_slope, 1.0, 300);
    }
}

/// Study (ignored): the verdict over a range of angles, to locate the flip. The range and
/// mesh come from `SCAN` = "yield_slope from to step triangles" (default: both yield
/// slopes, 1 degree apart, 300 triangles).
#[test]
#[ignore]
fn scan_of_the_verdict() {
    let plan: Vec<(String, f64, f64, f64, usize)> = match std::env::var("SCAN") {
        Ok(s) => {
            let w: Vec<&str> = s.split_whitespace().collect();
            let num = |i: usize| w[i].parse::<f64>().expect("SCAN: a number");
            vec![(w[0].to_string(), num(1), num(2), num(3), num(4) as usize)]
        }
        Err(_) => vec![
            ("tan_phi".into(), 27.0, 36.0, 1.0, 300),
            ("sin_phi".into(), 31.0, 44.0, 1.0, 300),
        ],
    };
    for (yield_slope, from, to, step, triangles) in plan {
        let mut phi = from;
        while phi <= to + 1e-9 {
            let (v, d, t) = verdict(phi, &yield_slope, triangles);
            eprintln!(
                "scan {yield_slope} {triangles} phi' {phi:.2}: {v:?}, {d:.3e} m at {t:.1} s (limit {:.2})",
                flip_angle(&yield_slope)
            );
            phi += step;
        }
    }
}
