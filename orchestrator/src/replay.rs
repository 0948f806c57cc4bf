//! `orchestrator replay`: feed a fresh component the calls one role received in a recorded
//! run, and compare its replies with the recorded ones.

use crate::launch;
use crate::logread::LogReader;
use schemas::bus::{self, RemoteComponent};
use schemas::wire::{self, Reply, ReplyData, Request};
use schemas::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

/// Largest differences seen for one variable (or step quantity).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Difference {
    pub max_abs: f64,
    pub max_rel: f64,
    /// Values compared.
    pub compared: u64,
    /// Mismatches of shape, kind or mesh version (not a number difference).
    pub structural: u64,
}

#[derive(Debug, Default, serde::Serialize)]
pub struct ReplayReport {
    pub role: String,
    pub calls: u64,
    pub identical_replies: u64,
    pub differences: BTreeMap<String, Difference>,
    /// Replies where one side is an error and the other is not, or the errors differ.
    pub outcome_mismatches: Vec<String>,
    /// How far a truncated log reaches (null when the log is complete).
    pub truncated: Option<String>,
}

impl ReplayReport {
    /// True when every reply matched within the tolerances.
    pub fn within(&self, rel_tol: f64, abs_tol: f64) -> bool {
        self.outcome_mismatches.is_empty()
            && self
                .differences
                .values()
                .all(|d| d.structural == 0 && (d.max_abs <= abs_tol || d.max_rel <= rel_tol))
    }
}

impl Difference {
    /// Account one pair of numbers. NaN against NaN is equal (the same bits came back);
    /// NaN against a number is an infinite difference.
    fn add(&mut self, a: f64, b: f64) {
        self.compared += 1;
        let (abs, rel) = match (a.is_nan(), b.is_nan()) {
            (true, true) => (0.0, 0.0),
            (true, false) | (false, true) => (f64::INFINITY, f64::INFINITY),
            _ => {
                let abs = (a - b).abs();
                let scale = a.abs().max(b.abs());
                let rel = if abs == 0.0 {
                    0.0
                } else if scale > 0.0 {
                    abs / scale
                } else {
                    f64::INFINITY
                };
                (abs, rel)
            }
        };
        self.max_abs = self.max_abs.max(abs);
        self.max_rel = self.max_rel.max(rel);
    }
}

fn note(diffs: &mut BTreeMap<String, Difference>, name: &str, a: f64, b: f64) {
    diffs.entry(name.to_string()).or_default().add(a, b);
}

fn compare_value(diffs: &mut BTreeMap<String, Difference>, name: &str, a: &Value, b: &Value) {
    match (a, b) {
        (Value::Field(x), Value::Field(y)) => {
            if x.data.len() != y.data.len()
                || x.location != y.location
                || x.mesh_version != y.mesh_version
            {
                diffs.entry(name.into()).or_default().structural += 1;
                return;
            }
            let d = diffs.entry(name.to_string()).or_default();
            for (p, q) in x.data.iter().zip(&y.data) {
                d.add(*p, *q);
            }
        }
        (Value::Indices(x), Value::Indices(y)) => {
            let d = diffs.entry(name.to_string()).or_default();
            d.compared += 1;
            if x != y {
                d.structural += 1;
            }
        }
        _ => match (a.as_f64(), b.as_f64()) {
            (Some(p), Some(q)) => note(diffs, name, p, q),
            _ => {
                let d = diffs.entry(name.to_string()).or_default();
                d.compared += 1;
                if a != b {
                    d.structural += 1;
                }
            }
        },
    }
}

fn compare(report: &mut ReplayReport, seq: u64, op: &str, recorded: &Reply, fresh: &Reply) {
    match (&recorded.ok, &fresh.ok) {
        (Some(ReplyData::Values { values: a }), Some(ReplyData::Values { values: b })) => {
            for (name, va) in a {
                match b.get(name) {
                    Some(vb) => compare_value(&mut report.differences, name, va, vb),
                    None => report
                        .outcome_mismatches
                        .push(format!("call {seq} (get): `{name}` missing")),
                }
            }
        }
        (Some(ReplyData::Step(a)), Some(ReplyData::Step(b))) => {
            note(
                &mut report.differences,
                "do_step.time_reached",
                a.time_reached,
                b.time_reached,
            );
            note(
                &mut report.differences,
                "do_step.substeps",
                a.substeps as f64,
                b.substeps as f64,
            );
        }
        (Some(ReplyData::State { state: a }), Some(ReplyData::State { state: b })) => {
            let d = report.differences.entry("get_state".into()).or_default();
            d.compared += 1;
            if a != b {
                d.structural += 1;
            }
        }
        // Descriptions legitimately differ between two programs; acknowledgements are equal.
        (Some(ReplyData::Info(_)), Some(ReplyData::Info(_)))
        | (Some(ReplyData::Done), Some(ReplyData::Done)) => {}
        _ => {
            if recorded.error != fresh.error || recorded.ok.is_some() != fresh.ok.is_some() {
                let show = |r: &Reply| match &r.error {
                    Some(e) => format!("error: {e}"),
                    None => "ok".to_string(),
                };
                report.outcome_mismatches.push(format!(
                    "call {seq} ({op}): recorded {}, now {}",
                    show(recorded),
                    show(fresh)
                ));
            }
        }
    }
}

/// Replay the role's recorded calls against a component started with `command` (default:
/// the role's own binary).
pub fn replay(
    log: &Path,
    role: &str,
    command: Option<&str>,
    log_dir: &Path,
) -> Result<ReplayReport, String> {
    let mut log = LogReader::open(log).map_err(|e| e.to_string())?;
    let call_topic = format!("/{role}/call");
    let reply_topic = format!("/{role}/reply");
    let decode_call = |data: &[u8]| -> Result<Request, String> {
        wire::decode(data).map_err(|e| format!("a recorded call is unreadable: {e}"))
    };
    // Up to the role's first call before starting anything: a log without one is an error.
    let mut roles = std::collections::BTreeSet::new();
    let first = loop {
        match log.next_message() {
            Some(m) if m.topic == call_topic => break m,
            Some(m) => {
                if let Some(r) = m.topic.strip_suffix("/call") {
                    roles.insert(r.trim_start_matches('/').to_string());
                }
            }
            None => {
                let roles: Vec<String> = roles.into_iter().collect();
                let cut = log
                    .end()
                    .and_then(|e| e.describe())
                    .map(|d| format!("; {d}"))
                    .unwrap_or_default();
                return Err(format!(
                    "the log has no calls to role `{role}` (roles in it: {}){cut}",
                    roles.join(", ")
                ));
            }
        }
    };
    let mut pending: Option<(Request, Vec<u8>)> = Some((decode_call(&first.data)?, first.data));
    let command: Option<Vec<String>> = match command {
        Some(c) => Some(shlex::split(c).ok_or_else(|| format!("cannot split the command `{c}`"))?),
        None => None,
    };
    let run_id = bus::new_run_id();
    let access = crate::access::RunAccess::new(&run_id, &[role], &[])?;
    let (session, _token, own) =
        crate::session::open_run_session(&run_id, &[], vec![], None, &access.session_access())
            .map_err(|e| e.to_string())?;
    let connect = vec![own];
    std::fs::create_dir_all(log_dir).map_err(|e| e.to_string())?;
    let launch_cfg = command.map(|c| crate::case::Launch {
        command: Some(c),
        ..Default::default()
    });
    let child = launch::spawn(
        role,
        launch_cfg.as_ref(),
        &run_id,
        &connect,
        access.password(role).unwrap_or_default(),
        log_dir,
        Path::new("."),
    )?;
    let mut proxy = RemoteComponent::new(&session, &run_id, role);
    proxy.set_death_probe(Box::new(child.death_probe()));
    proxy
        .wait_ready(Duration::from_secs(30))
        .map_err(|e| e.to_string())?;

    let mut report = ReplayReport {
        role: role.into(),
        ..Default::default()
    };
    // Calls are one at a time: each call of the role is followed by its reply, and only
    // one call is held while the log is read on to that reply.
    let mut last_sim_time = None;
    while let Some(m) = log.next_message() {
        if m.topic == call_topic {
            if pending.is_some() {
                // The run stopped waiting for that reply: nothing to compare against.
                break;
            }
            pending = Some((decode_call(&m.data)?, m.data));
            continue;
        }
        if m.topic != reply_topic {
            continue;
        }
        let recorded: Reply =
            wire::decode(&m.data).map_err(|e| format!("a recorded reply is unreadable: {e}"))?;
        let Some((request, bytes)) = pending.take() else {
            continue;
        };
        if recorded.seq != request.seq {
            return Err(format!(
                "the log's reply number {} follows call number {} of `{role}`: the log is not a run's record",
                recorded.seq, request.seq
            ));
        }
        let recorded_bytes = m.data;
        let op = request.call.op();
        let fresh_bytes = proxy
            .call_bytes(op, bytes, request.sim_time, &mut |_| {})
            .map_err(|e| format!("call {} ({op}): {e}", request.seq))?;
        report.calls += 1;
        last_sim_time = Some(request.sim_time);
        if recorded_bytes == fresh_bytes {
            report.identical_replies += 1;
            // Count the values compared, so the table shows what was checked.
            if let Some(ReplyData::Values { values }) = &recorded.ok {
                for (name, v) in values {
                    compare_value(&mut report.differences, name, v, v);
                }
            }
            continue;
        }
        let fresh: Reply =
            wire::decode(&fresh_bytes).map_err(|e| format!("an unreadable reply: {e}"))?;
        if fresh.seq != request.seq {
            report.outcome_mismatches.push(format!(
                "call {} ({op}): the reply carries sequence number {}",
                request.seq, fresh.seq
            ));
        }
        compare(&mut report, request.seq, op, &recorded, &fresh);
    }
    report.truncated = log
        .end()
        .and_then(|e| e.describe())
        .map(|d| match last_sim_time {
            Some(t) => format!(
                "{d}; {} calls replayed, the last sent at simulated t = {t} s",
                report.calls
            ),
            None => format!("{d}; no call of `{role}` with its reply in it"),
        });
    child.finish(Duration::from_secs(2));
    Ok(report)
}

pub fn print_report(r: &ReplayReport) {
    println!(
        "replayed {} calls to `{}`; {} replies byte-identical",
        r.calls, r.role, r.identical_replies
    );
    println!(
        "{:<28} {:>12} {:>14} {:>14} {:>10}",
        "variable", "values", "max abs diff", "max rel diff", "mismatch"
    );
    for (name, d) in &r.differences {
        println!(
            "{name:<28} {:>12} {:>14.6e} {:>14.6e} {:>10}",
            d.compared, d.max_abs, d.max_rel, d.structural
        );
    }
    for m in &r.outcome_mismatches {
        println!("outcome differs: {m}");
    }
    if let Some(t) = &r.truncated {
        println!("{t}");
    }
}

#[cfg(test)]
mod tests {
    use super::Difference;

    #[test]
    fn differences_count_nan_against_a_number_as_infinite() {
        let mut d = Difference::default();
        d.add(1.0, 1.0);
        assert_eq!((d.max_abs, d.max_rel), (0.0, 0.0));
        d.add(2.0, 2.5);
        assert_eq!((d.max_abs, d.max_rel), (0.5, 0.2));
        d.add(f64::NAN, f64::NAN);
        assert_eq!(d.max_abs, 0.5);
        d.add(f64::NAN, 3.0);
        assert!(d.max_abs.is_infinite() && d.max_rel.is_infinite());
        assert_eq!(d.compared, 4);
    }
}
