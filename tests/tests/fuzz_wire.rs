//! The wire decoder fuzzed (no nightly needed): random bytes, valid messages mutated, and
//! random CBOR trees built from the protocol's own words, fed to everything that reads bytes
//! from another process:
//! - `wire::decode` as a request and as a reply, and `wire::peek_seq`;
//! - a component in step mode (`Component::handle_bytes`, the whole path from the bytes of a
//!   call to the bytes of its reply), whose reply must itself decode, with the call's
//!   sequence number when the call had one.
//!
//! A panic fails the test and prints the input (hex) and the seed that made it. The default
//! run (20,000 inputs, a few seconds) is part of the tests; the long run is
//!
//! ```text
//! WIRE_FUZZ_INPUTS=1000000 cargo test --release -p tests --test fuzz_wire -- --nocapture
//! ```
//!
//! (`WIRE_FUZZ_SEED` picks another sequence of inputs).

use schemas::wire::{self, Call, Reply, ReplyData, Request};
use schemas::{Component, Field, Location, ModelError, StepOutcome, Value, PROTOCOL_VERSION};
use std::collections::BTreeMap;
use std::time::Instant;

/// xorshift64*: a small deterministic generator, so that a failure is reproduced by its seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn byte(&mut self) -> u8 {
        self.next() as u8
    }
    fn chance(&mut self, one_in: usize) -> bool {
        self.below(one_in) == 0
    }
}

fn field(data: Vec<f64>) -> Value {
    Value::Field(Field::scalar(Location::GridCells, 0, data))
}

/// Valid messages of every kind, the seeds of the mutations.
fn seeds() -> Vec<Vec<u8>> {
    let mut values = BTreeMap::new();
    values.insert("u".to_string(), field(vec![0.5, -1.0, 3.25]));
    let mut every = values.clone();
    every.insert("n".into(), Value::i64(-7));
    every.insert("b".into(), Value::bool(true));
    every.insert("s".into(), Value::text("grès"));
    every.insert(
        "i".into(),
        Value::Indices(schemas::IndexField {
            location: Location::SolidTriangles,
            mesh_version: 3,
            components: 3,
            data: vec![0, 1, 2, 2, 1, 3],
        }),
    );
    let calls = vec![
        Call::Describe,
        Call::Instantiate {
            params: serde_json::json!({"n": 3, "a": 1.0, "c": 0.5, "x0": 2.0, "nested": {"k": [1, 2.5, "x"]}}),
        },
        Call::EnterInitialization {
            start_time: 0.0,
            stop_time: 1.0,
        },
        Call::ExitInitialization,
        Call::Set { values },
        Call::Set {
            values: every.clone(),
        },
        Call::Get {
            names: vec!["x".into(), "u".into(), "steps".into()],
        },
        Call::DoStep { t: 0.0, dt: 0.1 },
        Call::GetState,
        Call::SetState {
            state: vec![1, 2, 3, 4],
        },
        Call::Terminate,
    ];
    let mut out: Vec<Vec<u8>> = calls
        .into_iter()
        .enumerate()
        .map(|(i, call)| {
            wire::encode(&Request {
                v: PROTOCOL_VERSION,
                seq: i as u64 + 1,
                sim_time: 0.25 * i as f64,
                call,
            })
            .expect("a valid request encodes")
        })
        .collect();
    let replies = [
        Reply::ok(1, ReplyData::Done),
        Reply::ok(2, ReplyData::Values { values: every }),
        Reply::ok(3, ReplyData::Step(StepOutcome::completed(0.1, 4))),
        Reply::ok(4, ReplyData::State { state: vec![9; 40] }),
        Reply::error(5, ModelError::BadValue("`u` is NaN".into())),
        Reply::ok(
            6,
            ReplyData::Info(schemas::Model::describe(&tests::OdeModel::new())),
        ),
    ];
    out.extend(
        replies
            .iter()
            .map(|r| wire::encode(r).expect("a valid reply encodes")),
    );
    out
}

/// CBOR heads that make decoders work hardest: huge and indefinite lengths, tags, floats of
/// every width, simple values, break codes.
const NASTY: &[&[u8]] = &[
    &[0x1b, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff],
    &[0x5b, 0x7f, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff],
    &[0x7b, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00],
    &[0x9b, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff],
    &[0xbb, 0x7f, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff],
    &[0x5f, 0x41, 0x00, 0xff],
    &[0x9f, 0x9f, 0x9f, 0xff],
    &[0xbf, 0x61, 0x76, 0x01, 0xff],
    &[0xc2, 0x49, 0x01, 0, 0, 0, 0, 0, 0, 0, 0],
    &[0xd9, 0xd9, 0xf7],
    &[0xf9, 0x7e, 0x00],
    &[0xfa, 0x7f, 0x80, 0x00, 0x00],
    &[0xfb, 0x7f, 0xf8, 0, 0, 0, 0, 0, 1],
    &[0xf8, 0x20],
    &[0xf7],
    &[0xff],
    &[0x3b, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff],
];

fn mutate(rng: &mut Rng, m: &mut Vec<u8>, seeds: &[Vec<u8>]) {
    // Half the time one mutation (most messages stay nearly valid and reach deep into the
    // decoder), else up to eight.
    let count = if rng.chance(2) { 1 } else { 1 + rng.below(8) };
    for _ in 0..count {
        let len = m.len();
        match rng.below(9) {
            0 if len > 0 => {
                let i = rng.below(len);
                m[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                m[i] = rng.byte();
            }
            2 => {
                let i = rng.below(len + 1);
                let extra: Vec<u8> = (0..1 + rng.below(8)).map(|_| rng.byte()).collect();
                m.splice(i..i, extra);
            }
            3 if len > 0 => {
                let i = rng.below(len);
                let j = (i + 1 + rng.below(16)).min(len);
                m.drain(i..j);
            }
            4 => m.truncate(rng.below(len + 1)),
            5 => {
                let i = rng.below(len + 1);
                let nasty = NASTY[rng.below(NASTY.len())];
                m.splice(i..i, nasty.iter().copied());
            }
            6 if len > 0 => {
                // Overwrite in place with a nasty head (lengths that claim the rest).
                let i = rng.below(len);
                let nasty = NASTY[rng.below(NASTY.len())];
                for (k, b) in nasty.iter().enumerate() {
                    if i + k < len {
                        m[i + k] = *b;
                    }
                }
            }
            7 => {
                // Splice a piece of another message.
                let other = &seeds[rng.below(seeds.len())];
                let a = rng.below(other.len());
                let b = (a + rng.below(64)).min(other.len());
                let i = rng.below(len + 1);
                m.splice(i..i, other[a..b].iter().copied());
            }
            _ if len > 1 => {
                // Duplicate a range (repeated keys, nested repeats).
                let i = rng.below(len);
                let j = (i + 1 + rng.below(32)).min(len);
                let piece = m[i..j].to_vec();
                m.splice(j..j, piece);
            }
            _ => m.push(rng.byte()),
        }
    }
}

/// Words of the protocol, so that random trees reach past the first key.
const WORDS: &[&str] = &[
    "v",
    "seq",
    "sim_time",
    "call",
    "op",
    "ok",
    "error",
    "kind",
    "message",
    "type",
    "values",
    "names",
    "params",
    "t",
    "dt",
    "state",
    "start_time",
    "stop_time",
    "value",
    "location",
    "mesh_version",
    "components",
    "data",
    "describe",
    "instantiate",
    "set",
    "get",
    "do_step",
    "set_state",
    "get_state",
    "terminate",
    "field",
    "indices",
    "f64",
    "i64",
    "bool",
    "text",
    "grid_cells",
    "solid_nodes",
    "u",
    "x",
    "steps",
    "done",
    "step",
    "time_reached",
    "early_return",
    "substeps",
    "note",
    "exit_initialization",
    "enter_initialization",
];

fn cbor_head(out: &mut Vec<u8>, major: u8, n: u64) {
    let m = major << 5;
    match n {
        0..=23 => out.push(m | n as u8),
        24..=0xff => out.extend([m | 24, n as u8]),
        0x100..=0xffff => {
            out.push(m | 25);
            out.extend((n as u16).to_be_bytes());
        }
        0x1_0000..=0xffff_ffff => {
            out.push(m | 26);
            out.extend((n as u32).to_be_bytes());
        }
        _ => {
            out.push(m | 27);
            out.extend(n.to_be_bytes());
        }
    }
}

fn text(out: &mut Vec<u8>, s: &str) {
    cbor_head(out, 3, s.len() as u64);
    out.extend(s.as_bytes());
}

/// A random CBOR item: maps keyed by protocol words, numbers at the edges.
fn tree(rng: &mut Rng, out: &mut Vec<u8>, depth: usize) {
    let leaf = depth > 4 || rng.chance(3);
    match if leaf { rng.below(6) } else { 6 + rng.below(2) } {
        0 => cbor_head(
            out,
            0,
            [0, 1, 23, 24, 255, u32::MAX as u64, u64::MAX][rng.below(7)],
        ),
        1 => cbor_head(out, 1, rng.next() >> rng.below(64)),
        2 => {
            out.push(0xfb);
            let v = [0.0, -0.0, 1.5, f64::NAN, f64::INFINITY, -1e308, 5e-324][rng.below(7)];
            out.extend(v.to_be_bytes());
        }
        3 => text(out, WORDS[rng.below(WORDS.len())]),
        4 => {
            let n = [0usize, 1, 8, 24, 64][rng.below(5)];
            cbor_head(out, 2, n as u64);
            out.extend((0..n).map(|_| rng.byte()));
        }
        5 => out.push([0xf4, 0xf5, 0xf6, 0xf7][rng.below(4)]),
        6 => {
            let n = rng.below(6);
            cbor_head(out, 4, n as u64);
            for _ in 0..n {
                tree(rng, out, depth + 1);
            }
        }
        _ => {
            let n = 1 + rng.below(5);
            cbor_head(out, 5, n as u64);
            for _ in 0..n {
                text(out, WORDS[rng.below(WORDS.len())]);
                tree(rng, out, depth + 1);
            }
        }
    }
}

/// A component in step mode (3 entries), as the master leaves it after initialisation.
fn stepping_component() -> Component<tests::OdeModel> {
    let mut c = Component::new(tests::OdeModel::new());
    let calls = [
        Call::Instantiate {
            params: serde_json::json!({"n": 3, "a": 0.7, "c": 0.3, "x0": 1.0}),
        },
        Call::EnterInitialization {
            start_time: 0.0,
            stop_time: 1.0,
        },
        Call::ExitInitialization,
    ];
    for call in calls {
        c.call(call).expect("the ODE component initialises");
    }
    c
}

/// Everything that reads `input`; a panic propagates.
fn exercise(input: &[u8], component: &mut Component<tests::OdeModel>) {
    let request = wire::decode::<Request>(input);
    let _ = wire::decode::<Reply>(input);
    let peeked = wire::peek_seq(input);
    let reply_bytes = component.handle_bytes(input);
    let reply: Reply = wire::decode(&reply_bytes).unwrap_or_else(|e| {
        panic!("the component's reply does not decode ({e}): {reply_bytes:x?}")
    });
    match &request {
        Ok(r) => assert_eq!(reply.seq, r.seq, "the reply must echo the call's seq"),
        Err(_) => {
            assert!(reply.error.is_some(), "an undecodable call got {reply:?}");
            assert_eq!(reply.seq, peeked.unwrap_or(0));
        }
    }
    if component.state() == schemas::State::Terminated {
        *component = stepping_component();
    }
}

fn env_number(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

#[test]
fn the_wire_decoder_survives_random_and_mutated_messages() {
    let inputs = env_number("WIRE_FUZZ_INPUTS", 20_000);
    let seed = env_number("WIRE_FUZZ_SEED", 0x5eed_da3b_0000_0001) | 1;
    let seeds = seeds();
    let mut rng = Rng(seed);
    let mut component = stepping_component();
    let start = Instant::now();
    let (mut decoded, mut bytes_total) = (0u64, 0u64);
    // Panics are reported with the input; the default hook's message stays quiet.
    for k in 0..inputs {
        let input = match k % 4 {
            0 => (0..rng.below(256)).map(|_| rng.byte()).collect(),
            1 | 2 => {
                let mut m = seeds[rng.below(seeds.len())].clone();
                mutate(&mut rng, &mut m, &seeds);
                m
            }
            _ => {
                let mut m = Vec::new();
                tree(&mut rng, &mut m, 0);
                if rng.chance(4) {
                    mutate(&mut rng, &mut m, &seeds);
                }
                m
            }
        };
        bytes_total += input.len() as u64;
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            exercise(&input, &mut component)
        }));
        if outcome.is_err() {
            panic!("input {k} (seed {seed:#x}) panicked: {input:02x?}");
        }
        if wire::decode::<Request>(&input).is_ok() || wire::decode::<Reply>(&input).is_ok() {
            decoded += 1;
        }
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "wire fuzz: {inputs} inputs ({bytes_total} bytes, {decoded} decoded as a request or a reply) in {secs:.1} s, {:.0} inputs/s, no panic",
        inputs as f64 / secs
    );
    // The generator must reach past the decoder's first refusal often, or it tests little:
    // at least 2 % of the inputs must decode (the mutated valid messages that stay valid).
    assert!(
        decoded * 50 > inputs,
        "only {decoded} of {inputs} inputs decoded: the mutations are too coarse"
    );
}
