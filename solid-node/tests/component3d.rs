//! The solid component in 3D (docs/VARIABLES.md, "3D"): Case A's section extruded across the
//! 2.46 m flume and held rigid, through the contract's wrapper.

use schemas::wire::{Call, ReplyData};
use schemas::{Component, Field, IndexField, Location, ModelError, Value};
use serde_json::json;
use solid_node::mesh3d::signed_volume;
use solid_node::SolidModel;
use std::collections::BTreeMap;
use vtk_files::read_back::read_back;

mod common;
use common::{case_a, started};

/// The flume's width [m] and the layers across it.
const W: f64 = 2.46;
const LAYERS: usize = 8;
/// Case A's section area [m2]: the trapezoid (3.4 + 0.4) / 2 x 1.
const AREA: f64 = 1.9;

fn case_a_3d() -> serde_json::Value {
    let mut p = case_a("rigid", 400);
    p["extrusion"] = json!({ "y_min": 0.0, "y_max": W, "layers": LAYERS });
    p
}

fn try_get(c: &mut Component<SolidModel>, name: &str) -> Result<Value, ModelError> {
    match c.call(Call::Get {
        names: vec![name.into()],
    })? {
        ReplyData::Values { mut values } => Ok(values.remove(name).unwrap()),
        other => panic!("unexpected reply {other:?}"),
    }
}

fn get(c: &mut Component<SolidModel>, name: &str) -> Value {
    try_get(c, name).unwrap()
}

fn field(c: &mut Component<SolidModel>, name: &str) -> Field {
    get(c, name).into_field().unwrap()
}

fn tets(c: &mut Component<SolidModel>) -> IndexField {
    get(c, "tetrahedra").as_indices().unwrap().clone()
}

fn set(c: &mut Component<SolidModel>, name: &str, f: Field) -> Result<ReplyData, ModelError> {
    let mut values = BTreeMap::new();
    values.insert(name.to_string(), Value::Field(f));
    c.call(Call::Set { values })
}

fn state(c: &mut Component<SolidModel>) -> Vec<u8> {
    match c.call(Call::GetState).unwrap() {
        ReplyData::State { state } => state,
        other => panic!("unexpected reply {other:?}"),
    }
}

fn points(f: &Field) -> Vec<[f64; 3]> {
    f.data.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// Hydrostatic water standing at `level` [m] over the nodes (x, y, z), p = 0 above it.
fn hydrostatic(nodes: &[[f64; 3]], level: f64) -> Vec<f64> {
    nodes
        .iter()
        .map(|p| 1000.0 * 9.81 * (level - p[2]).max(0.0))
        .collect()
}

/// The mesh is the 2D component's section extruded: N (L + 1) nodes, 3 L T tetrahedra,
/// node k + l N at the section's node k and y = W l / L, every volume positive and the total
/// the section's area times W to 1e-12 relative (the prisms tile the slab; round-off of
/// some 10^4 terms).
#[test]
fn the_3d_mesh_is_the_section_extruded() {
    let mut c2 = started(case_a("rigid", 400));
    let section = field(&mut c2, "nodes");
    let section: Vec<[f64; 2]> = section.data.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let section_triangles = get(&mut c2, "triangles").as_indices().unwrap().data.len() / 3;
    let mut c = started(case_a_3d());
    let nodes = field(&mut c, "nodes");
    assert_eq!(
        (nodes.location, nodes.components),
        (Location::SolidNodes, 3)
    );
    let nodes = points(&nodes);
    let n2 = section.len();
    assert_eq!(nodes.len(), n2 * (LAYERS + 1));
    let t = tets(&mut c);
    assert_eq!((t.location, t.components), (Location::SolidTetrahedra, 4));
    let nt = t.data.len() / 4;
    assert_eq!(nt, section_triangles * LAYERS * 3);
    for (k, p) in nodes.iter().enumerate() {
        let (s, l) = (section[k % n2], k / n2);
        assert_eq!([p[0], p[2]], s, "node {k}");
        assert!((0.0..=W).contains(&p[1]), "node {k} at y = {}", p[1]);
        let y = W * (l as f64 / LAYERS as f64);
        assert!((p[1] - y).abs() <= 1e-15 * W, "node {k}: y {} vs {y}", p[1]);
    }
    assert_eq!(nodes[nodes.len() - 1][1], W);
    let mut volume = 0.0;
    for q in t.data.chunks_exact(4) {
        let [a, b, c, d] = [0, 1, 2, 3].map(|k| nodes[q[k] as usize]);
        let v = signed_volume(a, b, c, d);
        assert!(v > 0.0, "tetrahedron {q:?}: {v} m3");
        volume += v;
    }
    let exact = AREA * W;
    assert!(
        (volume - exact).abs() < 1e-12 * exact,
        "{volume} vs {exact}"
    );
    let body_volume = get(&mut c, "body_area").as_f64().unwrap();
    assert!((body_volume - exact).abs() < 1e-12 * exact);
    println!(
        "{n2} section nodes, {section_triangles} triangles: {} nodes, {nt} tetrahedra, volume error {:.1e}",
        nodes.len(),
        (volume - exact).abs() / exact
    );
}

/// The outputs of the rigid 3D body: zero displacement and velocity (3 per node), one value
/// per tetrahedron, the failure measures and the kinetic energy 0; `triangles` is the 2D
/// mesh and refused in 3D, as `tetrahedra` is in 2D.
#[test]
fn the_3d_outputs_have_the_3d_shapes() {
    let mut c = started(case_a_3d());
    let n = field(&mut c, "nodes").data.len() / 3;
    let nt = tets(&mut c).data.len() / 4;
    for name in ["displacement", "velocity", "node_darcy_force"] {
        let f = field(&mut c, name);
        assert_eq!(
            (f.location, f.components, f.data.len()),
            (Location::SolidNodes, 3, 3 * n)
        );
        assert!(f.data.iter().all(|&v| v == 0.0), "{name}");
    }
    for name in ["effective_pressure", "node_pressure"] {
        let f = field(&mut c, name);
        assert_eq!(
            (f.location, f.components, f.data.len()),
            (Location::SolidNodes, 1, n)
        );
    }
    for name in ["apparent_viscosity", "yielded"] {
        let f = field(&mut c, name);
        assert_eq!(
            (f.location, f.components, f.data.len()),
            (Location::SolidTetrahedra, 1, nt)
        );
    }
    // At rest nothing has yielded, and the viscosity is the regularised one at rest,
    // mu_s + tau_0 m, at least mu_s.
    assert!(field(&mut c, "yielded").data.iter().all(|&v| v == 0.0));
    assert!(field(&mut c, "apparent_viscosity")
        .data
        .iter()
        .all(|&v| v >= 50.0));
    for name in [
        "advance_of_failure",
        "failed_anywhere",
        "failure_depth",
        "failed_area",
        "toe_advance",
        "failed_nodes",
        "fallbacks",
        "kinetic_energy",
        "mesh_version",
    ] {
        assert_eq!(get(&mut c, name).as_f64(), Some(0.0), "{name}");
    }
    let err = try_get(&mut c, "triangles").unwrap_err();
    assert!(
        matches!(&err, ModelError::UnknownVariable(m) if m.contains("tetrahedra")),
        "{err}"
    );
    let mut c2 = started(case_a("rigid", 100));
    let err = try_get(&mut c2, "tetrahedra").unwrap_err();
    assert!(
        matches!(&err, ModelError::UnknownVariable(m) if m.contains("triangles")),
        "{err}"
    );
}

/// The body holds still under loads for 10 steps (positions bit for bit, time advancing),
/// and its effective pressure follows the loads as in 2D: the rest pressure is linear in
/// the load, so water standing 0.2 m over the crest scales every node's p' by the buoyant
/// weight, (rho_s - (1 - n) rho_f) / rho_s = 900 / 1490 (the water's gradient is exact on
/// P1 elements), to 1e-7 of the largest p' (the solver stops at 1e-10 of the load's
/// residual); a drag D = rho_s g / n upward (the solid receives n D) cancels the weight:
/// p' = 0 to the same accuracy.
#[test]
fn the_rigid_3d_body_holds_still_and_feels_buoyancy_and_drag() {
    let mut c = started(case_a_3d());
    let nodes = field(&mut c, "nodes");
    let xyz = points(&nodes);
    let n = xyz.len();
    let dry = field(&mut c, "effective_pressure").data;
    let p_max = dry.iter().cloned().fold(f64::MIN, f64::max);
    // Dry, positive inside and below the lithostatic value of the full height.
    assert!(
        p_max > 5.0e3 && p_max < 1490.0 * 9.81 * 1.03,
        "max p' {p_max}"
    );
    set(
        &mut c,
        "node_pressure",
        Field::scalar(Location::SolidNodes, 0, hydrostatic(&xyz, 1.2)),
    )
    .unwrap();
    // Drag across the flume only: it adds a y force the z-only checks below must not see
    // in z; it is taken out again before the buoyancy is measured.
    let across: Vec<f64> = (0..n).flat_map(|_| [0.0, 100.0, 0.0]).collect();
    set(
        &mut c,
        "node_darcy_force",
        Field::vector(Location::SolidNodes, 0, 3, across),
    )
    .unwrap();
    let mut t = 0.0;
    for _ in 0..10 {
        c.call(Call::DoStep { t, dt: 0.1 }).unwrap();
        t += 0.1;
    }
    assert_eq!(field(&mut c, "nodes"), nodes);
    assert!(field(&mut c, "displacement").data.iter().all(|&v| v == 0.0));
    // The water force along z is the buoyancy alone, (1 - n) rho_f g V (exact: the water
    // stands over every node, its gradient is exact on P1), whatever the drag across y.
    let fz = get(&mut c, "water_force_z").as_f64().unwrap();
    let buoyancy = 0.59 * 1000.0 * 9.81 * AREA * W;
    assert!(
        (fz - buoyancy).abs() < 1e-9 * buoyancy,
        "{fz} vs {buoyancy}"
    );
    set(
        &mut c,
        "node_darcy_force",
        Field::vector(Location::SolidNodes, 0, 3, vec![0.0; 3 * n]),
    )
    .unwrap();
    c.call(Call::DoStep { t, dt: 0.1 }).unwrap();
    t += 0.1;
    let wet = field(&mut c, "effective_pressure").data;
    let ratio = 900.0 / 1490.0;
    let worst = dry
        .iter()
        .zip(&wet)
        .map(|(d, w)| (w - ratio * d).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-7 * p_max, "worst {worst} Pa of {p_max}");
    let lift: Vec<f64> = (0..n)
        .flat_map(|_| [0.0, 0.0, 1490.0 * 9.81 / 0.41])
        .collect();
    set(
        &mut c,
        "node_pressure",
        Field::scalar(Location::SolidNodes, 0, vec![0.0; n]),
    )
    .unwrap();
    set(
        &mut c,
        "node_darcy_force",
        Field::vector(Location::SolidNodes, 0, 3, lift),
    )
    .unwrap();
    c.call(Call::DoStep { t, dt: 0.1 }).unwrap();
    let lifted = field(&mut c, "effective_pressure").data;
    let worst = lifted.iter().map(|p| p.abs()).fold(0.0, f64::max);
    assert!(worst < 1e-7 * p_max, "weightless: {worst} Pa");
    println!(
        "dry max p' {p_max:.1} Pa; submerged ratio error {:.1e}; weightless {:.1e} Pa",
        dry.iter()
            .zip(&wet)
            .map(|(d, w)| (w - ratio * d).abs())
            .fold(0.0, f64::max)
            / p_max,
        worst
    );
}

/// With loads uniform across the flume the 3D rest pressure is the 2D one in every layer,
/// up to the discretisation (the tetrahedra of a prism are not symmetric in y): within
/// 1 % of the largest p' at every node, and the largest p' within 0.2 % (measured at 400
/// triangles and 8 layers: 0.29 % and 0.03 %).
#[test]
fn the_3d_rest_pressure_is_the_2d_one_for_uniform_loads() {
    let mut c2 = started(case_a("rigid", 400));
    let p2 = field(&mut c2, "effective_pressure").data;
    let mut c = started(case_a_3d());
    let p3 = field(&mut c, "effective_pressure").data;
    let n2 = p2.len();
    let max2 = p2.iter().cloned().fold(f64::MIN, f64::max);
    let max3 = p3.iter().cloned().fold(f64::MIN, f64::max);
    let worst = p3
        .iter()
        .enumerate()
        .map(|(k, p)| (p - p2[k % n2]).abs())
        .fold(0.0, f64::max);
    println!(
        "2D max p' {max2:.1} Pa, 3D {max3:.1} Pa; worst node difference {:.2e} of the max",
        worst / max2
    );
    assert!((max3 - max2).abs() < 0.002 * max2, "{max3} vs {max2}");
    assert!(worst < 0.01 * max2, "worst {worst} of {max2}");
}

/// Inputs are checked against the 3D mesh: 1 value per node for the pressure, 3 for the
/// drag, no NaN, mesh version 0.
#[test]
fn the_3d_inputs_are_checked() {
    let mut c = started(case_a_3d());
    let n = field(&mut c, "nodes").data.len() / 3;
    let p = |len| Field::scalar(Location::SolidNodes, 0, vec![0.0; len]);
    assert!(set(&mut c, "node_pressure", p(n)).is_ok());
    for bad in [p(n - 1), p(n + 1)] {
        let e = set(&mut c, "node_pressure", bad).unwrap_err();
        assert!(
            matches!(&e, ModelError::BadValue(m) if m.contains("node_pressure")),
            "{e}"
        );
    }
    let two = Field::vector(Location::SolidNodes, 0, 2, vec![0.0; 2 * n]);
    let e = set(&mut c, "node_darcy_force", two).unwrap_err();
    assert!(
        matches!(&e, ModelError::BadValue(m) if m.contains("3 components")),
        "{e}"
    );
    let short = Field::vector(Location::SolidNodes, 0, 3, vec![0.0; 3 * n - 3]);
    assert!(matches!(
        set(&mut c, "node_darcy_force", short),
        Err(ModelError::BadValue(_))
    ));
    let mut nan = vec![0.0; 3 * n];
    nan[7] = f64::NAN;
    let e = set(
        &mut c,
        "node_darcy_force",
        Field::vector(Location::SolidNodes, 0, 3, nan),
    )
    .unwrap_err();
    assert!(
        matches!(&e, ModelError::BadValue(m) if m.contains("non-finite")),
        "{e}"
    );
    let e = set(
        &mut c,
        "node_pressure",
        Field::scalar(Location::SolidNodes, 3, vec![0.0; n]),
    )
    .unwrap_err();
    assert!(
        matches!(&e, ModelError::BadValue(m) if m.contains("version")),
        "{e}"
    );
    assert!(set(
        &mut c,
        "node_darcy_force",
        Field::vector(Location::SolidNodes, 0, 3, vec![1.0; 3 * n])
    )
    .is_ok());
}

/// Bad `extrusion` values are BadParameter naming the key; the PFEM body is 2D only.
#[test]
fn bad_extrusions_are_refused_naming_the_key() {
    let rejected_naming = |extrusion: serde_json::Value, model: &str, key: &str| {
        let mut p = case_a(model, 100);
        p["extrusion"] = extrusion.clone();
        let err = Component::new(SolidModel::new())
            .call(Call::Instantiate { params: p })
            .unwrap_err();
        assert!(
            matches!(&err, ModelError::BadParameter(m) if m.contains(key)),
            "{extrusion}: {err}"
        );
        println!("{extrusion}: {err}");
    };
    let ok = || json!({ "y_min": 0.0, "y_max": W, "layers": 4 });
    let with = |k: &str, v: serde_json::Value| {
        let mut e = ok();
        e[k] = v;
        e
    };
    rejected_naming(with("y_min", json!("zero")), "rigid", "extrusion.y_min");
    rejected_naming(with("y_max", json!(null)), "rigid", "extrusion.y_max");
    rejected_naming(with("y_max", json!(0.0)), "rigid", "extrusion.y_max");
    rejected_naming(with("y_max", json!(-1.0)), "rigid", "extrusion.y_max");
    rejected_naming(with("layers", json!(0)), "rigid", "extrusion.layers");
    rejected_naming(with("layers", json!(-3)), "rigid", "extrusion.layers");
    rejected_naming(with("layers", json!(2.5)), "rigid", "extrusion.layers");
    rejected_naming(with("layers", json!(1001)), "rigid", "extrusion.layers");
    rejected_naming(with("width", json!(2.46)), "rigid", "extrusion.width");
    rejected_naming(
        json!({ "y_max": W, "layers": 4 }),
        "rigid",
        "extrusion.y_min",
    );
    rejected_naming(
        json!({ "y_min": 0.0, "y_max": W }),
        "rigid",
        "extrusion.layers",
    );
    rejected_naming(json!([0.0, W, 4]), "rigid", "extrusion");
    rejected_naming(
        json!({ "y_min": -1.7e308, "y_max": 1.7e308, "layers": 4 }),
        "rigid",
        "extrusion.y_max",
    );
    // Layers too thin for the floating point at that y: flat tetrahedra.
    rejected_naming(
        json!({ "y_min": 1.0e12, "y_max": 1.0e12 + 1.0e-3, "layers": 1000 }),
        "rigid",
        "extrusion",
    );
    let err = {
        let mut p = case_a("pfem", 100);
        p["extrusion"] = ok();
        Component::new(SolidModel::new())
            .call(Call::Instantiate { params: p })
            .unwrap_err()
    };
    assert!(
        matches!(&err, ModelError::BadParameter(m) if m.contains("2D only") && m.contains("rigid") && m.contains("extrusion")),
        "{err}"
    );
    // Placed anywhere across: from y = -1.23 m to 1.23 m.
    let mut p = case_a("rigid", 100);
    p["extrusion"] = json!({ "y_min": -1.23, "y_max": 1.23, "layers": 3 });
    let mut c = started(p);
    let ys: Vec<f64> = points(&field(&mut c, "nodes"))
        .iter()
        .map(|p| p[1])
        .collect();
    assert_eq!(ys.iter().cloned().fold(f64::MAX, f64::min), -1.23);
    assert_eq!(ys.iter().cloned().fold(f64::MIN, f64::max), 1.23);
}

/// Checkpoint and restore are byte exact in 3D, and a state of the other dimension or of
/// another extrusion is refused.
#[test]
fn the_3d_state_round_trips_byte_exact() {
    let mut c = started(case_a_3d());
    let xyz = points(&field(&mut c, "nodes"));
    let n = xyz.len();
    set(
        &mut c,
        "node_pressure",
        Field::scalar(Location::SolidNodes, 0, hydrostatic(&xyz, 0.8)),
    )
    .unwrap();
    let drag: Vec<f64> = xyz
        .iter()
        .flat_map(|p| [50.0 * p[2], 3.0 * p[1], -20.0])
        .collect();
    set(
        &mut c,
        "node_darcy_force",
        Field::vector(Location::SolidNodes, 0, 3, drag),
    )
    .unwrap();
    c.call(Call::DoStep { t: 0.0, dt: 0.1 }).unwrap();
    let saved = state(&mut c);
    let p_saved = field(&mut c, "effective_pressure");
    set(
        &mut c,
        "node_pressure",
        Field::scalar(Location::SolidNodes, 0, vec![0.0; n]),
    )
    .unwrap();
    c.call(Call::DoStep { t: 0.1, dt: 0.1 }).unwrap();
    let a = state(&mut c);
    assert_ne!(a, saved);
    c.call(Call::SetState {
        state: saved.clone(),
    })
    .unwrap();
    assert_eq!(state(&mut c), saved);
    assert_eq!(field(&mut c, "effective_pressure"), p_saved);
    set(
        &mut c,
        "node_pressure",
        Field::scalar(Location::SolidNodes, 0, vec![0.0; n]),
    )
    .unwrap();
    c.call(Call::DoStep { t: 0.1, dt: 0.1 }).unwrap();
    assert_eq!(state(&mut c), a);
    // The other dimension, and another extrusion of the same section.
    let mut c2 = started(case_a("rigid", 400));
    let two_d = state(&mut c2);
    let e = c.call(Call::SetState { state: two_d }).unwrap_err();
    assert!(
        matches!(&e, ModelError::BadState(m) if m.contains("2D")),
        "{e}"
    );
    let e = c2
        .call(Call::SetState {
            state: saved.clone(),
        })
        .unwrap_err();
    assert!(
        matches!(&e, ModelError::BadState(m) if m.contains("3D")),
        "{e}"
    );
    let mut other = case_a_3d();
    other["extrusion"]["layers"] = json!(LAYERS + 1);
    let mut c3 = started(other);
    let e = c3
        .call(Call::SetState {
            state: saved.clone(),
        })
        .unwrap_err();
    assert!(
        matches!(&e, ModelError::BadState(m) if m.contains("nodes")),
        "{e}"
    );
    let e = c
        .call(Call::SetState {
            state: saved[..saved.len() - 8].to_vec(),
        })
        .unwrap_err();
    assert!(matches!(e, ModelError::BadState(_)), "{e}");
}

/// The `.vtu` snapshots in 3D, read by meshio: tetrahedra with the node positions.
#[test]
fn the_3d_vtk_snapshot_has_tetrahedra() {
    let dir = std::env::temp_dir().join(format!("solid3d_vtk_{}", std::process::id()));
    let mut p = case_a("rigid", 60);
    p["extrusion"] = json!({ "y_min": 0.0, "y_max": W, "layers": 2 });
    p["vtk_dir"] = json!(dir.to_str().unwrap());
    p["vtk_every"] = json!(1);
    let mut c = started(p);
    let n = field(&mut c, "nodes").data.len() / 3;
    let nt = tets(&mut c).data.len() / 4;
    c.call(Call::DoStep { t: 0.0, dt: 0.1 }).unwrap();
    let read = read_back("effective_pressure", &[dir.join("solid_000001.vtu")]).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    // As meshio reads it: every node and tetrahedron, one value of the field per node.
    assert_eq!((read[0].points, read[0].cells), (n, nt));
    assert_eq!(
        read[0].cell_types.as_deref(),
        Some(&["tetra".to_string()][..])
    );
    assert_eq!(read[0].field.as_ref().map(Vec::len), Some(n));
    // The far wall is at y = W.
    assert_eq!(read[0].bounds[4], W);
}

/// Case A's dam at the case's resolution (3400 triangles) across the 4 cm grid's 62 layers:
/// the counts and the time to build it and to solve its rest pressure.
#[test]
#[ignore = "a size report: ~10^5 nodes, run by hand"]
fn case_a_at_full_resolution() {
    let mut p = case_a("rigid", 3400);
    p["extrusion"] = json!({ "y_min": 0.0, "y_max": W, "layers": 62 });
    let start = std::time::Instant::now();
    let mut c = Component::new(SolidModel::new());
    c.call(Call::Instantiate { params: p }).unwrap();
    let built = start.elapsed().as_secs_f64();
    c.call(Call::EnterInitialization {
        start_time: 0.0,
        stop_time: 100.0,
    })
    .unwrap();
    let start = std::time::Instant::now();
    c.call(Call::ExitInitialization).unwrap();
    let solved = start.elapsed().as_secs_f64();
    let cold = c.model().body3d().unwrap().last_iterations;
    let xyz = points(&field(&mut c, "nodes"));
    let (n, nt) = (xyz.len(), tets(&mut c).data.len() / 4);
    // A step under new loads (water standing at 0.8 m), from the dry pressure.
    set(
        &mut c,
        "node_pressure",
        Field::scalar(Location::SolidNodes, 0, hydrostatic(&xyz, 0.8)),
    )
    .unwrap();
    let start = std::time::Instant::now();
    c.call(Call::DoStep { t: 0.0, dt: 0.1 }).unwrap();
    let stepped = start.elapsed().as_secs_f64();
    println!(
        "{} section nodes: {n} nodes, {nt} tetrahedra: built in {built:.2} s, rest pressure {solved:.2} s ({cold} CG iterations), a step under new loads {stepped:.2} s ({} iterations)",
        n / 63,
        c.model().body3d().unwrap().last_iterations
    );
}

/// A confined layer (1 m x 0.5 m section between two slip walls, 200 triangles) extruded
/// 1 m across in 4 layers: the end sections are walls too, so the rest pressure is exactly
/// lithostatic, p' = rho_s g (H - z), and submerged (water to z = 0.8 m) it is
/// (rho_s - (1 - n) rho_f) g (H - z): P1 holds the linear fields exactly, so 1e-9 of the
/// base pressure (measured 1.8e-11 and 2.7e-11). The dry answer is
/// 59 % off in the submerged case.
#[test]
fn a_confined_3d_layer_is_lithostatic_and_buoyant() {
    const H: f64 = 0.5;
    let walls = json!([
        { "x_min": -0.2, "x_max": 0.0, "z_min": 0.0, "z_max": 1.0 },
        { "x_min": 1.0, "x_max": 1.2, "z_min": 0.0, "z_max": 1.0 }
    ]);
    let mut p = case_a("rigid", 200);
    p["polygon"] = json!([[0.0, 0.0], [1.0, 0.0], [1.0, H], [0.0, H]]);
    p["obstacles"] = walls;
    p["x_toe"] = json!(1.0);
    p["extrusion"] = json!({ "y_min": 0.0, "y_max": 1.0, "layers": 4 });
    let mut c = started(p);
    let xyz = points(&field(&mut c, "nodes"));
    let worst = |p: &[f64], unit_weight: f64| {
        xyz.iter()
            .zip(p)
            .map(|(x, p)| (p - unit_weight * (H - x[2])).abs() / (unit_weight * H))
            .fold(0.0, f64::max)
    };
    let dry = field(&mut c, "effective_pressure").data;
    let dry_error = worst(&dry, 1490.0 * 9.81);
    assert!(dry_error < 1e-9, "dry: {dry_error}");
    set(
        &mut c,
        "node_pressure",
        Field::scalar(Location::SolidNodes, 0, hydrostatic(&xyz, 0.8)),
    )
    .unwrap();
    c.call(Call::DoStep { t: 0.0, dt: 0.1 }).unwrap();
    let wet = field(&mut c, "effective_pressure").data;
    let wet_error = worst(&wet, (1490.0 - 0.59 * 1000.0) * 9.81);
    assert!(wet_error < 1e-9, "submerged: {wet_error}");
    assert!(worst(&wet, 1490.0 * 9.81) > 0.3);
    println!("lithostatic error {dry_error:.1e}, buoyant {wet_error:.1e} of the base pressure");
}
