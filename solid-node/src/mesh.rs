//! The solid's triangulations: the initial constrained-Delaunay mesh of the dam polygon, and
//! the Delaunay triangulation of the moving node cloud trimmed by an alpha shape (PFEM).

use spade::{
    AngleLimit, ConstrainedDelaunayTriangulation, DelaunayTriangulation, HasPosition, Point2,
    RefinementParameters, Triangulation,
};

/// Why a mesh could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    #[error("the dam polygon needs at least 3 vertices, got {0}")]
    TooFewVertices(usize),
    #[error("the dam polygon has zero or negative area ({0} m2) or self-intersects")]
    DegeneratePolygon(f64),
    #[error("triangulation failed: {0}")]
    Triangulation(String),
    #[error("meshing produced no triangles")]
    Empty,
    #[error("the dam polygon is not simple: {0}")]
    NotSimple(String),
}

/// A triangle mesh: node positions \[m\] and counter-clockwise node-index triples.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Mesh {
    pub nodes: Vec<[f64; 2]>,
    pub triangles: Vec<[usize; 3]>,
}

/// Signed area \[m2\] of the triangle (a, b, c): positive when counter-clockwise.
pub fn signed_area(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]))
}

/// Shape quality 4 sqrt(3) A / (sum of squared edge lengths): 1 for an equilateral triangle,
/// 0 for a degenerate one, negative for an inverted one.
pub fn quality(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let l2 = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
    let s = l2(a, b) + l2(b, c) + l2(c, a);
    if s <= 0.0 {
        return 0.0;
    }
    4.0 * 3f64.sqrt() * signed_area(a, b, c) / s
}

/// Circumradius \[m\] of a triangle (infinite for a degenerate one).
pub fn circumradius(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let l = |p: [f64; 2], q: [f64; 2]| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
    let area = signed_area(a, b, c).abs();
    if area <= 0.0 {
        return f64::INFINITY;
    }
    l(a, b) * l(b, c) * l(c, a) / (4.0 * area)
}

/// Signed area of a polygon \[m2\] (shoelace), positive when counter-clockwise.
pub fn polygon_area(polygon: &[[f64; 2]]) -> f64 {
    let n = polygon.len();
    (0..n)
        .map(|i| {
            let (p, q) = (polygon[i], polygon[(i + 1) % n]);
            p[0] * q[1] - q[0] * p[1]
        })
        .sum::<f64>()
        * 0.5
}

impl Mesh {
    pub fn triangle(&self, t: usize) -> [[f64; 2]; 3] {
        let [a, b, c] = self.triangles[t];
        [self.nodes[a], self.nodes[b], self.nodes[c]]
    }

    /// Total area of the triangles \[m2\].
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.triangle(t);
                signed_area(a, b, c)
            })
            .sum()
    }

    /// Quality of every triangle (see [`quality`]).
    pub fn qualities(&self) -> Vec<f64> {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.triangle(t);
                quality(a, b, c)
            })
            .collect()
    }

    /// Mean edge length \[m\]: the mesh size h used by the alpha shape.
    pub fn mean_edge_length(&self) -> f64 {
        let mut sum = 0.0;
        for t in 0..self.triangles.len() {
            let [a, b, c] = self.triangle(t);
            for (p, q) in [(a, b), (b, c), (c, a)] {
                sum += ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
            }
        }
        sum / (3 * self.triangles.len()).max(1) as f64
    }

    /// Boundary edges (node pairs, oriented with the body on their left), sorted for
    /// determinism.
    pub fn boundary_edges(&self) -> Vec<[usize; 2]> {
        use std::collections::BTreeMap;
        let mut count: BTreeMap<(usize, usize), (usize, [usize; 2])> = BTreeMap::new();
        for tri in &self.triangles {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                let key = (a.min(b), a.max(b));
                count.entry(key).or_insert((0, [a, b])).0 += 1;
            }
        }
        count
            .into_values()
            .filter(|(c, _)| *c == 1)
            .map(|(_, e)| e)
            .collect()
    }
}

/// Mesh a simple polygon (the dam's section) by constrained Delaunay triangulation with
/// Ruppert refinement, choosing the largest allowed triangle area so that the mesh has about
/// `target_triangles` triangles (within about 10 %).
pub fn mesh_polygon(polygon: &[[f64; 2]], target_triangles: usize) -> Result<Mesh, MeshError> {
    if polygon.len() < 3 {
        return Err(MeshError::TooFewVertices(polygon.len()));
    }
    let area = polygon_area(polygon).abs();
    if !(area > 0.0) || polygon.iter().flatten().any(|v| !v.is_finite()) {
        return Err(MeshError::DegeneratePolygon(area));
    }
    // spade panics ("Conflicting edge") on crossing constraint edges: refuse them first.
    if let Some(defect) = simple_polygon_defect(polygon) {
        return Err(MeshError::NotSimple(defect));
    }
    let target = target_triangles.max(2) as f64;
    // Refinement leaves the mean area below the allowed maximum: start at twice the mean and
    // correct with the measured ratio (the count scales like 1 / max_area).
    let mut max_area = 2.0 * area / target;
    let mut best: Option<Mesh> = None;
    for _ in 0..8 {
        let mesh = refine_polygon(polygon, max_area)?;
        let n = mesh.triangles.len() as f64;
        let close = (n - target).abs() <= 0.1 * target;
        let better = best
            .as_ref()
            .is_none_or(|b| (n - target).abs() < (b.triangles.len() as f64 - target).abs());
        if better {
            best = Some(mesh);
        }
        if close {
            break;
        }
        max_area *= n / target;
    }
    best.ok_or(MeshError::Empty)
}

/// Why `polygon` (closed, either orientation) is not simple, or None when it is: a repeated
/// vertex, two edges that cross or touch, or two consecutive edges that fold back on each
/// other. O(n^2) in the vertices, which a dam section has tens of.
pub fn simple_polygon_defect(polygon: &[[f64; 2]]) -> Option<String> {
    let n = polygon.len();
    let edge = |i: usize| (polygon[i], polygon[(i + 1) % n]);
    // The sign of the turn a -> b -> c (positive: counter-clockwise).
    // Not f64::signum, which gives 1 for +0: collinear points must give 0.
    let orient = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        let s = signed_area(a, b, c);
        if s > 0.0 {
            1.0
        } else if s < 0.0 {
            -1.0
        } else {
            0.0
        }
    };
    let on_segment = |p: [f64; 2], (a, b): ([f64; 2], [f64; 2])| {
        orient(a, b, p) == 0.0
            && p[0] >= a[0].min(b[0])
            && p[0] <= a[0].max(b[0])
            && p[1] >= a[1].min(b[1])
            && p[1] <= a[1].max(b[1])
    };
    for i in 0..n {
        for j in i + 1..n {
            if polygon[i] == polygon[j] {
                return Some(format!(
                    "vertices {i} and {j} are the same point ({}, {})",
                    polygon[i][0], polygon[i][1]
                ));
            }
        }
    }
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = edge(i);
            let (c, d) = edge(j);
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            let meet = if adjacent {
                // They share a vertex; they meet elsewhere only by folding back along it.
                let (shared, p, q) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                orient(p, shared, q) == 0.0
                    && (p[0] - shared[0]) * (q[0] - shared[0])
                        + (p[1] - shared[1]) * (q[1] - shared[1])
                        > 0.0
            } else {
                let (o1, o2) = (orient(a, b, c), orient(a, b, d));
                let (o3, o4) = (orient(c, d, a), orient(c, d, b));
                (o1 * o2 < 0.0 && o3 * o4 < 0.0)
                    || on_segment(c, (a, b))
                    || on_segment(d, (a, b))
                    || on_segment(a, (c, d))
                    || on_segment(b, (c, d))
            };
            if meet {
                return Some(format!(
                    "its edges {i} (vertices {i}-{}) and {j} (vertices {j}-{}) cross or overlap",
                    (i + 1) % n,
                    (j + 1) % n
                ));
            }
        }
    }
    None
}

fn refine_polygon(polygon: &[[f64; 2]], max_area: f64) -> Result<Mesh, MeshError> {
    let vertices: Vec<Point2<f64>> = polygon.iter().map(|p| Point2::new(p[0], p[1])).collect();
    let n = vertices.len();
    let edges: Vec<[usize; 2]> = (0..n).map(|i| [i, (i + 1) % n]).collect();
    let mut cdt: ConstrainedDelaunayTriangulation<Point2<f64>> =
        ConstrainedDelaunayTriangulation::bulk_load_cdt(vertices, edges)
            .map_err(|e| MeshError::Triangulation(format!("{e:?}")))?;
    let params = RefinementParameters::<f64>::new()
        .exclude_outer_faces(true)
        .with_angle_limit(AngleLimit::from_deg(28.0))
        .with_max_allowed_area(max_area)
        .with_max_additional_vertices(2_000_000);
    let result = cdt.refine(params);
    if !result.refinement_complete {
        return Err(MeshError::Triangulation(
            "refinement did not complete".into(),
        ));
    }
    let excluded: std::collections::HashSet<_> = result.excluded_faces.iter().copied().collect();
    let nodes: Vec<[f64; 2]> = cdt
        .vertices()
        .map(|v| [v.position().x, v.position().y])
        .collect();
    let mut triangles = Vec::new();
    for face in cdt.inner_faces() {
        if excluded.contains(&face.fix()) {
            continue;
        }
        let [a, b, c] = face.vertices().map(|v| v.fix().index());
        triangles.push(ccw(&nodes, [a, b, c]));
    }
    if triangles.is_empty() {
        return Err(MeshError::Empty);
    }
    // Drop vertices no triangle uses (none are expected; keeps the node list honest).
    Ok(compact(Mesh { nodes, triangles }))
}

fn ccw(nodes: &[[f64; 2]], t: [usize; 3]) -> [usize; 3] {
    if signed_area(nodes[t[0]], nodes[t[1]], nodes[t[2]]) < 0.0 {
        [t[0], t[2], t[1]]
    } else {
        t
    }
}

/// Remove nodes no triangle refers to, renumbering the triangles.
fn compact(mesh: Mesh) -> Mesh {
    let mut used = vec![false; mesh.nodes.len()];
    for t in &mesh.triangles {
        for &i in t {
            used[i] = true;
        }
    }
    if used.iter().all(|&u| u) {
        return mesh;
    }
    let mut new_index = vec![usize::MAX; mesh.nodes.len()];
    let mut nodes = Vec::new();
    for (i, p) in mesh.nodes.iter().enumerate() {
        if used[i] {
            new_index[i] = nodes.len();
            nodes.push(*p);
        }
    }
    let triangles = mesh
        .triangles
        .iter()
        .map(|t| t.map(|i| new_index[i]))
        .collect();
    Mesh { nodes, triangles }
}

/// A node of the cloud, carrying its index through spade.
#[derive(Debug, Clone, Copy)]
struct CloudNode {
    position: Point2<f64>,
    index: usize,
}

impl HasPosition for CloudNode {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.position
    }
}

/// PFEM remeshing: Delaunay triangulation of the node cloud, keeping only the triangles whose
/// circumradius is below `alpha * h` (the alpha shape), which removes the spurious triangles
/// spanning the concavities and free surface of the body. Triangles are counter-clockwise,
/// sorted by node indices so that the result is independent of spade's internal order.
pub fn alpha_shape(nodes: &[[f64; 2]], alpha: f64, h: f64) -> Result<Vec<[usize; 3]>, MeshError> {
    let cloud: Vec<CloudNode> = nodes
        .iter()
        .enumerate()
        .map(|(index, p)| CloudNode {
            position: Point2::new(p[0], p[1]),
            index,
        })
        .collect();
    let dt: DelaunayTriangulation<CloudNode> = DelaunayTriangulation::bulk_load(cloud)
        .map_err(|e| MeshError::Triangulation(format!("{e:?}")))?;
    let r_max = alpha * h;
    let mut triangles: Vec<[usize; 3]> = dt
        .inner_faces()
        .filter_map(|f| {
            let idx = f.vertices().map(|v| v.data().index);
            let [a, b, c] = idx.map(|i| nodes[i]);
            (circumradius(a, b, c) <= r_max && signed_area(a, b, c).abs() > 0.0)
                .then(|| ccw(nodes, idx))
        })
        .map(|t| {
            // Rotate so the smallest index leads (keeps orientation), then sort the list.
            let k = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
            [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
        })
        .collect();
    triangles.sort_unstable();
    Ok(triangles)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case_a() -> Vec<[f64; 2]> {
        vec![[0.0, 0.0], [3.4, 0.0], [1.9, 1.0], [1.5, 1.0]]
    }

    /// Case A at the source's resolution: about 3,400 triangles (within the 10 % the search
    /// aims for), counter-clockwise, covering the polygon's area to round-off (1e-12 relative:
    /// the triangles tile the polygon exactly), with no sliver (refinement bounds angles).
    #[test]
    fn case_a_mesh_has_target_count_and_tiles_the_polygon() {
        let mesh = mesh_polygon(&case_a(), 3400).unwrap();
        let n = mesh.triangles.len() as f64;
        assert!((n - 3400.0).abs() <= 340.0, "{n} triangles");
        let exact = polygon_area(&case_a());
        assert!(
            (mesh.area() - exact).abs() < 1e-12 * exact,
            "area {} vs {exact}",
            mesh.area()
        );
        let q = mesh.qualities();
        let qmin = q.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(qmin > 0.3, "worst quality {qmin}");
    }

    /// Re-triangulating the nodes of a good mesh with the alpha shape gives back the same area
    /// (the body is convex here; the only triangles removed are flat hull slivers, which have
    /// no area to speak of): within 1e-9 relative.
    #[test]
    fn alpha_shape_of_mesh_nodes_recovers_the_body() {
        let mesh = mesh_polygon(&case_a(), 800).unwrap();
        let h = mesh.mean_edge_length();
        let tris = alpha_shape(&mesh.nodes, 1.4, h).unwrap();
        let again = Mesh {
            nodes: mesh.nodes.clone(),
            triangles: tris,
        };
        let exact = polygon_area(&case_a());
        assert!(
            (again.area() - exact).abs() < 1e-9 * exact,
            "{} vs {exact}",
            again.area()
        );
        assert!(again.qualities().iter().all(|&q| q > 0.0));
    }

    /// A concave L-shaped body: the alpha shape must not bridge the notch (the convex hull
    /// would add 0.25 m2).
    #[test]
    fn alpha_shape_does_not_fill_a_concavity() {
        let l = vec![
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 0.5],
            [0.5, 0.5],
            [0.5, 1.0],
            [0.0, 1.0],
        ];
        let mesh = mesh_polygon(&l, 1500).unwrap();
        let tris = alpha_shape(&mesh.nodes, 1.4, mesh.mean_edge_length()).unwrap();
        let again = Mesh {
            nodes: mesh.nodes.clone(),
            triangles: tris,
        };
        assert!((again.area() - 0.75).abs() < 1e-3, "area {}", again.area());
    }

    /// A bow tie, a polygon folding back on an edge, a vertex touching an edge and a
    /// repeated vertex are refused before spade sees them (it panics on crossing edges);
    /// case A's section and a square in either orientation pass.
    #[test]
    fn polygons_that_are_not_simple_are_errors_not_panics() {
        let bow_tie = [[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 1.0]];
        assert!(matches!(
            mesh_polygon(&bow_tie, 100),
            Err(MeshError::NotSimple(m)) if m.contains("edges 0") && m.contains("and 2")
        ));
        let folds = [[0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        assert!(simple_polygon_defect(&folds).is_some());
        let touches = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [1.0, 0.0], [0.0, 2.0]];
        assert!(simple_polygon_defect(&touches).is_some());
        let repeated = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.5, 0.5]];
        assert!(simple_polygon_defect(&repeated)
            .unwrap()
            .contains("same point"));
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        assert_eq!(simple_polygon_defect(&square), None);
        let clockwise: Vec<[f64; 2]> = square.iter().rev().copied().collect();
        assert_eq!(simple_polygon_defect(&clockwise), None);
        assert_eq!(simple_polygon_defect(&case_a()), None);
    }

    #[test]
    fn degenerate_polygons_are_errors() {
        assert_eq!(
            mesh_polygon(&[[0.0, 0.0], [1.0, 0.0]], 10),
            Err(MeshError::TooFewVertices(2))
        );
        assert!(matches!(
            mesh_polygon(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], 10),
            Err(MeshError::DegeneratePolygon(_))
        ));
    }
}
