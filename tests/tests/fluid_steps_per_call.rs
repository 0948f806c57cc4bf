//! `coupling.fluid_steps_per_call = R`: one fluid `do_step(t0, dt_s)` per coupling step
//! instead of R of dt_f gives A2.1 the same outputs byte for byte, with 9 fewer fluid calls
//! per coupling step (R = 10); the log replays; bad values are refused naming the key.

mod common;
use common::*;
use std::path::Path;

/// A2.1 to t = 3 s (30 coupling steps), into `out`, with the overrides `set`.
fn a2_1(out: &Path, set: &[&str]) -> std::process::Output {
    let case = workspace_root().join("cases/a2_1.toml");
    let mut args = vec![
        "run".to_string(),
        case.display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--quiet".into(),
        "--set".into(),
        "case.end_time=3.0".into(),
    ];
    for s in set {
        args.push("--set".into());
        args.push(s.to_string());
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    run_orchestrator(&args)
}

fn text(o: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn one_fluid_call_per_coupling_step_gives_the_same_run() {
    let dir = tempfile::tempdir().unwrap();
    let (separate, batched) = (dir.path().join("separate"), dir.path().join("batched"));
    let o = a2_1(&separate, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let o = a2_1(&batched, &["coupling.fluid_steps_per_call=10"]);
    assert!(o.status.success(), "{}", text(&o));

    let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).expect("timeseries.csv");
    let (a, b) = (csv(&separate), csv(&batched));
    assert_eq!(
        a.iter().filter(|&&c| c == b'\n').count(),
        32,
        "the header and the rows of t = 0 .. 3 s"
    );
    assert!(a == b, "timeseries.csv differs");

    let (sa, sb) = (summary(&separate), summary(&batched));
    assert_eq!(sa["status"], "completed");
    assert_eq!(sb["status"], "completed");
    // Every coupling count: R = 10 fluid steps of each of the 30 coupling steps, the
    // fluid's CFL sub-steps summed, the solid's steps.
    assert_eq!(sa["coupling"], sb["coupling"]);
    assert_eq!(sb["coupling"]["fluid_steps"], 300);
    assert_eq!(sb["coupling"]["solid_steps"], 30);
    assert!(sb["coupling"]["fluid_substeps"].as_u64().unwrap() >= 300);

    // The same calls but for 9 do_step per coupling step: the step count rides on the
    // get the solid's phase makes anyway.
    let calls = |s: &serde_json::Value| s["bus"]["roles"]["fluid"]["calls"].as_u64().unwrap();
    let (ca, cb) = (calls(&sa), calls(&sb));
    eprintln!("fluid calls: {ca} separate, {cb} batched");
    // 300 do_step and 72 other calls (per coupling step a set of porosity and a get;
    // describe, instantiate, the initialisation, the first row, the end's fields,
    // terminate), against 30 do_step and the same 72.
    assert_eq!((ca, cb), (372, 102));
    for role in ["solid", "mapper"] {
        assert_eq!(
            sa["bus"]["roles"][role]["calls"], sb["bus"]["roles"][role]["calls"],
            "{role}"
        );
    }

    // The batched log replays: the fresh fluid is instantiated with the recorded
    // parameters, `steps_per_call` among them.
    let log = batched.join("run.mcap");
    let o = run_orchestrator(&["replay", log.to_str().unwrap(), "--role", "fluid"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("replies match"), "{}", text(&o));
}

#[test]
fn bad_fluid_steps_per_call_is_refused_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    for v in ["5", "0", "-1", "2.5", "\"10\""] {
        let out = dir.path().join(format!("bad{}", v.len()));
        let o = a2_1(&out, &[&format!("coupling.fluid_steps_per_call={v}")]);
        assert_eq!(o.status.code(), Some(2), "{v}: {}", text(&o));
        assert!(
            text(&o).contains("coupling.fluid_steps_per_call"),
            "{v}: {}",
            text(&o)
        );
    }
    // With R = 5, 5 is the ratio, and 10 is no longer.
    let out = dir.path().join("ratio5");
    let o = a2_1(
        &out,
        &["coupling.ratio=5", "coupling.fluid_steps_per_call=10"],
    );
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("coupling.fluid_steps_per_call") && text(&o).contains("= 5"),
        "{}",
        text(&o)
    );
    // The fluid's own parameter is the orchestrator's to set.
    let out = dir.path().join("fluid_key");
    let o = a2_1(&out, &["fluid.steps_per_call=10"]);
    assert!(!o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("fluid.steps_per_call"), "{}", text(&o));
}

/// A fluid that cannot count its steps (here the ODE test component, which has no
/// `last_call_steps`) is refused before the first step, not run with the wrong steps.
#[test]
fn a_fluid_without_the_step_count_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case.toml");
    let ode = vec![ode_bin().display().to_string()];
    std::fs::write(&case, ode_case(10, 3, 4, 0.1, &ode, &ode, "")).unwrap();
    let out = dir.path().join("out");
    let o = run_orchestrator(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--set",
        "coupling.fluid_steps_per_call=4",
    ]);
    assert!(!o.status.success(), "{}", text(&o));
    let s = summary(&out);
    assert_eq!(s["status"], "failed");
    let e = s["error"].as_str().unwrap();
    assert!(
        e.contains("last_call_steps") && e.contains("coupling.fluid_steps_per_call"),
        "{e}"
    );
    assert_eq!(s["coupling"]["fluid_steps"], 0);
    // Without the option the same case runs.
    let out = dir.path().join("out1");
    let o = run_orchestrator(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
}

/// A run with the option resumes: its fluid is instantiated from the case's parameters
/// (`steps_per_call` among them) as at the start. A2.1 to 6 s with a checkpoint every
/// 0.2 s, killed (SIGKILL) after its first checkpoint and resumed, gives the
/// `timeseries.csv` of the same run made whole, byte for byte.
#[test]
fn a_run_with_the_option_resumes_to_the_same_series() {
    let dir = tempfile::tempdir().unwrap();
    let (cut, whole) = (dir.path().join("cut"), dir.path().join("whole"));
    let case = workspace_root().join("cases/a2_1.toml");
    let sets = [
        "case.end_time=6.0",
        "output.checkpoint_every_s=0.2",
        "coupling.fluid_steps_per_call=10",
    ];
    let o = a2_1(
        &whole,
        &["case.end_time=6.0", "coupling.fluid_steps_per_call=10"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let mut child = std::process::Command::new(orchestrator_bin())
        .args(["run", &case.display().to_string(), "--quiet", "--out"])
        .arg(&cut)
        .args(sets.iter().flat_map(|s| ["--set", s]))
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    loop {
        assert!(
            started.elapsed() < std::time::Duration::from_secs(300),
            "no checkpoint in time"
        );
        if orchestrator::checkpoint::Checkpoint::load(&cut).is_ok() {
            break;
        }
        if let Ok(Some(_)) = child.try_wait() {
            panic!("the run ended before it could be killed");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let o = std::process::Command::new(orchestrator_bin())
        .args(["run", "--quiet", "--resume"])
        .arg(&cut)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(summary(&cut)["status"], "completed");
    let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).expect("timeseries.csv");
    assert!(csv(&whole) == csv(&cut), "timeseries.csv differs");
}
