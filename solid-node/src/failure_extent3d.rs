//! The failure measures of docs/MODEL.md section 4 on the 3D body: the dam section extruded
//! across the flume (x along it, y across it from 0 to the width W, z up) and split into
//! tetrahedra. The same definitions as the 2D ones ([`crate::failure_extent`], B in
//! `Body::advance_of_failure`), with the toe a line across the flume and B measured slice by
//! slice across the width, so that a failure that reaches further up on one side of the
//! flume than on the other shows as a spread of B.
//!
//! Pure functions of the initial and current node positions, the tetrahedra, the failure
//! threshold, the toe zone and the width. The failed region is B's: the nodes whose
//! displacement exceeds the threshold, connected through tetrahedron edges between failed
//! nodes to a failed node that started within the toe radius of the initial toe line
//! (distance in the x-z plane); nodes outside every tetrahedron join no region.

use crate::failure_extent::{connected_to_seeds, Face, ToeZone};
use crate::mesh3d::signed_volume;

/// The number of slices across the flume when the case does not choose one.
pub const DEFAULT_SLICES: usize = 8;

/// Why the measures could not be taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FailureExtent3dError {
    #[error("{initial} initial node positions but {current} current ones")]
    LengthMismatch { initial: usize, current: usize },
    #[error("tetrahedron {tet} refers to node {node} but the body has {nodes} nodes")]
    NodeOutOfRange {
        tet: usize,
        node: usize,
        nodes: usize,
    },
    #[error("the width across the flume must be finite and positive, got {0} m")]
    BadWidth(f64),
    #[error("B needs at least one slice across the flume, got 0")]
    NoSlices,
}

/// How B is taken across the flume: `slices` slices of equal width between y = 0 and
/// `width` \[m\]; a node at y belongs to slice floor(y n / W), the last slice holding y = W
/// and the nodes beyond the walls counting in the slice next to them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slicing {
    pub width: f64,
    pub slices: usize,
}

impl Slicing {
    /// The flume of `width` in [`DEFAULT_SLICES`] slices.
    pub fn new(width: f64) -> Slicing {
        Slicing {
            width,
            slices: DEFAULT_SLICES,
        }
    }

    /// The slice holding y.
    pub fn slice_of(&self, y: f64) -> usize {
        // A float-to-integer cast saturates (NaN and negatives give 0).
        let s = (y / self.width * self.slices as f64).floor() as usize;
        s.min(self.slices - 1)
    }

    fn check(&self) -> Result<(), FailureExtent3dError> {
        if !(self.width > 0.0) || !self.width.is_finite() {
            return Err(FailureExtent3dError::BadWidth(self.width));
        }
        if self.slices == 0 {
            return Err(FailureExtent3dError::NoSlices);
        }
        Ok(())
    }
}

/// The failure's measurements at one instant.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FailureExtent3d {
    /// Nodes of the failed region \[1\].
    pub failed_nodes: usize,
    /// B of each slice across the flume \[m\]: x_toe minus the initial x of the highest (by
    /// initial z) node of the failed region whose initial y lies in the slice; 0 when the
    /// slice holds nodes of the mesh but none of the region, None when it holds no node of
    /// the mesh.
    pub b_slices: Vec<Option<f64>>,
    /// B of the slice holding the centreline y = W/2 (of the nearest slice holding nodes if
    /// that one holds none) \[m\]; 0 without nodes.
    pub b_centreline: f64,
    /// The smallest and the largest B over the slices holding nodes, and their difference
    /// (0 for a flume failing uniformly across its width) \[m\].
    pub b_min: f64,
    pub b_max: f64,
    pub b_spread: f64,
    /// Deepest initial position of a node of the failed region below the initial
    /// downstream face (the 2D face extruded across the flume), normal to it \[m\]; 0
    /// without a failure.
    pub depth: f64,
    /// Volume of the body that moved, on the current mesh: each tetrahedron's volume times
    /// the share of its nodes in the failed region (a quarter per node, as the lumped
    /// mass) \[m3\].
    pub failed_volume: f64,
    /// How far the toe ran out: the largest current x of a node of a tetrahedron minus the
    /// initial toe's x \[m\].
    pub toe_advance: f64,
}

/// Nodes whose displacement from their initial position exceeds `threshold` \[m\].
pub fn failed(initial: &[[f64; 3]], current: &[[f64; 3]], threshold: f64) -> Vec<bool> {
    initial
        .iter()
        .zip(current)
        .map(|(a, b)| {
            let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() > threshold
        })
        .collect()
}

fn check_tets(n: usize, tets: &[[usize; 4]]) -> Result<(), FailureExtent3dError> {
    for (t, tet) in tets.iter().enumerate() {
        if let Some(&node) = tet.iter().find(|&&k| k >= n) {
            return Err(FailureExtent3dError::NodeOutOfRange {
                tet: t,
                node,
                nodes: n,
            });
        }
    }
    Ok(())
}

/// B's failed region: the failed nodes connected, through edges of `tets` between failed
/// nodes, to a failed node of the mesh that started within the toe zone's radius of the toe
/// line (x, z) = `zone.toe`, at any y.
pub fn toe_region(
    initial: &[[f64; 3]],
    tets: &[[usize; 4]],
    failed: &[bool],
    zone: ToeZone,
) -> Result<Vec<bool>, FailureExtent3dError> {
    if failed.len() != initial.len() {
        return Err(FailureExtent3dError::LengthMismatch {
            initial: initial.len(),
            current: failed.len(),
        });
    }
    check_tets(initial.len(), tets)?;
    let near_toe = |p: [f64; 3]| (p[0] - zone.toe[0]).hypot(p[2] - zone.toe[1]) <= zone.radius;
    Ok(connected_to_seeds(initial.len(), tets, failed, |i| {
        near_toe(initial[i])
    }))
}

/// The measurements of the failure of a body whose nodes started at `initial` and are now
/// at `current` (same indexing), with the current `tets`; B is taken from `zone.toe`'s x,
/// slice by slice as `slicing` says.
pub fn measure(
    initial: &[[f64; 3]],
    current: &[[f64; 3]],
    tets: &[[usize; 4]],
    threshold: f64,
    zone: ToeZone,
    face: Option<Face>,
    slicing: Slicing,
) -> Result<FailureExtent3d, FailureExtent3dError> {
    slicing.check()?;
    if initial.len() != current.len() {
        return Err(FailureExtent3dError::LengthMismatch {
            initial: initial.len(),
            current: current.len(),
        });
    }
    let failed = failed(initial, current, threshold);
    let region = toe_region(initial, tets, &failed, zone)?;
    let failed_nodes = region.iter().filter(|&&r| r).count();
    let depth = face.map_or(0.0, |f| {
        initial
            .iter()
            .zip(&region)
            .filter(|(_, &r)| r)
            .map(|(p, _)| f.depth_of([p[0], p[2]]))
            .fold(0.0, f64::max)
    });

    let mut in_mesh = vec![false; initial.len()];
    let mut failed_volume = 0.0;
    let mut x_max = f64::NEG_INFINITY;
    for t in tets {
        let [a, b, c, d] = t.map(|i| current[i]);
        let share = t.iter().filter(|&&i| region[i]).count() as f64 / 4.0;
        failed_volume += signed_volume(a, b, c, d).abs() * share;
        for &i in t {
            in_mesh[i] = true;
            x_max = x_max.max(current[i][0]);
        }
    }

    // The highest region node of each slice, higher z first, then the smaller x (the
    // larger B), as in 2D.
    let mut holds_nodes = vec![false; slicing.slices];
    let mut top: Vec<Option<[f64; 3]>> = vec![None; slicing.slices];
    for (i, p) in initial.iter().enumerate().filter(|&(i, _)| in_mesh[i]) {
        let s = slicing.slice_of(p[1]);
        holds_nodes[s] = true;
        if region[i] {
            let higher = top[s].is_none_or(|q| p[2] > q[2] || (p[2] == q[2] && p[0] < q[0]));
            if higher {
                top[s] = Some(*p);
            }
        }
    }
    let b_slices: Vec<Option<f64>> = holds_nodes
        .iter()
        .zip(&top)
        .map(|(&holds, t)| holds.then(|| t.map_or(0.0, |p| zone.toe[0] - p[0])))
        .collect();
    let held: Vec<f64> = b_slices.iter().flatten().copied().collect();
    let (b_min, b_max) = if held.is_empty() {
        (0.0, 0.0)
    } else {
        (
            held.iter().copied().fold(f64::INFINITY, f64::min),
            held.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    let centre = slicing.slice_of(0.5 * slicing.width);
    let b_centreline = (0..slicing.slices)
        .filter_map(|s| b_slices[s].map(|b| (s.abs_diff(centre), s, b)))
        .min_by_key(|&(distance, s, _)| (distance, s))
        .map_or(0.0, |(_, _, b)| b);

    Ok(FailureExtent3d {
        failed_nodes,
        b_slices,
        b_centreline,
        b_min,
        b_max,
        b_spread: b_max - b_min,
        depth,
        failed_volume,
        toe_advance: if x_max.is_finite() {
            x_max - zone.toe[0]
        } else {
            0.0
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXACT: f64 = 1e-12;

    /// The corner tetrahedron (0,0,0) (1,0,0) (0,1,0) (0,0,1), volume 1/6, shifted by `y`
    /// across the flume.
    fn corner(y: f64) -> (Vec<[f64; 3]>, Vec<[usize; 4]>) {
        let nodes = vec![
            [0.0, y, 0.0],
            [1.0, y, 0.0],
            [0.0, 1.0 + y, 0.0],
            [0.0, y, 1.0],
        ];
        (nodes, vec![[0, 1, 2, 3]])
    }

    /// The toe line through (0.9, z = 0), the radius 1.5 m reaching every node of the
    /// corner tetrahedron; one slice over a 1 m flume.
    const ZONE: ToeZone = ToeZone {
        toe: [0.9, 0.0],
        radius: 1.5,
    };
    const ONE: Slicing = Slicing {
        width: 1.0,
        slices: 1,
    };

    /// At rest: nothing failed, B 0 in the one slice, the runout the corner's x = 1 beyond
    /// the toe at 0.9. The apex moved 5 cm along x (parallel to the opposite face z = 0, so
    /// the volume stays 1/6): a quarter of the tetrahedron has failed, 1/24 m3 (a third
    /// would give 1/18); B = 0.9 - 0 (its initial x).
    #[test]
    fn one_failed_node_is_a_quarter_of_its_tetrahedron() {
        let (initial, tets) = corner(0.0);
        let rest = measure(&initial, &initial, &tets, 0.03, ZONE, None, ONE).unwrap();
        assert_eq!(rest.failed_nodes, 0);
        assert_eq!(rest.b_slices, vec![Some(0.0)]);
        assert_eq!(
            (rest.b_centreline, rest.b_spread, rest.failed_volume),
            (0.0, 0.0, 0.0)
        );
        assert!((rest.toe_advance - 0.1).abs() < EXACT);
        let mut current = initial.clone();
        current[3][0] += 0.05;
        let m = measure(&initial, &current, &tets, 0.03, ZONE, None, ONE).unwrap();
        assert_eq!(m.failed_nodes, 1);
        assert!(
            (m.failed_volume - 1.0 / 24.0).abs() < EXACT,
            "{}",
            m.failed_volume
        );
        assert!((m.b_centreline - 0.9).abs() < EXACT);
        assert_eq!(m.b_slices, vec![Some(m.b_centreline)]);
        assert!((m.toe_advance - 0.1).abs() < EXACT);
    }

    /// The toe is a line across the flume: the tetrahedron 2 m across, moved as a whole,
    /// has failed entirely (a toe point at y = 0 would leave it out). A 1 m flume of 2 m
    /// width in 4 slices: the nodes at y = 2 and 3 lie in the last slice, the others hold
    /// none, so the spread is 0.
    #[test]
    fn the_toe_zone_is_measured_in_the_x_z_plane() {
        let (initial, tets) = corner(2.0);
        let current: Vec<[f64; 3]> = initial.iter().map(|p| [p[0] + 0.05, p[1], p[2]]).collect();
        let slicing = Slicing {
            width: 2.0,
            slices: 4,
        };
        let m = measure(&initial, &current, &tets, 0.03, ZONE, None, slicing).unwrap();
        assert_eq!(m.failed_nodes, 4);
        assert!((m.failed_volume - 1.0 / 6.0).abs() < EXACT);
        assert_eq!(m.b_slices, vec![None, None, None, Some(0.9)]);
        // The centre slice (2) holds no node: the nearest that does is the last.
        assert_eq!((m.b_centreline, m.b_spread), (0.9, 0.0));
    }

    /// A node outside every tetrahedron (a grain in flight), near the toe and moved 1 m
    /// downstream, joins no region and does not count in the runout or the slices.
    #[test]
    fn nodes_outside_the_tetrahedra_are_not_measured() {
        let (mut initial, tets) = corner(0.0);
        initial.push([0.9, 0.5, 0.0]);
        let mut current = initial.clone();
        current[4][0] += 1.0;
        let m = measure(&initial, &current, &tets, 0.03, ZONE, None, ONE).unwrap();
        assert_eq!((m.failed_nodes, m.failed_volume, m.b_max), (0, 0.0, 0.0));
        assert!((m.toe_advance - 0.1).abs() < EXACT);
    }

    #[test]
    fn bad_input_is_an_error() {
        let (initial, tets) = corner(0.0);
        let m = |current: &[[f64; 3]], tets: &[[usize; 4]], slicing| {
            measure(&initial, current, tets, 0.03, ZONE, None, slicing)
        };
        assert_eq!(
            m(&initial[..3], &tets, ONE),
            Err(FailureExtent3dError::LengthMismatch {
                initial: 4,
                current: 3
            })
        );
        assert_eq!(
            m(&initial, &[[0, 1, 2, 4]], ONE),
            Err(FailureExtent3dError::NodeOutOfRange {
                tet: 0,
                node: 4,
                nodes: 4
            })
        );
        let no_slices = Slicing {
            width: 1.0,
            slices: 0,
        };
        assert_eq!(
            m(&initial, &tets, no_slices),
            Err(FailureExtent3dError::NoSlices)
        );
        for width in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let bad = Slicing { width, slices: 2 };
            assert!(matches!(
                m(&initial, &tets, bad),
                Err(FailureExtent3dError::BadWidth(_))
            ));
        }
    }
}
