//! The state machine every component obeys, enforced once here for every model.

use crate::model::{Model, ModelError, StepOutcome};
use crate::value::{Causality, ComponentInfo, Location, Value, ValueKind};
use crate::wire::{self, BatchReply, Call, CallTiming, Reply, ReplyData, Request};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// The FMI 3.0 Co-Simulation states (reduced to those a master here uses).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// Created, not yet configured.
    Created,
    /// `instantiate` succeeded.
    Instantiated,
    /// Between `enter_initialization` and `exit_initialization`.
    Initialization,
    /// Ready to step.
    StepMode,
    /// A step failed; only get, get_state, set_state (back to StepMode) and terminate.
    Failed,
    Terminated,
}

/// A model wrapped in the contract's state machine and argument checks.
pub struct Component<M: Model> {
    model: M,
    info: ComponentInfo,
    state: State,
    /// Time the component has reached [s]; `do_step` must start here.
    time: f64,
}

impl<M: Model> Component<M> {
    pub fn new(model: M) -> Self {
        let mut info = model.describe();
        // The batch call is answered here, for every model.
        info.batch = true;
        Component {
            model,
            info,
            state: State::Created,
            time: 0.0,
        }
    }

    pub fn state(&self) -> State {
        self.state
    }

    pub fn model(&self) -> &M {
        &self.model
    }

    pub fn model_mut(&mut self) -> &mut M {
        &mut self.model
    }

    pub fn info(&self) -> &ComponentInfo {
        &self.info
    }

    fn require(&self, op: &str, allowed: &[State]) -> Result<(), ModelError> {
        if allowed.contains(&self.state) {
            Ok(())
        } else {
            Err(ModelError::OutOfOrder(format!(
                "`{op}` is not allowed in state {:?} (allowed in {:?})",
                self.state, allowed
            )))
        }
    }

    /// Answer one decoded call.
    pub fn call(&mut self, call: Call) -> Result<ReplyData, ModelError> {
        match call {
            Call::Batch { calls } => Ok(self.batch(calls)),
            call => self.single(call),
        }
    }

    /// The calls of a batch in order, each as if it came alone, up to the first error.
    fn batch(&mut self, calls: Vec<Call>) -> ReplyData {
        let mut replies = Vec::with_capacity(calls.len());
        for call in calls {
            let result = match call {
                Call::Batch { .. } => {
                    Err(ModelError::Protocol("a batch may not hold a batch".into()))
                }
                call => self.single(call),
            };
            let failed = result.is_err();
            replies.push(match result {
                Ok(data) => BatchReply {
                    ok: Some(data),
                    error: None,
                },
                Err(e) => BatchReply {
                    ok: None,
                    error: Some(e),
                },
            });
            if failed {
                break;
            }
        }
        ReplyData::Batch { replies }
    }

    /// Answer one call that is not a batch.
    fn single(&mut self, call: Call) -> Result<ReplyData, ModelError> {
        use State::*;
        match call {
            Call::Batch { .. } => Err(ModelError::Protocol("a batch may not hold a batch".into())),
            Call::Describe => Ok(ReplyData::Info(self.info.clone())),
            Call::Instantiate { params } => {
                self.require("instantiate", &[Created])?;
                self.model.instantiate(&params)?;
                self.state = Instantiated;
                Ok(ReplyData::Done)
            }
            Call::EnterInitialization {
                start_time,
                stop_time,
            } => {
                self.require("enter_initialization", &[Instantiated])?;
                if !start_time.is_finite() || !stop_time.is_finite() || stop_time < start_time {
                    return Err(ModelError::BadValue(format!(
                        "start {start_time} s and stop {stop_time} s must be finite with stop >= start"
                    )));
                }
                self.model.enter_initialization(start_time, stop_time)?;
                self.time = start_time;
                self.state = Initialization;
                Ok(ReplyData::Done)
            }
            Call::ExitInitialization => {
                self.require("exit_initialization", &[Initialization])?;
                self.model.exit_initialization()?;
                self.state = StepMode;
                Ok(ReplyData::Done)
            }
            Call::Set { values } => {
                self.require("set", &[Initialization, StepMode])?;
                // Check everything before touching the model, so a bad call changes nothing.
                for (name, value) in &values {
                    self.check_input(name, value)?;
                }
                for (name, value) in values {
                    self.model.set(&name, value)?;
                }
                Ok(ReplyData::Done)
            }
            Call::Get { names } => {
                self.require("get", &[Initialization, StepMode, Failed])?;
                let mut out = BTreeMap::new();
                for name in names {
                    if self.info.variable(&name).is_none() {
                        return Err(self.unknown(&name));
                    }
                    let value = self.model.get(&name)?;
                    check_finite(&name, &value).map_err(|m| {
                        ModelError::StepFailed(format!("output {m} at t = {} s", self.time))
                    })?;
                    out.insert(name, value);
                }
                Ok(ReplyData::Values { values: out })
            }
            Call::DoStep { t, dt } => {
                self.require("do_step", &[StepMode])?;
                if !dt.is_finite() || dt <= 0.0 || !t.is_finite() {
                    return Err(ModelError::BadValue(format!(
                        "do_step needs finite t and dt > 0, got t = {t}, dt = {dt}"
                    )));
                }
                let tol = 1e-9 * t.abs().max(1.0);
                if (t - self.time).abs() > tol {
                    return Err(ModelError::OutOfOrder(format!(
                        "do_step from t = {t} s but the component is at t = {} s",
                        self.time
                    )));
                }
                match self.model.do_step(self.time, dt) {
                    Ok(outcome) => {
                        self.time = if outcome.early_return {
                            outcome.time_reached
                        } else {
                            t + dt
                        };
                        Ok(ReplyData::Step(StepOutcome {
                            time_reached: self.time,
                            ..outcome
                        }))
                    }
                    Err(e) => {
                        self.state = Failed;
                        Err(e)
                    }
                }
            }
            Call::GetState => {
                self.require("get_state", &[Initialization, StepMode, Failed])?;
                if !self.info.can_get_and_set_state {
                    return Err(ModelError::Other("component cannot save its state".into()));
                }
                let mut bytes = self.time.to_le_bytes().to_vec();
                bytes.extend(self.model.get_state()?);
                Ok(ReplyData::State { state: bytes })
            }
            Call::SetState { state } => {
                self.require("set_state", &[StepMode, Failed])?;
                if state.len() < 8 {
                    return Err(ModelError::BadState(
                        "state shorter than its time header".into(),
                    ));
                }
                let mut t = [0u8; 8];
                t.copy_from_slice(&state[..8]);
                self.model.set_state(&state[8..])?;
                self.time = f64::from_le_bytes(t);
                self.state = StepMode;
                Ok(ReplyData::Done)
            }
            Call::Terminate => {
                self.require(
                    "terminate",
                    &[Created, Instantiated, Initialization, StepMode, Failed],
                )?;
                self.model.terminate()?;
                self.state = Terminated;
                Ok(ReplyData::Done)
            }
        }
    }

    fn unknown(&self, name: &str) -> ModelError {
        let names: Vec<&str> = self
            .info
            .variables
            .iter()
            .map(|v| v.name.as_str())
            .collect();
        ModelError::UnknownVariable(match crate::nearest(name, &names) {
            Some(n) => format!("`{name}` (did you mean `{n}`?)"),
            None => format!("`{name}`"),
        })
    }

    fn check_input(&self, name: &str, value: &Value) -> Result<(), ModelError> {
        let var = self.info.variable(name).ok_or_else(|| self.unknown(name))?;
        if var.causality != Causality::Input {
            return Err(ModelError::BadValue(format!(
                "`{name}` is an output and cannot be set"
            )));
        }
        let kind = value.kind();
        let compatible = kind == var.kind || (var.kind == ValueKind::F64 && kind == ValueKind::I64);
        if !compatible {
            return Err(ModelError::BadValue(format!(
                "`{name}` takes a {:?}, got a {kind:?}",
                var.kind
            )));
        }
        let (location, components, len) = match value {
            Value::Field(f) => (f.location, f.components, f.data.len()),
            Value::Indices(f) => (f.location, f.components, f.data.len()),
            _ => return check_finite(name, value).map_err(ModelError::BadValue),
        };
        if location != var.location {
            return Err(ModelError::BadValue(format!(
                "`{name}` lives on {}, got a field on {}",
                var.location.as_str(),
                location.as_str()
            )));
        }
        let expected_components = self.model.components(name).unwrap_or(var.components);
        if components != expected_components {
            return Err(ModelError::BadValue(format!(
                "`{name}` has {expected_components} components per entry, got {components}"
            )));
        }
        if location != Location::Free {
            if let Some(entries) = self.model.entries(location) {
                let expected = entries * components as usize;
                if len != expected {
                    return Err(ModelError::BadValue(format!(
                        "`{name}` needs {expected} values ({entries} {} x {components}), got {len}",
                        location.as_str()
                    )));
                }
            }
        }
        check_finite(name, value).map_err(ModelError::BadValue)
    }

    /// Decode a request, answer it, and encode the reply: what a server does per message.
    /// Never panics on the bytes: a malformed message gets a protocol-error reply.
    pub fn handle_bytes(&mut self, bytes: &[u8]) -> Vec<u8> {
        self.handle_bytes_timed(bytes).0
    }

    /// [`Self::handle_bytes`], with where the time went: in the call, and in the decoding
    /// and encoding around it.
    pub fn handle_bytes_timed(&mut self, bytes: &[u8]) -> (Vec<u8>, CallTiming) {
        let start = Instant::now();
        let mut work = Duration::ZERO;
        let reply = match wire::decode::<Request>(bytes) {
            Ok(req) => {
                let seq = req.seq;
                let called = Instant::now();
                let result = self.call(req.call);
                work = called.elapsed();
                match result {
                    Ok(data) => Reply::ok(seq, data),
                    Err(e) => Reply::error(seq, e),
                }
            }
            Err(e) => Reply::error(wire::peek_seq(bytes).unwrap_or(0), e.into()),
        };
        let out = wire::encode(&reply).unwrap_or_else(|e| {
            // Only a reply that cannot be encoded at all lands here; say so in a small reply.
            let r = Reply::error(
                reply.seq,
                ModelError::Protocol(format!("cannot encode reply: {e}")),
            );
            wire::encode(&r).unwrap_or_default()
        });
        let timing = CallTiming {
            work_s: work.as_secs_f64(),
            codec_s: start.elapsed().saturating_sub(work).as_secs_f64(),
        };
        (out, timing)
    }
}

/// Err(message) naming the first non-finite entry of a value.
fn check_finite(name: &str, value: &Value) -> Result<(), String> {
    match value {
        Value::F64 { value } if !value.is_finite() => Err(format!("`{name}` is {value}")),
        Value::Field(f) => match f.first_non_finite() {
            Some(i) => Err(format!(
                "`{name}` has a non-finite value {} at index {i} ({} entry {})",
                f.data[i],
                f.location.as_str(),
                i / f.components.max(1) as usize
            )),
            None => Ok(()),
        },
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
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
                    VariableInfo::field(
                        "rate",
                        Causality::Input,
                        Location::GridCells,
                        "1/s",
                        1,
                        "",
                    ),
                    VariableInfo::field(
                        "level",
                        Causality::Output,
                        Location::GridCells,
                        "1",
                        1,
                        "",
                    ),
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
}
