//! The FMI master: starts the components, drives the staggered loop of docs/MODEL.md section 3,
//! records the traffic, and collects what is reported.

mod calls;
mod checkpoints;
mod frames;
mod probe;
mod rows;

use crate::case::{Case, Connection, Phase};
use crate::foxglove;
use crate::recorder::Recorder;
use crate::report::{EndFields, Report};
pub use crate::run_error::RunError;
pub use crate::session::{case_dir, open_run_session};
use crate::session::{start_components, Peer, Started};
use crate::summary::Summary;
use calls::{Queued, Then};
use schemas::roles::{FLUID, INFLOW, SOLID};
use schemas::vars::{fluid, solid};
use schemas::{Call, ComponentInfo, Value};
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
    /// `timeseries.csv`, appended and flushed each coupling step.
    csv: crate::timeseries::SeriesFile,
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
    /// The index fields last received from each role, by `role.variable`: while the role's
    /// fields read with it keep that mesh version, the index field is not asked for again
    /// (the mesh travels only when its version changes, schemas/WIRE.md "Values").
    meshes_received: BTreeMap<String, Value>,
    /// Coupling steps taken in this session, and the round trips at the loop's start.
    loop_steps: u64,
    round_trips_before_loop: u64,
}

impl<'c> Master<'c> {
    /// Open the bus, start or attach to every component, describe them.
    pub fn start(
        case: &'c Case,
        opts: &'c RunOptions,
        mut report: Report,
    ) -> Result<Self, RunError> {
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
        report.has_inflow = peers.contains_key(INFLOW);
        let csv_path = opts.out_dir.join("timeseries.csv");
        let csv = crate::timeseries::SeriesFile::create(&csv_path, &report)
            .map_err(|e| RunError::Setup(format!("{}: {e}", csv_path.display())))?;
        let failure_threshold = report.failure_threshold;
        let timeseries_schema =
            foxglove::timeseries_schema(&report.sensor_names, report.has_inflow);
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
            meshes_received: BTreeMap::new(),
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
        let has_inflow = self.peers.contains_key(INFLOW);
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
                // The inflow's discharge at the start, likewise, before the fluid's first
                // step takes it.
                if has_inflow {
                    self.call(INFLOW, Call::ExitInitialization)?;
                }
                self.transfer(&before_fluid, &none)?;
                for role in roles.iter().filter(|r| **r != SOLID && **r != INFLOW) {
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
            // The inflow to the step's end: its discharge there feeds the next step.
            if has_inflow {
                self.sim_time = t0;
                self.step(INFLOW, t0, dt_s, Then::InflowStep)?;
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
