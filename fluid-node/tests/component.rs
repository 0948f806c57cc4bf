//! The fluid behind the contract: variables, parameters, state save/restore, errors.

use schemas::{Call, Component, Location, ReplyData, Value};
use std::collections::BTreeMap;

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

fn ready() -> Component<fluid_node::FluidModel> {
    let mut c = Component::new(fluid_node::FluidModel::new());
    c.call(Call::Instantiate { params: params() })
        .expect("instantiate");
    c.call(Call::EnterInitialization {
        start_time: 0.0,
        stop_time: 10.0,
    })
    .expect("enter");
    c.call(Call::ExitInitialization).expect("exit");
    c
}

fn get(c: &mut Component<fluid_node::FluidModel>, names: &[&str]) -> BTreeMap<String, Value> {
    match c.call(Call::Get {
        names: names.iter().map(|s| s.to_string()).collect(),
    }) {
        Ok(ReplyData::Values { values }) => values,
        other => panic!("get failed: {other:?}"),
    }
}

#[test]
fn describes_the_shared_fluid_variables() {
    let info = fluid_node::FluidModel::new();
    let info = schemas::Model::describe(&info);
    assert_eq!(info.role, "fluid");
    for name in [
        "porosity",
        "pressure",
        "darcy_force",
        "velocity",
        "wet_fraction",
        "sensor_heads",
        "inflow_volume",
        "outflow_volume",
        "stored_volume",
        "water_balance_error",
    ] {
        assert!(info.variable(name).is_some(), "missing {name}");
    }
    assert_eq!(info.variable("darcy_force").map(|v| v.components), Some(2));
    assert_eq!(
        info.variable("sensor_heads").map(|v| v.location),
        Some(Location::Sensors)
    );
}

#[test]
fn state_round_trip_is_byte_exact_and_replays_identically() {
    let mut c = ready();
    c.call(Call::DoStep { t: 0.0, dt: 0.5 }).expect("step");
    let saved = match c.call(Call::GetState) {
        Ok(ReplyData::State { state }) => state,
        other => panic!("{other:?}"),
    };
    c.call(Call::DoStep { t: 0.5, dt: 0.5 }).expect("step");
    let after_first = match c.call(Call::GetState) {
        Ok(ReplyData::State { state }) => state,
        other => panic!("{other:?}"),
    };
    c.call(Call::SetState {
        state: saved.clone(),
    })
    .expect("restore");
    let restored = match c.call(Call::GetState) {
        Ok(ReplyData::State { state }) => state,
        other => panic!("{other:?}"),
    };
    assert_eq!(saved, restored, "restore is not byte-exact");
    c.call(Call::DoStep { t: 0.5, dt: 0.5 })
        .expect("step again");
    let after_second = match c.call(Call::GetState) {
        Ok(ReplyData::State { state }) => state,
        other => panic!("{other:?}"),
    };
    assert_eq!(
        after_first, after_second,
        "the same step from the same state differs"
    );
    // And the water came in.
    let v = get(
        &mut c,
        &[
            "inflow_volume",
            "stored_volume",
            "sensor_heads",
            "water_balance_error",
        ],
    );
    assert!(v["inflow_volume"].as_f64().unwrap_or(0.0) > 0.0);
    let heads = v["sensor_heads"].as_field().expect("field");
    assert_eq!(heads.data.len(), 2);
    // Still water at 0.25 m upstream: the head at x = 0 is near 0.25 m after 1 s.
    assert!(
        (heads.data[0] - 0.25).abs() < 0.05,
        "head {}",
        heads.data[0]
    );
    assert!(v["water_balance_error"].as_f64().unwrap_or(1.0).abs() < 1e-3);
}

#[test]
fn bad_parameters_name_the_key() {
    let mut c = Component::new(fluid_node::FluidModel::new());
    let mut p = params();
    p["viscosty"] = serde_json::json!(1e-3);
    let e = c
        .call(Call::Instantiate { params: p })
        .expect_err("typo must fail");
    assert!(e.to_string().contains("viscosty"), "{e}");
    let mut p = params();
    p["resistance"] = serde_json::json!({ "law": "ergun", "d50": -1.0 });
    let e = c
        .call(Call::Instantiate { params: p })
        .expect_err("negative d50");
    assert!(e.to_string().contains("d50"), "{e}");
    // A partial y (a 3D grid needs all three keys) is refused naming the missing one
    // (the 3D cases are in tests/component3d.rs).
    let mut p = params();
    p["grid"]["y_min"] = serde_json::json!(0.0);
    p["grid"]["ny"] = serde_json::json!(8);
    let e = c
        .call(Call::Instantiate { params: p })
        .expect_err("a partial y");
    assert!(
        e.to_string().contains("grid") && e.to_string().contains("`y_max` is missing"),
        "{e}"
    );
}

#[test]
fn porosity_outside_its_range_is_refused_with_the_cell() {
    let mut c = ready();
    // Round-off above 1 is accepted as open water; 1.5 is not.
    let mut n = vec![1.0 + 1e-15; 120];
    n[3] = 0.41;
    let mut values = BTreeMap::new();
    values.insert(
        "porosity".to_string(),
        Value::Field(schemas::Field::scalar(Location::GridCells, 0, n.clone())),
    );
    c.call(Call::Set { values }).expect("round-off porosity");
    n[25] = 1.5;
    let mut values = BTreeMap::new();
    values.insert(
        "porosity".to_string(),
        Value::Field(schemas::Field::scalar(Location::GridCells, 0, n)),
    );
    let e = c.call(Call::Set { values }).expect_err("n = 1.5");
    assert!(e.to_string().contains("i = 5, j = 1"), "{e}");
}

#[test]
fn a_diverging_step_is_an_error_naming_the_cell() {
    // A velocity bound of 1 mm/s is exceeded at once by water falling under gravity.
    let mut p = params();
    p["max_velocity"] = serde_json::json!(1e-3);
    p["initial_water"] = serde_json::json!({ "level": 0.5, "x_max": -0.5 });
    let mut c = Component::new(fluid_node::FluidModel::new());
    c.call(Call::Instantiate { params: p })
        .expect("instantiate");
    c.call(Call::EnterInitialization {
        start_time: 0.0,
        stop_time: 10.0,
    })
    .expect("enter");
    c.call(Call::ExitInitialization).expect("exit");
    let e = c
        .call(Call::DoStep { t: 0.0, dt: 0.5 })
        .expect_err("must diverge");
    let msg = e.to_string();
    assert!(matches!(e, schemas::ModelError::StepFailed(_)), "{msg}");
    assert!(
        msg.contains("cell (i =") && msg.contains("pore velocity") && msg.contains("t ="),
        "{msg}"
    );
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    // Same case, one and two rayon threads: the saved states must be identical bytes (the
    // parallel loops write disjoint rows and nothing is reduced across threads).
    let run = |threads: usize| -> Vec<u8> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        pool.install(|| {
            let mut c = ready();
            c.call(Call::DoStep { t: 0.0, dt: 1.0 }).expect("step");
            match c.call(Call::GetState) {
                Ok(ReplyData::State { state }) => state,
                other => panic!("{other:?}"),
            }
        })
    };
    assert_eq!(run(1), run(2));
}

/// `inflow_discharge` replaces the hydrograph from the step it is set on: the water let in
/// over a step of dt is Q dt / W (2D, per metre of the default 2.46 m width; the hydrograph
/// of `params` would give none at t = 0), held until set again; a negative or non-finite
/// discharge is refused. Tolerance 1e-12 relative: a sum of sub-step fluxes.
#[test]
fn a_discharge_set_from_outside_replaces_the_hydrograph() {
    let mut c = ready();
    let inflow = |c: &mut Component<fluid_node::FluidModel>| {
        get(c, &["inflow_volume"])["inflow_volume"]
            .as_f64()
            .unwrap()
    };
    let set = |c: &mut Component<fluid_node::FluidModel>, q: f64| {
        c.call(Call::Set {
            values: BTreeMap::from([("inflow_discharge".to_string(), Value::f64(q))]),
        })
    };
    set(&mut c, 0.05).expect("Q = 0.05 m3/s");
    let before = inflow(&mut c);
    for k in 0..3 {
        c.call(Call::DoStep {
            t: 0.01 * k as f64,
            dt: 0.01,
        })
        .expect("step");
    }
    let let_in = inflow(&mut c) - before;
    let expected = 0.05 * 0.03 / 2.46;
    assert!(
        (let_in - expected).abs() <= 1e-12 * expected,
        "{let_in} against {expected}"
    );
    for bad in [-1e-3, f64::NAN, f64::INFINITY] {
        let e = set(&mut c, bad).expect_err("a bad discharge");
        assert!(e.to_string().contains("inflow_discharge"), "{e}");
    }
}
