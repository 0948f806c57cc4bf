//! The master's checkpoints: taken at the end of a coupling step, and a resumed run brought
//! back to one ([`crate::checkpoint`] holds the file's format).

use super::Master;
use crate::run_error::RunError;
use schemas::bus::{self, Traffic};
use schemas::{Call, ReplyData};
use std::collections::BTreeMap;
use std::time::Instant;

impl Master<'_> {
    /// Save a checkpoint at the end of a coupling step (simulated time `t`), the loop to
    /// continue with step `next_step` ([`crate::checkpoint`]).
    pub(super) fn save_checkpoint(
        &mut self,
        next_step: u64,
        t: f64,
        slack: f64,
    ) -> Result<(), RunError> {
        let every = self.case.output.checkpoint_every_s;
        while self.next_checkpoint_time <= t + slack {
            self.next_checkpoint_time += every;
        }
        if let Some(p) = self.peers.values().find(|p| !p.info.can_get_and_set_state) {
            tracing::warn!(
                "no checkpoints: the component `{}` cannot save its state",
                p.info.name
            );
            self.next_checkpoint_time = f64::INFINITY;
            return Ok(());
        }
        let started = Instant::now();
        let mut states = BTreeMap::new();
        let mut sequence = BTreeMap::new();
        for (role, peer) in self.peers.iter_mut() {
            // Straight to the proxy: a get_state changes nothing, so what was fetched
            // ahead stays good.
            let recorder = &mut self.recorder;
            match peer.proxy.call(Call::GetState, t, &mut |tr: Traffic<'_>| {
                recorder.record(&tr)
            })? {
                ReplyData::State { state } => {
                    states.insert(role.to_string(), serde_bytes::ByteBuf::from(state));
                }
                other => {
                    return Err(RunError::Contract(format!(
                        "`{role}` answered get_state with {other:?}"
                    )))
                }
            }
            sequence.insert(role.to_string(), peer.proxy.last_seq());
        }
        self.checkpoint_number += 1;
        let wall_before = self.opts.resume.as_ref().map_or(0.0, |c| c.wall_time_s);
        let cp = crate::checkpoint::Checkpoint {
            format: crate::checkpoint::FORMAT_VERSION,
            build: crate::checkpoint::this_build(),
            case: crate::checkpoint::case_text(self.case),
            case_path: self.opts.case_path.clone(),
            overrides: self.opts.overrides.clone(),
            components: self.identities.clone(),
            number: self.checkpoint_number,
            sim_time: t,
            next_step,
            wall_time_s: wall_before + self.wall_start.elapsed().as_secs_f64(),
            states,
            sequence,
            master: crate::checkpoint::MasterState {
                rows: self.report.rows.clone(),
                fluid_steps: self.report.fluid_steps,
                fluid_substeps: self.report.fluid_substeps,
                solid_steps: self.report.solid_steps,
                solid_fallbacks: self.report.solid_fallbacks,
                solid_halved_steps: self.report.solid_halved_steps,
                solid_substeps: self.report.solid_substeps,
                solid_answers: self.report.solid_answers.clone(),
                next_frame_time: self.next_frame_time,
                last_row_was_frame: self.last_row_was_frame,
                frame_cache: self.frame_cache.clone(),
                prefetched: self.prefetched.clone(),
                meshes_sent: self.meshes_sent.clone(),
                meshes_received: self.meshes_received.clone(),
                next_checkpoint_time: self.next_checkpoint_time,
            },
        };
        self.recorder.json(
            crate::recorder::MARKER_TOPIC,
            "dam.Checkpoint",
            crate::checkpoint::MARKER_SCHEMA,
            bus::now_ns(),
            &cp.marker(),
        );
        // The checkpoint stands only with the log up to its marker on disk.
        self.recorder.sync()?;
        let bytes = cp.write(&self.opts.out_dir)?;
        let seconds = started.elapsed().as_secs_f64();
        tracing::info!(
            "checkpoint {} at t = {t} s: {bytes} bytes in {seconds:.3} s",
            cp.number
        );
        self.recorder.json(
            crate::checkpoint::SAVED_TOPIC,
            "dam.CheckpointSaved",
            crate::checkpoint::SAVED_SCHEMA,
            bus::now_ns(),
            &serde_json::json!({"checkpoint": cp.number, "bytes": bytes, "seconds": seconds}),
        );
        Ok(())
    }

    /// Bring the fresh components to the checkpoint `cp` and the master to its state;
    /// returns the coupling step to continue with.
    pub(super) fn restore(&mut self, cp: &crate::checkpoint::Checkpoint) -> Result<u64, RunError> {
        for (role, peer) in self.peers.iter_mut() {
            crate::restore::restore_component(
                role,
                &mut peer.proxy,
                self.case,
                cp,
                &mut self.recorder,
            )?;
        }
        let m = &cp.master;
        self.report.rows = m.rows.clone();
        self.report.fluid_steps = m.fluid_steps;
        self.report.fluid_substeps = m.fluid_substeps;
        self.report.solid_steps = m.solid_steps;
        self.report.solid_fallbacks = m.solid_fallbacks;
        self.report.solid_halved_steps = m.solid_halved_steps;
        self.report.solid_substeps = m.solid_substeps;
        self.report.solid_answers = m.solid_answers.clone();
        self.frame_cache = m.frame_cache.clone();
        self.prefetched = m.prefetched.clone();
        self.meshes_sent = m.meshes_sent.clone();
        self.meshes_received = m.meshes_received.clone();
        self.next_frame_time = m.next_frame_time;
        self.last_row_was_frame = m.last_row_was_frame;
        self.next_checkpoint_time = m.next_checkpoint_time;
        self.checkpoint_number = cp.number;
        self.sim_time = cp.sim_time;
        let csv_path = self.opts.out_dir.join("timeseries.csv");
        self.csv = crate::timeseries::SeriesFile::create(&csv_path, &self.report)
            .map_err(|e| RunError::Setup(format!("{}: {e}", csv_path.display())))?;
        Ok(cp.next_step)
    }
}
