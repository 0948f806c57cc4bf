//! Verification of the fluid solver in 3D (`FluidSolver<3>`, the same source as the 2D
//! solver with the dimension 3) against exact solutions, conservation and the 2D answer of
//! an extruded problem. Grids are coarse so the tests stay short.

use fluid_node::grid::{Grid, Grid2, Grid3, GridParams};
use fluid_node::pressure::PressureMethod;
use fluid_node::resistance::{Hydrograph, ResistanceLaw};
use fluid_node::solver::{
    Boundaries, FluidConfig, FluidSolver, Numerics, Physics, Rect, SideCondition, WallKind,
};

const RHO: f64 = 1000.0;
const G: f64 = 9.81;
const SLIP: SideCondition = SideCondition::Wall(WallKind::Slip);

fn grid3(lower: [f64; 3], upper: [f64; 3], cells: [usize; 3]) -> Grid3 {
    Grid::new(lower, upper, cells).expect("grid")
}

fn boxed(top: SideCondition, inlet: Option<(f64, f64)>) -> Boundaries {
    Boundaries {
        left: SLIP,
        right: SLIP,
        bottom: SLIP,
        top,
        front: SLIP,
        back: SLIP,
        inlet,
        left_outflow_above: None,
    }
}

fn solver3(
    grid: Grid3,
    physics: Physics,
    boundaries: Boundaries,
    hydrograph: &[[f64; 2]],
    obstacles: Vec<Rect>,
    method: PressureMethod,
) -> FluidSolver<3> {
    FluidSolver::new(FluidConfig {
        grid,
        physics,
        numerics: Numerics {
            pressure_solver: method,
            ..Numerics::default_for::<3>()
        },
        boundaries,
        obstacles,
        hydrograph: Hydrograph::new(hydrograph).expect("hydrograph"),
    })
    .expect("solver")
}

/// Porosity `n` in the cells whose centre lies in the box `lower`..`upper` (x, y, z).
fn porous_box(s: &mut FluidSolver<3>, lower: [f64; 3], upper: [f64; 3], n: f64) {
    let g = *s.grid();
    let mut field = s.porosity.clone();
    for (k, v) in field.iter_mut().enumerate() {
        let c = g.cell_centre(g.cell_multi_index(k));
        if (0..3).all(|a| c[a] > lower[a] && c[a] < upper[a]) {
            *v = n;
        }
    }
    s.set_porosity(&field).expect("porosity");
}

fn largest_speed(s: &FluidSolver<3>) -> f64 {
    s.u.iter().flatten().fold(0.0f64, |m, u| m.max(u.abs()))
}

#[test]
fn still_water_with_a_porous_block_in_3d_stays_hydrostatic_to_round_off() {
    // 1 m x 0.4 m x 0.6 m box, 5 cm cells, water to 0.40 m (a face), a block of n = 0.41
    // in the middle of the width (so its y faces are inside the water) and an obstacle
    // across the width. The predictor's gravity velocity h n_f g must be undone face by
    // face by the pressure: p = rho g (0.4 - z) at every wet centre, whatever the porosity.
    for method in [PressureMethod::Cholesky, PressureMethod::Multigrid] {
        let g = grid3([0.0, 0.0, 0.0], [1.0, 0.4, 0.6], [20, 8, 12]);
        let obstacle = Rect {
            x_min: 0.80,
            x_max: 0.90,
            z_min: 0.0,
            z_max: 0.20,
        };
        let mut s = solver3(
            g,
            Physics::default(),
            boxed(SideCondition::Outflow, None),
            &[[0.0, 0.0]],
            vec![obstacle],
            method,
        );
        porous_box(&mut s, [0.3, 0.1, 0.0], [0.6, 0.3, 0.3], 0.41);
        let level = 0.40;
        s.fill_still_water(level, 10.0);
        let v0 = s.stored_volume();
        let mut t = 0.0;
        for _ in 0..20 {
            s.advance(t, 0.1).expect("step");
            t += 0.1;
        }
        let mut worst: f64 = 0.0;
        let mut wet = 0;
        for k in 0..g.cell_count() {
            if s.is_solid(k) || s.fraction[k] < 0.5 {
                continue;
            }
            wet += 1;
            let z = g.cell_centre(g.cell_multi_index(k))[2];
            let exact = RHO * G * (level - z);
            worst = worst.max((s.pressure[k] - exact).abs());
        }
        let umax = largest_speed(&s);
        println!(
            "3D hydrostatic ({method:?}): {wet} wet cells, largest |p - rho g (h - z)| {worst:.3e} Pa, max |u| {umax:.3e} m/s, {} sub-steps",
            s.substeps
        );
        assert_eq!(wet, 20 * 8 * 8 - 2 * 8 * 4, "the water moved");
        // Round-off: p is about rho g h = 4e3 Pa; 1e-12 of it (4e-9 Pa) is a hundred
        // times what the multigrid's 1e-10 residual leaves (measured 3e-11 Pa); a missing n on gravity or on the pressure gradient
        // in the block puts p off by tens of percent there and moves the water.
        assert!(
            worst < 1e-12 * RHO * G * level,
            "pressure off by {worst} Pa"
        );
        // At rest to round-off (the gravity velocity is h n g ~ 0.1 m/s before projection).
        assert!(umax < 1e-11, "spurious currents: {umax} m/s");
        assert!(
            (s.stored_volume() - v0).abs() < 1e-13 * v0,
            "volume changed at rest"
        );
        // The bottom heads read the level in open water, in the block and beside the
        // obstacle, on the centreline and off it.
        for (x, y) in [(0.1, 0.2), (0.45, 0.2), (0.45, 0.05), (0.9, 0.37)] {
            let h = s.bottom_head(x, y);
            assert!(
                (h - level).abs() < 1e-9 * level,
                "head {h} m at ({x}, {y}) m, level {level} m"
            );
        }
    }
}

/// Steady uniform flow through a porous column of n = 0.41 along `axis` (0 = x, 1 = y,
/// 2 = z), the Darcy velocity `darcy_u` entering through the lower side and leaving
/// through zero pressure at the upper side. Returns (-dp/ds, the exact
/// value D(u) + rho g e_z . e_s, the largest relative departure of the face velocities
/// along the axis from u).
fn ergun_column(axis: usize, law: ResistanceLaw, darcy_u: f64) -> (f64, f64, f64) {
    let mut upper = [0.1, 0.1, 0.1];
    let mut cells = [2, 2, 2];
    upper[axis] = 2.0;
    cells[axis] = 40;
    let g = grid3([0.0; 3], upper, cells);
    // Gravity only along a vertical column: across a horizontal one it would meet the
    // zero pressure of the outflow end at every height and stir the water there.
    let physics = Physics {
        resistance: law,
        gravity: if axis == 2 { [0.0, -G] } else { [0.0, 0.0] },
        ..Physics::default()
    };
    let mut b = boxed(SLIP, None);
    let inflow = SideCondition::Inflow(darcy_u);
    match axis {
        0 => (b.left, b.right) = (inflow, SideCondition::Outflow),
        1 => (b.front, b.back) = (inflow, SideCondition::Outflow),
        _ => (b.bottom, b.top) = (inflow, SideCondition::Outflow),
    }
    let mut s = solver3(
        g,
        physics,
        b,
        &[[0.0, 0.0]],
        vec![],
        PressureMethod::Multigrid,
    );
    let n = 0.41;
    s.set_porosity(&vec![n; g.cell_count()]).expect("porosity");
    s.fill_still_water(10.0, 10.0);
    let mut t = 0.0;
    for _ in 0..10 {
        s.advance(t, 0.1).expect("step");
        t += 0.1;
    }
    // Between cells 10 and 30 along the axis, in the first cell across.
    let mut a = [0usize; 3];
    let mut b_ = [0usize; 3];
    a[axis] = 10;
    b_[axis] = 30;
    let ds = g.spacing[axis];
    let grad = (s.pressure[g.cell_index(a)] - s.pressure[g.cell_index(b_)]) / (20.0 * ds);
    let mut u = [0.0; 3];
    u[axis] = darcy_u;
    let d = law.force(n, 1e-3, RHO, u)[axis];
    let weight = if axis == 2 { RHO * G } else { 0.0 };
    let shape = g.face_shape(axis);
    let mut worst: f64 = 0.0;
    for (f, &v) in s.u[axis].iter().enumerate() {
        let mut idx = [0usize; 3];
        let mut rest = f;
        for q in 0..3 {
            idx[q] = rest % shape[q];
            rest /= shape[q];
        }
        if idx[axis] > 0 && idx[axis] < cells[axis] {
            worst = worst.max((v - darcy_u).abs() / darcy_u);
        }
    }
    (grad, d + weight, worst)
}

#[test]
fn a_porous_column_along_each_axis_has_the_ergun_pressure_gradient() {
    // Uniform flow: the predictor gives u* = beta (u + h n g_s), the projection removes
    // u* - u, so -dp/ds = D(u) + rho g (along z) exactly, the point-implicit factor beta
    // cancelling; only the pressure solve's round-off is left.
    let quadratic = ResistanceLaw::Quadratic {
        alpha: 2.0e6,
        beta: 1.5e4,
    };
    for axis in 0..3 {
        for (law, u) in [
            (ResistanceLaw::default(), 0.005),
            (ResistanceLaw::default(), 0.05),
            (quadratic, 0.03),
        ] {
            let (grad, exact, worst_u) = ergun_column(axis, law, u);
            let e = (grad - exact) / exact;
            println!(
                "column along axis {axis}, {law:?}, u = {u} m/s: -dp/ds = {grad:.9e} Pa/m, exact {exact:.9e} ({e:+.1e}); face velocities within {worst_u:.1e} of u"
            );
            // 1e-8: the CG stops at a relative residual of 1e-10; a missing n, a wrong
            // Ergun constant or the weight on the wrong axis are off by percent or more.
            assert!(e.abs() < 1e-8, "axis {axis}: {grad} against {exact}");
            assert!(
                worst_u < 1e-9,
                "axis {axis}: the flow is not uniform ({worst_u})"
            );
        }
    }
}

/// Steady seepage through a rectangular porous dam on a free outfall (the 2D test of
/// tests/verification.rs) in 2D: the reservoir head h1 [m] and outflow / q over the last
/// 5 s.
fn charny_2d(cells_per_m: usize) -> (f64, f64) {
    let (physics, boundaries, q, nx, nz) = charny_setup(cells_per_m);
    let g: Grid2 = GridParams {
        x_min: -0.3,
        x_max: 1.0,
        z_min: 0.0,
        z_max: 0.6,
        nx,
        nz,
        y_min: None,
        y_max: None,
        ny: None,
    }
    .to_grid()
    .expect("grid");
    let mut s = FluidSolver::new(FluidConfig {
        grid: g,
        physics,
        numerics: Numerics::default(),
        boundaries,
        obstacles: vec![],
        hydrograph: Hydrograph::new(&[[0.0, q * physics.flume_width]]).expect("h"),
    })
    .expect("solver");
    let field: Vec<f64> = (0..g.cell_count())
        .map(|k| {
            if g.cell_centre(g.cell_multi_index(k))[0] > 0.0 {
                0.4
            } else {
                1.0
            }
        })
        .collect();
    s.set_porosity(&field).expect("porosity");
    s.fill_still_water(0.4, 0.0);
    s.fill_still_water(0.28, 10.0);
    s.restart_balance();
    let mut t = 0.0;
    while t < CHARNY_TIME - 1e-9 {
        s.advance(t, 5.0).expect("seepage 2D");
        t += 5.0;
    }
    let before = s.balance.outflow;
    s.advance(t, 5.0).expect("seepage 2D");
    (s.bottom_head(-0.15), (s.balance.outflow - before) / 5.0 / q)
}

const CHARNY_TIME: f64 = 400.0;

fn charny_setup(cells_per_m: usize) -> (Physics, Boundaries, f64, usize, usize) {
    // Linear (Darcy) law: D = alpha mu u, hydraulic conductivity K = rho g / (alpha mu);
    // Charny: q = K h1^2 / (2 L) exactly for a rectangular dam on a free outfall.
    let k_hyd = 0.01;
    let alpha = RHO * G / (k_hyd * 1e-3);
    let q = k_hyd * 0.4 * 0.4 / 2.0;
    let physics = Physics {
        resistance: ResistanceLaw::Quadratic { alpha, beta: 0.0 },
        ..Physics::default()
    };
    let boundaries = Boundaries {
        right: SideCondition::Outflow,
        ..boxed(SideCondition::Outflow, Some((0.0, 0.1)))
    };
    (
        physics,
        boundaries,
        q,
        (13 * cells_per_m) / 10,
        (6 * cells_per_m) / 10,
    )
}

/// The same dam extruded across `ny` cells of a 0.1 m width in 3D: h1 [m], outflow /
/// (q L_y), the largest |u_y| [m/s] and the spread of h1 across y [m].
fn charny_3d(cells_per_m: usize, ny: usize, method: PressureMethod) -> (f64, f64, f64, f64) {
    let (physics, boundaries, q, nx, nz) = charny_setup(cells_per_m);
    let width = 0.1;
    let g = grid3([-0.3, 0.0, 0.0], [1.0, width, 0.6], [nx, ny, nz]);
    let mut s = solver3(
        g,
        physics,
        boundaries,
        &[[0.0, q * physics.flume_width]],
        vec![],
        method,
    );
    porous_box(&mut s, [0.0, -1.0, -1.0], [10.0, 10.0, 10.0], 0.4);
    s.fill_still_water(0.4, 0.0);
    s.fill_still_water(0.28, 10.0);
    s.restart_balance();
    let mut t = 0.0;
    while t < CHARNY_TIME - 1e-9 {
        s.advance(t, 5.0).expect("seepage 3D");
        t += 5.0;
    }
    let before = s.balance.outflow;
    s.advance(t, 5.0).expect("seepage 3D");
    let out = (s.balance.outflow - before) / 5.0 / (q * width);
    let heads: Vec<f64> = (0..ny)
        .map(|j| s.bottom_head(-0.15, (j as f64 + 0.5) * width / ny as f64))
        .collect();
    let spread = heads.iter().cloned().fold(f64::MIN, f64::max)
        - heads.iter().cloned().fold(f64::MAX, f64::min);
    let uy = s.u[1].iter().fold(0.0f64, |m, u| m.max(u.abs()));
    (s.bottom_head(-0.15, 0.5 * width), out, uy, spread)
}

#[test]
fn charny_seepage_extruded_across_y_gives_the_2d_answer() {
    let cells_per_m = 20;
    let exact = 0.4;
    let (h2, out2) = charny_2d(cells_per_m);
    for method in [PressureMethod::Cholesky, PressureMethod::Multigrid] {
        let (h3, out3, uy, spread) = charny_3d(cells_per_m, 2, method);
        println!(
            "Charny at {cells_per_m} cells/m ({method:?} in 3D): 2D h1 = {h2:.9} m (outflow/q {out2:.5}), 3D h1 = {h3:.9} m (outflow/(q W) {out3:.5}), 3D - 2D {:+.2e} m, max |u_y| {uy:.1e} m/s, spread across y {spread:.1e} m; exact {exact}",
            h3 - h2
        );
        // The extruded problem has no y flow and the 3D steps reduce to the 2D ones (the
        // side walls mirror f in the interface normal), so the 3D answer is the 2D one but
        // for the round-off of another pressure matrix, over 400 s of a moving free
        // surface (measured 3e-13 m with the Cholesky, 3e-12 m with the multigrid):
        // 1e-10 m. A wrong y face area, a missing y term or a flux booked per metre
        // instead of over the width moves h1 by percent.
        assert!((h3 - h2).abs() < 1e-10, "3D {h3} m against 2D {h2} m");
        assert!(uy < 1e-12, "flow across y: {uy} m/s");
        assert!(spread < 1e-12, "heads differ across y by {spread} m");
        // As in 2D: steady within 1%, h1 within 3% of Charny's.
        assert!((out3 - 1.0).abs() < 0.01, "not steady: {out3}");
        assert!(((h3 - exact) / exact).abs() < 0.03, "h1 = {h3} m");
    }
}

#[test]
fn filling_a_3d_reservoir_stores_the_inflow_to_round_off() {
    // 2 m x 0.5 m x 0.8 m tank, 10 cm cells, the inlet across the whole width over
    // z = 0..0.3 m, a porous block (n = 0.41) on part of the width; Q rises to 24.6 L/s
    // for the 2.46 m flume (q = 0.01 m2/s, so 5 L/s into this 0.5 m width) in 5 s.
    let g = grid3([0.0, 0.0, 0.0], [2.0, 0.5, 0.8], [20, 5, 8]);
    let hydro = [[0.0, 0.0], [5.0, 0.0246], [100.0, 0.0246]];
    let mut s = solver3(
        g,
        Physics::default(),
        boxed(SideCondition::Outflow, Some((0.0, 0.3))),
        &hydro,
        vec![],
        PressureMethod::Multigrid,
    );
    porous_box(&mut s, [1.0, 0.1, 0.0], [1.6, 0.35, 0.5], 0.41);
    s.restart_balance();
    let mut t = 0.0;
    while t < 20.0 - 1e-9 {
        s.advance(t, 0.5).expect("step");
        t += 0.5;
    }
    let b = s.balance;
    let stored = s.stored_volume() - b.stored_initial;
    let closure = b.inflow - b.outflow + b.clipping - stored;
    let expected = Hydrograph::new(&hydro).expect("h").volume(0.0, 20.0) / 2.46 * 0.5;
    println!(
        "3D filling: stored {stored:.9} m3, inflow {:.9} m3, hydrograph {expected:.9} m3, outflow {:.1e}, clipping {:.1e} m3, closure {closure:.1e} m3, {} sub-steps",
        b.inflow, b.outflow, b.clipping, s.substeps
    );
    assert_eq!(b.outflow, 0.0, "water left the tank");
    // The fluxes conserve sum n f V: what entered is stored, less what clipping removed,
    // to the round-off of some 10^5 flux additions (1e-12 of 0.1 m3).
    assert!(closure.abs() < 1e-12 * expected, "closure {closure:e} m3");
    // The inlet takes in q L_y: the midpoint rule of each sub-step is exact on the linear
    // pieces, so only the sub-step across the kink at 5 s errs (h^2 dq/dt: 1e-7 of it);
    // a face counted twice or missed at the walls is 20% off.
    assert!(
        (b.inflow - expected).abs() < 1e-6 * expected,
        "inflow {} m3 against {expected} m3",
        b.inflow
    );
    // Clipping is the scheme's loss, small: 0.5% as in 2D.
    assert!(
        b.clipping.abs() < 5e-3 * expected,
        "clipping {}",
        b.clipping
    );
}

/// A water column collapsing in a closed box onto a porous block, everything symmetric
/// about the box's mid-width: the state after `t_end` on a pool of `threads` threads.
fn collapsing_column(threads: usize, t_end: f64) -> FluidSolver<3> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| {
        let g = grid3([0.0, 0.0, 0.0], [0.6, 0.3, 0.3], [24, 12, 12]);
        let mut s = solver3(
            g,
            Physics::default(),
            boxed(SideCondition::Outflow, None),
            &[[0.0, 0.0]],
            vec![],
            PressureMethod::Multigrid,
        );
        porous_box(&mut s, [0.3, 0.075, 0.0], [0.45, 0.225, 0.1], 0.41);
        // The column: x < 0.2 m, the middle half of the width, 0.2 m high.
        let mut f = s.fraction.clone();
        for (k, v) in f.iter_mut().enumerate() {
            let c = g.cell_centre(g.cell_multi_index(k));
            if c[0] < 0.2 && c[1] > 0.075 && c[1] < 0.225 && c[2] < 0.2 {
                *v = 1.0;
            }
        }
        s.fraction = f;
        s.restart_balance();
        s.advance(0.0, t_end).expect("collapse");
        s
    })
}

#[test]
fn a_3d_flow_is_mirror_symmetric_across_y_and_the_same_on_one_and_two_threads() {
    // A genuinely 3D flow (the column spreads across y as well as along x, into and
    // around a block): the y code paths must treat both directions alike, and the
    // parallel loops must not change a bit.
    let s = collapsing_column(2, 0.3);
    let one = collapsing_column(1, 0.3);
    assert!(
        s.fraction == one.fraction && s.pressure == one.pressure && s.u == one.u,
        "the result depends on the thread count"
    );
    let g = *s.grid();
    let [nx, ny, nz] = g.cells;
    let (mut worst_f, mut worst_p, mut spread) = (0.0f64, 0.0f64, 0.0f64);
    for l in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let k = g.cell_index([i, j, l]);
                let m = g.cell_index([i, ny - 1 - j, l]);
                worst_f = worst_f.max((s.fraction[k] - s.fraction[m]).abs());
                worst_p = worst_p.max((s.pressure[k] - s.pressure[m]).abs());
                if j == 0 && s.fraction[k] > 0.0 {
                    spread = spread.max(g.cell_centre([i, j, l])[0]);
                }
            }
        }
    }
    // The flow reached the side walls (the water spread across y, not only along x).
    let wall_water: f64 = (0..nx * nz)
        .map(|c| s.fraction[g.cell_index([c % nx, 0, c / nx])])
        .sum();
    println!(
        "3D collapse, {} sub-steps: mirror differences f {worst_f:.1e}, p {worst_p:.1e} Pa; water at the y wall {wall_water:.3} cells, out to x = {spread:.3} m; clipping {:.1e} m3",
        s.substeps,
        s.balance.clipping
    );
    assert!(
        wall_water > 1.0,
        "a vacuous test: no water reached the side wall"
    );
    // Round-off of sums taken in mirrored order (measured 6e-16 in f, 6e-13 Pa in p of
    // some 2e3 Pa): 1e-13 and 1e-9 Pa; a y stencil off by a face or a sign breaks the
    // mirror by 1e-2 or more.
    assert!(worst_f < 1e-13, "f not symmetric across y: {worst_f}");
    assert!(worst_p < 1e-9, "p not symmetric across y: {worst_p} Pa");
    // The fluxes conserve the water; only the clipping changes it (booked).
    let b = s.balance;
    let closure = b.inflow - b.outflow + b.clipping - (s.stored_volume() - b.stored_initial);
    assert!(
        closure.abs() < 1e-14 * b.stored_initial,
        "closure {closure:e} m3 of {} m3",
        b.stored_initial
    );
}
