//! The FMI master: starts the components, drives the staggered loop of docs/MODEL.md section 3,
//! records the traffic, and collects what is reported.

mod checkpoints;
mod frames;
mod probe;

use crate::case::{Case, Connection, Phase};
use crate::foxglove;
use crate::recorder::Recorder;
use crate::report::{EndFields, Report, Row};
pub use crate::run_error::RunError;
pub use crate::session::{case_dir, open_run_session};
use crate::session::{start_components, Peer, Started};
use crate::summary::Summary;
use schemas::bus::{self, Traffic};
use schemas::roles::{FLUID, SOLID};
use schemas::vars::{fluid, solid};
use schemas::{Call, ComponentInfo, ReplyData, Value};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Options of one run that are not in the case.
pub struct RunOptions {
    pub out_dir: PathBuf,
    pub case_dir: PathBuf,
    /// Extra listen endpoints for the orchestrator's session (a flag or the case).
    pub listen: Vec<String>,
    pub compression: Option<mcap::Compression>,
    pub progress: bool,
    pub interrupted: Arc<AtomicBool>,
    /// The case file and its overrides, kept in the checkpoints.
    pub case_path: PathBuf,
    pub overrides: Vec<String>,
    /// The checkpoint to resume from (`run --resume`), checked against the case and build.
    pub resume: Option<Box<crate::checkpoint::Checkpoint>>,
}

pub struct Master<'c> {
    case: &'c Case,
    opts: &'c RunOptions,
    run_id: String,
    /// Kept open for the whole run (the proxies share it).
    _session: zenoh::Session,
    _token: zenoh::liveliness::LivelinessToken,
    peers: BTreeMap<&'static str, Peer>,
    recorder: Recorder,
    pub report: Report,
    sim_time: f64,
    /// `timeseries.csv`, appended and flushed each coupling step so that a killed run keeps
    /// its series; this is the only writer of the file.
    csv: std::io::BufWriter<std::fs::File>,
    /// The fluid grid, for the `foxglove.Grid` frames (in 3D the centreline's x-z section).
    grid: Option<schemas::grid::Grid2>,
    /// The fluid grid of a 3D case, whose frames show its centreline slice.
    grid3: Option<schemas::grid::Grid3>,
    /// The solid variables a frame is built from (the mesh is tetrahedra in 3D).
    solid_frame_variables: &'static [&'static str],
    /// The 3D rockfill's surface, found once per mesh for the frames.
    surface_cache: Option<foxglove::SurfaceCache>,
    /// The latest value of each Foxglove frame variable that the loop moved, by
    /// `role.variable`, with whether it is an output of that role (an output goes stale when
    /// its role steps; an input stays what was set). Frames reuse these instead of fetching.
    frame_cache: BTreeMap<String, (Value, bool)>,
    /// Whether the row being recorded also writes a Foxglove frame.
    frame_due: bool,
    next_frame_time: f64,
    last_row_was_frame: bool,
    /// Values fetched ahead of need, by role then variable: a row's quantities with the
    /// loop's `get` before it, the next phase's with a row's. One `get` then does the work
    /// of two (each is a round trip, about 1.3 ms on the shared 2-core machine). A role's
    /// values are dropped at its next call that is not a `get`.
    prefetched: BTreeMap<String, BTreeMap<String, Value>>,
    /// Displacement at which a solid node counts as failed [m] (the solid's parameter).
    failure_threshold: f64,
    timeseries_schema: String,
    /// Simulated time of the next checkpoint [s] (infinite: none).
    next_checkpoint_time: f64,
    checkpoint_number: u64,
    /// What identifies each role's component, kept in the checkpoints.
    identities: BTreeMap<String, crate::checkpoint::ComponentIdentity>,
    wall_start: Instant,
    /// The failure maps and the animation, drawn from the frames' fields.
    maps: Option<crate::failure_map::animation::MapWriter>,
    /// Roles that let a call time out: not called again (a stopped process would make
    /// each further call wait the whole timeout), and killed at the shutdown.
    unresponsive: std::collections::BTreeSet<String>,
    /// The sets and steps of a role that takes batches (schemas/WIRE.md "Batches"), held
    /// until the role's next call whose answer the loop needs, and sent with it in one
    /// message: one round trip per role and phase. Empty at the end of each coupling step.
    queued: BTreeMap<String, Vec<Queued>>,
    /// The index fields (the solid's triangles or tetrahedra) last set on each role, by
    /// `role.variable`: one equal to it (same mesh version, same indices) is not set again,
    /// the receiver keeping the last (schemas/WIRE.md "Values").
    meshes_sent: BTreeMap<String, Value>,
    /// Coupling steps taken in this session, and the round trips at the loop's start.
    loop_steps: u64,
    round_trips_before_loop: u64,
}

/// A call held for a batch, with the master's time when it was written and what its reply
/// must be.
struct Queued {
    call: Call,
    sim_time: f64,
    then: Then,
}

/// What the loop does with the reply of a held call.
#[derive(Clone, Copy)]
enum Then {
    /// A set: acknowledged.
    Done,
    /// A fluid step of the coupling step: counted; an early return breaks the ratio.
    FluidStep,
    /// The solid's step from `t0`: counted; a failure writes the probe.
    SolidStep { t0: f64 },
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

impl<'c> Master<'c> {
    /// Open the bus, start or attach to every component, describe them.
    pub fn start(case: &'c Case, opts: &'c RunOptions, report: Report) -> Result<Self, RunError> {
        let Started {
            run_id,
            session,
            token,
            peers,
        } = start_components(
            case,
            &opts.listen,
            &opts.case_dir,
            &opts.out_dir.join("logs"),
        )?;
        let identities: BTreeMap<String, crate::checkpoint::ComponentIdentity> = peers
            .iter()
            .map(|(role, p)| {
                let command = p.child.as_ref().map(|c| c.command.as_slice());
                (
                    role.to_string(),
                    crate::checkpoint::identity(&p.info, command),
                )
            })
            .collect();
        // A resumed run's outputs are touched only once its components are those that
        // wrote the checkpoint.
        let log_path = opts.out_dir.join("run.mcap");
        let recorder = match &opts.resume {
            Some(cp) => {
                cp.check_components(&identities, &opts.out_dir)?;
                crate::checkpoint::continue_log(&log_path, opts.compression, cp)?
            }
            None => Recorder::create(&log_path, opts.compression)?,
        };
        let csv_path = opts.out_dir.join("timeseries.csv");
        let csv = std::fs::File::create(&csv_path)
            .map(std::io::BufWriter::new)
            .map_err(|e| RunError::Setup(format!("{}: {e}", csv_path.display())))?;
        let failure_threshold = report.failure_threshold;
        let timeseries_schema = foxglove::timeseries_schema(&report.sensor_names);
        Ok(Master {
            case,
            opts,
            run_id,
            _session: session,
            _token: token,
            peers,
            recorder,
            csv,
            report,
            sim_time: case.case.start_time,
            grid: case
                .grid2()
                .or_else(|| case.grid3().map(|g| crate::section3d::centreline(&g).0)),
            grid3: case.grid3(),
            solid_frame_variables: foxglove::solid_variables(case.dimension()),
            surface_cache: None,
            frame_cache: BTreeMap::new(),
            frame_due: false,
            next_frame_time: case.case.start_time,
            last_row_was_frame: false,
            prefetched: BTreeMap::new(),
            failure_threshold,
            timeseries_schema,
            next_checkpoint_time: if case.output.checkpoint_every_s > 0.0 {
                case.case.start_time + case.output.checkpoint_every_s
            } else {
                f64::INFINITY
            },
            checkpoint_number: 0,
            identities,
            wall_start: Instant::now(),
            // The failure maps draw the 2D section; a 3D rockfill is held rigid.
            maps: (case.dimension() == 2).then(|| {
                crate::failure_map::animation::MapWriter::start(
                    crate::failure_map::animation::MapSettings {
                        dir: opts.out_dir.join("plots"),
                        case: case.case.name.clone(),
                        grid: case.grid2(),
                        failure_threshold,
                        x_toe: crate::hydrograph::x_toe(case),
                        step_ends: crate::hydrograph::discharge_step_ends(
                            &crate::hydrograph::hydrograph(case),
                        )
                        .into_iter()
                        .map(|(t, _)| t)
                        .collect(),
                    },
                )
            }),
            unresponsive: Default::default(),
            queued: BTreeMap::new(),
            meshes_sent: BTreeMap::new(),
            loop_steps: 0,
            round_trips_before_loop: 0,
        })
    }

    /// Mark the role of a timed-out call as not answering (see `unresponsive`).
    pub fn note_failure(&mut self, e: &RunError) {
        if let RunError::Bus(schemas::bus::BusError::Timeout { role, .. }) = e {
            self.unresponsive.insert(role.clone());
        }
    }

    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    pub fn components(&self) -> Vec<(String, ComponentInfo)> {
        self.peers
            .iter()
            .map(|(r, p)| (r.to_string(), p.info.clone()))
            .collect()
    }

    /// Round trips so far, all roles.
    fn round_trips(&self) -> u64 {
        self.peers
            .values()
            .map(|p| p.proxy.stats().round_trips)
            .sum()
    }

    /// Round trips per coupling step of the loop so far (None before the first step).
    pub fn round_trips_per_coupling_step(&self) -> Option<f64> {
        (self.loop_steps > 0).then(|| {
            (self.round_trips() - self.round_trips_before_loop) as f64 / self.loop_steps as f64
        })
    }

    /// Drop the calls held for a batch: after a failure, nothing more is stepped.
    pub fn drop_held(&mut self) {
        self.queued.clear();
    }

    /// What each role's calls have cost so far.
    pub fn call_stats(&self) -> BTreeMap<String, schemas::bus::CallStats> {
        self.peers
            .iter()
            .map(|(r, p)| (r.to_string(), p.proxy.stats()))
            .collect()
    }

    /// Send `call` to `role` and wait for its reply, with the role's held calls before it
    /// in one batch. A set to a role that takes batches is held instead (answered `done`;
    /// its own answer is checked when it is sent).
    fn call(&mut self, role: &str, call: Call) -> Result<ReplyData, RunError> {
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
    fn batches(&self, role: &str) -> bool {
        self.peers.get(role).is_some_and(|p| p.info.batch)
    }

    /// What a call changes in what the master holds of the role.
    fn before_call(&mut self, role: &str, call: &Call) {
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
    fn hold(&mut self, role: &str, call: Call, then: Then) {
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
    fn step(&mut self, role: &str, t: f64, dt: f64, then: Then) -> Result<(), RunError> {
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
    fn send_all_held(&mut self) -> Result<(), RunError> {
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
    fn send_held(
        &mut self,
        role: &str,
        last: Option<(Call, f64)>,
    ) -> Result<Vec<ReplyData>, RunError> {
        let held = self.queued.remove(role).unwrap_or_default();
        let thens: Vec<Then> = held.iter().map(|q| q.then).collect();
        let mut calls: Vec<(Call, f64)> = held.into_iter().map(|q| (q.call, q.sim_time)).collect();
        let has_last = last.is_some();
        calls.extend(last);
        if self.unresponsive.contains(role) {
            return Err(RunError::Setup(format!(
                "`{role}` did not answer its last call: not called again"
            )));
        }
        let peer = self
            .peers
            .get_mut(role)
            .ok_or_else(|| RunError::Setup(format!("no component for role `{role}`")))?;
        let recorder = &mut self.recorder;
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
    fn after(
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
            (_, Ok(other)) => Err(RunError::Contract(format!(
                "{role} answered do_step with {other:?}"
            ))),
        }
    }

    /// One call in its own message.
    fn call_alone(&mut self, role: &str, call: Call) -> Result<ReplyData, RunError> {
        let sim_time = self.sim_time;
        if self.unresponsive.contains(role) {
            return Err(RunError::Setup(format!(
                "`{role}` did not answer its last call: not called again"
            )));
        }
        let peer = self
            .peers
            .get_mut(role)
            .ok_or_else(|| RunError::Setup(format!("no component for role `{role}`")))?;
        let recorder = &mut self.recorder;
        let reply = peer
            .proxy
            .call(call, sim_time, &mut |t: Traffic<'_>| recorder.record(&t))
            .map_err(RunError::Bus);
        if let Err(e) = &reply {
            self.note_failure(e);
        }
        reply
    }

    fn get(&mut self, role: &str, names: &[&str]) -> Result<BTreeMap<String, Value>, RunError> {
        self.get_ahead(role, names, &[])
    }

    /// `names` of `role`, taken from what was fetched ahead where it can be; the variables
    /// of `ahead` are fetched in the same call, for a later [`Self::get`].
    fn get_ahead(
        &mut self,
        role: &str,
        names: &[&str],
        ahead: &[&str],
    ) -> Result<BTreeMap<String, Value>, RunError> {
        let mut out = BTreeMap::new();
        let mut fetch: Vec<String> = Vec::new();
        let mut held = self.prefetched.remove(role).unwrap_or_default();
        for n in names {
            match held.remove(*n) {
                Some(v) => {
                    out.insert(n.to_string(), v);
                }
                None => fetch.push(n.to_string()),
            }
        }
        // Asked now and wanted again later: kept as well.
        let again: Vec<&str> = ahead
            .iter()
            .copied()
            .filter(|a| names.contains(a))
            .collect();
        let ahead: Vec<String> = ahead
            .iter()
            .filter(|a| !names.contains(a) && !held.contains_key(**a))
            .map(|a| a.to_string())
            .collect();
        if !fetch.is_empty() || !ahead.is_empty() {
            fetch.extend(ahead.iter().cloned());
            let values = match self.call(role, Call::Get { names: fetch })? {
                ReplyData::Values { values } => values,
                other => {
                    return Err(RunError::Contract(format!(
                        "`{role}` answered get with {other:?}"
                    )))
                }
            };
            for (k, v) in values {
                if ahead.contains(&k) {
                    held.insert(k, v);
                } else {
                    out.insert(k, v);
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

    fn has(&self, role: &str, var: &str) -> bool {
        self.peers
            .get(role)
            .is_some_and(|p| p.info.variable(var).is_some())
    }

    /// Move the data of one phase of the loop, in the case's order. Consecutive transfers
    /// from one role are fetched in one `get`, and those to one role set in one `set`. The
    /// first `get` from a role also fetches that role's variables in `ahead`.
    fn transfer(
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

    /// The whole run: initialisation, the staggered loop, and the end.
    pub fn run(&mut self) -> Result<(), RunError> {
        // From here a signal finishes the current step and the outputs are written.
        crate::signals::loop_started();
        let case = self.case;
        let start = case.case.start_time;
        let stop = case.case.end_time;
        let roles: Vec<&'static str> = self.peers.keys().copied().collect();
        let opts = self.opts;
        let resume = opts.resume.as_deref();
        for role in roles.iter().filter(|_| resume.is_none()) {
            let params = case.params(role);
            self.call(role, Call::Instantiate { params })?;
        }
        for role in roles.iter().filter(|_| resume.is_none()) {
            self.call(
                role,
                Call::EnterInitialization {
                    start_time: start,
                    stop_time: stop,
                },
            )?;
        }
        let connections = case.connections();
        let before_fluid: Vec<Connection> = connections
            .iter()
            .filter(|c| c.phase == Phase::BeforeFluid)
            .cloned()
            .collect();
        let before_solid: Vec<Connection> = connections
            .iter()
            .filter(|c| c.phase == Phase::BeforeSolid)
            .cloned()
            .collect();
        let has_solid = self.peers.contains_key(SOLID);
        // What a row reads of the fluid is fetched with the loop's last fluid `get` before
        // it (the fluid does not step in between), and what the next step's first phase
        // reads of a role with the row's `get` of it.
        let row_ahead: BTreeMap<&str, Vec<&str>> =
            BTreeMap::from([(FLUID, self.row_variables(FLUID))]);
        let mut next_ahead: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
        for c in &before_fluid {
            if let Ok(((role, var), _)) = c.endpoints() {
                let vars = next_ahead.entry(role).or_default();
                if !vars.contains(&var) {
                    vars.push(var);
                }
            }
        }

        let none = BTreeMap::new();
        let ratio = case.coupling.ratio;
        let dt_s = case.coupling.solid_dt;
        let dt_f = dt_s / ratio as f64;
        let n_steps = ((stop - start) / dt_s - 1e-9).ceil().max(1.0) as u64;
        let progress = crate::progress::Progress::new(self.opts.progress, start, stop);
        let frame_every = case.output.foxglove_every_s;
        // Within this of a frame time, a coupling step's end counts as reaching it.
        let frame_slack = 1e-6 * dt_s;
        let first_step = match resume {
            Some(cp) => self.restore(cp)?,
            None => {
                // The solid's initial state (at rest under gravity) first; its shape then
                // gives the fluid its porosity before the fluid fixes its initial water
                // volume.
                if has_solid {
                    self.call(SOLID, Call::ExitInitialization)?;
                }
                self.transfer(&before_fluid, &none)?;
                for role in roles.iter().filter(|r| **r != SOLID) {
                    self.call(role, Call::ExitInitialization)?;
                }
                self.frame_due = true;
                self.record_row(start, &next_ahead)?;
                self.send_all_held()?;
                self.next_frame_time = start + frame_every;
                self.recorder.flush()?;
                0
            }
        };

        self.round_trips_before_loop = self.round_trips();
        for k in first_step..n_steps {
            if self.opts.interrupted.load(Ordering::SeqCst) {
                return Err(RunError::Interrupted(self.sim_time));
            }
            let t0 = start + k as f64 * dt_s;
            let t1 = start + (k + 1) as f64 * dt_s;
            self.frame_due = frame_every <= 0.0 || t1 >= self.next_frame_time - frame_slack;
            if k > 0 {
                self.transfer(&before_fluid, &none)?;
            }
            // R fluid steps, counted: the solid may step only after exactly R.
            let mut fluid_steps_since_solid = 0u32;
            for j in 0..ratio {
                let t = t0 + j as f64 * dt_f;
                self.sim_time = t;
                self.step(FLUID, t, dt_f, Then::FluidStep)?;
                fluid_steps_since_solid += 1;
            }
            self.sim_time = t1;
            if has_solid {
                if fluid_steps_since_solid != ratio {
                    return Err(RunError::Contract(format!(
                        "the solid would step after {fluid_steps_since_solid} fluid steps instead of {ratio}"
                    )));
                }
                self.transfer(&before_solid, &row_ahead)?;
                self.sim_time = t0;
                self.step(SOLID, t0, dt_s, Then::SolidStep { t0 })?;
                self.sim_time = t1;
            }
            self.record_row(t1, &next_ahead)?;
            // Whatever a row did not ask for is sent now: no call outlives its step.
            self.send_all_held()?;
            self.loop_steps += 1;
            if self.frame_due && frame_every > 0.0 {
                while self.next_frame_time <= t1 + frame_slack {
                    self.next_frame_time += frame_every;
                }
            }
            self.recorder.flush()?;
            progress.update(t1, &self.report);
            if case.steady.enabled && self.report.is_steady(&case.steady, t1 - start) {
                self.report.steady = true;
                break;
            }
            if t1 >= self.next_checkpoint_time - frame_slack && k + 1 < n_steps {
                self.save_checkpoint(k + 1, t1, frame_slack)?;
            }
        }
        progress.finish(self.sim_time);
        Ok(())
    }

    /// The quantities of `role` that a row of the time series reads (those it has).
    fn row_variables(&self, role: &str) -> Vec<&'static str> {
        let vars: &[&'static str] = match role {
            FLUID => &[
                fluid::SENSOR_HEADS,
                fluid::INFLOW_VOLUME,
                fluid::OUTFLOW_VOLUME,
                fluid::STORED_VOLUME,
                fluid::WATER_BALANCE_ERROR,
            ],
            SOLID => &[
                solid::ADVANCE_OF_FAILURE,
                solid::KINETIC_ENERGY,
                solid::FAILED_ANYWHERE,
                solid::FAILURE_DEPTH,
                solid::FAILED_AREA,
                solid::TOE_ADVANCE,
                solid::FAILED_NODES,
                solid::FALLBACKS,
                solid::ANSWERED_BY,
            ],
            _ => &[],
        };
        vars.iter().copied().filter(|v| self.has(role, v)).collect()
    }

    /// Read what is reported and append a row to the time series (and derived channels);
    /// `ahead` is fetched along for the next phase.
    fn record_row(&mut self, t: f64, ahead: &BTreeMap<&str, Vec<&str>>) -> Result<(), RunError> {
        let mut row = Row {
            time: t,
            ..Default::default()
        };
        let frame = self.frame_due;
        let no_ahead = Vec::new();
        let mut names = self.row_variables(FLUID);
        names.extend(self.frame_names(FLUID, &foxglove::FLUID_VARIABLES, frame));
        let mut frame_fluid = BTreeMap::new();
        if !names.is_empty() {
            let fluid_ahead = ahead.get(FLUID).unwrap_or(&no_ahead);
            let mut v = self.get_ahead(FLUID, &names, fluid_ahead)?;
            row.heads = v
                .get(fluid::SENSOR_HEADS)
                .and_then(|v| v.as_field())
                .map(|f| f.data.clone());
            row.inflow = v.get(fluid::INFLOW_VOLUME).and_then(Value::as_f64);
            row.outflow = v.get(fluid::OUTFLOW_VOLUME).and_then(Value::as_f64);
            row.stored = v.get(fluid::STORED_VOLUME).and_then(Value::as_f64);
            row.balance_error = v.get(fluid::WATER_BALANCE_ERROR).and_then(Value::as_f64);
            if frame {
                frame_fluid = self.frame_values(FLUID, &foxglove::FLUID_VARIABLES, &mut v);
            }
        }
        let mut names = self.row_variables(SOLID);
        names.extend(self.frame_names(SOLID, self.solid_frame_variables, frame));
        let mut frame_solid = BTreeMap::new();
        if !names.is_empty() {
            let solid_ahead = ahead.get(SOLID).unwrap_or(&no_ahead);
            let mut v = self.get_ahead(SOLID, &names, solid_ahead)?;
            row.advance_of_failure = v.get(solid::ADVANCE_OF_FAILURE).and_then(Value::as_f64);
            row.kinetic_energy = v.get(solid::KINETIC_ENERGY).and_then(Value::as_f64);
            row.failed_anywhere = v.get(solid::FAILED_ANYWHERE).and_then(Value::as_f64);
            row.failure_depth = v.get(solid::FAILURE_DEPTH).and_then(Value::as_f64);
            row.failed_area = v.get(solid::FAILED_AREA).and_then(Value::as_f64);
            row.toe_advance = v.get(solid::TOE_ADVANCE).and_then(Value::as_f64);
            row.failed_nodes = v.get(solid::FAILED_NODES).and_then(Value::as_f64);
            if let Some(f) = v.get(solid::FALLBACKS).and_then(Value::as_f64) {
                self.report.solid_fallbacks += f as u64;
            }
            let answered_by = v.get(solid::ANSWERED_BY).and_then(Value::as_f64);
            if let Some(name) = answered_by.and_then(|a| {
                // -1: no step yet (the initial row) or no nonlinear solve (the rigid body).
                (a >= 0.0)
                    .then(|| solid::ANSWER_NAMES.get(a as usize))
                    .flatten()
            }) {
                *self
                    .report
                    .solid_answers
                    .entry(name.to_string())
                    .or_default() += 1;
            }
            if frame {
                frame_solid = self.frame_values(SOLID, self.solid_frame_variables, &mut v);
            }
        }
        let json = row.to_json(&self.report.sensor_names);
        self.recorder.json(
            "/report/timeseries",
            "dam.Timeseries",
            &self.timeseries_schema,
            bus::now_ns(),
            &json,
        );
        if frame {
            if let Some(maps) = &mut self.maps {
                maps.frame(t, &frame_fluid, &frame_solid, row.advance_of_failure);
            }
            self.write_frame(t, frame_fluid, frame_solid);
        }
        self.last_row_was_frame = frame;
        {
            use std::io::Write;
            let f = &mut self.csv;
            let written = (if self.report.rows.is_empty() {
                writeln!(f, "{}", crate::timeseries::csv_header(&self.report))
            } else {
                Ok(())
            })
            .and_then(|_| writeln!(f, "{}", crate::timeseries::csv_line(&self.report, &row)))
            .and_then(|_| f.flush());
            written.map_err(|e| RunError::Setup(format!("writing timeseries.csv: {e}")))?;
        }
        self.report.push(row);
        Ok(())
    }

    /// Fields at the end of the run, for VTK and plots.
    pub fn final_fields(&mut self, role: &str, names: &[&str]) -> BTreeMap<String, Value> {
        let names: Vec<&str> = names
            .iter()
            .copied()
            .filter(|v| self.has(role, v))
            .collect();
        if names.is_empty() {
            return BTreeMap::new();
        }
        self.get(role, &names).unwrap_or_default()
    }

    /// Terminate every component that still answers, finish the log.
    pub fn shutdown(mut self) -> Result<(), RunError> {
        let roles: Vec<&'static str> = self.peers.keys().copied().collect();
        for role in roles {
            if self.unresponsive.contains(role) {
                // Stopped or hung: a terminate would wait its timeout too.
                if let Some(c) = self.peers.get(role).and_then(|p| p.child.as_ref()) {
                    c.kill();
                }
                continue;
            }
            let alive = self
                .peers
                .get(role)
                .and_then(|p| p.child.as_ref())
                .map(|c| c.death().is_none());
            if alive != Some(false) {
                if let Some(p) = self.peers.get_mut(role) {
                    p.proxy.timeout = Duration::from_secs(5);
                }
                let _ = self.call(role, Call::Terminate);
            }
        }
        for p in self.peers.values() {
            if let Some(c) = &p.child {
                c.finish(Duration::from_secs(3));
            }
        }
        if let Some(maps) = self.maps.take() {
            if let Err(e) = maps.finish() {
                tracing::warn!("the failure maps: {e}");
            }
        }
        self.recorder.finish()?;
        Ok(())
    }
}

/// Everything a `run` writes, whatever happens: the summary above all.
pub fn run_case(case: &Case, opts: &RunOptions) -> Summary {
    let wall = Instant::now();
    let report = Report::new(case);
    let mut summary = Summary::new(case);
    let mut round_trips_per_step = None;
    // The error carries the report gathered so far: a failed run still writes it.
    #[allow(clippy::result_large_err)]
    let result = (|| -> Result<Report, (RunError, Option<Report>)> {
        let mut master = Master::start(case, opts, report).map_err(|e| (e, None))?;
        summary.run_id = master.run_id().to_string();
        summary.components = master
            .components()
            .into_iter()
            .map(|(r, i)| (r, i.name))
            .collect();
        let outcome = master.run();
        if let Err(e) = &outcome {
            master.note_failure(e);
            master.drop_held();
        }
        round_trips_per_step = master.round_trips_per_coupling_step();
        let mesh = if case.dimension() == 3 {
            solid::TETRAHEDRA
        } else {
            solid::TRIANGLES
        };
        let fields = EndFields {
            grid: case.grid2(),
            grid3: case.grid3(),
            fluid: master.final_fields(
                FLUID,
                &[
                    fluid::PRESSURE,
                    fluid::VELOCITY,
                    fluid::WET_FRACTION,
                    fluid::POROSITY,
                ],
            ),
            solid: master.final_fields(
                SOLID,
                &[
                    solid::NODES,
                    mesh,
                    solid::DISPLACEMENT,
                    solid::VELOCITY,
                    solid::EFFECTIVE_PRESSURE,
                    solid::APPARENT_VISCOSITY,
                    solid::YIELDED,
                ],
            ),
        };
        master.write_final_frame(&fields);
        master.report.end_fields = Some(fields);
        master.report.call_stats = master.call_stats();
        let report = std::mem::replace(&mut master.report, Report::new(case));
        let shut = master.shutdown();
        match (outcome, shut) {
            (Ok(()), Ok(())) => Ok(report),
            (Err(e), _) | (Ok(()), Err(e)) => Err((e, Some(report))),
        }
    })();
    match result {
        Ok(report) => {
            summary.complete(report);
            // Nothing left to resume.
            crate::checkpoint::remove(&opts.out_dir);
        }
        Err((e, report)) => {
            summary.fail(e.to_string(), e.role(), report);
            if matches!(e, RunError::Interrupted(_)) {
                summary.status = "interrupted".into();
            }
        }
    }
    // A component's log tail may carry its terminal colours: summary.json holds text.
    summary.error = summary.error.as_deref().map(crate::plain::plain_text);
    summary.wall_time_s =
        wall.elapsed().as_secs_f64() + opts.resume.as_ref().map_or(0.0, |c| c.wall_time_s);
    // The calls are this session's: their share is of this session's wall time.
    summary.bus.set_shares(wall.elapsed().as_secs_f64());
    summary.bus.round_trips_per_coupling_step = round_trips_per_step;
    summary
}
