//! Fluid to solid, conservative: nodal forces whose sum is the integral of the force density
//! over the covered cells.

use mapper_node::fixtures::{case_a_dam, jittered_rectangle, Rng};
use mapper_node::{flume_grid, Overlaps, SolidMesh};

fn sums(f: &[f64]) -> [f64; 2] {
    let mut s = [0.0; 2];
    for k in 0..f.len() / 2 {
        s[0] += f[2 * k];
        s[1] += f[2 * k + 1];
    }
    s
}

#[test]
fn nodal_totals_sum_to_the_covered_integral() {
    // 64 cases drawn from a fixed seed: the same cases in every run.
    let mut rng = Rng::new(301);
    for _ in 0..64 {
        let nx = rng.int(1, 60);
        let nz = rng.int(1, 60);
        let mx = rng.int(1, 30);
        let mz = rng.int(1, 30);
        let x0 = rng.range(-0.5, 0.8);
        let x1 = rng.range(0.2, 1.5);
        let z0 = rng.range(-0.5, 0.8);
        let z1 = rng.range(0.2, 1.5);
        let jitter = rng.range(0.0, 0.24);
        let seed = rng.next_u64();

        if !(x1 > x0 + 0.05 && z1 > z0 + 0.05) {
            continue;
        }
        let grid = flume_grid(0.0, 1.0, 0.0, 1.0, nx, nz).unwrap();
        let mesh = jittered_rectangle(1, x0, x1, z0, z1, mx, mz, jitter, seed).unwrap();
        let o = Overlaps::build(&grid, &mesh).unwrap();
        let mut rng = Rng::new(seed ^ 1);
        // A density of both signs, so that the totals are not sums of positive terms only.
        let density: Vec<f64> = (0..2 * grid.cell_count())
            .map(|_| rng.range(-1e4, 1e4))
            .collect();
        let nodal = o.nodal_totals(&density, 2).unwrap();
        let covered = o.covered_area_per_cell(grid.cell_count());
        let integral = o.covered_integral(&covered, &density, 2).unwrap();
        // Scale: the integral of |density|, so a cancelling total is not compared to ~0.
        let scale: f64 = covered
            .iter()
            .enumerate()
            .map(|(c, a)| a * density[2 * c].abs().max(density[2 * c + 1].abs()))
            .sum();
        let s = sums(&nodal);
        for d in 0..2 {
            // Round-off of sums of ~1e4 products: 1e-12 relative to the absolute integral.
            assert!(
                (s[d] - integral[d]).abs() <= 1e-12 * scale.max(f64::MIN_POSITIVE),
                "component {d}: nodal sum {} vs integral {}",
                s[d],
                integral[d]
            );
        }
    }
}

/// The nodal split is the Galerkin one, F_k = integral of D_h N_k: then the first moment
/// sum_k F_k x_k equals the integral of D_h x (the N_k reproduce x), which for a mesh of
/// a rectangle R is sum over cells of D_c times the first moment of R within the cell,
/// known exactly. Splitting each piece's force equally among the three nodes would keep
/// the total but fail this.
#[test]
fn nodal_split_keeps_the_first_moment() {
    // 48 cases drawn from a fixed seed: the same cases in every run.
    let mut rng = Rng::new(302);
    for _ in 0..48 {
        let nx = rng.int(1, 40);
        let nz = rng.int(1, 40);
        let mx = rng.int(1, 25);
        let mz = rng.int(1, 25);
        let x0 = rng.range(0.0, 0.5);
        let x1 = rng.range(0.5, 1.0);
        let z0 = rng.range(0.0, 0.5);
        let z1 = rng.range(0.5, 1.0);
        let jitter = rng.range(0.0, 0.24);
        let seed = rng.next_u64();

        let grid = flume_grid(0.0, 1.0, 0.0, 1.0, nx, nz).unwrap();
        let mesh = jittered_rectangle(1, x0, x1, z0, z1, mx, mz, jitter, seed).unwrap();
        let o = Overlaps::build(&grid, &mesh).unwrap();
        let mut rng = Rng::new(seed ^ 2);
        let density: Vec<f64> = (0..grid.cell_count())
            .map(|_| rng.range(-1.0, 1.0))
            .collect();
        let nodal = o.nodal_totals(&density, 1).unwrap();
        let mut exact = [0.0; 2];
        let mut scale = 0.0;
        for j in 0..nz {
            for i in 0..nx {
                let [cx, cz] = grid.cell_corner([i, j]);
                let (xa, xb) = (x0.max(cx), x1.min(cx + grid.spacing[0]));
                let (za, zb) = (z0.max(cz), z1.min(cz + grid.spacing[1]));
                if xb > xa && zb > za {
                    let a = (xb - xa) * (zb - za);
                    let d = density[grid.cell_index([i, j])];
                    exact[0] += d * a * 0.5 * (xa + xb);
                    exact[1] += d * a * 0.5 * (za + zb);
                    scale += d.abs() * a;
                }
            }
        }
        for (dim, want) in exact.iter().enumerate() {
            let moment: f64 = (0..mesh.node_count())
                .map(|k| nodal[k] * mesh.node(k)[dim])
                .sum();
            // Round-off: 1e-12 of the integral of |D| (coordinates are at most 1 m).
            assert!(
                (moment - want).abs() <= 1e-12 * scale,
                "dim {dim}: {moment} vs {want}"
            );
        }
    }
}

/// Integral of each node's shape function over the triangles around it: A_t / 3 per triangle.
fn shape_integrals(mesh: &SolidMesh) -> Vec<f64> {
    let mut m = vec![0.0; mesh.node_count()];
    for t in 0..mesh.triangle_count() {
        let [a, b, c] = mesh.triangle(t);
        let area = 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]));
        for k in mesh.triangle_nodes(t) {
            m[k] += area / 3.0;
        }
    }
    m
}

#[test]
fn a_constant_density_gives_the_lumped_shape_integrals() {
    // Constant D over a mesh inside the grid: F_k = D * integral of N_k = D * sum of A_t / 3,
    // node by node, whatever the cells. Checks the split among nodes, not only the total.
    let grid = flume_grid(-1.0, 5.5, 0.0, 1.6, 325, 80).unwrap();
    let mesh = case_a_dam(1).unwrap();
    let o = Overlaps::build(&grid, &mesh).unwrap();
    let d = [120.0, -45.0];
    let density: Vec<f64> = (0..grid.cell_count()).flat_map(|_| d).collect();
    let nodal = o.nodal_totals(&density, 2).unwrap();
    let m = shape_integrals(&mesh);
    let worst = (0..mesh.node_count())
        .map(|k| {
            ((nodal[2 * k] - d[0] * m[k]).abs() / (d[0] * m[k]))
                .max((nodal[2 * k + 1] - d[1] * m[k]).abs() / (d[1].abs() * m[k]))
        })
        .fold(0.0, f64::max);
    println!("worst nodal relative error {worst:.3e}");
    // Round-off only: the shares are exact integrals of linear functions over the pieces.
    assert!(worst < 1e-11, "worst nodal relative error {worst:e}");
    let s = sums(&nodal);
    assert!((s[0] - d[0] * 1.9).abs() < 1e-12 * d[0] * 1.9);
    assert!((s[1] - d[1] * 1.9).abs() < 1e-12 * d[1].abs() * 1.9);
}

#[test]
fn a_density_varying_across_cells_loads_the_nodes_where_it_acts() {
    // D = 1 N/m3 in x only in the cells of x < 0.5 (the left half of the grid); the mesh covers
    // [0, 1] x [0, 1] with the nodes on the line x = 0.5. The nodes right of it (x > 0.5 + one
    // triangle) get nothing, the total is D times the left area.
    let grid = flume_grid(0.0, 1.0, 0.0, 1.0, 10, 10).unwrap();
    let mesh = jittered_rectangle(1, 0.0, 1.0, 0.0, 1.0, 20, 20, 0.0, 5).unwrap();
    let o = Overlaps::build(&grid, &mesh).unwrap();
    let density: Vec<f64> = (0..100)
        .flat_map(|c| if c % 10 < 5 { [1.0, 0.0] } else { [0.0, 0.0] })
        .collect();
    let nodal = o.nodal_totals(&density, 2).unwrap();
    let s = sums(&nodal);
    assert!((s[0] - 0.5).abs() < 1e-14, "total {}", s[0]);
    for k in 0..mesh.node_count() {
        if mesh.node(k)[0] > 0.5 + 0.05 + 1e-12 {
            assert_eq!(nodal[2 * k], 0.0, "node {k} at {:?}", mesh.node(k));
        }
    }
}
