//! The failure's own measurements beside the advance of failure B (docs/MODEL.md section 4):
//! how deep it reaches, how much of the body moved, how far the toe ran out. B alone does
//! not say whether a failure is a deep slide or a surface ravel: a 7 cm deep ravel of the
//! face and a slip through the dam can have the same B.
//!
//! Pure functions of the initial and current node positions, the triangles and the failure
//! threshold. The failed region is B's: the nodes whose displacement exceeds the threshold,
//! connected through mesh edges between failed nodes to a failed node that started within
//! the toe radius of the initial toe (nodes outside every triangle, grains in flight, join no
//! region). So the measurements describe the failure B measures, not a patch elsewhere (the
//! crest nodes the overflowing jet pushes in Case B).
//!
//! When a failure started and stopped needs the time history; the orchestrator derives them
//! from the series of these outputs (`failed_nodes` and B), so that the component keeps no
//! state beyond its checkpoint.

/// The initial downstream face of the dam: the straight segment from the toe up to the
/// crest's downstream corner \[m\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Face {
    pub toe: [f64; 2],
    pub top: [f64; 2],
}

impl Face {
    /// The downstream face of a dam polygon (either orientation): the edge that rises from
    /// the polygon's downstream-most vertex on the bottom (z within `tol` of `bottom_z`) to
    /// its neighbour off the bottom. None when no vertex lies on the bottom, or when both
    /// neighbours of that vertex do.
    pub fn of_polygon(polygon: &[[f64; 2]], bottom_z: f64, tol: f64) -> Option<Face> {
        let n = polygon.len();
        let on_bottom = |v: [f64; 2]| (v[1] - bottom_z).abs() <= tol;
        let toe = (0..n)
            .filter(|&i| on_bottom(polygon[i]))
            .max_by(|&a, &b| polygon[a][0].total_cmp(&polygon[b][0]))?;
        let neighbours = [polygon[(toe + 1) % n], polygon[(toe + n - 1) % n]];
        let top = neighbours
            .into_iter()
            .filter(|&v| !on_bottom(v))
            .max_by(|a, b| a[1].total_cmp(&b[1]))?;
        Some(Face {
            toe: polygon[toe],
            top,
        })
    }

    /// Distance of `p` from the line of the face \[m\], positive on the side of the body
    /// (upstream of the face), negative outside it.
    pub fn depth_of(&self, p: [f64; 2]) -> f64 {
        let d = [self.top[0] - self.toe[0], self.top[1] - self.toe[1]];
        let len = d[0].hypot(d[1]);
        let r = [p[0] - self.toe[0], p[1] - self.toe[1]];
        // A downstream face rises towards the upstream side (x decreasing, as in every case)
        // and the body lies to the left of its toe-to-top direction; a face that leans the
        // other way (an upstream face) has the body to its right.
        let cross = d[0] * r[1] - d[1] * r[0];
        if d[0] <= 0.0 {
            cross / len
        } else {
            -cross / len
        }
    }
}

/// Where B's failed region starts: within `radius` of the initial toe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToeZone {
    pub toe: [f64; 2],
    pub radius: f64,
}

/// The failure's measurements at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FailureExtent {
    /// Nodes of the failed region \[1\].
    pub failed_nodes: usize,
    /// Deepest initial position of a failed node below the initial face, measured normal to
    /// it \[m\]; 0 without a failure.
    pub depth: f64,
    /// Area of the body that moved, on the current mesh: each triangle's area times the
    /// share of its nodes in the failed region (a third per node, as the lumped mass)
    /// [m2/m].
    pub failed_area: f64,
    /// How far the toe ran out: the largest x of a node of the current mesh minus the
    /// initial toe's x \[m\] (0 at rest: the toe node is held on the bottom).
    pub toe_advance: f64,
}

/// Nodes whose displacement from their initial position exceeds `threshold` \[m\].
pub fn failed(initial: &[[f64; 2]], current: &[[f64; 2]], threshold: f64) -> Vec<bool> {
    initial
        .iter()
        .zip(current)
        .map(|(a, b)| (b[0] - a[0]).hypot(b[1] - a[1]) > threshold)
        .collect()
}

/// B's failed region: the failed nodes connected, through edges of `triangles` between
/// failed nodes, to a failed node of the mesh that started in the toe zone.
pub fn toe_region(
    initial: &[[f64; 2]],
    triangles: &[[usize; 3]],
    failed: &[bool],
    zone: ToeZone,
) -> Vec<bool> {
    let near_toe = |p: [f64; 2]| (p[0] - zone.toe[0]).hypot(p[1] - zone.toe[1]) <= zone.radius;
    connected_to_seeds(initial.len(), triangles, failed, |i| near_toe(initial[i]))
}

/// The failed nodes connected, through element edges between failed nodes, to a failed
/// node of an element for which `seed` holds: the region search of B on triangles (K = 3)
/// and tetrahedra (K = 4), every pair of an element's nodes being one of its edges.
/// Every index in `elements` must be below `n`.
pub(crate) fn connected_to_seeds<const K: usize>(
    n: usize,
    elements: &[[usize; K]],
    failed: &[bool],
    seed: impl Fn(usize) -> bool,
) -> Vec<bool> {
    let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut in_mesh = vec![false; n];
    for e in elements {
        for k in 0..K {
            in_mesh[e[k]] = true;
            for l in k + 1..K {
                let (a, b) = (e[k], e[l]);
                if failed[a] && failed[b] {
                    neighbours[a].push(b);
                    neighbours[b].push(a);
                }
            }
        }
    }
    let mut region = vec![false; n];
    let mut stack: Vec<usize> = (0..n)
        .filter(|&i| failed[i] && in_mesh[i] && seed(i))
        .collect();
    for &i in &stack {
        region[i] = true;
    }
    while let Some(i) = stack.pop() {
        for &j in &neighbours[i] {
            if !region[j] {
                region[j] = true;
                stack.push(j);
            }
        }
    }
    region
}

/// The measurements of the failure of a body whose nodes started at `initial` and are now
/// at `current` (same indexing), with the current `triangles`.
pub fn measure(
    initial: &[[f64; 2]],
    current: &[[f64; 2]],
    triangles: &[[usize; 3]],
    threshold: f64,
    zone: ToeZone,
    face: Option<Face>,
) -> FailureExtent {
    let failed = failed(initial, current, threshold);
    let region = toe_region(initial, triangles, &failed, zone);
    let failed_nodes = region.iter().filter(|&&r| r).count();
    let depth = face.map_or(0.0, |f| {
        initial
            .iter()
            .zip(&region)
            .filter(|(_, &r)| r)
            .map(|(&p, _)| f.depth_of(p))
            .fold(0.0, f64::max)
    });
    let mut failed_area = 0.0;
    let mut x_max = f64::NEG_INFINITY;
    for t in triangles {
        let [a, b, c] = t.map(|i| current[i]);
        let area = 0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]));
        let share = t.iter().filter(|&&i| region[i]).count() as f64 / 3.0;
        failed_area += area.abs() * share;
        for p in [a, b, c] {
            x_max = x_max.max(p[0]);
        }
    }
    FailureExtent {
        failed_nodes,
        depth,
        failed_area,
        toe_advance: if x_max.is_finite() {
            x_max - zone.toe[0]
        } else {
            0.0
        },
    }
}

/// The measurements of a body, with B's toe zone (`failure_toe_radius`, default a third of
/// the body's initial height, around (x_toe, bottom_z)).
pub fn of_body(body: &crate::body::Body, face: Option<Face>) -> FailureExtent {
    let c = &body.config;
    let radius = c.failure_toe_radius.unwrap_or_else(|| {
        let top = body.initial.iter().map(|p| p[1]).fold(f64::MIN, f64::max);
        (top - c.bottom_z) / 3.0
    });
    let zone = ToeZone {
        toe: [c.x_toe, c.bottom_z],
        radius,
    };
    measure(
        &body.initial,
        &body.nodes,
        &body.triangles,
        c.failure_threshold,
        zone,
        face,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A structured mesh of the rectangle [0, nx h] x [0, nz h], two triangles per square
    /// (counter-clockwise), node (i, k) at index k (nx + 1) + i.
    fn grid(nx: usize, nz: usize, h: f64) -> (Vec<[f64; 2]>, Vec<[usize; 3]>) {
        let mut nodes = Vec::new();
        for k in 0..=nz {
            for i in 0..=nx {
                nodes.push([i as f64 * h, k as f64 * h]);
            }
        }
        let id = |i: usize, k: usize| k * (nx + 1) + i;
        let mut tris = Vec::new();
        for k in 0..nz {
            for i in 0..nx {
                tris.push([id(i, k), id(i + 1, k), id(i + 1, k + 1)]);
                tris.push([id(i, k), id(i + 1, k + 1), id(i, k + 1)]);
            }
        }
        (nodes, tris)
    }

    const EXACT: f64 = 1e-12;

    /// The faces of the two case sections: Case A's rises from (3.4, 0) to (1.9, 1), Case
    /// B's from (1.8, 0) to (0.3, 1); the reversed polygon gives the same face.
    #[test]
    fn the_face_is_the_edge_rising_from_the_downstream_toe() {
        let a = [[0.0, 0.0], [3.4, 0.0], [1.9, 1.0], [1.5, 1.0]];
        let face = Face::of_polygon(&a, 0.0, 1e-9).unwrap();
        assert_eq!(face.toe, [3.4, 0.0]);
        assert_eq!(face.top, [1.9, 1.0]);
        let mut reversed = a;
        reversed.reverse();
        assert_eq!(Face::of_polygon(&reversed, 0.0, 1e-9), Some(face));
        let b = [[0.0, 0.0], [1.8, 0.0], [0.3, 1.0], [0.0, 1.0]];
        let face = Face::of_polygon(&b, 0.0, 1e-9).unwrap();
        assert_eq!((face.toe, face.top), ([1.8, 0.0], [0.3, 1.0]));
        assert_eq!(
            Face::of_polygon(&[[0.0, 1.0], [1.0, 1.0], [0.0, 2.0]], 0.0, 1e-9),
            None
        );
    }

    /// Depth normal to the face, for a 1.5H:1V face from (3, 0) to (1.5, 1): its unit normal
    /// into the body is (-1, -1.5) / sqrt(3.25). A point on the face is at depth 0; the point
    /// 0.1 m inside along the normal at 0.1; (3.5, 0.5), outside, at -1.25 / sqrt(3.25); a point
    /// 0.4 m upstream of the crest corner, (1.1, 1), at 0.4 sin(atan(1/1.5)) = 0.4 / sqrt(3.25).
    #[test]
    fn depth_is_the_distance_from_the_initial_face() {
        let face = Face {
            toe: [3.0, 0.0],
            top: [1.5, 1.0],
        };
        let s = 3.25f64.sqrt();
        assert!(face.depth_of([2.25, 0.5]).abs() < EXACT);
        let inside = [2.25 - 0.1 / s, 0.5 - 0.15 / s];
        assert!((face.depth_of(inside) - 0.1).abs() < EXACT);
        assert!((face.depth_of([3.5, 0.5]) + 1.25 / s).abs() < EXACT);
        assert!((face.depth_of([1.1, 1.0]) - 0.4 / s).abs() < EXACT);
        // A face leaning the other way (an upstream face from its toe) keeps the body on
        // the positive side.
        let upstream = Face {
            toe: [0.0, 0.0],
            top: [1.5, 1.0],
        };
        assert!(upstream.depth_of([1.0, 0.2]) > 0.0);
        assert!(upstream.depth_of([0.2, 1.0]) < 0.0);
    }

    /// The 4 x 2 block of 0.1 m squares (5 nodes a row), its right side the face rising
    /// vertically from the toe (0.4, 0), toe zone 0.15 m. At rest nothing is measured.
    /// Translated as a whole by 5 cm downstream (a slide of the body): every node has
    /// failed, the area is the whole block's 0.08 m2, the deepest node (x = 0) started 0.4 m
    /// behind the face, and the toe ran out 5 cm.
    #[test]
    fn a_translated_block_has_failed_entirely() {
        let (initial, tris) = grid(4, 2, 0.1);
        let zone = ToeZone {
            toe: [0.4, 0.0],
            radius: 0.15,
        };
        let face = Some(Face {
            toe: [0.4, 0.0],
            top: [0.4, 0.2],
        });
        let at_rest = measure(&initial, &initial, &tris, 0.03, zone, face);
        assert_eq!(at_rest, FailureExtent::default());
        let moved: Vec<[f64; 2]> = initial.iter().map(|p| [p[0] + 0.05, p[1]]).collect();
        let m = measure(&initial, &moved, &tris, 0.03, zone, face);
        assert_eq!(m.failed_nodes, 15);
        assert!(
            (m.failed_area - 0.08).abs() < EXACT,
            "area {}",
            m.failed_area
        );
        assert!((m.depth - 0.4).abs() < EXACT, "depth {}", m.depth);
        assert!(
            (m.toe_advance - 0.05).abs() < EXACT,
            "runout {}",
            m.toe_advance
        );
        // Below the threshold (2 cm of 3) nothing has failed.
        let crept: Vec<[f64; 2]> = initial.iter().map(|p| [p[0] + 0.02, p[1]]).collect();
        let m = measure(&initial, &crept, &tris, 0.03, zone, face);
        assert_eq!((m.failed_nodes, m.failed_area, m.depth), (0, 0.0, 0.0));
    }

    /// A surface ravel: the two upper nodes of the face, (4, 1) and (4, 2), slide d = 5 cm up
    /// along it (the face is vertical, so they stay on its line). Their triangles: T1 = (3,0)
    /// (4,0) (4,1) grows to 0.05 (0.1 + d) m2, the three others keep 0.005 m2 (their moved
    /// apex or base slides parallel to the opposite side). With a third of each triangle per
    /// failed node: (1/3) T1 + (1/3) 0.005 + (2/3) 0.005 + (1/3) 0.005 = (0.025 + 0.05 d) / 3.
    /// Depth 0 (both started on the face), runout 0 (no node beyond x = 0.4).
    #[test]
    fn a_surface_ravel_has_area_but_no_depth_and_no_runout() {
        let (initial, tris) = grid(4, 2, 0.1);
        let id = |i: usize, k: usize| k * 5 + i;
        let zone = ToeZone {
            toe: [0.4, 0.0],
            radius: 0.15,
        };
        let face = Some(Face {
            toe: [0.4, 0.0],
            top: [0.4, 0.2],
        });
        let d = 0.05;
        let mut current = initial.clone();
        for n in [id(4, 1), id(4, 2)] {
            current[n][1] += d;
        }
        let m = measure(&initial, &current, &tris, 0.03, zone, face);
        assert_eq!(m.failed_nodes, 2);
        let expected = (0.025 + 0.05 * d) / 3.0;
        assert!(
            (m.failed_area - expected).abs() < EXACT,
            "area {} against {expected}",
            m.failed_area
        );
        assert!(m.depth.abs() < EXACT, "depth {}", m.depth);
        assert!(m.toe_advance.abs() < EXACT, "runout {}", m.toe_advance);
    }

    /// A failed patch away from the toe zone is not the failure B measures: a block of the
    /// top-left corner moved 10 cm is left out, and joins once the nodes between have failed
    /// (the same rule as `Body::advance_of_failure`).
    #[test]
    fn a_failed_patch_away_from_the_toe_is_not_measured_until_it_joins() {
        let (initial, tris) = grid(4, 2, 0.1);
        let id = |i: usize, k: usize| k * 5 + i;
        let zone = ToeZone {
            toe: [0.4, 0.0],
            radius: 0.15,
        };
        let face = Some(Face {
            toe: [0.4, 0.0],
            top: [0.4, 0.2],
        });
        let mut current = initial.clone();
        for n in [id(0, 2), id(1, 2)] {
            current[n][0] += 0.1;
        }
        let m = measure(&initial, &current, &tris, 0.03, zone, face);
        assert_eq!(m.failed_nodes, 0);
        assert_eq!((m.depth, m.failed_area), (0.0, 0.0));
        // The whole top row and the toe column fail: one region of 5 + 2 nodes, the deepest
        // at x = 0, 0.4 m behind the face.
        for i in 0..5 {
            current[id(i, 2)] = [initial[id(i, 2)][0] + 0.1, initial[id(i, 2)][1]];
        }
        for k in 0..2 {
            current[id(4, k)][0] += 0.1;
        }
        let m = measure(&initial, &current, &tris, 0.03, zone, face);
        assert_eq!(m.failed_nodes, 7);
        assert!((m.depth - 0.4).abs() < EXACT);
        assert!((m.toe_advance - 0.1).abs() < EXACT);
    }

    /// Nodes outside every triangle (removed from the mesh, a grain in flight) count neither
    /// in the region nor in the runout.
    #[test]
    fn nodes_outside_the_mesh_are_not_measured() {
        let (mut initial, tris) = grid(2, 1, 0.1);
        initial.push([0.2, 0.0]);
        let mut current = initial.clone();
        let stray = current.len() - 1;
        current[stray] = [1.0, 0.0];
        let zone = ToeZone {
            toe: [0.2, 0.0],
            radius: 0.15,
        };
        let m = measure(&initial, &current, &tris, 0.03, zone, None);
        assert_eq!(m.failed_nodes, 0);
        assert!(m.toe_advance.abs() < EXACT);
        assert_eq!(m.depth, 0.0);
    }
}
