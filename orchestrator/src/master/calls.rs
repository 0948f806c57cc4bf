//! The master's calls to the components: one at a time, or held and sent in one batch per
//! role and phase (schemas/WIRE.md "Batches"), each reply checked as the loop needs it; the
//! values fetched ahead of need; and the transfers of a phase of the loop.

use super::Master;
use crate::case::Connection;
use crate::foxglove;
use crate::run_error::RunError;
use schemas::bus::Traffic;
use schemas::roles::{FLUID, SOLID};
use schemas::{Call, ReplyData, Value};
use std::collections::BTreeMap;

/// A call held for a batch, with the master's time when it was written and what its reply
/// must be.
pub(super) struct Queued {
    call: Call,
    sim_time: f64,
    then: Then,
}

/// What the loop does with the reply of a held call.
#[derive(Clone, Copy)]
pub(super) enum Then {
    /// A set: acknowledged.
    Done,
    /// A fluid step of the coupling step: counted; an early return breaks the ratio.
    FluidStep,
    /// The solid's step from `t0`: counted; a failure writes the probe.
    SolidStep { t0: f64 },
    /// The inflow's step over the coupling step: it must reach the step's end.
    InflowStep,
}

/// Whether `role.var` is one of the variables a Foxglove frame is built from.
fn frame_variable(role: &str, var: &str) -> bool {
    match role {
        FLUID => foxglove::FLUID_VARIABLES.contains(&var),
        SOLID => {
            foxglove::SOLID_VARIABLES.contains(&var) || foxglove::SOLID_VARIABLES_3D.contains(&var)
        }
        _ => false,
    }
}

impl Master<'_> {
    /// Send `call` to `role` and wait for its reply, with the role's held calls before it
    /// in one batch. A set to a role that takes batches is held instead (answered `done`;
    /// its own answer is checked when it is sent).
    pub(super) fn call(&mut self, role: &str, call: Call) -> Result<ReplyData, RunError> {
        if matches!(call, Call::Set { .. }) && self.batches(role) {
            self.hold(role, call, Then::Done);
            return Ok(ReplyData::Done);
        }
        self.before_call(role, &call);
        let sim_time = self.sim_time;
        if self.queued.get(role).is_some_and(|q| !q.is_empty()) {
            let mut replies = self.send_held(role, Some((call, sim_time)))?;
            return replies.pop().ok_or_else(|| {
                RunError::Contract(format!("`{role}` answered a batch without its last reply"))
            });
        }
        self.call_alone(role, call)
    }

    /// Whether `role`'s component takes batches.
    pub(super) fn batches(&self, role: &str) -> bool {
        self.peers.get(role).is_some_and(|p| p.info.batch)
    }

    /// What a call changes in what the master holds of the role.
    pub(super) fn before_call(&mut self, role: &str, call: &Call) {
        if !matches!(call, Call::Get { .. }) {
            // A set or a step may change what the role would answer.
            self.prefetched.remove(role);
        }
        if matches!(call, Call::DoStep { .. }) {
            // The role's outputs moved so far describe the state before this step.
            let prefix = format!("{role}.");
            self.frame_cache
                .retain(|k, (_, output)| !(*output && k.starts_with(&prefix)));
        }
    }

    /// Hold a set or a step of `role` for its next batch.
    pub(super) fn hold(&mut self, role: &str, call: Call, then: Then) {
        self.before_call(role, &call);
        let sim_time = self.sim_time;
        self.queued
            .entry(role.to_string())
            .or_default()
            .push(Queued {
                call,
                sim_time,
                then,
            });
    }

    /// A step of `role`: held for a batch, or sent at once to a role that takes none.
    pub(super) fn step(&mut self, role: &str, t: f64, dt: f64, then: Then) -> Result<(), RunError> {
        let call = Call::DoStep { t, dt };
        if self.batches(role) {
            self.hold(role, call, then);
            return Ok(());
        }
        self.before_call(role, &call);
        let reply = self.call_alone(role, call);
        self.after(role, then, reply)
    }

    /// Send every role's held calls (the end of a coupling step).
    pub(super) fn send_all_held(&mut self) -> Result<(), RunError> {
        let roles: Vec<String> = self
            .queued
            .iter()
            .filter(|(_, q)| !q.is_empty())
            .map(|(r, _)| r.clone())
            .collect();
        for role in roles {
            self.send_held(&role, None)?;
        }
        Ok(())
    }

    /// Send `role`'s held calls, and `last` after them, in one batch; check the held calls'
    /// replies as the loop would have checked them one by one. Returns `last`'s reply.
    pub(super) fn send_held(
        &mut self,
        role: &str,
        last: Option<(Call, f64)>,
    ) -> Result<Vec<ReplyData>, RunError> {
        let held = self.queued.remove(role).unwrap_or_default();
        let thens: Vec<Then> = held.iter().map(|q| q.then).collect();
        let mut calls: Vec<(Call, f64)> = held.into_iter().map(|q| (q.call, q.sim_time)).collect();
        let has_last = last.is_some();
        calls.extend(last);
        let (peer, recorder) = self.callable(role)?;
        let outcome = peer
            .proxy
            .call_batch(calls, &mut |t: Traffic<'_>| recorder.record(&t));
        let (replies, error) = (outcome.replies, outcome.error.map(RunError::Bus));
        if let Some(e) = &error {
            self.note_failure(e);
        }
        let mut replies = replies.into_iter();
        for then in thens {
            match replies.next() {
                Some(reply) => self.after(role, then, Ok(reply))?,
                // The held call that failed, or none reached for another failure.
                None => {
                    let e = error.unwrap_or_else(|| {
                        RunError::Contract(format!("`{role}` answered a batch in part"))
                    });
                    return self.after(role, then, Err(e)).map(|_| Vec::new());
                }
            }
        }
        if let Some(e) = error {
            return Err(e);
        }
        Ok(if has_last {
            replies.collect()
        } else {
            Vec::new()
        })
    }

    /// Check a held call's reply (or error) as the loop does.
    pub(super) fn after(
        &mut self,
        role: &str,
        then: Then,
        reply: Result<ReplyData, RunError>,
    ) -> Result<(), RunError> {
        let ratio = self.case.coupling.ratio;
        match (then, reply) {
            (Then::SolidStep { t0 }, Err(e)) => Err(self.with_step_probe(role, t0, e)),
            (_, Err(e)) => Err(e),
            (Then::Done, Ok(ReplyData::Done)) => Ok(()),
            (Then::Done, Ok(other)) => Err(RunError::Contract(format!(
                "`{role}` answered set with {other:?}"
            ))),
            (Then::FluidStep, Ok(ReplyData::Step(s))) if !s.early_return => {
                self.report.fluid_steps += 1;
                self.report.fluid_substeps += s.substeps as u64;
                Ok(())
            }
            (Then::FluidStep, Ok(ReplyData::Step(s))) => Err(RunError::Contract(format!(
                "the fluid returned early at t = {} s ({}); the ratio of {ratio} fluid steps per solid step cannot be kept",
                s.time_reached, s.note
            ))),
            (Then::SolidStep { .. }, Ok(ReplyData::Step(s))) if !s.early_return => {
                self.report.solid_steps += 1;
                if s.substeps > 1 {
                    self.report.solid_halved_steps += 1;
                    self.report.solid_substeps += u64::from(s.substeps);
                }
                Ok(())
            }
            (Then::InflowStep, Ok(ReplyData::Step(s))) if !s.early_return => Ok(()),
            (Then::InflowStep, Ok(ReplyData::Step(s))) => Err(RunError::Contract(format!(
                "the inflow returned early at t = {} s ({}): its discharge for the next \
                 coupling step is not known",
                s.time_reached, s.note
            ))),
            (_, Ok(other)) => Err(RunError::Contract(format!(
                "{role} answered do_step with {other:?}"
            ))),
        }
    }

    /// The role's component and the recorder, for a call: refused for a role that let a
    /// call time out, or that the run has no component for.
    fn callable(
        &mut self,
        role: &str,
    ) -> Result<(&mut crate::session::Peer, &mut crate::recorder::Recorder), RunError> {
        if self.unresponsive.contains(role) {
            return Err(RunError::Setup(format!(
                "`{role}` did not answer its last call: not called again"
            )));
        }
        let peer = self
            .peers
            .get_mut(role)
            .ok_or_else(|| RunError::Setup(format!("no component for role `{role}`")))?;
        Ok((peer, &mut self.recorder))
    }

    /// One call in its own message.
    pub(super) fn call_alone(&mut self, role: &str, call: Call) -> Result<ReplyData, RunError> {
        let sim_time = self.sim_time;
        let (peer, recorder) = self.callable(role)?;
        let reply = peer
            .proxy
            .call(call, sim_time, &mut |t: Traffic<'_>| recorder.record(&t))
            .map_err(RunError::Bus);
        if let Err(e) = &reply {
            self.note_failure(e);
        }
        reply
    }

    pub(super) fn get(
        &mut self,
        role: &str,
        names: &[&str],
    ) -> Result<BTreeMap<String, Value>, RunError> {
        self.get_ahead(role, names, &[])
    }

    /// `names` of `role`, taken from what was fetched ahead where it can be; the variables
    /// of `ahead` are fetched in the same call, for a later [`Self::get`].
    pub(super) fn get_ahead(
        &mut self,
        role: &str,
        names: &[&str],
        ahead: &[&str],
    ) -> Result<BTreeMap<String, Value>, RunError> {
        let mut out = BTreeMap::new();
        let mut fetch: Vec<String> = Vec::new();
        let mut held = self.prefetched.remove(role).unwrap_or_default();
        // A mesh received before is asked for again only if the fields read with it have
        // left its version (checked once they are here).
        let received = |n: &str| self.meshes_received.contains_key(&format!("{role}.{n}"));
        let mut kept: Vec<(String, bool)> = Vec::new();
        for n in names {
            match held.remove(*n) {
                Some(v) => {
                    out.insert(n.to_string(), v);
                }
                None if received(n) => kept.push((n.to_string(), true)),
                None => fetch.push(n.to_string()),
            }
        }
        // Asked now and wanted again later: kept as well.
        let again: Vec<&str> = ahead
            .iter()
            .copied()
            .filter(|a| names.contains(a))
            .collect();
        let mut ahead_fetch: Vec<String> = Vec::new();
        for a in ahead {
            if names.contains(a) || held.contains_key(*a) {
                continue;
            }
            if received(a) {
                kept.push((a.to_string(), false));
            } else {
                ahead_fetch.push(a.to_string());
            }
        }
        let ahead = ahead_fetch;
        if !fetch.is_empty() || !ahead.is_empty() {
            fetch.extend(ahead.iter().cloned());
            for (k, v) in self.fetch(role, fetch)? {
                if ahead.contains(&k) {
                    held.insert(k, v);
                } else {
                    out.insert(k, v);
                }
            }
        }
        if !kept.is_empty() {
            let versions: std::collections::BTreeSet<u64> = out
                .values()
                .chain(held.values())
                .filter_map(|v| match v {
                    Value::Field(f) => Some(f.mesh_version),
                    _ => None,
                })
                .collect();
            let mut again_fetch: Vec<(String, bool)> = Vec::new();
            for (n, now) in kept {
                match self.meshes_received.get(&format!("{role}.{n}")) {
                    Some(v @ Value::Indices(ix))
                        if versions.len() == 1 && versions.contains(&ix.mesh_version) =>
                    {
                        let v = v.clone();
                        if now {
                            out.insert(n, v);
                        } else {
                            held.insert(n, v);
                        }
                    }
                    _ => again_fetch.push((n, now)),
                }
            }
            if !again_fetch.is_empty() {
                let names: Vec<String> = again_fetch.iter().map(|(n, _)| n.clone()).collect();
                let mut values = self.fetch(role, names)?;
                for (n, now) in again_fetch {
                    if let Some(v) = values.remove(&n) {
                        if now {
                            out.insert(n, v)
                        } else {
                            held.insert(n, v)
                        };
                    }
                }
            }
        }
        for a in again {
            if let Some(v) = out.get(a) {
                held.insert(a.to_string(), v.clone());
            }
        }
        if !held.is_empty() {
            self.prefetched.insert(role.to_string(), held);
        }
        Ok(out)
    }

    /// One `get` of `names` from `role`; the index fields among the values are kept as the
    /// role's last mesh.
    fn fetch(
        &mut self,
        role: &str,
        names: Vec<String>,
    ) -> Result<BTreeMap<String, Value>, RunError> {
        let values = match self.call(role, Call::Get { names })? {
            ReplyData::Values { values } => values,
            other => {
                return Err(RunError::Contract(format!(
                    "`{role}` answered get with {other:?}"
                )))
            }
        };
        for (k, v) in &values {
            if matches!(v, Value::Indices(_)) {
                self.meshes_received
                    .insert(format!("{role}.{k}"), v.clone());
            }
        }
        Ok(values)
    }

    pub(super) fn has(&self, role: &str, var: &str) -> bool {
        self.peers
            .get(role)
            .is_some_and(|p| p.info.variable(var).is_some())
    }

    /// Move the data of one phase of the loop, in the case's order. Consecutive transfers
    /// from one role are fetched in one `get`, and those to one role set in one `set`. The
    /// first `get` from a role also fetches that role's variables in `ahead`.
    pub(super) fn transfer(
        &mut self,
        connections: &[Connection],
        ahead: &BTreeMap<&str, Vec<&str>>,
    ) -> Result<(), RunError> {
        let mut asked_ahead: Vec<String> = Vec::new();
        let mut i = 0;
        while i < connections.len() {
            let ((from_role, _), _) = connections[i]
                .endpoints()
                .map_err(|e| RunError::Setup(e.to_string()))?;
            let from_role = from_role.to_string();
            let mut group = Vec::new();
            while i < connections.len() {
                let ((fr, fv), (tr, tv)) = connections[i]
                    .endpoints()
                    .map_err(|e| RunError::Setup(e.to_string()))?;
                if fr != from_role {
                    break;
                }
                group.push((fv.to_string(), tr.to_string(), tv.to_string()));
                i += 1;
            }
            let names: Vec<&str> = group.iter().map(|(v, _, _)| v.as_str()).collect();
            let extra = match ahead.get(from_role.as_str()) {
                Some(a) if !asked_ahead.contains(&from_role) => a.clone(),
                _ => Vec::new(),
            };
            asked_ahead.push(from_role.clone());
            let mut values = self.get_ahead(&from_role, &names, &extra)?;
            let mut by_target: BTreeMap<String, BTreeMap<String, Value>> = BTreeMap::new();
            for (fv, tr, tv) in group {
                let v = values.remove(&fv).ok_or_else(|| {
                    RunError::Contract(format!("`{from_role}` did not return `{fv}`"))
                })?;
                if frame_variable(&from_role, &fv) {
                    self.frame_cache
                        .insert(format!("{from_role}.{fv}"), (v.clone(), true));
                }
                if frame_variable(&tr, &tv) {
                    self.frame_cache
                        .insert(format!("{tr}.{tv}"), (v.clone(), false));
                }
                by_target.entry(tr).or_default().insert(tv, v);
            }
            for (target, mut vals) in by_target {
                // A mesh the target has already: not sent again.
                vals.retain(|var, v| {
                    if !matches!(v, Value::Indices(_)) {
                        return true;
                    }
                    let key = format!("{target}.{var}");
                    if self.meshes_sent.get(&key) == Some(v) {
                        return false;
                    }
                    self.meshes_sent.insert(key, v.clone());
                    true
                });
                if !vals.is_empty() {
                    self.call(&target, Call::Set { values: vals })?;
                }
            }
        }
        Ok(())
    }
}
