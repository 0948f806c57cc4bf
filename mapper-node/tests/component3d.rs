//! The mapper on the contract in 3D (a grid with y, docs/VARIABLES.md "3D"), driven through
//! `schemas::Component` as the orchestrator does: the set-up of tests/component.rs with
//! tetrahedra.

use mapper_node::fixtures::dam_section;
use mapper_node::fixtures3::{extruded, jittered_box};
use mapper_node::sum::sum;
use mapper_node::{Mapper, TetMesh};
use schemas::{Call, Component, Field, IndexField, Location, ModelError, ReplyData, Value};
use serde_json::json;
use std::collections::BTreeMap;

mod common;
use common::{node_field, started};

/// A tetrahedral mesh as the solid would send it (possibly broken, for the rejection tests).
#[derive(Debug, Clone)]
struct Raw {
    version: u64,
    nodes: Vec<f64>,
    tets: Vec<u32>,
}

fn raw(m: TetMesh) -> Raw {
    Raw {
        version: m.version(),
        nodes: m.nodes().to_vec(),
        tets: m.tets().to_vec(),
    }
}

/// Width of the extruded body across the flume [m].
const WIDTH: f64 = 2.46;
/// The Case A section (toes at 0 and 3.40 m, crest 1.50 to 1.90 m at 1.00 m: 1.90 m2) in
/// 2 x 24 x 12 triangles, extruded over y in [0, WIDTH] in 6 layers: 3,456 tetrahedra.
const VOLUME: f64 = 1.9 * WIDTH;

fn dam(version: u64) -> Raw {
    let section = dam_section(version, 0.0, 1.5, 1.9, 3.4, 1.0, 24, 12).unwrap();
    raw(extruded(version, &section, WIDTH, 6).unwrap())
}

/// The grid: x -1..5.5 m, y -0.1..2.56 m (the body lies inside it), z 0..1.6 m, coarse
/// (0.25 x 0.38 x 0.2 m cells) so that every cell the body touches is cut.
const CELLS: [usize; 3] = [26, 7, 8];

fn grid3() -> serde_json::Value {
    json!({ "x_min": -1.0, "x_max": 5.5, "y_min": -0.1, "y_max": 2.56, "ny": CELLS[1],
            "z_min": 0.0, "z_max": 1.6, "nx": CELLS[0], "nz": CELLS[2] })
}

fn params() -> serde_json::Value {
    json!({ "grid": grid3(), "obstacles": [], "solid_porosity": 0.41 })
}

fn cells() -> usize {
    CELLS.iter().product()
}

fn cell_volume() -> f64 {
    (6.5 / 26.0) * (2.66 / 7.0) * (1.6 / 8.0)
}

/// Centre of cell c (index i + nx (k + ny j)) [m].
fn centre(c: usize) -> [f64; 3] {
    let [nx, ny, _] = CELLS;
    let (i, k, j) = (c % nx, (c / nx) % ny, c / (nx * ny));
    [
        -1.0 + (i as f64 + 0.5) * 6.5 / 26.0,
        -0.1 + (k as f64 + 0.5) * 2.66 / 7.0,
        (j as f64 + 0.5) * 1.6 / 8.0,
    ]
}

fn nodes(mesh: &Raw) -> Value {
    node_field(mesh.version, 3, &mesh.nodes)
}

fn tets(mesh: &Raw) -> Value {
    Value::Indices(IndexField {
        location: Location::SolidTetrahedra,
        mesh_version: mesh.version,
        components: 4,
        data: mesh.tets.clone(),
    })
}

fn mesh_values(mesh: &Raw) -> Vec<(&'static str, Value)> {
    vec![
        ("solid_nodes", nodes(mesh)),
        ("solid_tetrahedra", tets(mesh)),
    ]
}

fn set(c: &mut Component<Mapper>, values: Vec<(&str, Value)>) -> Result<(), ModelError> {
    let values: BTreeMap<String, Value> = values
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    c.call(Call::Set { values }).map(|_| ())
}

fn get(c: &mut Component<Mapper>, name: &str) -> Result<Value, ModelError> {
    match c.call(Call::Get {
        names: vec![name.to_string()],
    })? {
        ReplyData::Values { mut values } => Ok(values.remove(name).unwrap()),
        other => panic!("unexpected reply {other:?}"),
    }
}

fn get_f64(c: &mut Component<Mapper>, name: &str) -> f64 {
    get(c, name).unwrap().as_f64().unwrap()
}

fn get_field(c: &mut Component<Mapper>, name: &str) -> Field {
    get(c, name).unwrap().into_field().unwrap()
}

fn grid_field(components: u32, data: Vec<f64>) -> Value {
    Value::Field(Field::vector(Location::GridCells, 0, components, data))
}

/// A linear Darcy force density [N/m3], a different one per component (a swapped or
/// dropped component shows).
fn linear_d(p: [f64; 3]) -> [f64; 3] {
    let [x, y, z] = p;
    [
        30.0 + 20.0 * x - 7.0 * y + 5.0 * z,
        -10.0 + 3.0 * x + 40.0 * y - 2.0 * z,
        70.0 - 10.0 * x + 1.0 * y + 20.0 * z,
    ]
}

/// The error's message, for the checks that it names the variable.
fn message(r: Result<(), ModelError>) -> String {
    match r {
        Err(e) => e.to_string(),
        Ok(()) => panic!("accepted"),
    }
}

#[test]
fn porosity_and_volumes_of_the_extruded_dam() {
    let mut c = started(params());
    let mesh = dam(1);
    set(&mut c, mesh_values(&mesh)).unwrap();
    c.call(Call::ExitInitialization).unwrap();
    let porosity = get_field(&mut c, "porosity");
    assert_eq!(porosity.location, Location::GridCells);
    assert_eq!(porosity.data.len(), cells());
    // sum over cells of (1 - n) / (1 - n_r) V_cell = the body's volume, to 1e-12 relative.
    let solid = sum(porosity
        .data
        .iter()
        .map(|n| (1.0 - n) / 0.59 * cell_volume()));
    assert!(
        (solid - VOLUME).abs() < 1e-12 * VOLUME,
        "covered volume from the porosity {solid} m3, body {VOLUME} m3"
    );
    // n in [n_r, 1] up to round-off, and some cells are full (the body is 4 cells deep in y).
    assert!(porosity
        .data
        .iter()
        .all(|&n| (0.41 - 1e-15..=1.0 + 1e-15).contains(&n)));
    assert!(porosity.data.iter().any(|&n| (n - 0.41).abs() < 1e-12));
    // The body lies inside the grid: covered volume = solid volume (m3).
    let covered = get_f64(&mut c, "covered_area");
    let solid_volume = get_f64(&mut c, "solid_area");
    assert!(
        (solid_volume - VOLUME).abs() < 1e-12 * VOLUME,
        "{solid_volume}"
    );
    assert!((covered - solid_volume).abs() < 1e-12 * VOLUME, "{covered}");
    let clamped = get_f64(&mut c, "clamped_area");
    println!(
        "porosity integral: relative {:.1e}; covered - solid {:.1e} m3; clamped {clamped:.1e} m3",
        (solid - VOLUME).abs() / VOLUME,
        covered - solid_volume
    );
    assert!(clamped < 1e-12 * VOLUME);
    assert!(get_f64(&mut c, "clip_area_error") < 1e-12);
    assert_eq!(get_f64(&mut c, "outside_nodes"), 0.0);
    assert_eq!(get_f64(&mut c, "rebuilds"), 1.0);
    assert_eq!(get_f64(&mut c, "mesh_version"), 1.0);
}

#[test]
fn nodal_fields_uniform_pressure_linear_force_and_conservative_totals() {
    let mut c = started(params());
    let mesh = dam(1);
    let d: Vec<f64> = (0..cells()).flat_map(|k| linear_d(centre(k))).collect();
    let mut values = mesh_values(&mesh);
    values.push(("fluid_pressure", grid_field(1, vec![7300.0; cells()])));
    values.push(("fluid_darcy_force", grid_field(3, d.clone())));
    set(&mut c, values).unwrap();
    c.call(Call::ExitInitialization).unwrap();
    let n_nodes = mesh.nodes.len() / 3;

    // Uniform pressure: every node gets it (weights sum to 1), to 1e-12.
    let p = get_field(&mut c, "node_pressure");
    assert_eq!(
        (p.location, p.components, p.mesh_version),
        (Location::SolidNodes, 1, 1)
    );
    assert_eq!(p.data.len(), n_nodes);
    for (k, v) in p.data.iter().enumerate() {
        assert!((v - 7300.0).abs() < 1e-12 * 7300.0, "node {k}: {v} Pa");
    }

    // Consistent: the trilinear interpolation reproduces a linear field at every node
    // (extrapolated within half a cell of the grid's faces), each of the 3 components.
    let f = get_field(&mut c, "node_darcy_force");
    assert_eq!((f.components, f.data.len()), (3, 3 * n_nodes));
    let mut worst: f64 = 0.0;
    for k in 0..n_nodes {
        let x = [
            mesh.nodes[3 * k],
            mesh.nodes[3 * k + 1],
            mesh.nodes[3 * k + 2],
        ];
        let exact = linear_d(x);
        for (m, e) in exact.iter().enumerate() {
            worst = worst.max((f.data[3 * k + m] - e).abs());
        }
    }
    println!("linear Darcy force at the nodes: worst error {worst:.1e} N/m3");
    assert!(worst < 1e-12 * 200.0, "worst node error {worst} N/m3");

    // Conservative: the nodal forces [N] sum, per component, to sum over the cells of D
    // times the covered volume of the cell (from the porosity), to 1e-12 relative.
    let t = get_field(&mut c, "node_darcy_force_total");
    assert_eq!((t.components, t.data.len()), (3, 3 * n_nodes));
    let n = get_field(&mut c, "porosity").data;
    let covered = |c: usize| (1.0 - n[c]) / 0.59 * cell_volume();
    let names = [
        "darcy_force_integral_x",
        "darcy_force_integral_y",
        "darcy_force_integral_z",
    ];
    for (m, name) in names.into_iter().enumerate() {
        let nodal = sum((0..n_nodes).map(|k| t.data[3 * k + m]));
        let expected = sum((0..cells()).map(|c| d[3 * c + m] * covered(c)));
        let scale = sum((0..cells()).map(|c| (d[3 * c + m] * covered(c)).abs()));
        assert!(
            (nodal - expected).abs() < 1e-12 * scale,
            "component {m}: nodal {nodal} N, covered integral {expected} N"
        );
        println!(
            "component {m}: nodal total {nodal:.6} N, relative to the covered integral {:.1e}",
            (nodal - expected).abs() / scale
        );
        let reported = get_f64(&mut c, name);
        assert!((reported - expected).abs() < 1e-12 * scale, "{name}");
    }
    assert!(get_f64(&mut c, "darcy_force_total_error") < 1e-12);

    // A constant density: the totals are D times the body's volume (no factor lost).
    let constant: Vec<f64> = (0..cells()).flat_map(|_| [11.0, -3.0, 5.0]).collect();
    set(&mut c, vec![("fluid_darcy_force", grid_field(3, constant))]).unwrap();
    let t = get_field(&mut c, "node_darcy_force_total");
    for (m, dm) in [11.0, -3.0, 5.0].into_iter().enumerate() {
        let nodal = sum((0..n_nodes).map(|k| t.data[3 * k + m]));
        assert!(
            (nodal - dm * VOLUME).abs() < 1e-12 * dm.abs() * VOLUME,
            "component {m}: {nodal} N against {} N",
            dm * VOLUME
        );
    }
    // Only the Darcy-force caches were dropped: no new clipping.
    assert_eq!(get_f64(&mut c, "rebuilds"), 1.0);
}

#[test]
fn identical_nodes_are_not_clipped_again_and_moved_nodes_are() {
    let mut c = started(params());
    let mesh = dam(1);
    set(&mut c, mesh_values(&mesh)).unwrap();
    let first = get_field(&mut c, "porosity");
    // A rigid rockfill sends the same nodes (and tetrahedra) every coupling step.
    for _ in 0..3 {
        set(&mut c, mesh_values(&mesh)).unwrap();
        assert_eq!(get_field(&mut c, "porosity"), first);
        get(&mut c, "solid_area").unwrap();
    }
    set(&mut c, vec![("solid_nodes", nodes(&mesh))]).unwrap();
    get(&mut c, "porosity").unwrap();
    assert_eq!(get_f64(&mut c, "rebuilds"), 1.0);
    assert_eq!(get_f64(&mut c, "remeshes"), 1.0);

    // One node moved by 1 mm (a node on the downstream face, so the volume changes): rebuilt.
    let mut moved = mesh.clone();
    let k = (0..mesh.nodes.len() / 3)
        .max_by(|&a, &b| mesh.nodes[3 * a].total_cmp(&mesh.nodes[3 * b]))
        .unwrap();
    moved.nodes[3 * k] += 1e-3;
    set(&mut c, vec![("solid_nodes", nodes(&moved))]).unwrap();
    let after = get_field(&mut c, "porosity");
    assert_eq!(get_f64(&mut c, "rebuilds"), 2.0);
    assert_eq!(get_f64(&mut c, "remeshes"), 1.0);
    assert_ne!(after, first);
    // The same moved nodes again: no rebuild.
    set(&mut c, vec![("solid_nodes", nodes(&moved))]).unwrap();
    get(&mut c, "porosity").unwrap();
    assert_eq!(get_f64(&mut c, "rebuilds"), 2.0);

    // The whole body shifted by 5 cm in x: rebuilt, same volume.
    let mut shifted = mesh.clone();
    for k in 0..shifted.nodes.len() / 3 {
        shifted.nodes[3 * k] += 0.05;
    }
    set(&mut c, vec![("solid_nodes", nodes(&shifted))]).unwrap();
    let n = get_field(&mut c, "porosity");
    assert_eq!(get_f64(&mut c, "rebuilds"), 3.0);
    let solid = sum(n.data.iter().map(|n| (1.0 - n) / 0.59 * cell_volume()));
    assert!((solid - VOLUME).abs() < 1e-12 * VOLUME);

    // Remeshed: a new version, a box 1 x 1 x 0.5 m.
    let remeshed =
        raw(jittered_box(2, [0.5, 0.2, 0.0], [1.5, 1.2, 0.5], [4, 4, 2], 0.1, 3).unwrap());
    set(&mut c, mesh_values(&remeshed)).unwrap();
    assert!((get_f64(&mut c, "solid_area") - 0.5).abs() < 1e-12);
    assert_eq!(get_f64(&mut c, "rebuilds"), 4.0);
    assert_eq!(get_f64(&mut c, "remeshes"), 2.0);
    assert_eq!(get_f64(&mut c, "mesh_version"), 2.0);
}

#[test]
fn nodes_of_a_new_version_wait_for_its_tetrahedra() {
    let mut c = started(params());
    let mesh = dam(1);
    set(&mut c, mesh_values(&mesh)).unwrap();
    let new = raw(jittered_box(2, [0.5, 0.2, 0.0], [1.5, 1.2, 0.5], [3, 3, 2], 0.1, 1).unwrap());
    set(&mut c, vec![("solid_nodes", nodes(&new))]).unwrap();
    match get(&mut c, "porosity") {
        Err(ModelError::BadValue(m)) => assert!(
            m.contains("version 2") && m.contains("`solid_tetrahedra` at 1"),
            "{m}"
        ),
        other => panic!("{other:?}"),
    }
    // A rejected half mesh (an index beyond the nodes) keeps the nodes waiting.
    let mut bad = new.clone();
    bad.tets[5] = 10_000;
    let m = message(set(&mut c, vec![("solid_tetrahedra", tets(&bad))]));
    assert!(
        m.contains("solid_tetrahedra") && m.contains("node 10000"),
        "{m}"
    );
    set(&mut c, vec![("solid_tetrahedra", tets(&new))]).unwrap();
    assert!((get_f64(&mut c, "solid_area") - 0.5).abs() < 1e-12);
    assert_eq!(get_f64(&mut c, "mesh_version"), 2.0);

    // Stale and changed-without-bump tetrahedra are refused, naming the variable.
    let m = message(set(&mut c, vec![("solid_tetrahedra", tets(&mesh))]));
    assert!(m.contains("solid_tetrahedra") && m.contains("older"), "{m}");
    let mut changed = new.clone();
    changed.tets.swap(1, 2);
    let m = message(set(&mut c, vec![("solid_tetrahedra", tets(&changed))]));
    assert!(m.contains("solid_tetrahedra") && m.contains("bump"), "{m}");
}

#[test]
fn bad_inputs_are_errors_naming_the_variable() {
    let mut c = started(params());
    // Two-component nodes on a 3D grid.
    let flat = Value::Field(Field::vector(Location::SolidNodes, 1, 2, vec![0.0; 8]));
    let m = message(set(&mut c, vec![("solid_nodes", flat)]));
    assert!(
        m.contains("solid_nodes") && m.contains("3 components"),
        "{m}"
    );
    // Nodes not in triples (the wrapper does not know the node count).
    let odd = Value::Field(Field::vector(Location::SolidNodes, 1, 3, vec![0.0; 5]));
    let m = message(set(&mut c, vec![("solid_nodes", odd)]));
    assert!(m.contains("solid_nodes") && m.contains("triples"), "{m}");
    // A 2-component Darcy force on a 3D grid.
    let d2 = grid_field(2, vec![0.0; 2 * cells()]);
    let m = message(set(&mut c, vec![("fluid_darcy_force", d2)]));
    assert!(m.contains("fluid_darcy_force"), "{m}");
    // Tetrahedra not in quadruples.
    let triple = Value::Indices(IndexField {
        location: Location::SolidTetrahedra,
        mesh_version: 1,
        components: 4,
        data: vec![0, 1, 2],
    });
    let m = message(set(&mut c, vec![("solid_tetrahedra", triple)]));
    assert!(
        m.contains("solid_tetrahedra") && m.contains("quadruples"),
        "{m}"
    );

    let unit = vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    // An index beyond the nodes: the first bad tetrahedron is named.
    let out_of_range = Raw {
        version: 1,
        nodes: unit.clone(),
        tets: vec![0, 1, 2, 3, 0, 1, 2, 4],
    };
    let m = message(set(&mut c, mesh_values(&out_of_range)));
    assert!(
        m.contains("solid_tetrahedra") && m.contains("tetrahedron 1") && m.contains("node 4"),
        "{m}"
    );
    // An inverted tetrahedron (two vertices swapped).
    let inverted = Raw {
        version: 2,
        nodes: unit.clone(),
        tets: vec![0, 1, 2, 3, 0, 2, 1, 3],
    };
    let m = message(set(&mut c, mesh_values(&inverted)));
    assert!(
        m.contains("solid_tetrahedra") && m.contains("tetrahedron 1") && m.contains("inverted"),
        "{m}"
    );
    // Nodes that move so as to invert a tetrahedron of the current mesh.
    let good = Raw {
        version: 3,
        nodes: unit.clone(),
        tets: vec![0, 1, 2, 3],
    };
    set(&mut c, mesh_values(&good)).unwrap();
    let mut through = good.clone();
    through.nodes[11] = -1.0;
    let m = message(set(&mut c, vec![("solid_nodes", nodes(&through))]));
    assert!(m.contains("solid_nodes") && m.contains("inverted"), "{m}");
    // Triangles on a 3D grid.
    let triangles = Value::Indices(IndexField {
        location: Location::SolidTriangles,
        mesh_version: 3,
        components: 3,
        data: vec![0, 1, 2],
    });
    let m = message(set(&mut c, vec![("solid_triangles", triangles)]));
    assert!(
        m.contains("solid_triangles") && m.contains("3D") && m.contains("solid_tetrahedra"),
        "{m}"
    );
    // The good mesh is still current.
    assert!((get_f64(&mut c, "solid_area") - 1.0 / 6.0).abs() < 1e-15);

    // Tetrahedra on a 2D grid; and the y integral is 3D only.
    let mut c2 = started(json!({
        "grid": { "x_min": 0.0, "x_max": 1.0, "z_min": 0.0, "z_max": 1.0, "nx": 4, "nz": 4 }
    }));
    let m = message(set(&mut c2, vec![("solid_tetrahedra", tets(&good))]));
    assert!(
        m.contains("solid_tetrahedra") && m.contains("2D") && m.contains("solid_triangles"),
        "{m}"
    );
    let e = get(&mut c2, "darcy_force_integral_y")
        .unwrap_err()
        .to_string();
    assert!(e.contains("darcy_force_integral_y"), "{e}");

    // A partial y in the grid parameter names the missing key.
    let mut p = params();
    p["grid"].as_object_mut().unwrap().remove("y_max");
    let e = Component::new(Mapper::new())
        .call(Call::Instantiate { params: p })
        .unwrap_err();
    assert!(
        matches!(&e, ModelError::BadParameter(m) if m.contains("y_max")),
        "{e}"
    );
}

#[test]
fn obstacles_are_extruded_across_the_flume() {
    // A core x -1.0..-0.5, z 0..1.0 (cell faces): 0.5 m2 in (x, z), across the 2.66 m grid.
    let mut p = params();
    p["obstacles"] = json!([{ "x_min": -1.0, "x_max": -0.5, "z_min": 0.0, "z_max": 1.0 }]);
    let mut c = started(p);
    let f = get_field(&mut c, "obstacle_fraction");
    assert_eq!(f.data.len(), cells());
    let volume = sum(f.data.iter().map(|f| f * cell_volume()));
    assert!((volume - 0.5 * 2.66).abs() < 1e-12, "{volume}");
    // The same in every y layer: cell (0, k, 0) is inside, (2, k, 0) is not.
    for k in 0..CELLS[1] {
        assert!((f.data[CELLS[0] * k] - 1.0).abs() < 1e-12);
        assert_eq!(f.data[CELLS[0] * k + 2], 0.0);
    }
    // Garbage in the core cells does not reach a node on the core's face.
    let block = raw(jittered_box(1, [-0.5, 0.0, 0.0], [0.0, 1.0, 0.5], [2, 3, 2], 0.1, 5).unwrap());
    let pressure: Vec<f64> = (0..cells())
        .map(|c| {
            if centre(c)[0] < -0.5 && centre(c)[2] < 1.0 {
                1e9
            } else {
                2000.0
            }
        })
        .collect();
    let mut values = mesh_values(&block);
    values.push(("fluid_pressure", grid_field(1, pressure)));
    set(&mut c, values).unwrap();
    let np = get_field(&mut c, "node_pressure");
    assert!(
        np.data.iter().all(|&v| (v - 2000.0).abs() < 1e-9),
        "{:?}",
        np.data
    );
}

fn state(c: &mut Component<Mapper>) -> Vec<u8> {
    match c.call(Call::GetState).unwrap() {
        ReplyData::State { state } => state,
        other => panic!("{other:?}"),
    }
}

#[test]
fn state_round_trip_in_3d() {
    let mut c = started(params());
    let mesh = dam(1);
    let p: Vec<f64> = (0..cells()).map(|k| (k % 97) as f64 * 13.7).collect();
    let d: Vec<f64> = (0..3 * cells()).map(|k| (k % 31) as f64 - 15.3).collect();
    let mut values = mesh_values(&mesh);
    values.push(("fluid_pressure", grid_field(1, p)));
    values.push(("fluid_darcy_force", grid_field(3, d)));
    set(&mut c, values).unwrap();
    c.call(Call::ExitInitialization).unwrap();
    let names = [
        "porosity",
        "node_pressure",
        "node_darcy_force",
        "node_darcy_force_total",
        "covered_area",
        "darcy_force_integral_y",
        "rebuilds",
    ];
    let before: Vec<Value> = names.iter().map(|n| get(&mut c, n).unwrap()).collect();
    let saved = state(&mut c);
    // Change the mesh, then go back: same values, and the restore is not a counted rebuild.
    let other = raw(jittered_box(2, [0.5, 0.2, 0.0], [1.5, 1.2, 0.5], [3, 3, 2], 0.1, 1).unwrap());
    set(&mut c, mesh_values(&other)).unwrap();
    get(&mut c, "porosity").unwrap();
    c.call(Call::SetState {
        state: saved.clone(),
    })
    .unwrap();
    let after: Vec<Value> = names.iter().map(|n| get(&mut c, n).unwrap()).collect();
    assert_eq!(before, after);
    assert_eq!(state(&mut c), saved);
    // A fresh 3D mapper restored from it agrees.
    let mut fresh = started(params());
    fresh.call(Call::ExitInitialization).unwrap();
    fresh
        .call(Call::SetState {
            state: saved.clone(),
        })
        .unwrap();
    let restored: Vec<Value> = names.iter().map(|n| get(&mut fresh, n).unwrap()).collect();
    assert_eq!(before, restored);

    // The dimension is checked both ways.
    let mut flat = started(json!({
        "grid": { "x_min": -1.0, "x_max": 5.5, "z_min": 0.0, "z_max": 1.6, "nx": 26, "nz": 8 }
    }));
    flat.call(Call::ExitInitialization).unwrap();
    let e = flat.call(Call::SetState { state: saved }).unwrap_err();
    assert!(
        matches!(&e, ModelError::BadState(m) if m.contains("3D") && m.contains("2D")),
        "{e}"
    );
    let flat_state = state(&mut flat);
    let e = fresh
        .call(Call::SetState { state: flat_state })
        .unwrap_err();
    assert!(
        matches!(&e, ModelError::BadState(m) if m.contains("2D") && m.contains("3D")),
        "{e}"
    );
}
