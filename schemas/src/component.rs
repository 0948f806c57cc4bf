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
mod tests;
