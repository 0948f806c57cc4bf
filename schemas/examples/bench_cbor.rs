//! The crate's own CBOR reader (`cbor.rs`, the fast path of `wire::decode`) against ciborium
//! alone, on the replies and calls a coupled run sends: is the 466-line reader worth keeping?
//!
//! `cargo run --release -p schemas --no-default-features --example bench_cbor [REPEATS]`
//!
//! Prints, for each message, its size and the median time of a decode by each reader, and
//! checks that both give the same message.

use schemas::wire::{self, Call, Reply, ReplyData, Request, PROTOCOL_VERSION};
use schemas::{Field, Location, StepOutcome, Value};
use std::collections::BTreeMap;
use std::time::Instant;

fn field_reply(names: &[(&str, usize, u32)]) -> Reply {
    let mut values = BTreeMap::new();
    for (k, &(name, n, components)) in names.iter().enumerate() {
        // Not constant data: a reader could not take a shortcut.
        let data: Vec<f64> = (0..n * components as usize)
            .map(|i| (i as f64 * 0.37 + k as f64).sin())
            .collect();
        let field = Field::vector(Location::GridCells, 3, components, data);
        values.insert(name.to_string(), Value::Field(field));
    }
    Reply::ok(12, ReplyData::Values { values })
}

fn median_s(repeats: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..repeats)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn bench<T>(name: &str, bytes: &[u8], repeats: usize)
where
    T: serde::de::DeserializeOwned + wire::HasVersion + PartialEq + std::fmt::Debug,
{
    let fast: T = wire::decode(bytes).expect("the crate's reader decodes it");
    let reference: T = ciborium::from_reader(bytes).expect("ciborium decodes it");
    assert_eq!(fast, reference, "{name}: the two readers disagree");
    let t_fast = median_s(repeats, || {
        std::hint::black_box(wire::decode::<T>(std::hint::black_box(bytes)).ok());
    });
    let t_ref = median_s(repeats, || {
        std::hint::black_box(ciborium::from_reader::<T, _>(std::hint::black_box(bytes)).ok());
    });
    println!(
        "| {name} | {:.3} MB | {:.4} ms | {:.4} ms | {:.1}x | {:.2} GB/s | {:.2} GB/s |",
        bytes.len() as f64 / 1e6,
        t_fast * 1e3,
        t_ref * 1e3,
        t_ref / t_fast,
        bytes.len() as f64 / t_fast / 1e9,
        bytes.len() as f64 / t_ref / 1e9,
    );
}

fn main() {
    let repeats: usize = match std::env::args().nth(1).map(|a| a.parse()) {
        None => 21,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!("usage: bench_cbor [REPEATS > 0]");
            std::process::exit(2);
        }
    };
    println!("median of {repeats} decodes each");
    println!("| message | size | crate's reader | ciborium | ratio | crate GB/s | ciborium GB/s |");
    println!("|---|---|---|---|---|---|---|");
    let step = Reply::ok(5, ReplyData::Step(StepOutcome::completed(1.25, 10)));
    bench::<Reply>("do_step reply", &wire::encode(&step).unwrap(), repeats * 50);
    let call = Request {
        v: PROTOCOL_VERSION,
        seq: 9,
        sim_time: 1.0,
        call: Call::DoStep { t: 1.0, dt: 0.01 },
    };
    bench::<Request>("do_step call", &wire::encode(&call).unwrap(), repeats * 50);
    // A2.1's fluid grid is 325 x 80 cells; its coupling reply carries pressure, Darcy force
    // (2 components) and the wet fraction.
    let cells = 325 * 80;
    let fluid = field_reply(&[
        ("pressure", cells, 1),
        ("darcy_force", cells, 2),
        ("wet_fraction", cells, 1),
    ]);
    bench::<Reply>(
        "A2.1 fluid coupling reply",
        &wire::encode(&fluid).unwrap(),
        repeats,
    );
    // The solid's nodes (about 4,000) with positions and velocities.
    let solid = field_reply(&[("nodes", 4000, 2), ("velocity", 4000, 2)]);
    bench::<Reply>("solid nodes reply", &wire::encode(&solid).unwrap(), repeats);
    let big = field_reply(&[("x", 1_000_000, 1)]);
    bench::<Reply>(
        "1M-entry field (8 MB)",
        &wire::encode(&big).unwrap(),
        repeats,
    );
    let mut values = BTreeMap::new();
    if let ReplyData::Values { values: v } = big.ok.clone().unwrap() {
        values = v;
    }
    let set = Request {
        v: PROTOCOL_VERSION,
        seq: 10,
        sim_time: 1.0,
        call: Call::Set { values },
    };
    bench::<Request>(
        "set of a 1M-entry field",
        &wire::encode(&set).unwrap(),
        repeats,
    );
}
