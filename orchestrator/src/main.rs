//! `orchestrator`: run a case, inspect or replay a log, or serve a component.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use orchestrator::runner::{self, Finished, RunSettings};
use orchestrator::{inspect, replay, study, table};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Exit status of an `export` of a truncated or damaged log: the frames it could read are
/// written, but not the whole run.
const PARTIAL_EXPORT_STATUS: u8 = 3;

/// The default laboratory case, run by `cargo run --release` with no argument.
const DEFAULT_CASE: &str = "cases/a2_1.toml";

#[derive(Parser)]
#[command(
    name = "orchestrator",
    version,
    about = "Rockfill-dam co-simulation: runs a case over zenoh, records, replays"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a case: start the components, drive the staggered loop, write the outputs.
    Run {
        /// The case file (TOML); with --resume, the checkpoint's own by default.
        #[arg(required_unless_present = "resume")]
        case: Option<PathBuf>,
        /// Output folder (default: out/<case name>). A folder holding a previous run's
        /// outputs is refused unless --overwrite.
        #[arg(long, conflicts_with = "resume")]
        out: Option<PathBuf>,
        /// Remove a previous run's outputs from the output folder first (run.mcap,
        /// summary.json, timeseries.csv, plots/, vtk/, logs/, checkpoint/); other files stay.
        #[arg(long, conflicts_with = "resume")]
        overwrite: bool,
        /// Continue the run in DIR from its last checkpoint (the case and build must be
        /// those that wrote it).
        #[arg(long, value_name = "DIR")]
        resume: Option<PathBuf>,
        /// Override a case key with a TOML value, e.g. --set coupling.ratio=5 --set solid.model='"pfem"'.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Also listen on this zenoh endpoint (to let components on another host attach).
        #[arg(long, value_name = "ENDPOINT")]
        listen: Vec<String>,
        /// Compression of the MCAP log chunks.
        #[arg(long, default_value = "zstd", value_parser = ["zstd", "none"])]
        log_compression: String,
        /// No progress display.
        #[arg(long)]
        quiet: bool,
    },
    /// Run a list of cases (default: every cases/*.toml) and print one table of the results;
    /// writes ROOT/table.csv and ROOT/table.md. Exits 1 if any case failed.
    Table {
        /// Case files, in the order of the table (default: every cases/*.toml, sorted).
        cases: Vec<PathBuf>,
        /// Output root: each case runs into ROOT/<case name>/.
        #[arg(long, value_name = "ROOT", default_value = "out")]
        out: PathBuf,
        /// Override a key of every case, e.g. --set case.end_time=20.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Build the table from the existing ROOT/<case name>/summary.json, without running.
        #[arg(long, conflicts_with = "keep_completed")]
        from_existing: bool,
        /// Keep each case whose ROOT/<case name>/ holds a completed run and run the others,
        /// so an interrupted table goes on where it stopped (delete a folder to run it again).
        #[arg(long)]
        keep_completed: bool,
        #[arg(long, default_value = "zstd", value_parser = ["zstd", "none"])]
        log_compression: String,
        /// No progress display inside each run (the line per case stays).
        #[arg(long)]
        quiet: bool,
    },
    /// Run one case for each value of one parameter; writes study.csv, study.md, study.svg
    /// into ROOT/study_<case>_<param>/. Exits 1 if any run failed.
    Study {
        case: PathBuf,
        /// porosity, d50, phi, m, resolution (cell size in m), or a dotted case key.
        #[arg(long, value_name = "NAME")]
        param: String,
        /// The values, comma-separated, e.g. --values 0.38,0.41,0.44.
        #[arg(long, value_name = "V1,V2,...")]
        values: String,
        #[arg(long, value_name = "ROOT", default_value = "out")]
        out: PathBuf,
        /// Override a key of the case for every run (before the parameter's keys).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Make study.csv, study.md and study.svg from the runs' existing summary.json,
        /// without running.
        #[arg(long, conflicts_with = "keep_completed")]
        from_existing: bool,
        /// Keep each run whose folder holds a completed run and run the others, so an
        /// interrupted study goes on where it stopped (delete a folder to run it again).
        #[arg(long)]
        keep_completed: bool,
        #[arg(long, default_value = "zstd", value_parser = ["zstd", "none"])]
        log_compression: String,
        /// No progress display inside each run (the line per run stays).
        #[arg(long)]
        quiet: bool,
    },
    /// What a log holds: components, channels, counts, steps, ratio, time span.
    Inspect {
        log: PathBuf,
        /// Print a JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Drive a fresh component with the calls recorded for ROLE and compare its replies.
    Replay {
        log: PathBuf,
        #[arg(long)]
        role: String,
        /// The command that starts the component (default: the role's own binary).
        #[arg(long = "with", value_name = "COMMAND")]
        with: Option<String>,
        /// Relative difference accepted as equal.
        #[arg(long, default_value_t = 0.0)]
        tolerance: f64,
        /// Absolute difference accepted as equal.
        #[arg(long, default_value_t = 0.0)]
        abs_tolerance: f64,
        /// Print the comparison as JSON.
        #[arg(long)]
        json: bool,
    },
    /// The fields of a run as a VTK time series for ParaView (fluid.pvd, solid.pvd and a file
    /// per frame), from the log alone. Exits 2 for a file that is not a log of this project,
    /// 3 for a truncated or damaged log (the frames before the cut are written).
    Export {
        log: PathBuf,
        /// Output folder of the VTK files.
        #[arg(long, value_name = "DIR")]
        vtk: PathBuf,
        /// Simulated time between two frames [s] (0: every coupling step).
        #[arg(long, value_name = "S", default_value_t = 0.5)]
        every: f64,
    },
    /// Write ROLE.fmu: a built-in component (fluid, solid, mapper) as an FMI 3.0
    /// Co-Simulation FMU for the case's parameters, to run in another tool (docs/FMI.md).
    Fmu {
        role: String,
        /// The case whose parameters the FMU carries (its arrays have the case's sizes).
        #[arg(long, default_value = DEFAULT_CASE)]
        case: PathBuf,
        /// Override a case key with a TOML value, as for `run`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Output folder of ROLE.fmu.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Serve an FMU as a role on the bus (what `[components.ROLE] fmu` starts).
    #[command(name = "fmu-host", hide = true)]
    FmuHost {
        fmu: PathBuf,
        /// ROLE_VARIABLE=FMU_VARIABLE, where the names differ.
        #[arg(long = "map")]
        map: Vec<String>,
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Make the TLS certificates of a run across hosts in DIR: a CA and one certificate
    /// and key per side (ca.pem, orchestrator.pem/.key, component.pem/.key).
    Certs {
        dir: PathBuf,
        /// A name or address a side is reached at (repeatable; localhost is always in).
        #[arg(long = "host", value_name = "HOST")]
        hosts: Vec<String>,
    },
    /// Serve one of the built-in components (what the orchestrator starts when the sibling
    /// binary is missing): `orchestrator component fluid --run RUN --connect EP`.
    #[command(hide = true)]
    Component {
        role: String,
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

fn main() -> ExitCode {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(schemas::bus::QUIET_LOG_FILTER));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_writer(std::io::stderr)
        .try_init();
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn dispatch(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        None => {
            let path = default_case()?;
            run(
                &path,
                None,
                &[],
                &[],
                "zstd",
                false,
                Mode::Fresh { overwrite: false },
            )
        }
        Some(Command::Run {
            case,
            out,
            overwrite,
            resume,
            set,
            listen,
            log_compression,
            quiet,
        }) => match resume {
            Some(dir) => {
                // The case file and overrides the checkpoint was written with, unless given;
                // a --set given now comes after them, so that a change it makes is named
                // by the check of the case against the checkpoint (never ignored).
                let (case, set) = match case {
                    Some(case) => (case, set),
                    None => {
                        let cp = orchestrator::checkpoint::Checkpoint::load(&dir)?;
                        let mut all = cp.overrides;
                        all.extend(set);
                        (cp.case_path, all)
                    }
                };
                run(
                    &case,
                    Some(dir),
                    &set,
                    &listen,
                    &log_compression,
                    quiet,
                    Mode::Resume,
                )
            }
            None => match case {
                Some(case) => run(
                    &case,
                    out,
                    &set,
                    &listen,
                    &log_compression,
                    quiet,
                    Mode::Fresh { overwrite },
                ),
                None => bail!("give a case file, or --resume DIR"),
            },
        },
        Some(Command::Table {
            cases,
            out,
            set,
            from_existing,
            keep_completed,
            log_compression,
            quiet,
        }) => {
            let settings = settings(&set, &[], &log_compression, quiet);
            let existing = existing_runs(from_existing, keep_completed);
            table_command(cases, &out, &settings, existing)
        }
        Some(Command::Study {
            case,
            param,
            values,
            out,
            set,
            from_existing,
            keep_completed,
            log_compression,
            quiet,
        }) => {
            let settings = settings(&set, &[], &log_compression, quiet);
            let existing = existing_runs(from_existing, keep_completed);
            study_command(&case, &param, &values, &out, &settings, existing)
        }
        Some(Command::Inspect { log, json }) => {
            let i = inspect::inspect(&log).map_err(anyhow::Error::msg)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&i)?);
            } else {
                inspect::print_human(&i);
            }
            Ok(ExitCode::SUCCESS)
        }
        Some(Command::Replay {
            log,
            role,
            with,
            tolerance,
            abs_tolerance,
            json,
        }) => {
            // A fresh private folder (unpredictable name, 0700) for the component's own log:
            // kept when the replay fails or the replies differ (and named), removed
            // otherwise. Nothing in it is opened that this process did not create.
            let dir = tempfile::Builder::new()
                .prefix("dam-replay-")
                .tempdir()
                .context("creating the replay's temporary folder")?;
            let keep_log = |dir: tempfile::TempDir| {
                eprintln!("the component's log is in {}", dir.keep().display())
            };
            let r = match replay::replay(&log, &role, with.as_deref(), dir.path()) {
                Ok(r) => r,
                Err(e) => {
                    keep_log(dir);
                    return Err(anyhow::Error::msg(e))
                        .with_context(|| format!("replaying {} for role `{role}`", log.display()));
                }
            };
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                replay::print_report(&r);
            }
            let ok = r.within(tolerance, abs_tolerance);
            println!(
                "{}",
                match (ok, r.truncated.is_some()) {
                    (true, false) => "replies match",
                    (true, true) => "replies match as far as the truncated log reaches",
                    (false, _) => "replies differ",
                }
            );
            if ok {
                // Dropping the folder removes it (best effort).
                drop(dir);
            } else {
                keep_log(dir);
            }
            Ok(if ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Some(Command::Export { log, vtk, every }) => {
            if !(every.is_finite() && every >= 0.0) {
                bail!("--every {every}: must be a number of seconds >= 0");
            }
            let done = orchestrator::export::export_vtk(&log, &vtk, every)
                .with_context(|| format!("exporting {}", log.display()))?;
            eprintln!(
                "{} fluid and {} solid frames in {}",
                done.fluid.len(),
                done.solid.len(),
                vtk.display()
            );
            match &done.truncated {
                None => Ok(ExitCode::SUCCESS),
                Some(why) => {
                    // Partial: the frames before the cut are written, and the status says so.
                    eprintln!(
                        "partial export: {why}; the frames are those before the cut (exit status {PARTIAL_EXPORT_STATUS})"
                    );
                    Ok(ExitCode::from(PARTIAL_EXPORT_STATUS))
                }
            }
        }
        Some(Command::Component { role, args }) => Ok(serve_builtin(&role, args)),
        Some(Command::Fmu {
            role,
            case,
            set,
            out,
        }) => export_fmu(&role, &case, &set, &out),
        Some(Command::FmuHost { fmu, map, args }) => Ok(serve_fmu(&fmu, &map, args)),
        Some(Command::Certs { dir, hosts }) => {
            for f in orchestrator::certs::make(&dir, &hosts)? {
                println!("{}", f.display());
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// `cases/` here, or beside the workspace (as for the default case).
fn cases_dir() -> PathBuf {
    let here = PathBuf::from("cases");
    if here.is_dir() {
        return here;
    }
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("cases")
}

/// What `table` and `study` do with the runs already in their folders.
fn existing_runs(from_existing: bool, keep_completed: bool) -> table::Existing {
    if from_existing {
        table::Existing::Read
    } else if keep_completed {
        table::Existing::KeepCompleted
    } else {
        table::Existing::Rerun
    }
}

fn table_command(
    cases: Vec<PathBuf>,
    root: &Path,
    settings: &RunSettings,
    existing: table::Existing,
) -> Result<ExitCode> {
    let paths = if cases.is_empty() {
        table::case_files_in(&cases_dir())?
    } else {
        cases
    };
    let rows = table::run_cases(&paths, root, settings, existing);
    let t = table::runs_table(&rows, None);
    print!("{}", table::render_text(&t));
    table::write_table(root, "table", &t)?;
    eprintln!(
        "table: {} and {}",
        root.join("table.csv").display(),
        root.join("table.md").display()
    );
    let failed = rows.iter().filter(|r| !r.completed()).count();
    if failed > 0 {
        eprintln!("{failed} of {} cases did not complete", rows.len());
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

fn study_command(
    path: &Path,
    param: &str,
    values: &str,
    root: &Path,
    settings: &RunSettings,
    existing: table::Existing,
) -> Result<ExitCode> {
    let param = study::Parameter::parse(param)?;
    let values = study::split_values(values)?;
    let (dir, runs) = study::plan(path, &param, &values, &settings.overrides, root)?;
    let to_run = |r: &study::StudyRun| match existing {
        table::Existing::Rerun => true,
        table::Existing::Read => false,
        table::Existing::KeepCompleted => !table::holds_completed_run(&r.out_dir),
    };
    if runs.iter().any(to_run) {
        study::check_components(path, &param, &runs)?;
    }
    let label = param.label();
    let n = runs.len();
    let mut rows = Vec::new();
    let case_name = runs
        .first()
        .map(|r| r.case.case.name.clone())
        .unwrap_or_default();
    for (i, run) in runs.into_iter().enumerate() {
        let facts = table::CaseFacts::of(&run.case);
        if settings.interrupted.load(Ordering::SeqCst) {
            rows.push(table::RunRow::without_result(
                &facts,
                "failed",
                "not run: interrupted by the user".into(),
            ));
            continue;
        }
        let keep = !to_run(&run);
        eprintln!(
            "[{}/{n}] {label} = {}: {}--set {} -> {}",
            i + 1,
            run.value,
            match (keep, existing) {
                (false, _) => "",
                (true, table::Existing::Read) => "reading ",
                (true, _) => "keeping the completed run of ",
            },
            run.sets.join(" --set "),
            run.out_dir.display()
        );
        let row = if keep {
            table::row_from_summary_file(&facts, &run.out_dir.join("summary.json"))
        } else {
            // The run's checkpoint names the study's own --sets too, so that `run --resume`
            // of its folder loads the same case.
            let mut run_settings = settings.clone();
            run_settings.overrides.extend(run.sets.iter().cloned());
            match runner::run_loaded_case(run.case, path, run.out_dir.clone(), &run_settings) {
                Ok(done) => {
                    table::row_from_summary_file(&facts, &done.out_dir.join("summary.json"))
                }
                Err(e) => table::RunRow::without_result(&facts, "failed", e.to_string()),
            }
        };
        eprintln!(
            "[{}/{n}] {label} = {}: {}",
            i + 1,
            run.value,
            table::row_line(&row)
        );
        rows.push(row);
    }
    let t = table::runs_table(&rows, Some((label.as_str(), values.as_slice())));
    print!("{}", table::render_text(&t));
    table::write_table(&dir, "study", &t)?;
    study::write_plot(&dir.join("study.svg"), &case_name, &label, &values, &rows)?;
    eprintln!("study: {}/study.csv, study.md, study.svg", dir.display());
    let failed = rows.iter().filter(|r| !r.completed()).count();
    if failed > 0 {
        eprintln!("{failed} of {} runs did not complete", rows.len());
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

fn default_case() -> Result<PathBuf> {
    let here = PathBuf::from(DEFAULT_CASE);
    if here.is_file() {
        return Ok(here);
    }
    let beside = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(DEFAULT_CASE);
    if beside.is_file() {
        return Ok(beside);
    }
    bail!("the default case {DEFAULT_CASE} is not found; give one: orchestrator run CASE.toml")
}

/// The interruption flag shared by every run of this process: the first Ctrl-C, SIGTERM or
/// SIGHUP stops after the current coupling step (the outputs are still written, status
/// "interrupted"), the second at once.
fn interrupt_flag() -> Arc<AtomicBool> {
    orchestrator::signals::interrupt_flag()
}

/// The settings of `run`, `table` and `study` from their shared options.
fn settings(set: &[String], listen: &[String], log_compression: &str, quiet: bool) -> RunSettings {
    RunSettings {
        overrides: set.to_vec(),
        listen: listen.to_vec(),
        compression: compression(log_compression),
        quiet,
        interrupted: interrupt_flag(),
        resume: false,
        // `table` and `study` own their ROOT/<case name>/ folders: each run replaces the
        // outputs of the last one there.
        overwrite: true,
    }
}

/// A fresh run (replacing a previous run's outputs only with `overwrite`), or a resumed one.
enum Mode {
    Fresh { overwrite: bool },
    Resume,
}

fn compression(name: &str) -> Option<mcap::Compression> {
    match name {
        "none" => None,
        _ => Some(mcap::Compression::Zstd),
    }
}

fn run(
    path: &Path,
    out: Option<PathBuf>,
    set: &[String],
    listen: &[String],
    log_compression: &str,
    quiet: bool,
    mode: Mode,
) -> Result<ExitCode> {
    let (resume, overwrite) = match mode {
        Mode::Fresh { overwrite } => (false, overwrite),
        Mode::Resume => (true, false),
    };
    let settings = RunSettings {
        resume,
        overwrite,
        ..settings(set, listen, log_compression, quiet)
    };
    let Finished {
        out_dir, summary, ..
    } = runner::run_case_file(path, out.as_deref(), &settings)?;
    if summary.status == "completed" {
        eprintln!(
            "completed at t = {:.3} s{} in {:.1} s; outputs in {}",
            summary.sim_time_s,
            if summary.steady {
                " (steady state)"
            } else {
                ""
            },
            summary.wall_time_s,
            out_dir.display()
        );
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "failed{}: {}\noutputs so far in {}",
            summary
                .failed_role
                .as_ref()
                .map(|r| format!(" ({r})"))
                .unwrap_or_default(),
            summary.error.as_deref().unwrap_or("unknown error"),
            out_dir.display()
        );
        Ok(ExitCode::from(1))
    }
}

#[cfg(feature = "builtin")]
fn export_fmu(role: &str, case: &Path, set: &[String], out: &Path) -> Result<ExitCode> {
    let path = orchestrator::fmu::export(role, case, set, out)?;
    println!("{}", path.display());
    Ok(ExitCode::SUCCESS)
}

#[cfg(not(feature = "builtin"))]
fn export_fmu(_role: &str, _case: &Path, _set: &[String], _out: &Path) -> Result<ExitCode> {
    bail!("this orchestrator was built without its models (no feature `builtin`): it cannot write an FMU")
}

#[cfg(feature = "builtin")]
fn serve_fmu(fmu: &Path, map: &[String], args: Vec<String>) -> ExitCode {
    orchestrator::fmu::serve(fmu, map, args)
}

#[cfg(not(feature = "builtin"))]
fn serve_fmu(fmu: &Path, _map: &[String], _args: Vec<String>) -> ExitCode {
    eprintln!(
        "{}: this orchestrator was built without feature `builtin`, which hosts FMUs",
        fmu.display()
    );
    ExitCode::from(2)
}

#[cfg(feature = "builtin")]
fn serve_builtin(role: &str, args: Vec<String>) -> ExitCode {
    use schemas::bus::component_main_with_args as serve;
    use schemas::roles::{FLUID, MAPPER, SOLID};
    match role {
        FLUID => serve(FLUID, fluid_node::FluidModel::new, args),
        SOLID => serve(SOLID, solid_node::SolidModel::new, args),
        MAPPER => serve(MAPPER, mapper_node::Mapper::new, args),
        _ => {
            eprintln!(
                "`{role}`: no built-in component of this name (roles: {})",
                schemas::roles::ALL.join(", ")
            );
            ExitCode::from(2)
        }
    }
}

/// Built without the solvers (`--no-default-features`): every role needs a command.
#[cfg(not(feature = "builtin"))]
fn serve_builtin(role: &str, _args: Vec<String>) -> ExitCode {
    eprintln!(
        "`{role}`: this orchestrator was built without the built-in components (cargo \
         feature `builtin`); name the role's program in `[components.{role}] command`"
    );
    ExitCode::from(2)
}
