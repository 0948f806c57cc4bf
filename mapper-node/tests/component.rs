//! The mapper on the contract, driven through `schemas::Component` as the orchestrator does.

use mapper_node::fixtures::{case_a_dam, jittered_rectangle};
use mapper_node::{Mapper, SolidMesh};

/// A mesh as the solid would send it (possibly broken, for the rejection tests).
#[derive(Debug, Clone)]
struct Raw {
    version: u64,
    nodes: Vec<f64>,
    triangles: Vec<u32>,
}

fn raw(m: SolidMesh) -> Raw {
    Raw {
        version: m.version(),
        nodes: m.nodes().to_vec(),
        triangles: m.triangles().to_vec(),
    }
}

fn dam(version: u64) -> Raw {
    raw(case_a_dam(version).unwrap())
}

#[allow(clippy::too_many_arguments)]
fn rect(
    v: u64,
    x0: f64,
    x1: f64,
    z0: f64,
    z1: f64,
    mx: usize,
    mz: usize,
    j: f64,
    seed: u64,
) -> Raw {
    raw(jittered_rectangle(v, x0, x1, z0, z1, mx, mz, j, seed).unwrap())
}
use schemas::{Call, Component, Field, IndexField, Location, ModelError, ReplyData, Value};
use serde_json::json;
use std::collections::BTreeMap;

mod common;
use common::{node_field, started};

fn params() -> serde_json::Value {
    json!({
        "grid": { "x_min": -1.0, "x_max": 5.5, "z_min": 0.0, "z_max": 1.6, "nx": 325, "nz": 80 },
        "obstacles": [],
        "solid_porosity": 0.41
    })
}

fn nodes(mesh: &Raw) -> Value {
    node_field(mesh.version, 2, &mesh.nodes)
}

fn triangles(mesh: &Raw) -> Value {
    Value::Indices(IndexField {
        location: Location::SolidTriangles,
        mesh_version: mesh.version,
        components: 3,
        data: mesh.triangles.clone(),
    })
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

fn cells() -> usize {
    325 * 80
}

fn grid_field(components: u32, data: Vec<f64>) -> Value {
    Value::Field(Field::vector(Location::GridCells, 0, components, data))
}

#[test]
fn full_coupling_round_in_one_set_call() {
    let mut c = started(params());
    let mesh = dam(1);
    let pressure = grid_field(1, vec![5000.0; cells()]);
    let darcy = grid_field(2, (0..cells()).flat_map(|_| [30.0, -10.0]).collect());
    // All four inputs at once: the BTreeMap applies fluid fields, nodes, then triangles.
    set(
        &mut c,
        vec![
            ("solid_triangles", triangles(&mesh)),
            ("solid_nodes", nodes(&mesh)),
            ("fluid_pressure", pressure),
            ("fluid_darcy_force", darcy),
        ],
    )
    .unwrap();
    c.call(Call::ExitInitialization).unwrap();

    let porosity = get_field(&mut c, "porosity");
    assert_eq!(porosity.data.len(), cells());
    let cell_area = 0.02 * 0.02;
    let solid = mapper_node::sum::sum(porosity.data.iter().map(|n| (1.0 - n) * cell_area));
    // The porosity conserves the solid: integral of (1 - n) equals (1 - n_r) times the solid area to 1e-12.
    assert!(
        (solid - 0.59 * 1.9).abs() < 1e-12 * 1.9,
        "integral of (1 - n) {solid}"
    );
    // Round-off only around the bounds [n_r, 1].
    assert!(porosity
        .data
        .iter()
        .all(|&n| (0.41 - 1e-15..=1.0 + 1e-15).contains(&n)));
    assert!((get_f64(&mut c, "solid_area") - 1.9).abs() < 1e-12);
    assert!((get_f64(&mut c, "covered_area") - 1.9).abs() < 1e-12);
    // Round-off only (a valid mesh does not overlap itself): 1e-12 of the solid area.
    let clamped = get_f64(&mut c, "clamped_area");
    assert!(clamped < 1e-12 * 1.9, "clamped {clamped}");
    assert!(get_f64(&mut c, "clip_area_error") < 1e-12);

    let p = get_field(&mut c, "node_pressure");
    assert_eq!(
        (p.location, p.mesh_version, p.data.len()),
        (Location::SolidNodes, 1, 1800)
    );
    assert!(p.data.iter().all(|&v| (v - 5000.0).abs() < 1e-9));
    let d = get_field(&mut c, "node_darcy_force");
    assert!(d
        .data
        .chunks(2)
        .all(|v| (v[0] - 30.0).abs() < 1e-12 && (v[1] + 10.0).abs() < 1e-12));
    let total = get_field(&mut c, "node_darcy_force_total");
    let sx: f64 = total.data.iter().step_by(2).sum();
    assert!((sx - 30.0 * 1.9).abs() < 1e-12 * 57.0, "sum {sx}");
    assert!((get_f64(&mut c, "darcy_force_integral_x") - 57.0).abs() < 1e-11);
    assert!((get_f64(&mut c, "darcy_force_integral_z") + 19.0).abs() < 1e-11);
    assert!(get_f64(&mut c, "darcy_force_total_error") < 1e-12);
    assert_eq!(get_f64(&mut c, "rebuilds"), 1.0);
    assert_eq!(get_f64(&mut c, "outside_nodes"), 0.0);

    // A step changes nothing: the mapper has no dynamics.
    c.call(Call::DoStep { t: 0.0, dt: 0.1 }).unwrap();
    assert_eq!(get_field(&mut c, "porosity"), porosity);
}

#[test]
fn caches_are_rebuilt_only_when_the_mesh_changes() {
    let mut c = started(params());
    let mesh = dam(1);
    set(
        &mut c,
        vec![
            ("solid_nodes", nodes(&mesh)),
            ("solid_triangles", triangles(&mesh)),
        ],
    )
    .unwrap();
    get(&mut c, "porosity").unwrap();
    // Same mesh again (a rigid solid sends it every step): nothing is rebuilt.
    for _ in 0..3 {
        set(
            &mut c,
            vec![
                ("solid_nodes", nodes(&mesh)),
                ("solid_triangles", triangles(&mesh)),
            ],
        )
        .unwrap();
        get(&mut c, "porosity").unwrap();
        get(&mut c, "solid_area").unwrap();
    }
    assert_eq!(get_f64(&mut c, "rebuilds"), 1.0);
    assert_eq!(get_f64(&mut c, "remeshes"), 1.0);

    // Nodes moved, same version: the overlaps are recomputed, no remesh.
    let mut moved = mesh.clone();
    for k in 0..moved.nodes.len() / 2 {
        moved.nodes[2 * k] += 0.01 * moved.nodes[2 * k + 1];
    }
    set(&mut c, vec![("solid_nodes", nodes(&moved))]).unwrap();
    get(&mut c, "porosity").unwrap();
    assert_eq!(get_f64(&mut c, "rebuilds"), 2.0);
    assert_eq!(get_f64(&mut c, "remeshes"), 1.0);

    // Remeshed: a new version with other nodes and triangles.
    let remeshed = rect(2, 0.0, 3.4, 0.0, 1.0, 40, 12, 0.2, 9);
    set(
        &mut c,
        vec![
            ("solid_nodes", nodes(&remeshed)),
            ("solid_triangles", triangles(&remeshed)),
        ],
    )
    .unwrap();
    let p = get_field(&mut c, "porosity");
    assert_eq!(get_f64(&mut c, "rebuilds"), 3.0);
    assert_eq!(get_f64(&mut c, "remeshes"), 2.0);
    assert_eq!(get_f64(&mut c, "mesh_version"), 2.0);
    let solid: f64 = p.data.iter().map(|n| (1.0 - n) * 4e-4).sum();
    assert!((solid - 0.59 * 3.4).abs() < 1e-12 * 3.4);
}

#[test]
fn nodes_and_triangles_of_a_new_version_may_come_in_separate_calls() {
    let mut c = started(params());
    let mesh = dam(1);
    set(
        &mut c,
        vec![
            ("solid_nodes", nodes(&mesh)),
            ("solid_triangles", triangles(&mesh)),
        ],
    )
    .unwrap();
    let new = rect(2, 0.5, 2.5, 0.0, 0.5, 10, 5, 0.1, 1);
    set(&mut c, vec![("solid_nodes", nodes(&new))]).unwrap();
    // Half a mesh: reading the transfer is refused, naming both versions.
    match get(&mut c, "porosity") {
        Err(ModelError::BadValue(m)) => {
            assert!(m.contains("version 2") && m.contains("at 1"), "{m}")
        }
        other => panic!("{other:?}"),
    }
    set(&mut c, vec![("solid_triangles", triangles(&new))]).unwrap();
    assert!((get_f64(&mut c, "solid_area") - 1.0).abs() < 1e-12);
}

#[test]
fn mesh_version_mismatches_are_rejected() {
    let mut c = started(params());
    let mesh = dam(3);
    set(
        &mut c,
        vec![
            ("solid_nodes", nodes(&mesh)),
            ("solid_triangles", triangles(&mesh)),
        ],
    )
    .unwrap();

    // Older versions are stale.
    let old = dam(2);
    assert!(
        matches!(set(&mut c, vec![("solid_nodes", nodes(&old))]), Err(ModelError::BadValue(m)) if m.contains("older"))
    );
    assert!(matches!(
        set(&mut c, vec![("solid_triangles", triangles(&old))]),
        Err(ModelError::BadValue(_))
    ));

    // Other triangles under the same version.
    let mut changed = mesh.clone();
    changed.triangles.swap(0, 1);
    assert!(
        matches!(set(&mut c, vec![("solid_triangles", triangles(&changed))]), Err(ModelError::BadValue(m)) if m.contains("bump"))
    );

    // Other node count under the same version.
    let mut fewer = mesh.clone();
    fewer.nodes.truncate(fewer.nodes.len() - 2);
    assert!(
        matches!(set(&mut c, vec![("solid_nodes", nodes(&fewer))]), Err(ModelError::BadValue(m)) if m.contains("bump"))
    );

    // Nodes of version 4 with triangles of version 5: the mesh is not usable.
    let mut v4 = mesh.clone();
    v4.version = 4;
    let mut v5 = mesh.clone();
    v5.version = 5;
    set(
        &mut c,
        vec![
            ("solid_nodes", nodes(&v4)),
            ("solid_triangles", triangles(&v5)),
        ],
    )
    .unwrap();
    assert!(
        matches!(get(&mut c, "node_pressure"), Err(ModelError::BadValue(m)) if m.contains("version 4") && m.contains("at 5"))
    );

    // A grid field with another grid version than the first one.
    set(
        &mut c,
        vec![("fluid_pressure", grid_field(1, vec![0.0; cells()]))],
    )
    .unwrap();
    let other = Value::Field(Field::vector(Location::GridCells, 7, 1, vec![0.0; cells()]));
    assert!(
        matches!(set(&mut c, vec![("fluid_pressure", other)]), Err(ModelError::BadValue(m)) if m.contains("grid version"))
    );
}

#[test]
fn wrong_lengths_and_bad_meshes_are_rejected() {
    let mut c = started(params());
    // Grid fields: checked by the wrapper through `entries`.
    assert!(matches!(
        set(
            &mut c,
            vec![("fluid_pressure", grid_field(1, vec![0.0; cells() - 1]))]
        ),
        Err(ModelError::BadValue(_))
    ));
    assert!(matches!(
        set(
            &mut c,
            vec![("fluid_darcy_force", grid_field(2, vec![0.0; cells()]))]
        ),
        Err(ModelError::BadValue(_))
    ));
    // Solid fields: checked by the mapper.
    let odd = Value::Field(Field::vector(Location::SolidNodes, 1, 2, vec![0.0; 5]));
    assert!(matches!(
        set(&mut c, vec![("solid_nodes", odd)]),
        Err(ModelError::BadValue(_))
    ));
    let pairs = Value::Indices(IndexField {
        location: Location::SolidTriangles,
        mesh_version: 1,
        components: 3,
        data: vec![0, 1],
    });
    assert!(matches!(
        set(&mut c, vec![("solid_triangles", pairs)]),
        Err(ModelError::BadValue(_))
    ));
    // An index beyond the nodes.
    let mesh = Raw {
        version: 1,
        nodes: vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
        triangles: vec![0, 1, 3],
    };
    assert!(
        matches!(set(&mut c, vec![("solid_nodes", nodes(&mesh)), ("solid_triangles", triangles(&mesh))]), Err(ModelError::BadValue(m)) if m.contains("node 3"))
    );
    // A clockwise (inverted) triangle.
    let cw = Raw {
        version: 2,
        nodes: vec![0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
        triangles: vec![0, 2, 1],
    };
    assert!(
        matches!(set(&mut c, vec![("solid_nodes", nodes(&cw)), ("solid_triangles", triangles(&cw))]), Err(ModelError::BadValue(m)) if m.contains("clockwise"))
    );
    // Outputs cannot be set, unknown names are named.
    assert!(set(
        &mut c,
        vec![("porosity", grid_field(1, vec![1.0; cells()]))]
    )
    .is_err());
    assert!(
        matches!(get(&mut c, "porositty"), Err(ModelError::UnknownVariable(m)) if m.contains("porosity"))
    );
    // Reading loads before the fluid fields were set says which is missing.
    let ok = dam(3);
    set(
        &mut c,
        vec![
            ("solid_nodes", nodes(&ok)),
            ("solid_triangles", triangles(&ok)),
        ],
    )
    .unwrap();
    assert!(
        matches!(get(&mut c, "node_pressure"), Err(ModelError::OutOfOrder(m)) if m.contains("fluid_pressure"))
    );
}

#[test]
fn parameters_are_checked() {
    let mut c = Component::new(Mapper::new());
    let mut p = params();
    p["solid_porosty"] = json!(0.4);
    assert!(
        matches!(c.call(Call::Instantiate { params: p }), Err(ModelError::BadParameter(m)) if m.contains("solid_porosty"))
    );
    let mut p = params();
    p["solid_porosity"] = json!(1.0);
    assert!(matches!(
        c.call(Call::Instantiate { params: p }),
        Err(ModelError::BadParameter(_))
    ));
    let mut p = params();
    p["grid"]["nx"] = json!(0);
    assert!(matches!(
        c.call(Call::Instantiate { params: p }),
        Err(ModelError::BadParameter(_))
    ));
    let mut p = params();
    p["obstacles"] = json!([{ "x_min": 0.0, "x_max": -0.1, "z_min": 0.0, "z_max": 1.0 }]);
    assert!(matches!(
        c.call(Call::Instantiate { params: p }),
        Err(ModelError::BadParameter(_))
    ));
    // Defaults: no obstacles, n_r = 0.41.
    let mut c = started(
        json!({ "grid": { "x_min": 0.0, "x_max": 1.0, "z_min": 0.0, "z_max": 1.0, "nx": 4, "nz": 4 } }),
    );
    let square = rect(1, 0.0, 1.0, 0.0, 1.0, 2, 2, 0.0, 0);
    set(
        &mut c,
        vec![
            ("solid_nodes", nodes(&square)),
            ("solid_triangles", triangles(&square)),
        ],
    )
    .unwrap();
    let n = get_field(&mut c, "porosity");
    assert!(n.data.iter().all(|&v| (v - 0.41).abs() < 1e-15));
}

#[test]
fn obstacles_are_reported_and_porosity_left_as_computed() {
    // Case B: core x -0.10..0.00, z 0..1.00; a shoulder block against it.
    let mut c = started(json!({
        "grid": { "x_min": -0.10, "x_max": 4.50, "z_min": 0.0, "z_max": 1.50, "nx": 230, "nz": 75 },
        "obstacles": [{ "x_min": -0.10, "x_max": 0.0, "z_min": 0.0, "z_max": 1.0 }]
    }));
    let f = get_field(&mut c, "obstacle_fraction");
    let core: f64 = f.data.iter().sum::<f64>() * 0.02 * 0.02;
    assert!((core - 0.1).abs() < 1e-12);
    let shoulder = rect(1, 0.0, 0.3, 0.0, 1.0, 6, 20, 0.2, 4);
    set(
        &mut c,
        vec![
            ("solid_nodes", nodes(&shoulder)),
            ("solid_triangles", triangles(&shoulder)),
        ],
    )
    .unwrap();
    let n = get_field(&mut c, "porosity");
    // Core cells: open water as far as the solid is concerned (the fluid applies the core).
    assert_eq!(n.data[0], 1.0);
    assert!((n.data[5] - 0.41).abs() < 1e-12);
    // Pressure in the core cells is garbage to the mapper: the face nodes take water cells only.
    let p: Vec<f64> = (0..230 * 75)
        .map(|c| {
            if c % 230 < 5 && c / 230 < 50 {
                1e9
            } else {
                2000.0
            }
        })
        .collect();
    set(&mut c, vec![("fluid_pressure", grid_field(1, p))]).unwrap();
    let np = get_field(&mut c, "node_pressure");
    assert!(
        np.data.iter().all(|&v| (v - 2000.0).abs() < 1e-9),
        "max {}",
        np.data.iter().fold(0.0f64, |a, &b| a.max(b))
    );
}

#[test]
fn state_round_trip_gives_the_same_bytes() {
    let mut c = started(params());
    let mesh = dam(1);
    let p: Vec<f64> = (0..cells()).map(|k| (k % 97) as f64 * 13.7).collect();
    let d: Vec<f64> = (0..2 * cells()).map(|k| (k % 31) as f64 - 15.3).collect();
    set(
        &mut c,
        vec![
            ("solid_nodes", nodes(&mesh)),
            ("solid_triangles", triangles(&mesh)),
            ("fluid_pressure", grid_field(1, p)),
            ("fluid_darcy_force", grid_field(2, d)),
        ],
    )
    .unwrap();
    c.call(Call::ExitInitialization).unwrap();
    let names = [
        "porosity",
        "node_pressure",
        "node_darcy_force",
        "node_darcy_force_total",
        "rebuilds",
    ];
    let before: Vec<Value> = names.iter().map(|n| get(&mut c, n).unwrap()).collect();
    let state = match c.call(Call::GetState).unwrap() {
        ReplyData::State { state } => state,
        other => panic!("{other:?}"),
    };
    // Change the mesh, then go back.
    let other = rect(2, 0.0, 1.0, 0.0, 1.0, 5, 5, 0.1, 2);
    set(
        &mut c,
        vec![
            ("solid_nodes", nodes(&other)),
            ("solid_triangles", triangles(&other)),
        ],
    )
    .unwrap();
    get(&mut c, "porosity").unwrap();
    c.call(Call::SetState { state }).unwrap();
    let after: Vec<Value> = names.iter().map(|n| get(&mut c, n).unwrap()).collect();
    assert_eq!(before, after);
    // A second mapper restored from the same state agrees too (same bytes, same run).
    let mut fresh = started(params());
    c.call(Call::GetState).unwrap();
    let state = match c.call(Call::GetState).unwrap() {
        ReplyData::State { state } => state,
        other => panic!("{other:?}"),
    };
    fresh.call(Call::ExitInitialization).unwrap();
    fresh.call(Call::SetState { state }).unwrap();
    let restored: Vec<Value> = names.iter().map(|n| get(&mut fresh, n).unwrap()).collect();
    assert_eq!(before, restored);
    assert!(matches!(
        fresh.call(Call::SetState { state: vec![0; 20] }),
        Err(ModelError::BadState(_))
    ));
}

#[test]
fn a_rejected_half_mesh_keeps_the_other_half_waiting() {
    let mut c = started(params());
    let new = rect(2, 0.5, 2.5, 0.0, 0.5, 10, 5, 0.1, 1);
    set(&mut c, vec![("solid_nodes", nodes(&new))]).unwrap();
    let mut bad = new.clone();
    bad.triangles[0] = 10_000;
    assert!(matches!(
        set(&mut c, vec![("solid_triangles", triangles(&bad))]),
        Err(ModelError::BadValue(_))
    ));
    // The nodes of version 2 still wait for their triangles.
    set(&mut c, vec![("solid_triangles", triangles(&new))]).unwrap();
    assert!((get_f64(&mut c, "solid_area") - 1.0).abs() < 1e-12);
    assert_eq!(get_f64(&mut c, "mesh_version"), 2.0);
}

#[test]
fn solid_beyond_the_grid_is_reported() {
    // A block from x = 5.0 to 6.0 m on the A2 grid (x_max = 5.5 m): half of it is outside.
    let mut c = started(params());
    let block = rect(0, 5.0, 6.0, 0.0, 0.4, 20, 8, 0.0, 3);
    set(
        &mut c,
        vec![
            ("solid_nodes", nodes(&block)),
            ("solid_triangles", triangles(&block)),
        ],
    )
    .unwrap();
    assert!((get_f64(&mut c, "solid_area") - 0.4).abs() < 1e-12);
    assert!((get_f64(&mut c, "covered_area") - 0.2).abs() < 1e-12);
    // Node columns at x = 5.55, 5.60, ..., 6.00 (10 of 21), 9 nodes each.
    assert_eq!(get_f64(&mut c, "outside_nodes"), 90.0);
    let p: Vec<f64> = vec![1000.0; cells()];
    set(&mut c, vec![("fluid_pressure", grid_field(1, p))]).unwrap();
    let np = get_field(&mut c, "node_pressure");
    let outside = block
        .nodes
        .chunks(2)
        .zip(&np.data)
        .filter(|(x, _)| x[0] > 5.5 + 1e-9);
    for (_, &v) in outside {
        assert_eq!(v, 0.0);
    }
}
