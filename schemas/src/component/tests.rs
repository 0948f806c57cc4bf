//! Unit tests of the contract's state machine around a model (a linear ODE): calls out of
//! order, bad values, failed steps, protocol errors, timing and batches.

use super::*;
use crate::value::{Field, VariableInfo};
use crate::wire::{decode, encode, PROTOCOL_VERSION};

/// x' = u on n cells, explicit. With `rate_components` given at instantiation, `rate` is
/// a vector of that many components per cell (only its first component is used).
struct Integrator {
    x: Vec<f64>,
    u: Vec<f64>,
    rate_components: Option<u32>,
}

impl Model for Integrator {
    fn describe(&self) -> ComponentInfo {
        ComponentInfo {
            name: "integrator".into(),
            version: "0".into(),
            role: "test".into(),
            variables: vec![
                VariableInfo::field("rate", Causality::Input, Location::GridCells, "1/s", 1, ""),
                VariableInfo::field("level", Causality::Output, Location::GridCells, "1", 1, ""),
            ],
            can_get_and_set_state: true,
            needs_fixed_step: false,
            batch: false,
        }
    }
    fn instantiate(&mut self, params: &crate::Params) -> Result<(), ModelError> {
        let n = params["n"]
            .as_u64()
            .ok_or_else(|| ModelError::BadParameter("n".into()))? as usize;
        self.x = vec![0.0; n];
        self.u = vec![0.0; n];
        self.rate_components = params
            .get("rate_components")
            .and_then(|v| v.as_u64())
            .map(|c| c as u32);
        Ok(())
    }
    fn entries(&self, location: Location) -> Option<usize> {
        (location == Location::GridCells).then_some(self.x.len())
    }
    fn components(&self, name: &str) -> Option<u32> {
        (name == "rate").then_some(self.rate_components).flatten()
    }
    fn enter_initialization(&mut self, _: f64, _: f64) -> Result<(), ModelError> {
        Ok(())
    }
    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        Ok(())
    }
    fn set(&mut self, _: &str, value: Value) -> Result<(), ModelError> {
        self.u = value.into_field().map(|f| f.data).unwrap_or_default();
        Ok(())
    }
    fn get(&mut self, _: &str) -> Result<Value, ModelError> {
        Ok(Value::Field(Field::scalar(
            Location::GridCells,
            0,
            self.x.clone(),
        )))
    }
    fn do_step(&mut self, t: f64, dt: f64) -> Result<StepOutcome, ModelError> {
        for (x, u) in self.x.iter_mut().zip(&self.u) {
            *x += dt * u;
        }
        if self.x.iter().any(|v| *v > 1e6) {
            return Err(ModelError::StepFailed("level beyond 1e6".into()));
        }
        Ok(StepOutcome::completed(t + dt, 1))
    }
    fn get_state(&self) -> Result<Vec<u8>, ModelError> {
        Ok(self.x.iter().flat_map(|v| v.to_le_bytes()).collect())
    }
    fn set_state(&mut self, s: &[u8]) -> Result<(), ModelError> {
        self.x = s
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
            .collect();
        Ok(())
    }
}

fn ready(n: u64) -> Component<Integrator> {
    ready_with(serde_json::json!({ "n": n }))
}

fn ready_with(params: serde_json::Value) -> Component<Integrator> {
    let mut c = Component::new(Integrator {
        x: vec![],
        u: vec![],
        rate_components: None,
    });
    c.call(Call::Instantiate { params }).unwrap();
    c.call(Call::EnterInitialization {
        start_time: 0.0,
        stop_time: 1.0,
    })
    .unwrap();
    c.call(Call::ExitInitialization).unwrap();
    c
}

fn set_rate(data: Vec<f64>) -> Call {
    let mut values = BTreeMap::new();
    values.insert(
        "rate".to_string(),
        Value::Field(Field::scalar(Location::GridCells, 0, data)),
    );
    Call::Set { values }
}

fn level(c: &mut Component<Integrator>) -> Vec<f64> {
    match c
        .call(Call::Get {
            names: vec!["level".into()],
        })
        .unwrap()
    {
        ReplyData::Values { mut values } => {
            values.remove("level").unwrap().into_field().unwrap().data
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn calls_out_of_order_are_refused_and_change_nothing() {
    let mut c = Component::new(Integrator {
        x: vec![],
        u: vec![],
        rate_components: None,
    });
    let e = c.call(Call::DoStep { t: 0.0, dt: 0.1 }).unwrap_err();
    assert!(matches!(e, ModelError::OutOfOrder(_)), "{e}");
    assert_eq!(c.state(), State::Created);
    let e = c.call(Call::ExitInitialization).unwrap_err();
    assert!(matches!(e, ModelError::OutOfOrder(_)));
    // Still usable: the regular sequence works afterwards.
    c.call(Call::Instantiate {
        params: serde_json::json!({ "n": 2 }),
    })
    .unwrap();
    assert_eq!(c.state(), State::Instantiated);
}

#[test]
fn unknown_variable_suggests_the_nearest_and_component_stays_usable() {
    let mut c = ready(3);
    let e = c
        .call(Call::Get {
            names: vec!["levl".into()],
        })
        .unwrap_err();
    assert!(e.to_string().contains("did you mean `level`"), "{e}");
    c.call(set_rate(vec![1.0, 2.0, 3.0])).unwrap();
    c.call(Call::DoStep { t: 0.0, dt: 0.5 }).unwrap();
    assert_eq!(level(&mut c), vec![0.5, 1.0, 1.5]);
}

#[test]
fn wrong_length_wrong_kind_output_and_nan_are_bad_values() {
    let mut c = ready(3);
    let e = c.call(set_rate(vec![1.0, 2.0])).unwrap_err();
    assert!(
        e.to_string().contains("needs 3 values") && e.to_string().contains("got 2"),
        "{e}"
    );
    let e = c.call(set_rate(vec![1.0, f64::NAN, 3.0])).unwrap_err();
    assert!(e.to_string().contains("index 1"), "{e}");
    let mut values = BTreeMap::new();
    values.insert(
        "level".to_string(),
        Value::Field(Field::scalar(Location::GridCells, 0, vec![0.0; 3])),
    );
    let e = c.call(Call::Set { values }).unwrap_err();
    assert!(e.to_string().contains("output"), "{e}");
    let mut values = BTreeMap::new();
    values.insert("rate".to_string(), Value::f64(1.0));
    let e = c.call(Call::Set { values }).unwrap_err();
    assert!(matches!(e, ModelError::BadValue(_)), "{e}");
    // None of the bad calls reached the model: the rate is still zero.
    c.call(Call::DoStep { t: 0.0, dt: 1.0 }).unwrap();
    assert_eq!(level(&mut c), vec![0.0; 3]);
}

#[test]
fn a_vector_input_has_the_components_the_instantiated_model_says() {
    // As a 3D grid makes the fluid's vectors 3 components where the describe reply says 2.
    let mut c = ready_with(serde_json::json!({ "n": 2, "rate_components": 3 }));
    let rate = |components, data| {
        let mut values = BTreeMap::new();
        values.insert(
            "rate".to_string(),
            Value::Field(Field::vector(Location::GridCells, 0, components, data)),
        );
        Call::Set { values }
    };
    let e = c.call(rate(1, vec![1.0, 2.0])).unwrap_err();
    assert!(
        e.to_string().contains("has 3 components per entry, got 1"),
        "{e}"
    );
    let e = c.call(rate(3, vec![1.0; 5])).unwrap_err();
    assert!(e.to_string().contains("needs 6 values"), "{e}");
    c.call(rate(3, vec![1.0, 0.0, 0.0, 2.0, 0.0, 0.0]))
        .expect("3 components on 2 cells");
    // Without the parameter the described count (1) holds.
    let mut c = ready(2);
    let e = c.call(rate(3, vec![1.0; 6])).unwrap_err();
    assert!(e.to_string().contains("has 1 components"), "{e}");
}

#[test]
fn do_step_must_start_where_the_component_is() {
    let mut c = ready(1);
    c.call(Call::DoStep { t: 0.0, dt: 0.25 }).unwrap();
    let e = c.call(Call::DoStep { t: 0.0, dt: 0.25 }).unwrap_err();
    assert!(e.to_string().contains("0.25"), "{e}");
    c.call(Call::DoStep { t: 0.25, dt: 0.25 }).unwrap();
}

#[test]
fn failed_step_blocks_stepping_until_a_state_is_restored() {
    let mut c = ready(1);
    c.call(set_rate(vec![1.0])).unwrap();
    c.call(Call::DoStep { t: 0.0, dt: 1.0 }).unwrap();
    let saved = match c.call(Call::GetState).unwrap() {
        ReplyData::State { state } => state,
        other => panic!("{other:?}"),
    };
    c.call(set_rate(vec![1e7])).unwrap();
    assert!(matches!(
        c.call(Call::DoStep { t: 1.0, dt: 1.0 }),
        Err(ModelError::StepFailed(_))
    ));
    assert_eq!(c.state(), State::Failed);
    assert!(matches!(
        c.call(Call::DoStep { t: 1.0, dt: 1.0 }),
        Err(ModelError::OutOfOrder(_))
    ));
    c.call(Call::SetState { state: saved }).unwrap();
    c.call(set_rate(vec![1.0])).unwrap();
    c.call(Call::DoStep { t: 1.0, dt: 1.0 }).unwrap();
    assert_eq!(level(&mut c), vec![2.0]);
}

#[test]
fn bytes_of_another_version_get_a_protocol_error_reply() {
    let mut c = ready(1);
    let req = Request {
        v: PROTOCOL_VERSION + 1,
        seq: 42,
        sim_time: 0.0,
        call: Call::Describe,
    };
    let reply: Reply = decode(&c.handle_bytes(&encode(&req).unwrap())).unwrap();
    assert_eq!(reply.seq, 42);
    assert!(
        matches!(reply.error, Some(ModelError::Protocol(ref m)) if m.contains("version")),
        "{reply:?}"
    );
    let reply: Reply = decode(&c.handle_bytes(b"\x00garbage")).unwrap();
    assert!(matches!(reply.error, Some(ModelError::Protocol(_))));
    assert_eq!(c.state(), State::StepMode);
}

#[test]
fn timed_handling_gives_the_same_reply_and_its_timing_reads_back() {
    let n = 200_000;
    let (mut a, mut b) = (ready(n), ready(n));
    let get = Request {
        v: PROTOCOL_VERSION,
        seq: 7,
        sim_time: 0.0,
        call: Call::Get {
            names: vec!["level".into()],
        },
    };
    let bytes = encode(&get).unwrap();
    let (timed, timing) = a.handle_bytes_timed(&bytes);
    assert_eq!(timed, b.handle_bytes(&bytes));
    // Encoding a 1.6 MB field takes time; so does the call.
    assert!(timing.codec_s > 0.0 && timing.work_s > 0.0, "{timing:?}");
    assert_eq!(CallTiming::decode(&timing.encode()), Some(timing));
    // Not a timing, or an impossible one: ignored, never an error.
    assert_eq!(CallTiming::decode(b"\x00garbage"), None);
    let negative = CallTiming {
        work_s: -1.0,
        codec_s: 0.0,
    };
    assert_eq!(CallTiming::decode(&negative.encode()), None);
    let nan = CallTiming {
        work_s: 0.0,
        codec_s: f64::NAN,
    };
    assert_eq!(CallTiming::decode(&nan.encode()), None);
}

#[test]
fn a_batch_answers_as_its_calls_alone_and_stops_at_the_first_error() {
    let calls = || {
        vec![
            set_rate(vec![1.0, 2.0]),
            Call::DoStep { t: 0.0, dt: 0.25 },
            Call::DoStep { t: 0.25, dt: 0.25 },
            Call::Get {
                names: vec!["level".into()],
            },
        ]
    };
    let (mut alone, mut batched) = (ready(2), ready(2));
    let want: Vec<ReplyData> = calls()
        .into_iter()
        .map(|c| alone.call(c).unwrap())
        .collect();
    let got = match batched.call(Call::Batch { calls: calls() }).unwrap() {
        ReplyData::Batch { replies } => replies,
        other => panic!("{other:?}"),
    };
    let got: Vec<ReplyData> = got.into_iter().map(|r| r.into_result().unwrap()).collect();
    assert_eq!(got, want);
    assert_eq!(level(&mut batched), vec![0.5, 1.0]);
    assert!(batched.info().batch, "the wrapper says it takes batches");

    // The second step starts at the wrong time: its error is the last reply, and the
    // call after it is not made (the rate stays 1, 2).
    let bad = vec![
        Call::DoStep { t: 0.5, dt: 0.5 },
        Call::DoStep { t: 0.5, dt: 0.5 },
        set_rate(vec![10.0, 10.0]),
    ];
    let replies = match batched.call(Call::Batch { calls: bad }).unwrap() {
        ReplyData::Batch { replies } => replies,
        other => panic!("{other:?}"),
    };
    assert_eq!(replies.len(), 2, "{replies:?}");
    assert!(replies[0].error.is_none());
    assert!(
        matches!(replies[1].error, Some(ModelError::OutOfOrder(ref m)) if m.contains("t = 1")),
        "{:?}",
        replies[1]
    );
    batched.call(Call::DoStep { t: 1.0, dt: 1.0 }).unwrap();
    assert_eq!(level(&mut batched), vec![2.0, 4.0]);

    // A batch in a batch is refused, as the batch's only reply.
    let nested = Call::Batch {
        calls: vec![Call::Batch { calls: vec![] }, Call::Describe],
    };
    match batched.call(nested).unwrap() {
        ReplyData::Batch { replies } => {
            assert_eq!(replies.len(), 1);
            assert!(matches!(replies[0].error, Some(ModelError::Protocol(_))));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_batch_round_trips_through_the_wire_bytes() {
    let mut c = ready(3);
    let req = Request {
        v: PROTOCOL_VERSION,
        seq: 5,
        sim_time: 0.0,
        call: Call::Batch {
            calls: vec![
                set_rate(vec![1.0, 2.0, 3.0]),
                Call::DoStep { t: 0.0, dt: 1.0 },
                Call::Get {
                    names: vec!["level".into()],
                },
            ],
        },
    };
    let bytes = encode(&req).unwrap();
    assert_eq!(decode::<Request>(&bytes).unwrap(), req);
    assert_eq!(wire::decode_with_ciborium::<Request>(&bytes).unwrap(), req);
    let reply_bytes = c.handle_bytes(&bytes);
    let reply: Reply = decode(&reply_bytes).unwrap();
    assert_eq!(
        wire::decode_with_ciborium::<Reply>(&reply_bytes).unwrap(),
        reply
    );
    assert_eq!(reply.seq, 5);
    match reply.ok {
        Some(ReplyData::Batch { replies }) => {
            assert_eq!(replies.len(), 3);
            match replies[2].clone().into_result().unwrap() {
                ReplyData::Values { values } => assert_eq!(
                    values["level"].as_field().unwrap().data,
                    vec![1.0, 2.0, 3.0]
                ),
                other => panic!("{other:?}"),
            }
        }
        other => panic!("{other:?}"),
    }
}
