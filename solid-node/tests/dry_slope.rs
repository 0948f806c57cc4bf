//! A dry cohesionless 1.5H:1V slope (beta = 33.69 degrees, 1 m high, against a vertical
//! wall, on the no-slip flume bottom) through the component's public API: where it flips
//! between standing and sliding as phi' varies, against the two readings of the yield slope.
//!
//! The law's yield condition compares the radius of the Mohr circle with p' k, p' its
//! centre. Read as a Mohr-Coulomb surface (radius = centre x sin(phi_MC)), k is sin(phi_MC),
//! and a face of angle beta would stand while beta < asin(k): with `tan_phi`, down to phi' =
//! atan(sin(beta)) = 29.02 degrees. But the flow is incompressible and non-dilatant, so on
//! a slip plane the yield condition acts as a Coulomb friction coefficient mu = k
//! (docs/MODEL.md section 2; `infinite_slope.rs` reads it off the model's stress field), and
//! an infinite slope stands while beta < atan(k): with `tan_phi`, down to phi' = beta. A
//! finite slope, held by the wall behind its crest and the no-slip bottom at its toe, can
//! hold a little more than the infinite one; the test below checks that its flip lies
//! between the two readings and moves towards atan(k) as the mesh is refined. Only k
//! matters to the model (`yield_slope` maps phi' to it: k = sin(phi') under `sin_phi`), so
//! the flip is sought under `tan_phi` and stated as k.
//!
//! "Stands" and "slides" are defined by what the regularisation allows. Material loaded to a
//! fraction r of its yield stress creeps at a shear rate of about r / m, and the `yielded`
//! flag is raised at m gamma_dot = ln(100) (99 % of the yield stress mobilised). So material
//! that has not yielded shears at most at ln(100) / m, and a body of height H moves at most
//! ln(100) H T / m in a time T: 9.2 mm for H = 1 m, T = 20 s, m = 1e4 s. The slope *stands*
//! when its largest displacement after T stays below that bound; it *slides* when a node moves
//! more than the failure threshold (3 cm, the model's own measure of failure) within T.
//! Between the two (*neither*) the face creeps faster than unyielded material can without
//! failing within T: a band about half a degree of phi' wide just above the flip.
//!
//! Measured (a scan of phi' in steps of 0.25 degrees, `tan_phi`, with `verdict` below):
//!
//! | triangles | slides up to | neither | stands from |
//! |---|---|---|---|
//! | 300 | 30.25 | 30.50-30.75 | 31.00 |
//! | 1,200 | 30.50 | 30.75-31.00 | 31.25 |
//! | 4,800 | 31.25 | 31.50 | 31.75 |
//!
//! so the flip, at k = 0.58-0.61, lies between sin(beta) = 0.555 and tan(beta) = 0.667 and
//! rises with refinement.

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

/// The Mohr-circle reading's limit, k = sin(beta) [degrees of phi'].
fn mohr_circle_angle(yield_slope: &str) -> f64 {
    phi_for_k(yield_slope, BETA_DEG.to_radians().sin())
}

/// The Coulomb reading's limit (mu = k, the infinite slope), k = tan(beta) [degrees of phi'].
fn coulomb_angle(yield_slope: &str) -> f64 {
    phi_for_k(yield_slope, BETA_DEG.to_radians().tan())
}

/// The meshes of the refinement, coarse to fine (each four times the last: elements half
/// as large).
const MESHES: [usize; 3] = [300, 1200, 4800];

/// Halvings of the search between the two readings' angles: the flip is located to
/// (33.69 - 29.02) / 2^5 = 0.146 degrees of phi' (a change of 0.003 in k).
const HALVINGS: u32 = 5;

/// The flip on one mesh, under `tan_phi`: the largest phi' found to slide and the smallest
/// found not to, `HALVINGS` bisections from the two readings' angles, which the caller
/// has checked (the face slides at the first and stands at the second).
#[derive(Debug, Clone, Copy)]
struct Flip {
    slides: f64,
    holds: f64,
}

fn flip(triangles: usize) -> Flip {
    let (mut slides, mut holds) = (mohr_circle_angle("tan_phi"), coulomb_angle("tan_phi"));
    for _ in 0..HALVINGS {
        let mid = 0.5 * (slides + holds);
        let (v, d, t) = verdict(mid, "tan_phi", triangles);
        eprintln!("{triangles} triangles, phi' {mid:.3}: {v:?}, {d:.3e} m at {t:.1} s");
        if v == Verdict::Slides {
            slides = mid;
        } else {
            holds = mid;
        }
    }
    Flip { slides, holds }
}

/// The finite dry face at three meshes (300, 1,200, 4,800 triangles):
/// - at the Mohr-circle reading's limit, phi' = atan(sin(beta)) = 29.02 degrees under
///   `tan_phi`, it slides, and at the Coulomb reading's, phi' = beta, it stands, so the flip
///   lies between the two readings;
/// - the flip, found by bisection to 0.146 degrees (`HALVINGS`), does not move down as the
///   mesh is refined, and on the finest mesh it lies above the coarsest's by at least that
///   resolution (their brackets do not overlap): it moves towards atan(k) = beta.
///
/// Measured (the last phi' that slides and the first that does not): 30.19-30.33 degrees
/// at 300 triangles (k = 0.582-0.585), 30.62-30.77 at 1,200 (k = 0.592-0.595), 31.21-31.35
/// at 4,800 (k = 0.606-0.609); atan(k) = beta would be k = 0.667, the Mohr-circle reading
/// k = 0.555. The run takes about 2 minutes on the shared 2-core machine, most of it the
/// finest mesh.
#[test]
fn the_dry_face_flips_between_the_two_readings_and_towards_atan_k_with_refinement() {
    let mut flips = Vec::new();
    for triangles in MESHES {
        for (phi, expected) in [
            (mohr_circle_angle("tan_phi"), Verdict::Slides),
            (coulomb_angle("tan_phi"), Verdict::Stands),
        ] {
            let (v, d, t) = verdict(phi, "tan_phi", triangles);
            eprintln!(
                "{triangles} triangles, phi' {phi:.3}: {v:?}, {d:.3e} m at {t:.1} s; creep bound {:.2e} m",
                creep_bound()
            );
            assert_eq!(
                v, expected,
                "{triangles} triangles, phi' {phi}: {d} m at {t} s"
            );
        }
        let f = flip(triangles);
        let k = |phi: f64| phi.to_radians().tan();
        eprintln!(
            "{triangles} triangles: flip between phi' {:.3} and {:.3} (k {:.4}-{:.4}; sin(beta) {:.4}, tan(beta) {:.4})",
            f.slides,
            f.holds,
            k(f.slides),
            k(f.holds),
            BETA_DEG.to_radians().sin(),
            BETA_DEG.to_radians().tan()
        );
        flips.push((triangles, f));
    }
    for w in flips.windows(2) {
        let ((coarse, a), (fine, b)) = (w[0], w[1]);
        assert!(
            b.slides >= a.slides,
            "the flip moved down from {coarse} to {fine} triangles: {a:?} then {b:?}"
        );
    }
    let ((coarse, a), (fine, b)) = (flips[0], flips[flips.len() - 1]);
    assert!(
        b.slides >= a.holds,
        "the flip did not move up from {coarse} to {fine} triangles: {a:?} then {b:?}"
    );
}

/// The verdict over a range of angles, 1 degree apart at 300 triangles, under both yield
/// slopes: as phi' rises it changes once, from slides through at most one band of neither to
/// stands, never back (a face that stands at some angle stands at every steeper friction),
/// and the flip, stated as k, lies between sin(beta) and tan(beta) under either mapping
/// from phi' to k (the model sees only k).
#[test]
#[ignore = "a scan of 24 angles, about a minute in release"]
fn the_verdict_changes_once_as_phi_rises() {
    for (yield_slope, from, to) in [("tan_phi", 27.0, 36.0), ("sin_phi", 31.0, 44.0)] {
        let mut verdicts = Vec::new();
        let mut phi: f64 = from;
        while phi <= to + 1e-9 {
            let (v, d, t) = verdict(phi, yield_slope, 300);
            eprintln!("{yield_slope} phi' {phi:.1}: {v:?}, {d:.3e} m at {t:.1} s");
            verdicts.push((phi, v));
            phi += 1.0;
        }
        let rank = |v: Verdict| match v {
            Verdict::Slides => 0,
            Verdict::Neither => 1,
            Verdict::Stands => 2,
        };
        for w in verdicts.windows(2) {
            assert!(
                rank(w[1].1) >= rank(w[0].1),
                "{yield_slope}: {:?} at {} degrees, then {:?} at {}",
                w[0].1,
                w[0].0,
                w[1].1,
                w[1].0
            );
        }
        let last_slide = verdicts.iter().rfind(|(_, v)| *v == Verdict::Slides);
        let first_stand = verdicts.iter().find(|(_, v)| *v == Verdict::Stands);
        let (Some(&(lo, _)), Some(&(hi, _))) = (last_slide, first_stand) else {
            panic!("{yield_slope}: the scan does not bracket the flip: {verdicts:?}");
        };
        let k = |phi: f64| match yield_slope {
            "sin_phi" => phi.to_radians().sin(),
            _ => phi.to_radians().tan(),
        };
        let beta = BETA_DEG.to_radians();
        assert!(
            k(hi) > beta.sin() && k(lo) < beta.tan(),
            "{yield_slope}: the flip between k = {:.3} and {:.3} is outside sin(beta) = {:.3} .. tan(beta) = {:.3}",
            k(lo),
            k(hi),
            beta.sin(),
            beta.tan()
        );
    }
}
