//! Test components with exact discrete answers, for the end-to-end tests of the backbone.
//!
//! [`OdeModel`] integrates n independent linear ODEs `dx_i/dt = -a x_i + c u_i` with one
//! explicit Euler step per `do_step`: `x_i <- x_i + dt (-a x_i + c u_i) + perturb`. Two of
//! them coupled through the staggered loop (fluid.x -> solid.u, solid.x -> fluid.u) have an
//! answer the test computes in the same f64 arithmetic, so any error in the loop's order,
//! ratio or data shows as a mismatch.

use schemas::{
    params_into, Causality, ComponentInfo, Field, Location, Model, ModelError, Params, StepOutcome,
    Value, ValueKind, VariableInfo,
};
use serde::Deserialize;
use std::time::Duration;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OdeParams {
    /// Number of entries of the state field.
    #[serde(default = "one")]
    pub n: usize,
    /// Decay rate a [1/s].
    pub a: f64,
    /// Coupling gain c [1/s].
    pub c: f64,
    /// Initial value of entry i: x0 + i * x0_slope.
    pub x0: f64,
    #[serde(default)]
    pub x0_slope: f64,
    /// Added to every entry at every step: a deliberately changed model, for replay tests.
    #[serde(default)]
    pub perturb: f64,
    /// Panic in the do_step after this many completed steps (a crashing component).
    #[serde(default)]
    pub crash_after_steps: Option<u64>,
    /// Wall time each do_step takes \[s\] (a slow component).
    #[serde(default)]
    pub step_seconds: f64,
}

/// Largest n (two fields of 8 bytes per entry: 1.6 GB).
pub const MAX_ENTRIES: usize = 100_000_000;

fn one() -> usize {
    1
}

#[derive(Default)]
pub struct OdeModel {
    params: Option<OdeParams>,
    x: Vec<f64>,
    u: Vec<f64>,
    steps: u64,
    /// From the environment `ODE_PERTURB`: lets a replay start a changed component.
    env_perturb: f64,
}

impl OdeModel {
    pub fn new() -> Self {
        let env_perturb = std::env::var("ODE_PERTURB")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0.0);
        OdeModel {
            env_perturb,
            ..Default::default()
        }
    }

    /// The exact discrete step, shared with the tests' reference computation.
    #[inline]
    pub fn step(x: f64, u: f64, a: f64, c: f64, dt: f64, perturb: f64) -> f64 {
        x + dt * (-a * x + c * u) + perturb
    }

    pub fn initial(p: &OdeParams) -> Vec<f64> {
        (0..p.n).map(|i| p.x0 + i as f64 * p.x0_slope).collect()
    }
}

impl Model for OdeModel {
    fn describe(&self) -> ComponentInfo {
        ComponentInfo {
            name: "ode-component".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            role: "ode".into(),
            variables: vec![
                VariableInfo::field(
                    "u",
                    Causality::Input,
                    Location::GridCells,
                    "1",
                    1,
                    "coupling input",
                ),
                VariableInfo::field("x", Causality::Output, Location::GridCells, "1", 1, "state"),
                VariableInfo::of_kind(
                    "steps",
                    Causality::Output,
                    ValueKind::I64,
                    Location::Scalar,
                    "1",
                    1,
                    "do_step calls",
                ),
            ],
            can_get_and_set_state: true,
            needs_fixed_step: false,
            batch: false,
        }
    }

    fn instantiate(&mut self, params: &Params) -> Result<(), ModelError> {
        let p: OdeParams = params_into(params)?;
        // Two fields of n f64: a bound keeps an absurd n an error, not an aborted process.
        if p.n == 0 || p.n > MAX_ENTRIES {
            return Err(ModelError::BadParameter(format!(
                "n must be in 1 ..= {MAX_ENTRIES}, got {}",
                p.n
            )));
        }
        self.x = Self::initial(&p);
        self.u = vec![0.0; p.n];
        self.params = Some(p);
        Ok(())
    }

    fn entries(&self, location: Location) -> Option<usize> {
        match location {
            Location::GridCells => Some(self.x.len()),
            _ => None,
        }
    }

    fn enter_initialization(&mut self, _start: f64, _stop: f64) -> Result<(), ModelError> {
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), ModelError> {
        Ok(())
    }

    fn set(&mut self, name: &str, value: Value) -> Result<(), ModelError> {
        match (name, value) {
            ("u", Value::Field(f)) => {
                self.u = f.data;
                Ok(())
            }
            (n, _) => Err(ModelError::UnknownVariable(n.into())),
        }
    }

    fn get(&mut self, name: &str) -> Result<Value, ModelError> {
        match name {
            "x" => Ok(Value::Field(Field::scalar(
                Location::GridCells,
                0,
                self.x.clone(),
            ))),
            "u" => Ok(Value::Field(Field::scalar(
                Location::GridCells,
                0,
                self.u.clone(),
            ))),
            "steps" => Ok(Value::i64(self.steps as i64)),
            n => Err(ModelError::UnknownVariable(n.into())),
        }
    }

    fn do_step(&mut self, _t: f64, dt: f64) -> Result<StepOutcome, ModelError> {
        let p = self
            .params
            .as_ref()
            .ok_or_else(|| ModelError::OutOfOrder("not instantiated".into()))?;
        if p.crash_after_steps.is_some_and(|n| self.steps >= n) {
            panic!(
                "deliberate crash of the test component after {} steps",
                self.steps
            );
        }
        if p.step_seconds > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(p.step_seconds.min(3600.0)));
        }
        let perturb = p.perturb + self.env_perturb;
        let (a, c) = (p.a, p.c);
        for (x, u) in self.x.iter_mut().zip(&self.u) {
            *x = Self::step(*x, *u, a, c, dt, perturb);
        }
        self.steps += 1;
        Ok(StepOutcome::completed(_t + dt, 1))
    }

    fn get_state(&self) -> Result<Vec<u8>, ModelError> {
        let mut out = self.steps.to_le_bytes().to_vec();
        for v in self.x.iter().chain(&self.u) {
            out.extend(v.to_le_bytes());
        }
        Ok(out)
    }

    fn set_state(&mut self, state: &[u8]) -> Result<(), ModelError> {
        let n = self.x.len();
        if state.len() != 8 + 16 * n {
            return Err(ModelError::BadState(format!(
                "expected {} bytes, got {}",
                8 + 16 * n,
                state.len()
            )));
        }
        let word = |i: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&state[i..i + 8]);
            b
        };
        self.steps = u64::from_le_bytes(word(0));
        for i in 0..n {
            self.x[i] = f64::from_le_bytes(word(8 + 8 * i));
            self.u[i] = f64::from_le_bytes(word(8 + 8 * (n + i)));
        }
        Ok(())
    }
}
