//! What the body reports of its failure: displacements, B (the advance of failure), the
//! yielded elements, kinetic energy and area.

use super::Body;
use crate::mesh;

impl Body {
    pub fn displacement(&self) -> Vec<[f64; 2]> {
        self.nodes
            .iter()
            .zip(&self.initial)
            .map(|(p, q)| [p[0] - q[0], p[1] - q[1]])
            .collect()
    }

    /// Largest nodal displacement \[m\].
    pub fn max_displacement(&self) -> f64 {
        self.displacement()
            .iter()
            .map(|d| d[0].hypot(d[1]))
            .fold(0.0, f64::max)
    }

    /// Advance of failure B \[m\] (docs/MODEL.md section 4): x_toe minus the initial x of the
    /// highest (by initial z) node of the failed region; 0 when no node has failed.
    ///
    /// The failed region is the set of failed nodes (displacement above the threshold)
    /// connected, through edges of the current mesh between failed nodes, to a failed node
    /// of the mesh that started within `failure_toe_radius` (default a third of the body's
    /// initial height) of the initial toe
    /// (x_toe, bottom_z): the slide of the downstream slope, which starts at the toe. A
    /// failed patch elsewhere (the crest nodes pushed by the overflowing jet's impact in
    /// Case B, a second slip) does not move B until the failure joins it; nodes outside
    /// every element (grains in flight) join no region. [`Body::failed_anywhere`] is the
    /// highest failed node wherever it is.
    pub fn advance_of_failure(&self) -> f64 {
        self.failed_region_top()
            .map_or(0.0, |p| self.config.x_toe - p[0])
    }

    /// x_toe minus the initial x of the highest failed node, connected to the toe or not
    /// \[m\]; 0 when no node has failed.
    pub fn failed_anywhere(&self) -> f64 {
        let failed = self.failed_nodes();
        self.initial
            .iter()
            .zip(&failed)
            .filter(|(_, &f)| f)
            .map(|(p, _)| *p)
            .max_by(|a, b| a[1].total_cmp(&b[1]).then(b[0].total_cmp(&a[0])))
            .map_or(0.0, |p| self.config.x_toe - p[0])
    }

    fn failed_nodes(&self) -> Vec<bool> {
        let thr = self.config.failure_threshold;
        self.displacement()
            .iter()
            .map(|d| d[0].hypot(d[1]) > thr)
            .collect()
    }

    /// Initial position of the highest node of the toe-connected failed region (of two at
    /// the same height, the one further upstream).
    fn failed_region_top(&self) -> Option<[f64; 2]> {
        let failed = self.failed_nodes();
        let toe = [self.config.x_toe, self.config.bottom_z];
        // The bottom nodes are held (no slip), so a slide of the face starts some way up
        // from the toe: in a dry 1.5H:1V slope that slides, the lowest failed node is 0.14 m
        // up, 0.25 m from the toe, of 1 m (`slope::slope_slides_at_25_degrees`).
        let radius = self.config.failure_toe_radius.unwrap_or_else(|| {
            let top = self.initial.iter().map(|p| p[1]).fold(f64::MIN, f64::max);
            (top - self.config.bottom_z) / 3.0
        });
        let near_toe = |i: usize| {
            let p = self.initial[i];
            (p[0] - toe[0]).hypot(p[1] - toe[1]) <= radius
        };
        let region = crate::failure_extent::connected_to_seeds(
            self.nodes.len(),
            &self.triangles,
            &failed,
            near_toe,
        );
        self.initial
            .iter()
            .zip(&region)
            .filter(|(_, &r)| r)
            .map(|(p, _)| *p)
            .max_by(|a, b| a[1].total_cmp(&b[1]).then(b[0].total_cmp(&a[0])))
    }

    /// Yielded flag per triangle: the regularised stress has mobilised 99 % of the yield
    /// stress (m gamma_dot > ln 100) and the material is in compression.
    pub fn yielded(&self) -> Vec<bool> {
        self.shear_rate
            .iter()
            .map(|&g| self.config.rheology.mobilised_fraction(g) > 0.99)
            .collect()
    }

    /// Kinetic energy per metre of width [J/m], with the lumped mass.
    pub fn kinetic_energy(&self) -> f64 {
        let mut mass = vec![0.0; self.nodes.len()];
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.nodes[i]);
            let m = self.config.density * mesh::signed_area(a, b, c).abs() / 3.0;
            for &i in t {
                mass[i] += m;
            }
        }
        mass.iter()
            .zip(&self.velocity)
            .map(|(m, u)| 0.5 * m * (u[0] * u[0] + u[1] * u[1]))
            .sum()
    }

    /// Area of the body \[m2\].
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| mesh::signed_area(self.nodes[t[0]], self.nodes[t[1]], self.nodes[t[2]]))
            .sum()
    }
}
