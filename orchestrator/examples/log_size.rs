//! What the compact encoding does to a log: copies the calls, replies and derived channels
//! of LOG into a new log through the recorder (compact encoding, zstd) and prints the sizes
//! and the time the writer took.
//!
//! `cargo run --release -p orchestrator --example log_size -- LOG.mcap OUT.mcap [--level N]`

use orchestrator::recorder::{read_log, Recorder};
use schemas::bus::Traffic;
use std::time::Instant;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(input), Some(output)) = (args.get(1), args.get(2)) else {
        return Err("usage: log_size LOG.mcap OUT.mcap".into());
    };
    let read = Instant::now();
    let (messages, complete) = read_log(std::path::Path::new(input))?;
    let read_s = read.elapsed().as_secs_f64();
    let original: u64 = messages.iter().map(|m| m.data.len() as u64).sum();
    let write = Instant::now();
    let mut recorder =
        Recorder::create(std::path::Path::new(output), Some(mcap::Compression::Zstd))
            .map_err(|e| e.to_string())?;
    let mut per_topic: std::collections::BTreeMap<String, (u64, u64)> = Default::default();
    for m in &messages {
        let e = per_topic.entry(m.topic.clone()).or_default();
        e.0 += 1;
        e.1 += m.data.len() as u64;
        let parts: Vec<&str> = m.topic.trim_start_matches('/').split('/').collect();
        match (parts.as_slice(), m.message_encoding.as_str()) {
            ([role, direction @ ("call" | "reply")], "cbor") => recorder.record(&Traffic {
                role,
                direction: if *direction == "call" {
                    "call"
                } else {
                    "reply"
                },
                op: "",
                send_time_ns: m.log_time,
                sim_time: 0.0,
                bytes: &m.data,
            }),
            _ => {
                let value: serde_json::Value =
                    serde_json::from_slice(&m.data).map_err(|e| e.to_string())?;
                let name = m.schema.as_ref().map(|s| s.0.clone()).unwrap_or_default();
                recorder.json(&m.topic, &name, "{}", m.log_time, &value);
            }
        }
        if m.topic == "/report/timeseries" {
            recorder.flush().map_err(|e| e.to_string())?;
        }
    }
    recorder.finish().map_err(|e| e.to_string())?;
    let write_s = write.elapsed().as_secs_f64();
    let size = |p: &str| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
    println!(
        "{input}: {} bytes ({} messages, {original} bytes of messages{}), read in {read_s:.1} s",
        size(input),
        messages.len(),
        if complete { "" } else { ", cut short" }
    );
    println!(
        "{output}: {} bytes, written in {write_s:.1} s ({:.1} MB/s of messages)",
        size(output),
        original as f64 / write_s / 1e6
    );
    for (topic, (n, bytes)) in per_topic {
        println!("  {topic:<24} {n:>8} messages {bytes:>14} bytes");
    }
    // The copy must read back as the original.
    let (copied, _) = read_log(std::path::Path::new(output))?;
    let same = copied.len() == messages.len()
        && copied
            .iter()
            .zip(&messages)
            .all(|(a, b)| a.topic == b.topic && a.data == b.data);
    println!("read back byte for byte: {same}");
    Ok(())
}
