//! `orchestrator inspect`: what a log holds.

use crate::logread::LogReader;
use schemas::roles::{FLUID, SOLID};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

#[derive(Debug, Serialize)]
pub struct ChannelCount {
    pub topic: String,
    pub messages: u64,
    pub bytes: u64,
}

#[derive(Debug, Serialize)]
pub struct Inspection {
    pub components: Vec<String>,
    pub channels: Vec<ChannelCount>,
    pub fluid_steps: u64,
    pub solid_steps: u64,
    /// fluid_steps / solid_steps (null without solid steps).
    pub ratio: Option<f64>,
    /// Fewest and most fluid steps between two solid steps (they are equal in a sound run).
    pub ratio_min: Option<u64>,
    pub ratio_max: Option<u64>,
    /// Wall-clock span of the log \[s\].
    pub time_span_s: f64,
    pub sim_time_start_s: Option<f64>,
    pub sim_time_end_s: Option<f64>,
    /// False when the log was cut short (a killed writer); its complete messages are counted.
    pub complete: bool,
    /// How far a truncated log reaches (null when complete).
    pub truncated: Option<String>,
    /// Wall time from each call to its reply, summed per role and operation: the
    /// component's work plus the transport of the call and the reply. Calls are one at a
    /// time, so the rest of `time_span_s` is the orchestrator's own (recording, outputs).
    pub time_in_calls: Vec<CallTime>,
    /// How the `do_step` wall times of each role are spread (a few hard steps or many
    /// ordinary ones).
    pub step_times: Vec<StepTimes>,
    /// Channels of this project's names (`/ROLE/call`, `/ROLE/reply`) with messages of which
    /// none reads as a call or reply of the contract: a foreign log, or one of another
    /// protocol version.
    pub undecodable: Vec<String>,
}

#[derive(Debug, Serialize)]
pub struct StepTimes {
    pub role: String,
    pub steps: u64,
    pub median_s: f64,
    pub p90_s: f64,
    pub max_s: f64,
    /// Share of the role's `do_step` time spent in its slowest tenth of steps.
    pub slowest_tenth_share: f64,
}

/// Percentiles and the slowest tenth's share of a role's step durations [ns].
fn step_times(role: String, mut ns: Vec<u64>) -> Option<StepTimes> {
    if ns.is_empty() {
        return None;
    }
    ns.sort_unstable();
    let n = ns.len();
    let at = |q: f64| ns[((q * (n - 1) as f64).round() as usize).min(n - 1)] as f64 * 1e-9;
    let total: u64 = ns.iter().sum();
    let tenth = n.div_ceil(10);
    let slowest: u64 = ns[n - tenth..].iter().sum();
    Some(StepTimes {
        role,
        steps: n as u64,
        median_s: at(0.5),
        p90_s: at(0.9),
        max_s: ns[n - 1] as f64 * 1e-9,
        slowest_tenth_share: if total > 0 {
            slowest as f64 / total as f64
        } else {
            0.0
        },
    })
}

#[derive(Debug, Serialize)]
pub struct CallTime {
    pub role: String,
    pub op: String,
    pub calls: u64,
    pub seconds: f64,
}

#[derive(serde::Deserialize)]
struct CallHeader {
    sim_time: f64,
    call: OpOnly,
}

#[derive(serde::Deserialize)]
struct OpOnly {
    op: String,
}

pub fn inspect(path: &Path) -> Result<Inspection, String> {
    let mut log = LogReader::open(path).map_err(|e| e.to_string())?;
    let mut channels: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    let mut components = Vec::new();
    let (mut fluid_steps, mut solid_steps) = (0u64, 0u64);
    let mut since_solid = 0u64;
    let (mut rmin, mut rmax): (Option<u64>, Option<u64>) = (None, None);
    let (mut t0, mut t1) = (u64::MAX, 0u64);
    let (mut s0, mut s1): (Option<f64>, Option<f64>) = (None, None);
    let mut pending: BTreeMap<String, (String, u64)> = BTreeMap::new();
    let mut call_time: BTreeMap<(String, String), (u64, u64)> = BTreeMap::new();
    // Per role, when its last reply was logged: the calls of a batch are logged as if sent
    // alone but all at the batch's send time, so a call's time starts at the later of its
    // send and the reply before it (the batch's time counted once, not once per call).
    let mut last_reply: BTreeMap<String, u64> = BTreeMap::new();
    let mut step_ns: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    // Per call or reply channel: (messages, messages that decode).
    let mut decoded: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    while let Some(m) = log.next_message() {
        let e = channels.entry(m.topic.clone()).or_default();
        e.0 += 1;
        e.1 += m.data.len() as u64;
        t0 = t0.min(m.log_time);
        t1 = t1.max(m.log_time);
        let parts: Vec<&str> = m.topic.trim_start_matches('/').split('/').collect();
        if parts.len() == 2 && parts[1] == "reply" {
            let d = decoded.entry(m.topic.clone()).or_default();
            // Decoded whole until one message of the channel reads: then the channel is
            // the contract's, and the rest are only counted (a whole decode of every
            // field would slow the inspection of a long log).
            let ok = d.1 > 0 || schemas::wire::decode::<schemas::Reply>(&m.data).is_ok();
            d.0 += 1;
            d.1 += u64::from(ok);
            if let Some((op, sent)) = pending.remove(parts[0]).filter(|_| ok) {
                let from = last_reply.get(parts[0]).map_or(sent, |&r| r.max(sent));
                let took = m.log_time.saturating_sub(from);
                last_reply.insert(parts[0].to_string(), m.log_time);
                if op == "do_step" {
                    step_ns.entry(parts[0].to_string()).or_default().push(took);
                }
                let e = call_time.entry((parts[0].to_string(), op)).or_default();
                e.0 += 1;
                e.1 += took;
            }
        }
        if parts.len() == 2 && parts[1] == "call" {
            let role = parts[0].to_string();
            let d = decoded.entry(m.topic.clone()).or_default();
            let ok = d.1 > 0 || schemas::wire::decode::<schemas::wire::Request>(&m.data).is_ok();
            d.0 += 1;
            d.1 += u64::from(ok);
            // A component is a role whose calls read as calls of the contract.
            if ok && !components.contains(&role) {
                components.push(role.clone());
            }
            let header = ciborium::from_reader::<CallHeader, _>(m.data.as_slice())
                .ok()
                .filter(|_| ok);
            if let Some(h) = header {
                s0 = Some(s0.map_or(h.sim_time, |s| s.min(h.sim_time)));
                s1 = Some(s1.map_or(h.sim_time, |s| s.max(h.sim_time)));
                pending.insert(role.clone(), (h.call.op.clone(), m.log_time));
                if h.call.op == "do_step" {
                    match role.as_str() {
                        FLUID => {
                            fluid_steps += 1;
                            since_solid += 1;
                        }
                        SOLID => {
                            solid_steps += 1;
                            rmin = Some(rmin.map_or(since_solid, |r| r.min(since_solid)));
                            rmax = Some(rmax.map_or(since_solid, |r| r.max(since_solid)));
                            since_solid = 0;
                        }
                        _ => {}
                    }
                }
            }
        }
    }
    let end = log
        .end()
        .cloned()
        .unwrap_or(crate::logread::LogEnd::Complete);
    let complete = end.is_complete();
    let undecodable = decoded
        .into_iter()
        .filter(|(_, (n, ok))| *n > 0 && *ok == 0)
        .map(|(topic, (n, _))| {
            format!("{topic}: none of its {n} messages reads as a message of the contract (schemas/WIRE.md)")
        })
        .collect();
    let truncated = end.describe().map(|d| match s1 {
        Some(t) => format!("{d}; the last call in it was sent at simulated t = {t} s"),
        None => format!("{d}; no call in it"),
    });
    Ok(Inspection {
        components,
        channels: channels
            .into_iter()
            .map(|(topic, (messages, bytes))| ChannelCount {
                topic,
                messages,
                bytes,
            })
            .collect(),
        fluid_steps,
        solid_steps,
        ratio: (solid_steps > 0).then(|| fluid_steps as f64 / solid_steps as f64),
        ratio_min: rmin,
        ratio_max: rmax,
        time_span_s: if t1 >= t0 && t0 != u64::MAX {
            (t1 - t0) as f64 * 1e-9
        } else {
            0.0
        },
        sim_time_start_s: s0,
        sim_time_end_s: s1,
        complete,
        truncated,
        time_in_calls: call_time
            .into_iter()
            .map(|((role, op), (calls, ns))| CallTime {
                role,
                op,
                calls,
                seconds: ns as f64 * 1e-9,
            })
            .collect(),
        step_times: step_ns
            .into_iter()
            .filter_map(|(role, ns)| step_times(role, ns))
            .collect(),
        undecodable,
    })
}

pub fn print_human(i: &Inspection) {
    if i.components.is_empty() {
        println!("components: none (no call of the contract in this log)");
    } else {
        println!("components: {}", i.components.join(", "));
    }
    for u in &i.undecodable {
        println!("undecodable: {u}");
    }
    println!("channels:");
    for c in &i.channels {
        println!(
            "  {:<28} {:>8} messages {:>12} bytes",
            c.topic, c.messages, c.bytes
        );
    }
    println!(
        "fluid steps: {}, solid steps: {}",
        i.fluid_steps, i.solid_steps
    );
    match (i.ratio, i.ratio_min, i.ratio_max) {
        (Some(r), Some(a), Some(b)) => {
            println!("fluid steps per solid step: {r:.3} (min {a}, max {b})")
        }
        _ => println!("fluid steps per solid step: no solid steps"),
    }
    if let (Some(a), Some(b)) = (i.sim_time_start_s, i.sim_time_end_s) {
        println!("simulated time: {a} .. {b} s");
    }
    println!("wall-clock span: {:.3} s", i.time_span_s);
    if !i.time_in_calls.is_empty() {
        println!("wall time from call to reply (component work + transport):");
        let mut total = 0.0;
        for c in &i.time_in_calls {
            total += c.seconds;
            println!(
                "  {:<8} {:<22} {:>8} calls {:>10.3} s {:>6.1} %",
                c.role,
                c.op,
                c.calls,
                c.seconds,
                100.0 * c.seconds / i.time_span_s.max(1e-300)
            );
        }
        println!(
            "  outside calls (orchestrator: recording, outputs): {:.3} s {:.1} %",
            i.time_span_s - total,
            100.0 * (i.time_span_s - total) / i.time_span_s.max(1e-300)
        );
    }
    if !i.step_times.is_empty() {
        println!("do_step wall time per step:");
        for s in &i.step_times {
            println!(
                "  {:<8} {:>8} steps  median {:.4} s  90th percentile {:.4} s  max {:.3} s  slowest tenth {:.0} % of the time",
                s.role,
                s.steps,
                s.median_s,
                s.p90_s,
                s.max_s,
                100.0 * s.slowest_tenth_share
            );
        }
    }
    if let Some(t) = &i.truncated {
        println!("{t}; the complete messages before the cut are counted");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Nine 1 s steps and one of 91 s: the slowest tenth holds 91 % of the time.
    #[test]
    fn step_times_show_the_share_of_the_slowest_tenth() {
        let ns: Vec<u64> = [1u64, 1, 1, 91, 1, 1, 1, 1, 1, 1]
            .iter()
            .map(|s| s * 1_000_000_000)
            .collect();
        let t = step_times("solid".into(), ns).unwrap();
        assert_eq!(t.steps, 10);
        assert_eq!(t.median_s, 1.0);
        assert_eq!(t.max_s, 91.0);
        assert!((t.slowest_tenth_share - 0.91).abs() < 1e-12);
        assert!(step_times("fluid".into(), vec![]).is_none());
    }
}
