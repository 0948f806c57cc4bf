//! Steady flow of a mu(I) layer down a rough inclined plane (Jop, Forterre and Pouliquen
//! 2006; GDR MiDi 2004): a layer of thickness h on a no-slip base inclined at theta, its free
//! surface at z = h, in a frame whose x runs down the slope. Equilibrium gives tau = rho g
//! sin(theta) (h - z) and p' = rho g cos(theta) (h - z), so tau / p' = tan(theta) = mu(I) at
//! every depth: I is uniform, I = I_0 (tan(theta) - mu_1) / (mu_2 - tan(theta)), and
//! gamma_dot = I sqrt(p' / rho_grain) / d grows as sqrt(h - z). Integrated from the base,
//! the Bagnold profile
//!
//!     u(z) = (2 / 3) (I / d) sqrt(rho g cos(theta) / rho_grain) (h^(3/2) - (h - z)^(3/2)).
//!
//! Below theta = atan(mu_1) no I > 0 satisfies mu(I) = tan(theta): the layer stands.
//!
//! The layer is a strip of finite length L = 8 h. Its ends carry u_z = 0 and, as a nodal
//! load, the traction of the material beyond them, -sigma_xx = p' (exact, hydrostatic), so
//! that the uniform flow is the strip's solution; the PSPG stabilisation sees those loads as
//! body forces in the end elements, a disturbance that decays within about h, so the profile
//! is read on the middle column (4 h from either end).
//!
//! The law: mu_1 = tan(20.9 degrees), mu_2 = tan(32.76 degrees), I_0 = 0.279, Jop et al.'s
//! glass beads (the test checks the discretised law against its exact solution, not the
//! values), d = 35.04 mm and rho_grain = 2500 kg/m3 (docs/MODEL.md's rockfill), the bulk
//! density 1490 kg/m3, mu_s = 1e-3 Pa s (its stress mu_s gamma_dot is below 1e-6 of tau
//! here), m = 1e4 s.

use solid_node::fem::{solve_step, Numerics, Previous, Problem};
use solid_node::rheology::{Laws, MuI, Rheology};

const H: f64 = 1.0;
const RHO: f64 = 1490.0;
const G: f64 = 9.81;
const D: f64 = 0.03504;
const RHO_GRAIN: f64 = 2500.0;

fn mu_1() -> f64 {
    20.9f64.to_radians().tan()
}
fn mu_2() -> f64 {
    32.76f64.to_radians().tan()
}
const I_0: f64 = 0.279;

fn rheology() -> Rheology {
    Rheology {
        fluidised_viscosity: 1.0e-3,
        regularisation: 1.0e4,
        tan_friction: mu_1(),
        cohesion: 0.0,
        laws: Laws {
            friction: None,
            flow: Some(MuI {
                friction_rise: mu_2() - mu_1(),
                inertial_number_scale: I_0,
                grain_diameter: D,
                grain_density: RHO_GRAIN,
            }),
        },
    }
}

/// The Bagnold profile at slope theta \[rad\] (zero below atan(mu_1)).
fn bagnold(theta: f64, z: f64) -> f64 {
    let t = theta.tan();
    if t <= mu_1() {
        return 0.0;
    }
    let i = I_0 * (t - mu_1()) / (mu_2() - t);
    2.0 / 3.0
        * (i / D)
        * (RHO * G * theta.cos() / RHO_GRAIN).sqrt()
        * (H.powf(1.5) - (H - z).max(0.0).powf(1.5))
}

/// A structured strip of nx x nz cells (alternating diagonals), 0 <= z <= H.
fn strip(nx: usize, nz: usize, length: f64) -> (Vec<[f64; 2]>, Vec<[usize; 3]>) {
    let mut nodes = Vec::new();
    for j in 0..=nz {
        for i in 0..=nx {
            nodes.push([length * i as f64 / nx as f64, H * j as f64 / nz as f64]);
        }
    }
    let id = |i: usize, j: usize| i + (nx + 1) * j;
    let mut tris = Vec::new();
    for j in 0..nz {
        for i in 0..nx {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                tris.push([a, b, c]);
                tris.push([a, c, d]);
            } else {
                tris.push([a, b, d]);
                tris.push([b, c, d]);
            }
        }
    }
    (nodes, tris)
}

struct Flow {
    /// (z, u_x) on the middle column.
    middle: Vec<(f64, f64)>,
    iterations: u32,
}

/// The steady state at slope theta: one step of 1e6 s from rest (inertia rho / dt is
/// negligible), as the plane-Poiseuille verification does.
fn steady_flow(theta: f64, nx: usize, nz: usize) -> Flow {
    let length = 8.0 * H;
    let (nodes, tris) = strip(nx, nz, length);
    let n = nodes.len();
    let tol = 1e-9;
    let is_end = |p: &[f64; 2]| p[0] < tol || (p[0] - length).abs() < tol;
    let fixed: Vec<[bool; 2]> = nodes
        .iter()
        .map(|p| {
            let base = p[1] < tol;
            [base, base || is_end(p)]
        })
        .collect();
    let pressure_fixed: Vec<bool> = nodes.iter().map(|p| (p[1] - H).abs() < tol).collect();
    // Gravity in the tilted frame, per unit volume.
    let mut nodal_force = vec![[RHO * G * theta.sin(), -RHO * G * theta.cos()]; n];
    // The end traction p' = rho g cos(theta) (h - z), integrated against each end node's hat
    // function along the end (p' linear: (2 p_i + p_j) dz / 6 per segment), applied as a force
    // per unit volume over the node's lumped area (the element system integrates a nodal
    // force as a / 3 per element), pushing inward at both ends.
    let mut lumped = vec![0.0; n];
    for t in &tris {
        let [a, b, c] = t.map(|i| nodes[i]);
        let area = 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]));
        for &i in t {
            lumped[i] += area / 3.0;
        }
    }
    let dz = H / nz as f64;
    let p_exact = |z: f64| RHO * G * theta.cos() * (H - z);
    for (i, p) in nodes.iter().enumerate() {
        if !is_end(p) {
            continue;
        }
        let z = p[1];
        let mut load = 0.0;
        if z > tol {
            load += dz * (2.0 * p_exact(z) + p_exact(z - dz)) / 6.0;
        }
        if z < H - tol {
            load += dz * (2.0 * p_exact(z) + p_exact(z + dz)) / 6.0;
        }
        let inward = if p[0] < tol { 1.0 } else { -1.0 };
        nodal_force[i][0] += inward * load / lumped[i];
    }
    let element_force = vec![[0.0; 2]; tris.len()];
    let problem = Problem {
        nodes: &nodes,
        triangles: &tris,
        fixed: &fixed,
        pressure_fixed: &pressure_fixed,
        density: RHO,
        rheology: rheology(),
        nodal_force: &nodal_force,
        element_force: &element_force,
    };
    let zero = vec![[0.0; 2]; n];
    let p0: Vec<f64> = nodes.iter().map(|p| p_exact(p[1])).collect();
    let prev = Previous {
        velocity: &zero,
        acceleration: &zero,
        pressure: &p0,
    };
    let numerics = Numerics {
        picard_tolerance: 1e-9,
        picard_max_iterations: 400,
        ..Numerics::default()
    };
    let sol = solve_step(&problem, &prev, &numerics, 1.0e6).expect("steady solve");
    let middle = nodes
        .iter()
        .zip(&sol.velocity)
        .filter(|(p, _)| (p[0] - 0.5 * length).abs() < tol)
        .map(|(p, u)| (p[1], u[0]))
        .collect();
    Flow {
        middle,
        iterations: sol.iterations,
    }
}

/// At theta = 25 degrees (I = 0.133): the middle column's velocity against the Bagnold
/// profile, within 2 % of the surface speed (5.82 m/s) at every node. Measured 1.04 % on h /
/// 16 (1.93 % on h / 8, 0.50 % on h / 32: first order, from the shear rate's sqrt(h - z) at
/// the free surface; `the_bagnold_misfit_converges`). A missing factor 2/3 would be 50 %,
/// rho for rho_grain in I 30 %, p' for sqrt(p') a different shape: any is caught.
#[test]
fn steady_flow_is_the_bagnold_profile() {
    let theta = 25f64.to_radians();
    let flow = steady_flow(theta, 32, 16);
    let u_top = bagnold(theta, H);
    let mut worst: f64 = 0.0;
    for &(z, u) in &flow.middle {
        let e = (u - bagnold(theta, z)).abs() / u_top;
        eprintln!(
            "z {z:.4}  u {u:.5}  Bagnold {:.5}  error {e:.2e}",
            bagnold(theta, z)
        );
        worst = worst.max(e);
    }
    eprintln!(
        "Bagnold: surface {u_top:.4} m/s, largest error {:.3} % of it, {} iterations",
        100.0 * worst,
        flow.iterations
    );
    assert!(
        worst < 0.02,
        "largest error {worst:.4} of the surface speed"
    );
}

/// Below atan(mu_1) = 20.9 degrees the layer stands. "Stands" as the regularised law
/// allows (as `dry_slope.rs` defines it): at 19 degrees the stress ratio tau / p' =
/// tan(19) is r = 0.902 of mu_1 at every depth, and the Papanastasiou law mobilises it at a
/// uniform creep rate gamma_dot = -ln(1 - r) / m, so u(h) = -ln(1 - r) h / m = 2.32e-4 m/s
/// (the mu(I) term adds I / I_0 ~ 1e-5 of the stress, nothing). The middle column must
/// creep at that rate within 2 % (the law's unyielded material is as rigid as the Bingham
/// law's), below the yield flag's ln(100) h / m = 4.6e-4 m/s. At 22 degrees, 1.1 degrees
/// above, the same layer flows at the Bagnold speed (within 10 % here): the flip lies
/// between.
#[test]
fn no_flow_below_the_angle_of_mu_1() {
    let theta = 19f64.to_radians();
    let below = steady_flow(theta, 32, 16);
    let top_below = below.middle.iter().map(|m| m.1.abs()).fold(0.0, f64::max);
    let r = theta.tan() / mu_1();
    let creep = -(1.0 - r).ln() * H / 1.0e4;
    let above_theta = 22f64.to_radians();
    let above = steady_flow(above_theta, 32, 16);
    let top_above = above.middle.iter().map(|m| m.1).fold(0.0, f64::max);
    eprintln!(
        "19 deg: {top_below:.4e} m/s (creep {creep:.4e}); 22 deg: {top_above:.4} m/s (Bagnold {:.4})",
        bagnold(above_theta, H)
    );
    assert!(
        (top_below - creep).abs() < 0.02 * creep,
        "19 degrees moves at {top_below} m/s, creep {creep}"
    );
    assert!(top_below < 100f64.ln() * H / 1.0e4);
    assert!(
        (top_above - bagnold(above_theta, H)).abs() < 0.1 * bagnold(above_theta, H),
        "22 degrees moves at {top_above} m/s"
    );
}

/// The Bagnold profile's misfit converges with the mesh: measured on h / 32 (ignored:
/// 4 times the default test's cost).
#[test]
#[ignore = "a refinement study on h / 32, four times the default test's cost"]
fn the_bagnold_misfit_converges() {
    let theta = 25f64.to_radians();
    let u_top = bagnold(theta, H);
    for (nx, nz) in [(16, 8), (32, 16), (64, 32)] {
        let flow = steady_flow(theta, nx, nz);
        let worst = flow
            .middle
            .iter()
            .map(|&(z, u)| (u - bagnold(theta, z)).abs() / u_top)
            .fold(0.0, f64::max);
        eprintln!("h / {nz}: largest error {:.3} %", 100.0 * worst);
    }
}
