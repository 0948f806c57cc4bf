//! Benchmark of the bus, in one run:
//!
//! 1. round trip of small calls (`describe`, `get` of the scalar `steps`) to an
//!    `ode-component` child process over zenoh, through `schemas::bus::RemoteComponent`;
//! 2. `set` of the 1M-f64 field `u` and `get` of `x` (8 MB each) through that process,
//!    CBOR encoding and decoding included, as the orchestrator does them;
//! 3. a plain loopback TCP copy of the same volume (8 MB there, 8 MB back) between two
//!    threads, the reference for 2;
//! 4. MCAP write throughput of 8 MB messages through `orchestrator::recorder::Recorder`,
//!    with zstd and without, flushed after every message as the orchestrator flushes
//!    after every coupling step.
//!
//! Build the component first, then run:
//!
//! ```text
//! cargo build --release -p tests --bin ode-component
//! cargo run --release -p tests --example bench_bus
//! ```
//!
//! The `ode-component` binary is looked up next to this example's target directory
//! (`target/release/`), or taken from `$ODE_COMPONENT`. `BENCH_SHM=off` opens this side's
//! session without shared memory, to see what zenoh's shared memory brings. `BENCH_AUTH=off`
//! runs both sides without authentication and access control, to see what they cost.
//! `BENCH_ONLY=calls` times the small calls alone (1), to compare two builds of the bus.
//!
//! The rows `no bus: ...` time the same set and get with the component in this process,
//! piece by piece: the CPU work of both ends without any transport.

#[path = "support/ode_child.rs"]
mod ode_child;

use ode_child::{ode_component_bin, ChildGuard};
use orchestrator::recorder::Recorder;
use schemas::bus::{self, Endpoints, RemoteComponent, Traffic};
use schemas::{
    Call, Component, Field, Location, Reply, ReplyData, Request, Value, PROTOCOL_VERSION,
};
use std::collections::BTreeMap;
use std::error::Error;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Entries of the field: 1M f64 = 8 MB.
const N: usize = 1_000_000;
/// The field is a grid of NX x NZ cells, index i + NX * j, bottom row first.
const NX: usize = 1000;
const NZ: usize = N / NX;
/// 1 MB = 10^6 bytes throughout.
const MB: f64 = 1e6;

const SMALL_WARMUP: usize = 100;
const SMALL_REPS: usize = 2000;
const FIELD_WARMUP: usize = 3;
const FIELD_REPS: usize = 30;
const TCP_WARMUP: usize = 3;
const TCP_REPS: usize = 30;
const CODEC_REPS: usize = 20;
const MCAP_WARMUP: usize = 2;
const MCAP_REPS: usize = 20;
const MCAP_NOISE_REPS: usize = 10;

type BoxError = Box<dyn Error + Send + Sync>;

/// Median and minimum of a set of durations.
#[derive(Clone, Copy)]
struct Stats {
    reps: usize,
    median: Duration,
    min: Duration,
}

impl Stats {
    fn of(samples: &[Duration]) -> Stats {
        let mut s = samples.to_vec();
        s.sort();
        let n = s.len();
        let median = if n == 0 {
            Duration::ZERO
        } else if n % 2 == 1 {
            s[n / 2]
        } else {
            (s[n / 2 - 1] + s[n / 2]) / 2
        };
        Stats {
            reps: n,
            median,
            min: s.first().copied().unwrap_or_default(),
        }
    }

    fn median_ms(&self) -> f64 {
        self.median.as_secs_f64() * 1e3
    }

    /// MB/s at the median and at the best repetition, for `bytes` per repetition.
    fn rates(&self, bytes: f64) -> (f64, f64) {
        (
            bytes / MB / self.median.as_secs_f64(),
            bytes / MB / self.min.as_secs_f64(),
        )
    }
}

/// One line of the table.
struct Row {
    what: String,
    stats: Stats,
    /// Bytes per repetition, for a throughput column.
    bytes: Option<f64>,
}

fn print_table(rows: &[Row]) {
    println!(
        "{:<52} {:>6} {:>11} {:>11} {:>12} {:>12}",
        "measurement", "reps", "median", "min", "MB/s median", "MB/s best"
    );
    println!("{}", "-".repeat(109));
    for r in rows {
        let (med, best) = match r.bytes {
            Some(b) => {
                let (m, x) = r.stats.rates(b);
                (format!("{m:.0}"), format!("{x:.0}"))
            }
            None => ("-".into(), "-".into()),
        };
        println!(
            "{:<52} {:>6} {:>8.3} ms {:>8.3} ms {:>12} {:>12}",
            r.what,
            r.stats.reps,
            r.stats.median.as_secs_f64() * 1e3,
            r.stats.min.as_secs_f64() * 1e3,
            med,
            best
        );
    }
}

/// Time `f` `warmup + reps` times; keep the last `reps`.
fn time_reps<E>(
    warmup: usize,
    reps: usize,
    mut f: impl FnMut() -> Result<Duration, E>,
) -> Result<Stats, E> {
    let mut samples = Vec::with_capacity(reps);
    for i in 0..warmup + reps {
        let d = f()?;
        if i >= warmup {
            samples.push(d);
        }
    }
    Ok(Stats::of(&samples))
}

/// A realistic field: the pore pressure [Pa] of a 100 m x 50 m section through a rockfill
/// dam on a 1000 x 1000 grid. Hydrostatic below a phreatic surface that falls smoothly from
/// 40 m upstream to 5 m downstream, plus a small smooth non-hydrostatic part; exactly zero
/// in the dry cells above the surface (about half the grid).
fn pressure_field() -> Vec<f64> {
    let (lx, lz) = (100.0, 50.0);
    let (rho, g) = (1000.0, 9.81);
    let (h_up, h_down) = (40.0, 5.0);
    let mut p = Vec::with_capacity(N);
    for j in 0..NZ {
        let z = (j as f64 + 0.5) * lz / NZ as f64;
        for i in 0..NX {
            let x = (i as f64 + 0.5) * lx / NX as f64;
            // Smoothstep from the upstream level to the downstream level across the dam.
            let s = ((x - 30.0) / 40.0).clamp(0.0, 1.0);
            let h = h_up + (h_down - h_up) * s * s * (3.0 - 2.0 * s);
            let v = if z < h {
                rho * g * (h - z) + 50.0 * (x / 7.0).sin() * (z / 5.0).cos() * (h - z) / h
            } else {
                0.0
            };
            p.push(v);
        }
    }
    p
}

/// Incompressible data of the same size (a xorshift generator's bits as f64 in [0, 1)).
fn noise_field() -> Vec<f64> {
    let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
    (0..N)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect()
}

fn field_value(data: Vec<f64>) -> Value {
    Value::Field(Field::scalar(Location::GridCells, 0, data))
}

fn set_call(data: &[f64]) -> Call {
    let mut values = BTreeMap::new();
    values.insert("u".to_string(), field_value(data.to_vec()));
    Call::Set { values }
}

fn expect_done(r: ReplyData, op: &str) -> Result<(), BoxError> {
    match r {
        ReplyData::Done => Ok(()),
        other => Err(format!("{op} answered {other:?}").into()),
    }
}

fn take_field(r: ReplyData, name: &str) -> Result<Vec<f64>, BoxError> {
    match r {
        ReplyData::Values { mut values } => match values.remove(name) {
            Some(Value::Field(f)) => Ok(f.data),
            other => Err(format!("get {name} returned {other:?}").into()),
        },
        other => Err(format!("get {name} answered {other:?}").into()),
    }
}

/// Sections 1 and 2: the component over zenoh. Returns the rows and the median of set+get.
fn bench_zenoh(field: &[f64]) -> Result<(Vec<Row>, Stats), BoxError> {
    let endpoint = bus::free_loopback_endpoint()?;
    let endpoints = Endpoints {
        listen: vec![endpoint.clone()],
        connect: vec![],
        tls: None,
    };
    let run = bus::new_run_id();
    // BENCH_AUTH=off: neither side authenticates (what zenoh's authentication and access
    // control cost); by default both do, as in a run.
    let authenticated = !std::env::var("BENCH_AUTH").is_ok_and(|v| v == "off");
    let run_access = orchestrator::access::RunAccess::new(&run, &["solid"], &[])?;
    let access = if authenticated {
        run_access.session_access()
    } else {
        println!("authentication OFF on both sides (BENCH_AUTH=off)");
        schemas::auth::Access::Open
    };
    // BENCH_SHM=off: this side without shared memory (a diagnosis of the transport).
    let session = if std::env::var("BENCH_SHM").is_ok_and(|v| v == "off") {
        println!("shared memory OFF on the caller's side (BENCH_SHM=off)");
        let mut c = bus::config(&endpoints, &access)?;
        c.zenoh
            .insert_json5("transport/shared_memory/enabled", "false")
            .map_err(|e| format!("config: {e}"))?;
        bus::open_config(c)?
    } else {
        bus::open(&endpoints, &access)?
    };
    // The component exits when this token goes away, so a killed bench leaves no orphan.
    let _token = session
        .liveliness()
        .declare_token(schemas::keys::alive(&run, "orchestrator"))
        .wait()
        .map_err(|e| format!("liveliness token: {e}"))?;

    let bin = ode_component_bin()?;
    let mut command = Command::new(&bin);
    if authenticated {
        command.env(
            schemas::auth::PASSWORD_ENV,
            run_access.password("solid").unwrap_or_default(),
        );
    } else {
        command.env(schemas::auth::INSECURE_ENV, "1");
    }
    let child = command
        .args(["--run", &run, "--role", "solid", "--connect", &endpoint])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", bin.display()))?;
    let child = Arc::new(Mutex::new(child));
    let _guard = ChildGuard(child.clone());

    let mut proxy = RemoteComponent::new(&session, &run, "solid");
    let probe = child.clone();
    proxy.set_death_probe(Box::new(move || {
        let mut c = probe.lock().ok()?;
        match c.try_wait() {
            Ok(Some(status)) => Some(format!("exited with {status}")),
            _ => None,
        }
    }));
    let started = Instant::now();
    let info = proxy.wait_ready(Duration::from_secs(20))?;
    let ready = started.elapsed();
    let mut nop = |_: Traffic<'_>| {};

    let params = serde_json::json!({ "n": N, "a": 1.0, "c": 1.0, "x0": 0.0 });
    expect_done(
        proxy.call(Call::Instantiate { params }, 0.0, &mut nop)?,
        "instantiate",
    )?;
    expect_done(
        proxy.call(
            Call::EnterInitialization {
                start_time: 0.0,
                stop_time: 1.0,
            },
            0.0,
            &mut nop,
        )?,
        "enter_initialization",
    )?;
    // Check once, outside the timings, that a field arrives bit for bit.
    expect_done(proxy.call(set_call(field), 0.0, &mut nop)?, "set")?;
    let back = take_field(
        proxy.call(
            Call::Get {
                names: vec!["u".into()],
            },
            0.0,
            &mut nop,
        )?,
        "u",
    )?;
    if back.len() != field.len()
        || back
            .iter()
            .zip(field)
            .any(|(a, b)| a.to_bits() != b.to_bits())
    {
        return Err("the field read back differs from the field set".into());
    }
    expect_done(
        proxy.call(Call::ExitInitialization, 0.0, &mut nop)?,
        "exit_initialization",
    )?;
    println!(
        "component `{}` {} ready {:.0} ms after spawn (endpoint {endpoint}, run {run})",
        info.name,
        info.version,
        ready.as_secs_f64() * 1e3
    );

    let mut rows = Vec::new();

    // 1. Small calls.
    let describe = time_reps(SMALL_WARMUP, SMALL_REPS, || -> Result<_, BoxError> {
        let t = Instant::now();
        match proxy.call(Call::Describe, 0.0, &mut nop)? {
            ReplyData::Info(_) => Ok(t.elapsed()),
            other => Err(format!("describe answered {other:?}").into()),
        }
    })?;
    rows.push(Row {
        what: "describe round trip (zenoh, child process)".into(),
        stats: describe,
        bytes: None,
    });
    let get_steps = time_reps(SMALL_WARMUP, SMALL_REPS, || -> Result<_, BoxError> {
        let names = vec!["steps".to_string()];
        let t = Instant::now();
        match proxy.call(Call::Get { names }, 0.0, &mut nop)? {
            ReplyData::Values { values } if values.contains_key("steps") => Ok(t.elapsed()),
            other => Err(format!("get steps answered {other:?}").into()),
        }
    })?;
    rows.push(Row {
        what: "get `steps` (i64) round trip".into(),
        stats: get_steps,
        bytes: None,
    });
    if calls_only() {
        let _ = proxy.call(Call::Terminate, 0.0, &mut nop);
        return Ok((rows, get_steps));
    }

    // 2. Fields: set u, then get x, in pairs, as one coupling transfer does.
    let bytes = (N * 8) as f64;
    let (mut set_t, mut get_t, mut both_t) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..FIELD_WARMUP + FIELD_REPS {
        // The orchestrator moves the values it got; the copy made here is not timed.
        let call = set_call(field);
        let t0 = Instant::now();
        expect_done(proxy.call(call, 0.0, &mut nop)?, "set")?;
        let t1 = Instant::now();
        let x = take_field(
            proxy.call(
                Call::Get {
                    names: vec!["x".into()],
                },
                0.0,
                &mut nop,
            )?,
            "x",
        )?;
        let t2 = Instant::now();
        if x.len() != N {
            return Err(format!("get x returned {} values, not {N}", x.len()).into());
        }
        drop(x);
        if i >= FIELD_WARMUP {
            set_t.push(t1 - t0);
            get_t.push(t2 - t1);
            both_t.push(t2 - t0);
        }
    }
    rows.push(Row {
        what: "set u, 1M f64 (8 MB), encode+send+decode".into(),
        stats: Stats::of(&set_t),
        bytes: Some(bytes),
    });
    rows.push(Row {
        what: "get x, 1M f64 (8 MB), encode+send+decode".into(),
        stats: Stats::of(&get_t),
        bytes: Some(bytes),
    });
    let both = Stats::of(&both_t);
    rows.push(Row {
        what: "set u + get x (16 MB round trip)".into(),
        stats: both,
        bytes: Some(2.0 * bytes),
    });

    let _ = proxy.call(Call::Terminate, 0.0, &mut nop);
    Ok((rows, both))
}

/// The same set and get without the bus: the CPU work of both ends of a transfer, timed
/// piece by piece with the component in this process. What a bus transfer costs beyond
/// their sum is the transport's share.
fn bench_path_cpu(field: &[f64]) -> Result<Vec<Row>, BoxError> {
    let mut component = Component::new(tests::OdeModel::new());
    let params = serde_json::json!({ "n": N, "a": 1.0, "c": 1.0, "x0": 0.0 });
    component.call(Call::Instantiate { params })?;
    component.call(Call::EnterInitialization {
        start_time: 0.0,
        stop_time: 1.0,
    })?;
    let get_x = schemas::wire::encode(&Request {
        v: PROTOCOL_VERSION,
        seq: 2,
        sim_time: 0.0,
        call: Call::Get {
            names: vec!["x".into()],
        },
    })?;
    let (mut enc, mut serve_set, mut serve_get, mut dec, mut sum) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for i in 0..1 + CODEC_REPS {
        let request = Request {
            v: PROTOCOL_VERSION,
            seq: 1,
            sim_time: 0.0,
            call: set_call(field),
        };
        let t0 = Instant::now();
        let bytes = schemas::wire::encode(&request)?;
        let t1 = Instant::now();
        let reply = component.handle_bytes(&bytes);
        let t2 = Instant::now();
        let reply: Reply = schemas::wire::decode(&reply)?;
        expect_done(reply.into_result()?, "set")?;
        drop(bytes);
        let t3 = Instant::now();
        let reply = component.handle_bytes(&get_x);
        let t4 = Instant::now();
        let reply: Reply = schemas::wire::decode(&reply)?;
        let x = take_field(reply.into_result()?, "x")?;
        let t5 = Instant::now();
        if x.len() != N {
            return Err(format!("get x returned {} values, not {N}", x.len()).into());
        }
        if i >= 1 {
            enc.push(t1 - t0);
            serve_set.push(t2 - t1);
            serve_get.push(t4 - t3);
            dec.push(t5 - t4);
            sum.push((t2 - t0) + (t5 - t3));
        }
    }
    let bytes = Some((N * 8) as f64);
    let row = |what: &str, samples: &[Duration], bytes: Option<f64>| Row {
        what: what.into(),
        stats: Stats::of(samples),
        bytes,
    };
    Ok(vec![
        row("  no bus: caller encodes the set request", &enc, bytes),
        row(
            "  no bus: component decodes, checks, stores u",
            &serve_set,
            bytes,
        ),
        row(
            "  no bus: component copies x, checks, encodes",
            &serve_get,
            bytes,
        ),
        row("  no bus: caller decodes the get reply", &dec, bytes),
        row(
            "  no bus: sum, set + get (16 MB)",
            &sum,
            Some((2 * N * 8) as f64),
        ),
    ])
}

/// Section 3: 8 MB to an echo thread and 8 MB back over loopback TCP.
fn bench_tcp(field: &[f64]) -> Result<Row, BoxError> {
    let len = N * 8;
    let listener = TcpListener::bind("127.0.0.1:0")?;
    let addr = listener.local_addr()?;
    let echo = std::thread::spawn(move || -> std::io::Result<()> {
        let (mut s, _) = listener.accept()?;
        s.set_nodelay(true)?;
        let mut buf = vec![0u8; len];
        loop {
            match s.read_exact(&mut buf) {
                Ok(()) => s.write_all(&buf)?,
                Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(()),
                Err(e) => return Err(e),
            }
        }
    });
    let mut s = TcpStream::connect(addr)?;
    s.set_nodelay(true)?;
    let out: Vec<u8> = field.iter().flat_map(|v| v.to_le_bytes()).collect();
    let mut back = vec![0u8; len];
    let stats = time_reps(TCP_WARMUP, TCP_REPS, || -> Result<_, BoxError> {
        let t = Instant::now();
        s.write_all(&out)?;
        s.read_exact(&mut back)?;
        Ok(t.elapsed())
    })?;
    if back != out {
        return Err("the TCP echo returned other bytes".into());
    }
    drop(s);
    echo.join()
        .map_err(|_| "the TCP echo thread panicked")?
        .map_err(|e| format!("TCP echo: {e}"))?;
    Ok(Row {
        what: "TCP loopback copy, 8 MB there + 8 MB back".into(),
        stats,
        bytes: Some((2 * len) as f64),
    })
}

/// Section 4: one 8 MB set request per message, flushed after each, as a coupling step.
fn bench_mcap(
    dir: &std::path::Path,
    data: &[f64],
    compression: Option<mcap::Compression>,
    reps: usize,
    label: &str,
) -> Result<(Row, f64), BoxError> {
    let name = match compression {
        Some(_) => "zstd",
        None => "none",
    };
    let path = dir.join(format!("bench-{label}-{name}.mcap"));
    let request = Request {
        v: PROTOCOL_VERSION,
        seq: 1,
        sim_time: 0.0,
        call: set_call(data),
    };
    let bytes = schemas::wire::encode(&request)?;
    let mut recorder = Recorder::create(&path, compression)?;
    let stats = time_reps(MCAP_WARMUP, reps, || -> Result<_, BoxError> {
        let t = Instant::now();
        recorder.record(&Traffic {
            role: "solid",
            direction: "call",
            op: "set",
            send_time_ns: bus::now_ns(),
            sim_time: 0.0,
            bytes: &bytes,
        });
        recorder.flush()?;
        Ok(t.elapsed())
    })?;
    let written = recorder.finish()? as f64;
    let file = std::fs::metadata(&path)?.len() as f64;
    let ratio = written / file;
    Ok((
        Row {
            what: format!("MCAP record + flush, {name}, {label} ({ratio:.2}x)"),
            stats,
            bytes: Some(bytes.len() as f64),
        },
        ratio,
    ))
}

fn calls_only() -> bool {
    std::env::var("BENCH_ONLY").is_ok_and(|v| v == "calls")
}

fn main() -> Result<(), BoxError> {
    let wall = Instant::now();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "bench_bus: {} cores, load average {}",
        std::thread::available_parallelism().map_or(0, |n| n.get()),
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    let field = pressure_field();
    let zeros = field.iter().filter(|v| **v == 0.0).count();
    println!(
        "field data: pore pressure of a 100 m x 50 m dam section, {NX} x {NZ} cells, \
         hydrostatic under a phreatic surface falling from 40 m to 5 m, {:.0} % exact zeros \
         (dry), max {:.0} Pa",
        100.0 * zeros as f64 / N as f64,
        field.iter().copied().fold(0.0, f64::max)
    );
    println!("1 MB = 10^6 bytes; times per repetition after warm-up repetitions\n");

    let (mut rows, both) = bench_zenoh(&field)?;
    if calls_only() {
        print_table(&rows);
        return Ok(());
    }
    rows.extend(bench_path_cpu(&field)?);
    let tcp = bench_tcp(&field)?;
    let tcp_median = tcp.stats.median;
    rows.push(tcp);

    let dir = tempfile::tempdir()?;
    let (zstd, zstd_ratio) = bench_mcap(
        dir.path(),
        &field,
        Some(mcap::Compression::Zstd),
        MCAP_REPS,
        "pressure",
    )?;
    rows.push(zstd);
    let (plain, _) = bench_mcap(dir.path(), &field, None, MCAP_REPS, "pressure")?;
    rows.push(plain);
    let noise = noise_field();
    let (zstd_noise, _) = bench_mcap(
        dir.path(),
        &noise,
        Some(mcap::Compression::Zstd),
        MCAP_NOISE_REPS,
        "random bits",
    )?;
    rows.push(zstd_noise);

    print_table(&rows);

    let small: Vec<&Row> = rows.iter().take(2).collect();
    let ratio = tcp_median.as_secs_f64() / both.median.as_secs_f64();
    println!("\ntargets:");
    for r in small {
        let ms = r.stats.median_ms();
        println!(
            "  small call < 0.5 ms: {:<44} median {ms:.3} ms  {}",
            r.what,
            if ms < 0.5 { "MET" } else { "MISSED" }
        );
    }
    println!(
        "  field transfer >= 0.5 x TCP copy: (set+get) / TCP = {ratio:.2} (medians)  {}",
        if ratio >= 0.5 { "MET" } else { "MISSED" }
    );
    println!(
        "  MCAP zstd on the pressure field compresses {zstd_ratio:.2}x (message bytes / file bytes)"
    );
    println!("\ntotal {:.1} s", wall.elapsed().as_secs_f64());
    Ok(())
}
