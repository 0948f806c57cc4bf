//! FMUs nobody here wrote (the Modelica Association's Reference FMUs, tests/data) served
//! through the host as a component, in the contract's state machine.

use dam_fmu::host::FmuModel;
use schemas::{Call, Causality, Component, Model, ReplyData, Value, ValueKind};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/reference-fmus")
        .join(name)
}

fn get(c: &mut Component<impl Model>, name: &str) -> Value {
    match c.call(Call::Get {
        names: vec![name.into()],
    }) {
        Ok(ReplyData::Values { mut values }) => values.remove(name).unwrap(),
        other => panic!("{other:?}"),
    }
}

fn ready(c: &mut Component<impl Model>, params: serde_json::Value, stop: f64) {
    c.call(Call::Instantiate { params }).unwrap();
    c.call(Call::EnterInitialization {
        start_time: 0.0,
        stop_time: stop,
    })
    .unwrap();
    c.call(Call::ExitInitialization).unwrap();
}

/// Dahlquist (x' = -k x, forward Euler with the FMU's fixed step of 0.1 s), its state `x`
/// under the role's name `level`, `k` set from the role's parameters: each step's value is
/// the Euler recurrence's, bit for bit (the same two operations in the same order); a saved
/// and restored FMU state gives the same steps again.
#[test]
fn the_reference_dahlquist_fmu_steps_as_its_euler_recurrence() {
    let map = BTreeMap::from([("level".to_string(), "x".to_string())]);
    let model = FmuModel::load(&data("Dahlquist.fmu"), "inflow", map).unwrap();
    let info = model.describe();
    let level = info.variable("level").expect("x under its role name");
    assert_eq!(
        (level.causality, level.kind),
        (Causality::Output, ValueKind::F64)
    );
    // Only inputs and outputs are the component's variables: not der(x), not k.
    assert_eq!(info.variables.len(), 1, "{:?}", info.variables);
    assert!(info.can_get_and_set_state);

    let mut c = Component::new(model);
    // `k` goes to the FMU's parameter; `note` has none and is left to the FMU.
    ready(&mut c, serde_json::json!({ "k": 0.5, "note": "x" }), 2.0);
    let (k, h) = (0.5f64, 0.1f64);
    let mut x = 1.0f64;
    let mut expected = Vec::new();
    let mut t = 0.0;
    let mut saved = None;
    for step in 0..20 {
        c.call(Call::DoStep { t, dt: h }).unwrap();
        t += h;
        x += h * (-k * x);
        expected.push(x);
        assert_eq!(get(&mut c, "level"), Value::f64(x), "step {step}");
        if step == 9 {
            saved = match c.call(Call::GetState).unwrap() {
                ReplyData::State { state } => Some((state, t)),
                other => panic!("{other:?}"),
            };
        }
    }
    let (state, t_saved) = saved.unwrap();
    c.call(Call::SetState { state }).unwrap();
    let mut t = t_saved;
    for want in &expected[10..] {
        c.call(Call::DoStep { t, dt: h }).unwrap();
        t += h;
        assert_eq!(get(&mut c, "level"), Value::f64(*want));
    }
    assert!(x < 0.36 && x > 0.35, "{x}"); // 0.95^20
}

/// Feedthrough: an f64, an i64, a bool and a text go in and come out through the FMU's
/// Float64, Int64, Boolean and String variables.
#[test]
fn the_reference_feedthrough_fmu_passes_each_kind() {
    let model = FmuModel::load(&data("Feedthrough.fmu"), "any", BTreeMap::new()).unwrap();
    let mut c = Component::new(model);
    ready(&mut c, serde_json::json!({}), 1.0);
    let values = BTreeMap::from([
        ("Float64_continuous_input".to_string(), Value::f64(-2.75e-3)),
        ("Int64_input".to_string(), Value::i64(-9_000_000_000)),
        ("Boolean_input".to_string(), Value::bool(true)),
        ("String_input".to_string(), Value::text("rockfill")),
    ]);
    c.call(Call::Set { values }).unwrap();
    c.call(Call::DoStep { t: 0.0, dt: 0.1 }).unwrap();
    assert_eq!(
        get(&mut c, "Float64_continuous_output"),
        Value::f64(-2.75e-3)
    );
    assert_eq!(get(&mut c, "Int64_output"), Value::i64(-9_000_000_000));
    assert_eq!(get(&mut c, "Boolean_output"), Value::bool(true));
    assert_eq!(get(&mut c, "String_output"), Value::text("rockfill"));
    // A kind the variable does not take is refused by the contract, naming it.
    let e = c
        .call(Call::Set {
            values: BTreeMap::from([("Int64_input".to_string(), Value::text("1"))]),
        })
        .unwrap_err();
    assert!(e.to_string().contains("Int64_input"), "{e}");
}
