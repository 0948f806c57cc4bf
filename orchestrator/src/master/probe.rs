//! The state before a step that a component could not take, written beside the run's
//! outputs so that the step can be re-run alone (the solid's `examples/probe_step.rs`).

use super::Master;
use crate::run_error::RunError;
use schemas::bus::BusError;
use schemas::{Call, ModelError, ReplyData};

/// The folder of the probe files in a run's output folder.
pub const PROBE_DIR: &str = "probe";

impl Master<'_> {
    /// `error` from `role`'s do_step at `t`, with the probe written: the component's state
    /// (it keeps the state of the step's start when a step fails) and its parameters, in
    /// `probe/`. The message names the files and the command that re-runs the step; a probe
    /// that cannot be written is said in the message, and the error stays the step's.
    pub(super) fn with_step_probe(&mut self, role: &str, t: f64, error: RunError) -> RunError {
        let RunError::Bus(BusError::Remote {
            role: at_fault,
            op,
            place,
            error: ModelError::StepFailed(message),
        }) = error
        else {
            return error;
        };
        let note = match self.write_step_probe(role, t) {
            Ok((params, state)) => format!(
                "; the state before the step is in {state} with the parameters in {params} \
                 (re-run it: cargo run --release -p solid-node --example probe_step -- {params} {state})"
            ),
            Err(e) => format!("; the state before the step could not be written: {e}"),
        };
        RunError::Bus(BusError::Remote {
            role: at_fault,
            op,
            place,
            error: ModelError::StepFailed(format!("{message}{note}")),
        })
    }

    fn write_step_probe(&mut self, role: &str, t: f64) -> Result<(String, String), String> {
        // The component's state is its time (8 bytes, schemas/WIRE.md "get_state") and the
        // model's state, which is what the probe examples restore.
        let state = match self.call(role, Call::GetState) {
            Ok(ReplyData::State { state }) if state.len() >= 8 => state[8..].to_vec(),
            Ok(other) => return Err(format!("`{role}` answered get_state with {other:?}")),
            Err(e) => return Err(e.to_string()),
        };
        let dir = self.opts.out_dir.join(PROBE_DIR);
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        // The names of the solid's own dumps (`SOLID_DUMP_DIR`), so that `bench_recorded`
        // takes the folder as it is.
        let params = dir.join("params.json");
        let state_path = dir.join(format!("state_{t:.2}.bin"));
        let text = self.case.params(role).to_string();
        std::fs::write(&params, text).map_err(|e| format!("{}: {e}", params.display()))?;
        std::fs::write(&state_path, state).map_err(|e| format!("{}: {e}", state_path.display()))?;
        Ok((
            params.display().to_string(),
            state_path.display().to_string(),
        ))
    }
}
