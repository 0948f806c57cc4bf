//! The fast path against ciborium on the same bytes: whatever this deserializer accepts,
//! ciborium must accept with the same value, and `wire::decode` must give what ciborium
//! alone gives (values, and error messages).

use crate::model::{ModelError, StepOutcome};
use crate::value::{
    Causality, ComponentInfo, Field, IndexField, Location, Value, ValueKind, VariableInfo,
};
use crate::wire::{
    decode, decode_with_ciborium, encode, Call, HasVersion, Reply, ReplyData, Request,
    PROTOCOL_VERSION,
};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::collections::BTreeMap;

/// Checks the fast path on `bytes`; true when it took them.
fn agrees<T: Serialize + DeserializeOwned + HasVersion + std::fmt::Debug>(bytes: &[u8]) -> bool {
    let fast = super::from_slice::<T>(bytes);
    let slow = ciborium::from_reader::<T, _>(bytes);
    if let Ok(f) = &fast {
        match &slow {
            // Compared by their encodings: NaN != NaN, but their bits must agree.
            Ok(s) => assert_eq!(
                encode(f).unwrap(),
                encode(s).unwrap(),
                "fast and ciborium differ on {bytes:x?}"
            ),
            Err(e) => panic!("the fast path took what ciborium refuses ({e}): {f:?}"),
        }
    }
    match (decode::<T>(bytes), decode_with_ciborium::<T>(bytes)) {
        (Ok(a), Ok(b)) => assert_eq!(encode(&a).unwrap(), encode(&b).unwrap()),
        (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
        (a, b) => panic!("decode gave {a:?}, ciborium {b:?}"),
    }
    fast.is_ok()
}

fn every_value() -> BTreeMap<String, Value> {
    let mut v = BTreeMap::new();
    v.insert("a_f64".into(), Value::f64(-1.25e-300));
    v.insert("b_f64_half".into(), Value::f64(0.5));
    v.insert("c_f64_single".into(), Value::f64(0.1f32 as f64));
    v.insert("d_i64_min".into(), Value::i64(i64::MIN));
    v.insert("e_i64_max".into(), Value::i64(i64::MAX));
    v.insert("f_i64_neg".into(), Value::i64(-24));
    v.insert("g_bool".into(), Value::bool(true));
    v.insert("h_bool".into(), Value::bool(false));
    v.insert("i_text".into(), Value::text("grès, 岩, 🪨"));
    v.insert("j_text_long".into(), Value::text("é".repeat(5000)));
    let data: Vec<f64> = (0..1000)
        .map(|i| (i as f64 - 500.0) * std::f64::consts::PI.powi(i % 40 - 20))
        .chain([0.0, -0.0, f64::MIN_POSITIVE, f64::MAX, 5e-324])
        .collect();
    v.insert(
        "k_field".into(),
        Value::Field(Field::vector(Location::SolidNodes, 7, 1, data)),
    );
    v.insert(
        "l_field_empty".into(),
        Value::Field(Field::scalar(Location::Sensors, 0, vec![])),
    );
    v.insert(
        "m_field_nan".into(),
        Value::Field(Field::vector(
            Location::GridFacesX,
            u64::MAX,
            2,
            vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1.0],
        )),
    );
    v.insert(
        "n_indices".into(),
        Value::Indices(IndexField {
            location: Location::SolidTriangles,
            mesh_version: 3,
            components: 3,
            data: vec![0, 1, 2, u32::MAX, 65536, 7],
        }),
    );
    v
}

fn requests() -> Vec<Request> {
    let calls = vec![
        Call::Describe,
        Call::Instantiate {
            params: serde_json::json!({
                "n": 3, "neg": -7, "big": u64::MAX, "x": 1.5, "s": "text",
                "list": [1, -2.5, null, true, {"deep": [[[]]]}], "none": null
            }),
        },
        Call::EnterInitialization {
            start_time: 0.0,
            stop_time: 1e9,
        },
        Call::ExitInitialization,
        Call::Set {
            values: every_value(),
        },
        Call::Get {
            names: vec!["u".into(), "".into(), "ü".into()],
        },
        Call::DoStep { t: 0.1, dt: 1e-3 },
        Call::GetState,
        Call::SetState {
            state: (0..=255).collect(),
        },
        Call::SetState {
            state: vec![0xab; 10_000],
        },
        Call::Terminate,
    ];
    calls
        .into_iter()
        .enumerate()
        .map(|(i, call)| Request {
            v: PROTOCOL_VERSION,
            seq: [0, 23, 24, 255, 256, 65535, 65536, u32::MAX as u64, u64::MAX][i % 9],
            sim_time: i as f64 * 0.37,
            call,
        })
        .collect()
}

fn replies() -> Vec<Reply> {
    let info = ComponentInfo {
        name: "ode".into(),
        version: "0.1".into(),
        role: "solid".into(),
        variables: vec![
            VariableInfo::field("u", Causality::Input, Location::GridCells, "1", 1, "in"),
            VariableInfo::of_kind(
                "tri",
                Causality::Output,
                ValueKind::Indices,
                Location::SolidTriangles,
                "1",
                3,
                "",
            ),
        ],
        can_get_and_set_state: true,
        needs_fixed_step: false,
        batch: false,
    };
    let errors = [
        ModelError::OutOfOrder("a".into()),
        ModelError::UnknownVariable("b".into()),
        ModelError::BadValue("c".into()),
        ModelError::BadParameter("d".into()),
        ModelError::StepFailed("e".into()),
        ModelError::Protocol("f".into()),
        ModelError::BadState("g".into()),
        ModelError::Other("h".into()),
    ];
    let mut out = vec![
        Reply::ok(1, ReplyData::Done),
        Reply::ok(2, ReplyData::Info(info)),
        Reply::ok(
            3,
            ReplyData::Values {
                values: every_value(),
            },
        ),
        Reply::ok(
            4,
            ReplyData::Step(StepOutcome {
                time_reached: 0.2,
                early_return: true,
                substeps: 17,
                note: "cfl".into(),
            }),
        ),
        Reply::ok(
            5,
            ReplyData::State {
                state: vec![1, 2, 3],
            },
        ),
    ];
    out.extend(errors.into_iter().map(|e| Reply::error(6, e)));
    out
}

#[test]
fn every_message_takes_the_fast_path_and_round_trips() {
    for r in requests() {
        let bytes = encode(&r).unwrap();
        assert!(agrees::<Request>(&bytes), "fast path refused {r:?}");
        let back: Request = super::from_slice(&bytes).unwrap();
        assert_eq!(encode(&back).unwrap(), bytes);
    }
    for r in replies() {
        let bytes = encode(&r).unwrap();
        assert!(agrees::<Reply>(&bytes), "fast path refused {r:?}");
        let back: Reply = super::from_slice(&bytes).unwrap();
        assert_eq!(encode(&back).unwrap(), bytes);
    }
}

/// Bytes written by hand, as another implementation (cbor2) writes them: floats always
/// 8 bytes, keys in another order. A wrong byte order or a lost element fails here.
#[test]
fn hand_written_set_decodes_in_byte_order() {
    let mut b = vec![0xa4]; // map(4)
    b.extend([0x63, b's', b'e', b'q', 0x18, 42]); // "seq": 42 (1-byte argument)
    b.extend([0x68]);
    b.extend(b"sim_time");
    b.push(0xfb);
    b.extend(0.5f64.to_be_bytes());
    b.extend([0x61, b'v', 0x01]);
    b.extend([0x64]);
    b.extend(b"call");
    b.extend([0xa2, 0x62, b'o', b'p', 0x63, b's', b'e', b't', 0x66]);
    b.extend(b"values");
    b.extend([0xa1, 0x61, b'u', 0xa5]);
    for (k, v) in [("kind", "field"), ("location", "grid_cells")] {
        b.push(0x60 + k.len() as u8);
        b.extend(k.as_bytes());
        b.push(0x60 + v.len() as u8);
        b.extend(v.as_bytes());
    }
    b.push(0x64);
    b.extend(b"data");
    let data = [1.0f64, -2.0, 3.5e10];
    b.push(0x58); // bytes, 1-byte length
    b.push(24);
    for x in data {
        b.extend(x.to_le_bytes());
    }
    b.push(0x6a);
    b.extend(b"components");
    b.push(0x01);
    b.push(0x6c);
    b.extend(b"mesh_version");
    b.extend([0x19, 0x01, 0x00]); // 256, 2-byte argument
    if let Err(e) = super::from_slice::<Request>(&b) {
        panic!("{e}; ciborium: {:?}", decode_with_ciborium::<Request>(&b));
    }
    assert!(agrees::<Request>(&b));
    let r: Request = super::from_slice(&b).unwrap();
    assert_eq!((r.v, r.seq, r.sim_time), (1, 42, 0.5));
    match r.call {
        Call::Set { values } => {
            let f = values["u"].as_field().unwrap();
            assert_eq!(f.data, data);
            assert_eq!(
                (f.location, f.mesh_version, f.components),
                (Location::GridCells, 256, 1)
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn truncated_messages_agree() {
    for bytes in requests()
        .iter()
        .map(|r| encode(r).unwrap())
        .chain(replies().iter().map(|r| encode(r).unwrap()))
    {
        for cut in 0..bytes.len() {
            // Every cut of the small messages, a sample of the large ones.
            if bytes.len() < 2000 || cut % 97 == 0 || bytes.len() - cut < 64 {
                assert!(!agrees::<Request>(&bytes[..cut]) || cut == bytes.len());
                agrees::<Reply>(&bytes[..cut]);
            }
        }
    }
}

#[test]
fn every_byte_changed_agrees() {
    let small: Vec<Vec<u8>> = requests()
        .iter()
        .map(|r| encode(r).unwrap())
        .chain(replies().iter().map(|r| encode(r).unwrap()))
        .filter(|b| b.len() < 600)
        .collect();
    for bytes in small {
        for i in 0..bytes.len() {
            for x in [
                0x00, 0x01, 0x17, 0x18, 0x1f, 0x20, 0x40, 0x5f, 0x60, 0x7f, 0x80, 0x9f, 0xa0, 0xbf,
                0xc0, 0xd9, 0xf4, 0xf5, 0xf6, 0xf7, 0xf8, 0xf9, 0xfa, 0xfb, 0xff,
            ] {
                let mut m = bytes.clone();
                m[i] = x;
                agrees::<Request>(&m);
                agrees::<Reply>(&m);
            }
        }
    }
}

/// Wrong types and shapes where a field is expected: the same errors as before.
#[test]
fn wrong_types_agree() {
    let set = |value: ciborium::Value| {
        let call = ciborium::Value::Map(vec![
            ("op".into(), "set".into()),
            (
                "values".into(),
                ciborium::Value::Map(vec![("u".into(), value)]),
            ),
        ]);
        let msg = ciborium::Value::Map(vec![
            ("v".into(), 1.into()),
            ("seq".into(), 5.into()),
            ("sim_time".into(), ciborium::Value::Float(0.0)),
            ("call".into(), call),
        ]);
        let mut out = Vec::new();
        ciborium::into_writer(&msg, &mut out).unwrap();
        out
    };
    let field = |data: ciborium::Value| {
        ciborium::Value::Map(vec![
            ("kind".into(), "field".into()),
            ("location".into(), "free".into()),
            ("mesh_version".into(), 0.into()),
            ("components".into(), 1.into()),
            ("data".into(), data),
        ])
    };
    let cases = [
        field(ciborium::Value::Bytes(vec![0; 12])),
        field(ciborium::Value::Bytes(vec![0; 7])),
        field(ciborium::Value::Integer(3.into())),
        field(ciborium::Value::Text("abcdefgh".into())),
        field(ciborium::Value::Array(vec![0.into(); 8])),
        field(ciborium::Value::Array(vec![300.into(); 8])),
        field(ciborium::Value::Float(1.0)),
        field(ciborium::Value::Null),
        ciborium::Value::Map(vec![("kind".into(), "tensor".into())]),
        ciborium::Value::Map(vec![
            ("kind".into(), "f64".into()),
            ("value".into(), 1.into()),
        ]),
        ciborium::Value::Map(vec![
            ("kind".into(), "i64".into()),
            ("value".into(), 1.5.into()),
        ]),
        ciborium::Value::Map(vec![
            ("kind".into(), "bool".into()),
            ("value".into(), 1.into()),
        ]),
        ciborium::Value::Map(vec![
            ("kind".into(), "text".into()),
            ("value".into(), ciborium::Value::Bytes(vec![65])),
        ]),
        ciborium::Value::Map(vec![("value".into(), 1.into())]),
        ciborium::Value::Tag(24, Box::new(1.into())),
        ciborium::Value::Array(vec![]),
    ];
    for c in cases {
        agrees::<Request>(&set(c));
    }
    // The envelope itself: wrong version, missing and mistyped keys, extra keys.
    let envelope = |entries: Vec<(&str, ciborium::Value)>| {
        let m = ciborium::Value::Map(entries.into_iter().map(|(k, v)| (k.into(), v)).collect());
        let mut out = Vec::new();
        ciborium::into_writer(&m, &mut out).unwrap();
        out
    };
    let describe = || ciborium::Value::Map(vec![("op".into(), "describe".into())]);
    for e in [
        vec![
            ("v", 2.into()),
            ("seq", 1.into()),
            ("sim_time", 0.5.into()),
            ("call", describe()),
        ],
        vec![
            ("v", 1.into()),
            ("seq", 1.into()),
            ("sim_time", 0.into()),
            ("call", describe()),
        ],
        vec![
            ("v", 1.into()),
            ("seq", (-1).into()),
            ("sim_time", 0.5.into()),
            ("call", describe()),
        ],
        vec![
            ("v", "1".into()),
            ("seq", 1.into()),
            ("sim_time", 0.5.into()),
            ("call", describe()),
        ],
        vec![
            ("v", 1.into()),
            ("sim_time", 0.5.into()),
            ("call", describe()),
        ],
        vec![
            ("v", 1.into()),
            ("v", 1.into()),
            ("seq", 1.into()),
            ("sim_time", 0.5.into()),
            ("call", describe()),
        ],
        vec![
            ("v", 1.into()),
            ("seq", 1.into()),
            ("sim_time", 0.5.into()),
            ("call", describe()),
            ("extra", ciborium::Value::Array(vec![1.into()])),
        ],
        vec![
            ("v", 1.into()),
            ("seq", 1.into()),
            ("sim_time", 0.5.into()),
            (
                "call",
                ciborium::Value::Map(vec![("op".into(), "jump".into())]),
            ),
        ],
        vec![
            ("v", 1.into()),
            ("seq", 1.into()),
            ("sim_time", 0.5.into()),
            ("call", "describe".into()),
        ],
    ] {
        let bytes = envelope(e);
        agrees::<Request>(&bytes);
        agrees::<Reply>(&bytes);
    }
}

/// Indefinite lengths, tags, non-shortest headers: what the fast path leaves to ciborium
/// still decodes as before.
#[test]
fn unusual_encodings_fall_back_to_ciborium() {
    let req = Request {
        v: 1,
        seq: 9,
        sim_time: 0.0,
        call: Call::Describe,
    };
    let canonical = encode(&req).unwrap();
    // A self-described CBOR tag (55799) in front.
    let mut tagged = vec![0xd9, 0xd9, 0xf7];
    tagged.extend(&canonical);
    assert!(!agrees::<Request>(&tagged));
    assert_eq!(decode::<Request>(&tagged).unwrap(), req);
    // Indefinite-length outer map.
    let mut indefinite = canonical.clone();
    indefinite[0] = 0xbf;
    indefinite.push(0xff);
    assert!(!agrees::<Request>(&indefinite));
    assert_eq!(decode::<Request>(&indefinite).unwrap(), req);
    // A map header with an 8-byte length argument: the fast path takes it too.
    let mut long_header = vec![0xbb, 0, 0, 0, 0, 0, 0, 0, 4];
    long_header.extend(&canonical[1..]);
    assert!(agrees::<Request>(&long_header));
    // Trailing bytes are ignored by both.
    let mut trailing = canonical.clone();
    trailing.extend([0xff, 0x00]);
    assert!(agrees::<Request>(&trailing));
    // Nesting beyond the recursion limit is refused, not a stack overflow.
    let mut deep_params = encode(&Request {
        v: 1,
        seq: 9,
        sim_time: 0.0,
        call: Call::Instantiate {
            params: serde_json::json!([]),
        },
    })
    .unwrap();
    let last = deep_params.pop().unwrap();
    assert_eq!(last, 0x80);
    deep_params.extend(std::iter::repeat_n(0x81, 1000));
    deep_params.push(0x80);
    agrees::<Request>(&deep_params);
}

#[test]
fn every_half_float_agrees() {
    let head = encode(&Request {
        v: 1,
        seq: 1,
        sim_time: 0.0,
        call: Call::Describe,
    })
    .unwrap();
    // sim_time 0.0 is encoded as the half float f9 00 00; replace it by every pattern.
    let at = head
        .windows(3)
        .position(|w| w == [0xf9, 0, 0])
        .expect("a half float");
    for bits in 0..=u16::MAX {
        let mut m = head.clone();
        m[at + 1..at + 3].copy_from_slice(&bits.to_be_bytes());
        let fast: Request = super::from_slice(&m).unwrap();
        let slow: Request = ciborium::from_reader(&m[..]).unwrap();
        assert_eq!(
            fast.sim_time.to_bits(),
            slow.sim_time.to_bits(),
            "{bits:#x}"
        );
    }
}

/// SplitMix64: the random inputs of the tests below, the same in every run.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in 0..n.
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// Any f64, the special values (NaN, infinities, zeros, subnormals) often.
    fn any_f64(&mut self) -> f64 {
        const SPECIAL: [f64; 7] = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
            f64::MIN_POSITIVE / 3.0,
            f64::MAX,
        ];
        match self.below(8) {
            0 => SPECIAL[self.below(SPECIAL.len())],
            _ => f64::from_bits(self.next_u64()),
        }
    }

    /// A string of up to `max` characters, any Unicode scalar values.
    fn text(&mut self, max: usize) -> String {
        (0..self.below(max + 1))
            .filter_map(|_| char::from_u32((self.next_u64() % 0x11_0000) as u32))
            .collect()
    }
}

#[test]
fn random_bytes_agree() {
    let mut rng = Rng(1);
    for _ in 0..256 {
        let bytes: Vec<u8> = (0..rng.below(64)).map(|_| rng.next_u64() as u8).collect();
        agrees::<Request>(&bytes);
        agrees::<Reply>(&bytes);
    }
}

#[test]
fn random_fields_round_trip() {
    let mut rng = Rng(2);
    for _ in 0..256 {
        let data: Vec<f64> = (0..rng.below(300)).map(|_| rng.any_f64()).collect();
        let idx: Vec<u32> = (0..rng.below(300)).map(|_| rng.next_u64() as u32).collect();
        let seq = rng.next_u64();
        let t = rng.any_f64();
        let mesh = rng.next_u64();
        let comps = rng.next_u64() as u32;
        let i = rng.next_u64() as i64;
        let s = rng.text(40);
        let mut values = BTreeMap::new();
        values.insert(
            "f".to_string(),
            Value::Field(Field::vector(Location::Free, mesh, comps, data)),
        );
        values.insert(
            "i".to_string(),
            Value::Indices(IndexField {
                location: Location::SolidTriangles,
                mesh_version: mesh,
                components: comps,
                data: idx,
            }),
        );
        values.insert("n".to_string(), Value::i64(i));
        values.insert("x".to_string(), Value::f64(t));
        values.insert(s.clone(), Value::text(s));
        let req = Request {
            v: 1,
            seq,
            sim_time: t,
            call: Call::Set {
                values: values.clone(),
            },
        };
        let bytes = encode(&req).unwrap();
        assert!(agrees::<Request>(&bytes), "the fast path refused {req:?}");
        let reply = Reply::ok(seq, ReplyData::Values { values });
        let bytes = encode(&reply).unwrap();
        assert!(agrees::<Reply>(&bytes), "the fast path refused {reply:?}");
    }
}

#[test]
fn random_mutations_agree() {
    let msgs: Vec<Vec<u8>> = requests()
        .iter()
        .map(|r| encode(r).unwrap())
        .chain(replies().iter().map(|r| encode(r).unwrap()))
        .collect();
    let mut rng = Rng(3);
    for _ in 0..256 {
        let mut m = msgs[rng.below(msgs.len())].clone();
        let i = rng.below(m.len());
        m[i] = rng.next_u64() as u8;
        agrees::<Request>(&m);
        agrees::<Reply>(&m);
    }
}
