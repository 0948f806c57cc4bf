//! The fluid exported as an FMU and loaded back by the host: the same component, bit for bit.
//! Tolerance: none (the same model code on the same inputs in the same order).

use dam_fmu::export::{export_fmu, find_library, ExportRequest};
use dam_fmu::host::FmuModel;
use schemas::{Call, Component, Field, Location, Model, ReplyData, Value};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

fn params() -> serde_json::Value {
    serde_json::json!({
        "grid": { "x_min": -1.0, "x_max": 1.0, "z_min": 0.0, "z_max": 0.6, "nx": 20, "nz": 6 },
        "hydrograph": [[0.0, 0.0], [2.0, 0.0246]],
        "inlet": { "z_min": 0.0, "z_max": 0.3 },
        "sensors": [{ "name": "s1", "x": 0.0 }, { "name": "s2", "x": 0.5 }],
        "initial_water": { "level": 0.25, "x_max": 0.0 },
        "rigid_dam": { "polygon": [[0.2, 0.0], [0.8, 0.0], [0.5, 0.3]] },
    })
}

fn fluid_fmu(dir: &Path) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let library = find_library(&exe).expect("libdam_fmu beside the test (cargo builds it)");
    export_fmu(&ExportRequest {
        role: "fluid",
        params: params(),
        experiment: (0.0, 10.0, 0.01),
        open_entries: HashMap::new(),
        library: &library,
        out_dir: dir,
    })
    .unwrap()
}

fn get(c: &mut Component<impl Model>, name: &str) -> Value {
    match c.call(Call::Get {
        names: vec![name.into()],
    }) {
        Ok(ReplyData::Values { mut values }) => values.remove(name).unwrap(),
        other => panic!("{other:?}"),
    }
}

fn set(c: &mut Component<impl Model>, name: &str, value: Value) {
    c.call(Call::Set {
        values: BTreeMap::from([(name.to_string(), value)]),
    })
    .unwrap();
}

fn start(c: &mut Component<impl Model>, porosity_name: &str, porosity: &[f64]) {
    c.call(Call::Instantiate { params: params() }).unwrap();
    c.call(Call::EnterInitialization {
        start_time: 0.0,
        stop_time: 10.0,
    })
    .unwrap();
    let field = Field::scalar(Location::GridCells, 0, porosity.to_vec());
    set(c, porosity_name, Value::Field(field));
    c.call(Call::ExitInitialization).unwrap();
}

fn step(c: &mut Component<impl Model>, k: usize) {
    let t = k as f64 * 0.01;
    c.call(Call::DoStep { t, dt: 0.01 }).unwrap();
}

#[test]
fn the_fluid_hosted_from_its_fmu_is_the_fluid() {
    let dir = tempfile::tempdir().unwrap();
    let path = fluid_fmu(dir.path());
    let map = BTreeMap::from([("n".to_string(), "porosity".to_string())]);
    let mut hosted = Component::new(FmuModel::load(&path, "fluid", map).unwrap());
    let mut builtin = Component::new(fluid_node::FluidModel::new());

    // The same variables, the porosity under its mapped name; velocity_faces_y has no
    // entries in 2D and is left out of the FMU.
    let ours = builtin.info().clone();
    let theirs = hosted.info().clone();
    for v in &ours.variables {
        let name = if v.name == "porosity" { "n" } else { &v.name };
        match theirs.variable(name) {
            Some(h) => assert_eq!(
                (h.causality, h.kind, h.location, h.components),
                (v.causality, v.kind, v.location, v.components),
                "{name}"
            ),
            None => assert_eq!(v.name, "velocity_faces_y"),
        }
    }
    assert_eq!(theirs.can_get_and_set_state, ours.can_get_and_set_state);

    let mut porosity = vec![1.0; 120];
    for n in porosity.iter_mut().skip(40).take(20) {
        *n = 0.4;
    }
    start(&mut builtin, "porosity", &porosity);
    start(&mut hosted, "n", &porosity);
    let mut saved = None;
    for k in 0..6 {
        step(&mut builtin, k);
        step(&mut hosted, k);
        if k == 2 {
            saved = match hosted.call(Call::GetState).unwrap() {
                ReplyData::State { state } => Some(state),
                other => panic!("{other:?}"),
            };
        }
    }
    let moved = get(&mut builtin, "pressure");
    assert_eq!(get(&mut hosted, "pressure"), moved);
    assert_eq!(get(&mut hosted, "velocity"), get(&mut builtin, "velocity"));
    assert_eq!(
        get(&mut hosted, "sensor_heads"),
        get(&mut builtin, "sensor_heads")
    );
    // The water moved: the comparison is of something.
    let p = moved.as_field().unwrap().data.clone();
    assert!(p.iter().any(|x| *x > 100.0), "{p:?}");

    // Back to t = 0.03 s through the FMU's serialized state: the same three steps again.
    hosted
        .call(Call::SetState {
            state: saved.unwrap(),
        })
        .unwrap();
    for k in 3..6 {
        step(&mut hosted, k);
    }
    assert_eq!(get(&mut hosted, "pressure"), moved);
}

#[test]
fn an_fmu_refuses_what_it_was_not_exported_for() {
    let dir = tempfile::tempdir().unwrap();
    let path = fluid_fmu(dir.path());
    // A mapping to a variable the FMU does not have: named, with the nearest.
    let map = BTreeMap::from([("n".to_string(), "porosty".to_string())]);
    let e = FmuModel::load(&path, "fluid", map)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("porosty") && e.contains("porosity"), "{e}");

    // Other sizes than the export's: the FMU says to export it again.
    let mut c = Component::new(FmuModel::load(&path, "fluid", BTreeMap::new()).unwrap());
    let mut p = params();
    p["grid"]["nx"] = serde_json::json!(21);
    c.call(Call::Instantiate { params: p }).unwrap();
    let e = c
        .call(Call::EnterInitialization {
            start_time: 0.0,
            stop_time: 1.0,
        })
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("126 grid_cells") && e.contains("export it again"),
        "{e}"
    );

    // Not an FMU at all.
    let junk = dir.path().join("junk.fmu");
    std::fs::write(&junk, b"not a zip archive, just bytes").unwrap();
    let e = FmuModel::load(&junk, "fluid", BTreeMap::new())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("zip"), "{e}");
}

/// The same export gives the same bytes; its description says the arrays as FMI 3.0 does:
/// the cell count a structural parameter, a vector's components a fixed dimension.
#[test]
fn an_export_is_reproducible_and_its_arrays_are_dimensioned() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let first = std::fs::read(fluid_fmu(a.path())).unwrap();
    assert!(first == std::fs::read(fluid_fmu(b.path())).unwrap());
    let entries = dam_fmu::archive::read_zip(&first).unwrap();
    let (_, xml) = entries
        .iter()
        .find(|(n, _)| n == "modelDescription.xml")
        .unwrap();
    let xml = String::from_utf8_lossy(xml);
    assert!(
        xml.contains(r#"<UInt64 name="n_grid_cells" valueReference="10" causality="structuralParameter" variability="fixed""#)
            && xml.contains(r#"start="120""#),
        "{xml}"
    );
    let velocity = xml
        .lines()
        .find(|l| l.contains(r#"name="velocity""#))
        .unwrap();
    assert!(
        velocity.contains(r#"unit="m/s""#)
            && velocity.contains(r#"<Dimension valueReference="10"/><Dimension start="2"/>"#),
        "{velocity}"
    );
    assert!(
        xml.contains(r#"canGetAndSetFMUState="true""#) && !xml.contains("velocity_faces_y"),
        "{xml}"
    );
}
