//! A dry rockfill slope at 1.5H:1V (33.7 degrees) resting against a vertical wall: it stands
//! with phi' = 41 degrees and slides with phi' = 25 degrees; a horizontal seepage force
//! exiting the face makes it slide at phi' = 41 degrees.

use solid_node::body::{Body, BodyConfig, Rect};
use solid_node::mesh::mesh_polygon;

fn slope(phi_deg: f64, triangles: usize) -> Body {
    let poly = [[0.0, 0.0], [1.5, 0.0], [0.0, 1.0]];
    let mesh = mesh_polygon(&poly, triangles).unwrap();
    let mut config = BodyConfig::reference();
    config.rheology.tan_friction = phi_deg.to_radians().tan();
    config.obstacles = vec![Rect {
        x_min: -0.2,
        x_max: 0.0,
        z_min: 0.0,
        z_max: 1.5,
    }];
    config.bounding_box = Rect {
        x_min: -0.2,
        x_max: 4.0,
        z_min: -0.1,
        z_max: 1.5,
    };
    config.x_toe = 1.5;
    let mut body = Body::new(mesh, config).unwrap();
    body.compute_rest_pressure().unwrap();
    body
}

/// Run up to `duration` s in steps of `dt`, stopping early once the largest displacement
/// exceeds `stop_at` m. Returns (largest displacement, time reached).
fn run(body: &mut Body, duration: f64, dt: f64, stop_at: f64) -> (f64, f64) {
    let steps = (duration / dt).round() as usize;
    let mut t = 0.0;
    for _ in 0..steps {
        body.advance(dt)
            .unwrap_or_else(|e| panic!("step at t = {t} s failed: {e}"));
        t += dt;
        if body.max_displacement() > stop_at {
            break;
        }
    }
    (body.max_displacement(), t)
}

/// phi' = 41 > 33.7 degrees: the slope stands. The creep of the regularised law (m = 1e4 s)
/// must stay under the 1 cm over 20 s; a slope that yields moves metres.
#[test]
fn slope_stands_at_41_degrees() {
    let mut body = slope(41.0, 300);
    let (d, t) = run(&mut body, 20.0, 0.1, 0.01);
    eprintln!(
        "phi 41: max displacement {d:.3e} m after {t} s, remeshes {}, B = {}",
        body.remesh_count,
        body.advance_of_failure()
    );
    assert!(d < 0.01, "displacement {d} m at t = {t} s");
    assert!((t - 20.0).abs() < 1e-6);
    assert_eq!(body.advance_of_failure(), 0.0);
}

/// phi' = 25 < 33.7 degrees: the slope slides, more than 10 cm within 20 s.
#[test]
fn slope_slides_at_25_degrees() {
    let mut body = slope(25.0, 300);
    let (d, t) = run(&mut body, 20.0, 0.05, 0.10);
    eprintln!(
        "phi 25: max displacement {d:.3} m after {t} s, remeshes {}, B = {:.3} m",
        body.remesh_count,
        body.advance_of_failure()
    );
    assert!(d > 0.10, "displacement {d} m");
    assert!(body.advance_of_failure() > 0.0);
}

/// Horizontal seepage with hydraulic gradient i = 0.5 exiting the face: the drag
/// D = rho_f g i e_x per unit volume (the steady fluid momentum balance n grad p = n D with the
/// pressure gradient carried by the drag). The resultant body force leans 18 degrees
/// downstream, steepening the effective slope past 41 degrees: the slope slides.
#[test]
fn slope_with_seepage_force_slides_at_41_degrees() {
    let mut body = slope(41.0, 300);
    let c = body.config.clone();
    let i = 0.5;
    body.darcy_force = vec![[c.fluid_density * c.gravity * i, 0.0]; body.nodes.len()];
    let (d, t) = run(&mut body, 20.0, 0.05, 0.10);
    eprintln!(
        "phi 41 + seepage: max displacement {d:.3} m after {t} s, remeshes {}",
        body.remesh_count
    );
    assert!(d > 0.10, "displacement {d} m");
}

/// The three slope cases on a 4x finer mesh (1,200 triangles): the verdicts must not depend
/// on the mesh. Long: behind `--ignored`.
#[test]
#[ignore = "a refinement study on a 4x finer mesh, long"]
fn slope_verdicts_hold_on_a_finer_mesh() {
    let mut stands = slope(41.0, 1200);
    let (d, _) = run(&mut stands, 20.0, 0.1, 0.01);
    eprintln!(
        "fine, phi 41: max displacement {d:.3e} m, remeshes {}",
        stands.remesh_count
    );
    assert!(d < 0.01, "phi 41 moved {d} m");
    let mut slides = slope(25.0, 1200);
    let (d, t) = run(&mut slides, 20.0, 0.05, 0.10);
    eprintln!("fine, phi 25: max displacement {d:.3} m after {t:.2} s");
    assert!(d > 0.10, "phi 25 moved only {d} m");
    let mut seep = slope(41.0, 1200);
    let c = seep.config.clone();
    seep.darcy_force = vec![[c.fluid_density * c.gravity * 0.5, 0.0]; seep.nodes.len()];
    let (d, t) = run(&mut seep, 20.0, 0.05, 0.10);
    eprintln!("fine, phi 41 + seepage: max displacement {d:.3} m after {t:.2} s");
    assert!(d > 0.10, "seepage case moved only {d} m");
}

/// Either side of the flip. The model is not a Mohr-Coulomb material of angle asin(tan(phi')), which would
/// flip at phi' = 29.0 degrees: the
/// yield condition acts on the slip planes as Coulomb friction with mu = tan(phi')
/// (docs/MODEL.md section 2), and this face, held by the wall and the no-slip toe, flips at
/// phi' = 30.2-30.3 degrees on 300 triangles (`dry_slope.rs`, which locates the flip at three
/// meshes). Checked either side: phi' = 27 slides, phi' = 33 stands. Long: behind `--ignored`.
#[test]
#[ignore = "long (20 s of slope at two angles); dry_slope.rs locates the flip in the default run"]
fn dry_face_slides_at_27_and_stands_at_33_degrees() {
    let mut above = slope(33.0, 300);
    let (d_above, _) = run(&mut above, 20.0, 0.1, 0.01);
    let mut below = slope(27.0, 300);
    let (d_below, t) = run(&mut below, 20.0, 0.05, 0.10);
    eprintln!("phi 33: {d_above:.3e} m over 20 s; phi 27: {d_below:.3} m after {t:.2} s");
    assert!(d_above < 0.01, "phi 33 moved {d_above} m");
    assert!(d_below > 0.10, "phi 27 moved only {d_below} m");
}

/// The two direct solvers give the same sliding slope: LDLT (default, symmetric, the PSPG
/// inertia term iterated on the right-hand side, no pressure derivative in Newton) against
/// the pivoting LU of the full system. Both stop at the Picard tolerance 1e-4 (relative
/// change per iteration), so after 4 steps the velocities agree to a few 1e-4 of the
/// largest; 1e-3 of it is the bound (a wrong term in either would differ at order one).
#[test]
fn ldlt_and_lu_agree_on_a_sliding_slope() {
    use solid_node::fem::LinearSolver;
    let run = |solver| {
        let mut body = slope(25.0, 300);
        body.config.numerics.linear_solver = solver;
        for _ in 0..4 {
            body.advance(0.05).unwrap();
        }
        body.velocity
    };
    let (a, b) = (run(LinearSolver::Ldlt), run(LinearSolver::Lu));
    let vmax = a.iter().map(|u| u[0].hypot(u[1])).fold(0.0, f64::max);
    let diff = a
        .iter()
        .zip(&b)
        .map(|(u, v)| (u[0] - v[0]).hypot(u[1] - v[1]))
        .fold(0.0, f64::max);
    eprintln!("LDLT vs LU after 4 steps: largest velocity {vmax:.4} m/s, largest difference {diff:.3e} m/s");
    assert!(vmax > 0.1, "the slope should be sliding ({vmax} m/s)");
    assert!(diff < 1e-3 * vmax, "difference {diff} m/s");
}

/// The seeping slope of `slope_with_seepage_force_slides_at_41_degrees` with a cohesion
/// (`material.cohesion`, tau_0 = p' tan(phi') + c): 300 Pa holds it (measured 3.1 mm over
/// 20 s, against the 1 cm bound of the standing slopes), 20 Pa does not (10 cm within 0.4 s);
/// the flip lies between 60 and 120 Pa. A cohesion lost on the way to the yield stress would
/// let the 300 Pa slope slide like the cohesionless one.
#[test]
fn cohesion_holds_the_seeping_slope() {
    let seeping = |cohesion: f64| {
        let mut body = slope(41.0, 300);
        body.config.rheology.cohesion = cohesion;
        let c = body.config.clone();
        body.darcy_force = vec![[c.fluid_density * c.gravity * 0.5, 0.0]; body.nodes.len()];
        body
    };
    let mut holds = seeping(300.0);
    let (d, t) = run(&mut holds, 20.0, 0.05, 0.01);
    eprintln!("c 300 Pa: max displacement {d:.3e} m after {t:.2} s");
    assert!(
        d < 0.01 && (t - 20.0).abs() < 1e-6,
        "c = 300 Pa moved {d} m by {t} s"
    );
    let mut slides = seeping(20.0);
    let (d, t) = run(&mut slides, 20.0, 0.05, 0.10);
    eprintln!("c 20 Pa: max displacement {d:.3} m after {t:.2} s");
    assert!(d > 0.10, "c = 20 Pa moved only {d} m");
}
