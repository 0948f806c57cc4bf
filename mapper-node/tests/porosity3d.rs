//! Solid to fluid in 3D: the solid volume of tetrahedra in each grid cell by exact clipping,
//! conserved to round-off, against exact per-cell volumes where they are known.

use mapper_node::fixtures::Rng;
use mapper_node::fixtures3::{cube, extruded, jittered_box, soup};
use mapper_node::overlap3::porosity_from_covered;
use mapper_node::sum::sum;
use mapper_node::{flume_grid3, Overlaps3, TetMesh};
use schemas::grid::Grid3;

/// Volume of `{alpha . u <= s}` within the unit cube, alpha > 0 (inclusion-exclusion over the
/// cube's corners): the exact solid volume of a corner tetrahedron in a cell, in cell units.
fn corner_cut_volume(alpha: [f64; 3], s: f64) -> f64 {
    let total: f64 = alpha.iter().sum();
    if s <= 0.0 {
        return 0.0;
    }
    if s >= total {
        return 1.0;
    }
    let mut v = 0.0;
    for subset in 0..8usize {
        let shift: f64 = (0..3)
            .filter(|&a| subset >> a & 1 == 1)
            .map(|a| alpha[a])
            .sum();
        let sign = if subset.count_ones() % 2 == 0 {
            1.0
        } else {
            -1.0
        };
        v += sign * (s - shift).max(0.0).powi(3);
    }
    v / (6.0 * alpha[0] * alpha[1] * alpha[2])
}

fn tet_mesh(nodes: &[[f64; 3]], tets: &[[u32; 4]]) -> TetMesh {
    TetMesh::new(
        1,
        nodes.iter().flatten().copied().collect(),
        tets.iter().flatten().copied().collect(),
    )
    .unwrap()
}

fn mesh_volume(mesh: &TetMesh) -> f64 {
    sum((0..mesh.tet_count()).map(|t| mesh.tet_volume(t)))
}

/// Length of the overlap of `[a0, a1]` and `[b0, b1]`.
fn overlap(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    (a1.min(b1) - a0.max(b0)).max(0.0)
}

/// Exact volume of the box `[lo, hi]` in each cell of the grid.
fn box_in_cells(grid: &Grid3, lo: [f64; 3], hi: [f64; 3]) -> Vec<f64> {
    (0..grid.cell_count())
        .map(|c| {
            let idx = grid.cell_multi_index(c);
            let corner = grid.cell_corner(idx);
            (0..3)
                .map(|a| overlap(lo[a], hi[a], corner[a], corner[a] + grid.spacing[a]))
                .product()
        })
        .collect()
}

/// A tetrahedron inside one cell: all its volume in that cell, none elsewhere.
#[test]
fn one_tetrahedron_in_one_cell() {
    let grid = flume_grid3([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [4, 3, 5]).unwrap();
    // Inside cell (1, 2, 3): x in [0.25, 0.5], y in [2/3, 1], z in [0.6, 0.8].
    let m = tet_mesh(
        &[
            [0.26, 0.70, 0.61],
            [0.49, 0.72, 0.65],
            [0.30, 0.98, 0.62],
            [0.35, 0.80, 0.79],
        ],
        &[[0, 1, 2, 3]],
    );
    let o = Overlaps3::build(&grid, &m).unwrap();
    let covered = o.covered_volume_per_cell();
    let target = grid.cell_index([1, 2, 3]);
    let v = m.tet_volume(0);
    assert_eq!(o.pieces(), 1);
    // One piece, the tetrahedron itself: round-off of one volume formula against another.
    assert!(
        (covered[target] - v).abs() < 1e-15 * v,
        "{} vs {v}",
        covered[target]
    );
    assert!(covered
        .iter()
        .enumerate()
        .all(|(c, &x)| c == target || x == 0.0));
    assert!((o.inside_piece_volume - o.inside_volume).abs() < 1e-15 * v);
}

/// The corner tetrahedron `x / a + y / b + z / c <= 1` over many cells of a grid whose
/// spacing differs per axis: each cell's solid volume against the exact inclusion-exclusion
/// formula, 1e-13 of the cell volume; the sum against abc / 6, 1e-13 relative.
#[test]
fn one_tetrahedron_over_many_cells_is_exact_per_cell() {
    for (abc, cells) in [
        ([1.0, 1.0, 1.0], [10, 10, 10]),
        ([0.9, 0.7, 0.55], [13, 8, 11]),
        ([0.31, 0.83, 0.47], [7, 19, 5]),
    ] {
        // The grid from the tetrahedron's corner at the origin to 1 m: the corner on a node.
        let grid = flume_grid3([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], cells).unwrap();
        let [a, b, c] = abc;
        let m = tet_mesh(
            &[[0.0, 0.0, 0.0], [a, 0.0, 0.0], [0.0, b, 0.0], [0.0, 0.0, c]],
            &[[0, 1, 2, 3]],
        );
        let o = Overlaps3::build(&grid, &m).unwrap();
        let covered = o.covered_volume_per_cell();
        let h = grid.spacing;
        let cell = grid.cell_volume();
        let alpha = [h[0] / a, h[1] / b, h[2] / c];
        let mut worst: f64 = 0.0;
        for (k, &got) in covered.iter().enumerate() {
            let [i, j, l] = grid.cell_multi_index(k);
            let s = 1.0 - (i as f64 * h[0] / a + j as f64 * h[1] / b + l as f64 * h[2] / c);
            let exact = corner_cut_volume(alpha, s) * cell;
            worst = worst.max((got - exact).abs() / cell);
        }
        assert!(
            worst < 1e-13,
            "{abc:?} on {cells:?}: worst cell error {worst:e} of a cell"
        );
        let exact = a * b * c / 6.0;
        let total = sum(covered.iter().copied());
        assert!((total - exact).abs() < 1e-13 * exact, "{total} vs {exact}");
        println!(
            "corner tetrahedron {abc:?} on {cells:?}: worst cell {worst:.2e}, total {:.2e}",
            (total - exact).abs() / exact
        );
    }
}

/// A box in five and in six tetrahedra, its faces on cell faces (aligned) and across
/// cells (not aligned): every cell's solid volume is the exact box-cell overlap, 1e-14 of a
/// cell volume, so the cells fully inside have porosity exactly n_r to round-off.
#[test]
fn cube_in_five_or_six_tetrahedra() {
    let grid = flume_grid3([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [8, 8, 8]).unwrap();
    for (lo, hi) in [
        ([0.25, 0.25, 0.25], [0.75, 0.75, 0.75]),
        ([0.125, 0.375, 0.0], [1.0, 0.875, 0.625]),
        ([0.13, 0.21, 0.05], [0.77, 0.69, 0.93]),
    ] {
        for six in [false, true] {
            let m = cube(1, lo, hi, six).unwrap();
            let o = Overlaps3::build(&grid, &m).unwrap();
            let covered = o.covered_volume_per_cell();
            let exact = box_in_cells(&grid, lo, hi);
            let cell = grid.cell_volume();
            let worst = covered
                .iter()
                .zip(&exact)
                .map(|(g, e)| (g - e).abs() / cell)
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-14,
                "box {lo:?}-{hi:?}, six {six}: worst {worst:e}"
            );
            println!("box {lo:?}-{hi:?}, six {six}: worst cell {worst:.2e} of a cell");
            let (porosity, _, clamped) = porosity_from_covered(&covered, cell, 0.41);
            for (c, e) in exact.iter().enumerate() {
                if *e == cell {
                    assert!(
                        (porosity[c] - 0.41).abs() < 1e-14,
                        "full cell {c}: {}",
                        porosity[c]
                    );
                }
            }
            assert!(clamped < 1e-15 * cell * 512.0);
        }
    }
}

/// A cube turned against the grid (not aligned at all), in six tetrahedra: the cells whose
/// eight corners lie inside it are full to round-off (porosity n_r, 1e-14), and the total is
/// the cube's volume, 1e-13 relative.
#[test]
fn turned_cube_fills_the_cells_inside_it() {
    let grid = flume_grid3([-1.0, 1.0], [-1.0, 1.0], [-1.0, 1.0], [16, 16, 16]).unwrap();
    // A rotation about (1, 2, 3) / |.| by 0.7 rad, Rodrigues' formula.
    let axis = {
        let n = (1.0f64 + 4.0 + 9.0).sqrt();
        [1.0 / n, 2.0 / n, 3.0 / n]
    };
    let (s, c) = 0.7f64.sin_cos();
    let rotate = |p: [f64; 3]| -> [f64; 3] {
        let d = axis[0] * p[0] + axis[1] * p[1] + axis[2] * p[2];
        let x = [
            axis[1] * p[2] - axis[2] * p[1],
            axis[2] * p[0] - axis[0] * p[2],
            axis[0] * p[1] - axis[1] * p[0],
        ];
        std::array::from_fn(|k| p[k] * c + x[k] * s + axis[k] * d * (1.0 - c))
    };
    let half = 0.6;
    let cube6 = cube(1, [-half; 3], [half; 3], true).unwrap();
    let nodes: Vec<f64> = (0..8).flat_map(|k| rotate(cube6.node(k))).collect();
    let m = TetMesh::new(1, nodes, cube6.tets().to_vec()).unwrap();
    let o = Overlaps3::build(&grid, &m).unwrap();
    let covered = o.covered_volume_per_cell();
    let cell = grid.cell_volume();
    // Inside the turned cube: the back-rotated point within the half-width.
    let inside = |p: [f64; 3]| {
        let d = axis[0] * p[0] + axis[1] * p[1] + axis[2] * p[2];
        let x = [
            axis[1] * p[2] - axis[2] * p[1],
            axis[2] * p[0] - axis[0] * p[2],
            axis[0] * p[1] - axis[1] * p[0],
        ];
        let q: [f64; 3] = std::array::from_fn(|k| p[k] * c - x[k] * s + axis[k] * d * (1.0 - c));
        q.iter().all(|v| v.abs() < half - 1e-9)
    };
    let mut full = 0;
    let mut worst_full: f64 = 0.0;
    for (k, &v) in covered.iter().enumerate() {
        let corner = grid.cell_corner(grid.cell_multi_index(k));
        let all_in = (0..8).all(|b| {
            inside(std::array::from_fn(|a| {
                corner[a]
                    + if b >> a & 1 == 1 {
                        grid.spacing[a]
                    } else {
                        0.0
                    }
            }))
        });
        if all_in {
            full += 1;
            worst_full = worst_full.max((v - cell).abs() / cell);
            assert!((v - cell).abs() < 1e-14 * cell, "cell {k}: {v} of {cell}");
        }
    }
    assert!(full > 100, "{full} full cells");
    let exact = (2.0 * half).powi(3);
    let total = sum(covered.iter().copied());
    assert!((total - exact).abs() < 1e-13 * exact, "{total} vs {exact}");
    println!(
        "turned cube: {full} full cells, worst {worst_full:.2e} of a cell, total {:.2e}",
        (total - exact).abs() / exact
    );
}

/// Random soups of overlapping tetrahedra of any shape, from a hundredth of the grid to the
/// whole of it, on random grids: the pieces of the tetrahedra inside the grid add up to
/// their volume, 1e-12 relative (round-off of up to ~1e5 pieces; one lost cell would be
/// 1e-3 or more).
#[test]
fn random_tetrahedra_are_conserved() {
    let mut rng = Rng::new(401);
    let mut worst: f64 = 0.0;
    for case in 0..24 {
        let cells = [rng.int(1, 25), rng.int(1, 25), rng.int(1, 25)];
        let grid = flume_grid3([0.0, 1.0], [-0.5, 0.5], [0.0, 0.7], cells).unwrap();
        let m = soup(
            1,
            [0.0, -0.5, 0.0],
            [1.0, 0.5, 0.7],
            rng.int(1, 150),
            rng.next_u64(),
        )
        .unwrap();
        let o = Overlaps3::build(&grid, &m).unwrap();
        let exact = mesh_volume(&m);
        let covered = sum(o.covered_volume_per_cell());
        let err = (covered - exact).abs() / exact;
        worst = worst.max(err);
        assert!(err < 1e-12, "case {case}: {covered} vs {exact} ({err:e})");
        assert!((o.inside_volume - exact).abs() < 1e-12 * exact);
        assert!((o.inside_piece_volume - o.inside_volume).abs() < 1e-12 * exact);
    }
    println!("random soups: worst relative volume error {worst:.2e}");
}

/// A jittered box mesh (six tetrahedra per cube, conforming, interior nodes moved) on random
/// grids: covered volume = box volume, 1e-12 relative; every cell's solid volume the exact
/// box-cell overlap, 1e-12 of a cell (the tetrahedra tile the box, so the jitter must not
/// show in any cell).
#[test]
fn jittered_box_meshes_tile_the_cells_exactly() {
    let mut rng = Rng::new(402);
    let (mut worst_cell, mut worst_total): (f64, f64) = (0.0, 0.0);
    for case in 0..16 {
        let cells = [rng.int(1, 20), rng.int(1, 20), rng.int(1, 20)];
        let grid = flume_grid3([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], cells).unwrap();
        let lo = [
            rng.range(0.0, 0.4),
            rng.range(0.0, 0.4),
            rng.range(0.0, 0.4),
        ];
        let hi = [
            rng.range(0.6, 1.0),
            rng.range(0.6, 1.0),
            rng.range(0.6, 1.0),
        ];
        let m = [rng.int(1, 12), rng.int(1, 12), rng.int(1, 12)];
        let mesh = jittered_box(1, lo, hi, m, rng.range(0.0, 0.12), rng.next_u64()).unwrap();
        let o = Overlaps3::build(&grid, &mesh).unwrap();
        let covered = o.covered_volume_per_cell();
        let exact = box_in_cells(&grid, lo, hi);
        let cell = grid.cell_volume();
        let worst = covered
            .iter()
            .zip(&exact)
            .map(|(g, e)| (g - e).abs() / cell)
            .fold(0.0, f64::max);
        assert!(worst < 1e-12, "case {case}: worst cell {worst:e}");
        let v: f64 = (0..3).map(|a| hi[a] - lo[a]).product();
        let total = sum(covered.iter().copied());
        assert!((total - v).abs() < 1e-12 * v, "case {case}: {total} vs {v}");
        worst_cell = worst_cell.max(worst);
        worst_total = worst_total.max((total - v).abs() / v);
    }
    println!(
        "jittered boxes: worst cell {worst_cell:.2e} of a cell, worst total {worst_total:.2e}"
    );
}

/// A box overlapping the grid's boundary on every side: only the part inside is covered,
/// the exact intersection volume per cell, 1e-14 of a cell.
#[test]
fn only_the_part_inside_the_grid_is_covered() {
    let grid = flume_grid3([0.0, 1.0], [0.0, 2.0], [0.0, 1.0], [5, 7, 4]).unwrap();
    let (lo, hi) = ([-0.3, -0.2, -0.45], [1.2, 2.3, 1.1]);
    let mesh = jittered_box(1, lo, hi, [4, 5, 3], 0.1, 9).unwrap();
    let o = Overlaps3::build(&grid, &mesh).unwrap();
    let covered = o.covered_volume_per_cell();
    let exact = box_in_cells(&grid, lo, hi);
    let cell = grid.cell_volume();
    for (k, (g, e)) in covered.iter().zip(&exact).enumerate() {
        assert!((g - e).abs() < 1e-14 * cell, "cell {k}: {g} vs {e}");
    }
    // The whole grid is inside the box: every cell full.
    assert!(exact.iter().all(|&e| (e - cell).abs() < 1e-15));
    let v: f64 = (0..3).map(|a| hi[a] - lo[a]).product();
    assert!((o.solid_volume - v).abs() < 1e-13 * v);
    // The tetrahedra wholly inside the grid are reported apart, with their pieces.
    let inside = sum((0..mesh.tet_count())
        .filter(|&t| {
            mesh.tet(t)
                .iter()
                .all(|p| (0..3).all(|a| p[a] >= grid.origin[a] && p[a] <= grid.upper[a]))
        })
        .map(|t| mesh.tet_volume(t)));
    assert!(inside > 0.0);
    assert!((o.inside_volume - inside).abs() < 1e-14 * v);
    assert!((o.inside_piece_volume - inside).abs() < 1e-14 * v);
}

/// The order in which the tetrahedra come, and the order of each one's vertices (even
/// permutations, which keep the orientation), change the covered volumes by round-off only:
/// 1e-14 of a cell.
#[test]
fn traversal_order_changes_round_off_only() {
    let grid = flume_grid3([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [9, 7, 8]).unwrap();
    let mesh = jittered_box(1, [0.05, 0.1, 0.0], [0.9, 0.95, 0.8], [6, 5, 7], 0.1, 5).unwrap();
    let mut tets: Vec<[u32; 4]> = mesh
        .tets()
        .chunks(4)
        .map(|t| [t[0], t[1], t[2], t[3]])
        .collect();
    tets.reverse();
    let even = [
        [0, 1, 2, 3],
        [1, 2, 0, 3],
        [2, 0, 1, 3],
        [0, 2, 3, 1],
        [3, 1, 0, 2],
        [1, 0, 3, 2],
    ];
    for (k, t) in tets.iter_mut().enumerate() {
        let p = even[k % even.len()];
        *t = p.map(|i| t[i]);
    }
    let permuted = TetMesh::new(
        1,
        mesh.nodes().to_vec(),
        tets.into_iter().flatten().collect(),
    )
    .unwrap();
    let a = Overlaps3::build(&grid, &mesh)
        .unwrap()
        .covered_volume_per_cell();
    let b = Overlaps3::build(&grid, &permuted)
        .unwrap()
        .covered_volume_per_cell();
    let cell = grid.cell_volume();
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs() / cell)
        .fold(0.0, f64::max);
    assert!(worst < 1e-14, "worst {worst:e} of a cell");
    println!("traversal order: worst difference {worst:.2e} of a cell");
}

/// The Case A section (a structured dam mesh) extruded across the 2.46 m flume on a 4 cm
/// grid: covered volume = section area x width, 1e-12 relative; nothing clamped.
#[test]
fn case_a_dam_extruded_on_a_4_cm_grid() {
    let section = mapper_node::fixtures::dam_section(1, 0.0, 1.5, 1.9, 3.4, 1.0, 30, 12).unwrap();
    let mesh = extruded(1, &section, 2.46, 10).unwrap();
    let grid = flume_grid3([-1.0, 5.5], [0.0, 2.46], [0.0, 1.6], [162, 62, 40]).unwrap();
    let o = Overlaps3::build(&grid, &mesh).unwrap();
    let covered = o.covered_volume_per_cell();
    let exact = 1.9 * 2.46;
    let total = sum(covered.iter().copied());
    assert!((total - exact).abs() < 1e-12 * exact, "{total} vs {exact}");
    let (porosity, covered_total, clamped) =
        porosity_from_covered(&covered, grid.cell_volume(), 0.41);
    assert!((covered_total - exact).abs() < 1e-12 * exact);
    assert!(clamped < 1e-12 * exact, "clamped {clamped}");
    let solid = sum(porosity.iter().map(|n| (1.0 - n) * grid.cell_volume()));
    assert!((solid - 0.59 * exact).abs() < 1e-12 * exact);
    println!(
        "Case A extruded, {} tetrahedra, {} pieces: volume {:.2e}, clamped {clamped:.1e} m3",
        mesh.tet_count(),
        o.pieces(),
        (total - exact).abs() / exact
    );
}

/// Same bytes for 1 and 2 threads: the chunks are fixed and joined in mesh order.
#[test]
fn thread_count_determinism() {
    let grid = flume_grid3([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [20, 20, 20]).unwrap();
    // 6 x 12^3 = 10,368 tetrahedra: 21 chunks.
    let mesh = jittered_box(
        1,
        [0.02, 0.03, 0.01],
        [0.97, 0.96, 0.99],
        [12, 12, 12],
        0.1,
        3,
    )
    .unwrap();
    let density: Vec<f64> = (0..3 * grid.cell_count())
        .map(|k| ((k * 7919) % 1000) as f64 - 500.0)
        .collect();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let o = Overlaps3::build(&grid, &mesh).unwrap();
                let mut bits: Vec<u64> = o
                    .covered_volume_per_cell()
                    .iter()
                    .map(|v| v.to_bits())
                    .collect();
                bits.extend(
                    o.nodal_totals(&density, 3)
                        .unwrap()
                        .iter()
                        .map(|v| v.to_bits()),
                );
                bits.extend(
                    [o.solid_volume, o.inside_volume, o.inside_piece_volume].map(f64::to_bits),
                );
                bits
            })
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(2), "a second run with the same threads");
}

/// Degenerate input the solid can send: a flat tetrahedron (four coplanar points, across
/// many cells) and one whose vertices and edges lie on cell faces, edges and corners. No
/// error; the flat one covers nothing (below 1e-17 m3 per cell, round-off of the fan
/// volumes), the other exactly its volume, 1e-15 relative.
#[test]
fn degenerate_tetrahedra_are_taken() {
    let grid = flume_grid3([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [4, 4, 4]).unwrap();
    let flat = tet_mesh(
        &[
            [0.1, 0.1, 0.3],
            [0.9, 0.2, 0.3],
            [0.3, 0.8, 0.3],
            [0.5, 0.5, 0.3],
        ],
        &[[0, 1, 2, 3]],
    );
    let o = Overlaps3::build(&grid, &flat).unwrap();
    assert!(o.covered_volume_per_cell().iter().all(|v| v.abs() < 1e-17));
    let on_faces = tet_mesh(
        &[
            [0.25, 0.25, 0.25],
            [0.75, 0.25, 0.25],
            [0.25, 0.75, 0.25],
            [0.25, 0.25, 1.0],
        ],
        &[[0, 1, 2, 3]],
    );
    let o = Overlaps3::build(&grid, &on_faces).unwrap();
    let v = on_faces.tet_volume(0);
    let total = sum(o.covered_volume_per_cell());
    assert!((total - v).abs() < 1e-15 * v, "{total} vs {v}");
}

/// Tetrahedra whose vertices are snapped to half-cell multiples, so that vertices, edges
/// and faces lie on cell planes all the time (the cuts through vertices that leave
/// zero-length edges): no error, and the pieces add up to the volumes, 1e-12 relative.
#[test]
fn tetrahedra_on_cell_planes_are_conserved() {
    let mut rng = Rng::new(403);
    let mut worst: f64 = 0.0;
    for case in 0..16 {
        let n = rng.int(2, 12);
        let grid = flume_grid3([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [n, n, n]).unwrap();
        let snap = |v: f64| (v * 2.0 * n as f64).round() / (2.0 * n as f64);
        let raw = soup(1, [0.0; 3], [1.0; 3], 100, rng.next_u64()).unwrap();
        let nodes: Vec<f64> = raw.nodes().iter().map(|&v| snap(v)).collect();
        // Snapping may flip a thin tetrahedron: order each one to positive volume again.
        let mut tets: Vec<u32> = raw.tets().to_vec();
        for t in tets.chunks_mut(4) {
            let p = |k: u32| {
                let k = 3 * k as usize;
                [nodes[k], nodes[k + 1], nodes[k + 2]]
            };
            if mapper_node::tet_mesh::six_volume(p(t[0]), p(t[1]), p(t[2]), p(t[3])) < 0.0 {
                t.swap(1, 2);
            }
        }
        let m = TetMesh::new(1, nodes, tets).unwrap();
        let o = Overlaps3::build(&grid, &m).unwrap();
        let exact = mesh_volume(&m);
        let covered = sum(o.covered_volume_per_cell());
        let err = (covered - exact).abs() / exact;
        worst = worst.max(err);
        assert!(err < 1e-12, "case {case}: {covered} vs {exact}");
    }
    println!("tetrahedra on cell planes: worst relative volume error {worst:.2e}");
}
