//! Shared helpers of the end-to-end tests: where the binaries are, case files for the
//! linear-ODE test components, and the exact discrete answer of the staggered loop.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The built `orchestrator` binary (built by `cargo build --release --workspace --bins`, which the
/// test script runs before the tests).
pub fn orchestrator_bin() -> PathBuf {
    let test_exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> -> target/<profile>/orchestrator
    let dir = test_exe
        .parent()
        .and_then(Path::parent)
        .expect("target dir");
    let bin = dir.join(format!("orchestrator{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.is_file(),
        "{} is missing: build the binaries first (cargo build --release --workspace --bins), as ./run-tests does",
        bin.display()
    );
    bin
}

pub fn ode_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_ode-component"))
}

/// The Python interpreter that has eclipse-zenoh, cbor2 and numpy: $DAM_PYTHON, or the
/// project's .venv made by ./run-tests.
pub fn python() -> PathBuf {
    if let Ok(p) = std::env::var("DAM_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = workspace_root().join(".venv/bin/python");
    assert!(
        venv.is_file(),
        "no Python with the component's packages: run ./run-tests (it makes .venv) or set DAM_PYTHON"
    );
    venv
}

#[derive(Clone, Copy)]
pub struct Ode {
    pub a: f64,
    pub c: f64,
    pub x0: f64,
    pub x0_slope: f64,
}

pub const FLUID: Ode = Ode {
    a: 0.7,
    c: 0.3,
    x0: 1.0,
    x0_slope: 1e-6,
};
pub const SOLID: Ode = Ode {
    a: 0.2,
    c: 0.9,
    x0: -0.5,
    x0_slope: 3e-7,
};

pub fn toml_command(cmd: &[String]) -> String {
    let parts: Vec<String> = cmd.iter().map(|s| format!("{s:?}")).collect();
    format!("[{}]", parts.join(", "))
}

/// A case coupling two ODE components as fluid and solid.
pub fn ode_case(
    n: usize,
    steps: u32,
    ratio: u32,
    dt_s: f64,
    fluid_cmd: &[String],
    solid_cmd: &[String],
    solid_extra: &str,
) -> String {
    let end = steps as f64 * dt_s;
    format!(
        r#"
[case]
name = "ode_pair"
end_time = {end:?}

[coupling]
solid_dt = {dt_s:?}
ratio = {ratio}
step_timeout_s = 60.0
call_timeout_s = 60.0
start_timeout_s = 30.0

[steady]
enabled = false

[fluid]
n = {n}
a = {fa:?}
c = {fc:?}
x0 = {fx:?}
x0_slope = {fs:?}

[solid]
n = {n}
a = {sa:?}
c = {sc:?}
x0 = {sx:?}
x0_slope = {ss:?}
{solid_extra}

[components.fluid]
command = {fcmd}

[components.solid]
command = {scmd}

[[connections]]
phase = "before_fluid"
from = "solid.x"
to = "fluid.u"

[[connections]]
phase = "before_solid"
from = "fluid.x"
to = "solid.u"
"#,
        fa = FLUID.a,
        fc = FLUID.c,
        fx = FLUID.x0,
        fs = FLUID.x0_slope,
        sa = SOLID.a,
        sc = SOLID.c,
        sx = SOLID.x0,
        ss = SOLID.x0_slope,
        fcmd = toml_command(fluid_cmd),
        scmd = toml_command(solid_cmd),
    )
}

/// The exact discrete answer: the states the orchestrator must have moved, in order.
/// Returns (solid x at each before_fluid transfer, fluid x at each before_solid transfer).
pub fn reference(n: usize, steps: u32, ratio: u32, dt_s: f64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let init = |o: &Ode| {
        (0..n)
            .map(|i| o.x0 + i as f64 * o.x0_slope)
            .collect::<Vec<f64>>()
    };
    let step = tests::OdeModel::step;
    let (mut xf, mut xs) = (init(&FLUID), init(&SOLID));
    let dt_f = dt_s / ratio as f64;
    let (mut solid_sent, mut fluid_sent) = (Vec::new(), Vec::new());
    for _ in 0..steps {
        let uf = xs.clone();
        solid_sent.push(xs.clone());
        for _ in 0..ratio {
            for (x, u) in xf.iter_mut().zip(&uf) {
                *x = step(*x, *u, FLUID.a, FLUID.c, dt_f, 0.0);
            }
        }
        let us = xf.clone();
        fluid_sent.push(xf.clone());
        for (x, u) in xs.iter_mut().zip(&us) {
            *x = step(*x, *u, SOLID.a, SOLID.c, dt_s, 0.0);
        }
    }
    (solid_sent, fluid_sent)
}

/// The values of variable `name` in every recorded `get` reply of `role`, in order.
pub fn recorded_gets(log: &Path, role: &str, name: &str) -> Vec<Vec<f64>> {
    let (messages, _) = orchestrator::recorder::read_log(log).expect("log readable");
    let topic = format!("/{role}/reply");
    messages
        .iter()
        .filter(|m| m.topic == topic)
        .filter_map(|m| {
            let r: schemas::Reply = schemas::wire::decode(&m.data).ok()?;
            match r.ok? {
                schemas::ReplyData::Values { mut values } => {
                    values.remove(name)?.into_field().map(|f| f.data)
                }
                _ => None,
            }
        })
        .collect()
}

pub fn run_orchestrator(args: &[&str]) -> std::process::Output {
    Command::new(orchestrator_bin())
        .args(args)
        .output()
        .expect("orchestrator starts")
}

pub fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

pub fn assert_bits_equal(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    if let Some(i) = got
        .iter()
        .zip(want)
        .position(|(a, b)| a.to_bits() != b.to_bits())
    {
        panic!(
            "{what}: entry {i} is {} but the exact discrete answer is {}",
            got[i], want[i]
        );
    }
}
