//! The wire protocol: a versioned CBOR envelope. `WIRE.md` in this crate documents it for
//! implementers in other languages; keep the two in step.

use crate::model::{ModelError, Params, StepOutcome};
use crate::value::{ComponentInfo, Value};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Bumped on any incompatible change of the messages. A message of another version is
/// refused, never misread.
pub const PROTOCOL_VERSION: u32 = 1;

/// A call from the master to a component (FMI 3.0 Co-Simulation, with fields).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum Call {
    Describe,
    Instantiate {
        params: Params,
    },
    EnterInitialization {
        start_time: f64,
        stop_time: f64,
    },
    ExitInitialization,
    /// Set inputs; a BTreeMap so that the bytes of a call are deterministic.
    Set {
        values: BTreeMap<String, Value>,
    },
    Get {
        names: Vec<String>,
    },
    DoStep {
        t: f64,
        dt: f64,
    },
    GetState,
    SetState {
        #[serde(with = "serde_bytes")]
        state: Vec<u8>,
    },
    Terminate,
}

impl Call {
    /// The operation's name on the wire.
    pub fn op(&self) -> &'static str {
        match self {
            Call::Describe => "describe",
            Call::Instantiate { .. } => "instantiate",
            Call::EnterInitialization { .. } => "enter_initialization",
            Call::ExitInitialization => "exit_initialization",
            Call::Set { .. } => "set",
            Call::Get { .. } => "get",
            Call::DoStep { .. } => "do_step",
            Call::GetState => "get_state",
            Call::SetState { .. } => "set_state",
            Call::Terminate => "terminate",
        }
    }
}

/// What a successful call returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ReplyData {
    /// Acknowledgement of a call that returns nothing.
    Done,
    Info(ComponentInfo),
    Values {
        values: BTreeMap<String, Value>,
    },
    Step(StepOutcome),
    State {
        #[serde(with = "serde_bytes")]
        state: Vec<u8>,
    },
}

/// The envelope of a call.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Request {
    /// Protocol version, [`PROTOCOL_VERSION`].
    pub v: u32,
    /// Sequence number chosen by the caller; echoed in the reply.
    pub seq: u64,
    /// Simulation time of the master when it sent the call \[s\].
    pub sim_time: f64,
    pub call: Call,
}

/// The envelope of a reply: exactly one of `ok` and `error` is present.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reply {
    pub v: u32,
    pub seq: u64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ok: Option<ReplyData>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<ModelError>,
}

impl Reply {
    pub fn ok(seq: u64, data: ReplyData) -> Self {
        Reply {
            v: PROTOCOL_VERSION,
            seq,
            ok: Some(data),
            error: None,
        }
    }
    pub fn error(seq: u64, error: ModelError) -> Self {
        Reply {
            v: PROTOCOL_VERSION,
            seq,
            ok: None,
            error: Some(error),
        }
    }
    pub fn into_result(self) -> Result<ReplyData, ModelError> {
        match (self.ok, self.error) {
            (_, Some(e)) => Err(e),
            (Some(d), None) => Ok(d),
            (None, None) => Err(ModelError::Protocol(
                "reply has neither ok nor error".into(),
            )),
        }
    }
}

/// Errors of encoding and decoding.
#[derive(Debug, thiserror::Error)]
pub enum WireError {
    #[error("malformed message: {0}")]
    Malformed(String),
    #[error("protocol version {found} is not the supported version {expected}")]
    Version { found: u32, expected: u32 },
    #[error("cannot encode message: {0}")]
    Encode(String),
}

impl From<WireError> for ModelError {
    fn from(e: WireError) -> Self {
        ModelError::Protocol(e.to_string())
    }
}

pub fn encode<T: Serialize>(message: &T) -> Result<Vec<u8>, WireError> {
    let mut out = Vec::new();
    ciborium::into_writer(message, &mut out).map_err(|e| WireError::Encode(e.to_string()))?;
    Ok(out)
}

#[derive(Deserialize)]
struct VersionOnly {
    v: u32,
}

/// Decode an envelope (request or reply), refusing another protocol version.
///
/// The message is first read by the crate's own CBOR reader (`cbor.rs`), which borrows byte strings from `bytes`
/// (one copy per field instead of three); a message it does not take (or cannot read) is
/// decoded again by ciborium, so errors and unusual encodings are ciborium's.
pub fn decode<T: serde::de::DeserializeOwned + HasVersion>(bytes: &[u8]) -> Result<T, WireError> {
    let m = match crate::cbor::from_slice::<T>(bytes) {
        Ok(m) => Ok(m),
        Err(_) => ciborium::from_reader::<T, _>(bytes),
    };
    check_version(m, bytes)
}

/// [`decode`] with ciborium only (the reference the fast path is tested against).
#[cfg(test)]
pub(crate) fn decode_with_ciborium<T: serde::de::DeserializeOwned + HasVersion>(
    bytes: &[u8],
) -> Result<T, WireError> {
    check_version(ciborium::from_reader::<T, _>(bytes), bytes)
}

fn check_version<T: HasVersion>(
    decoded: Result<T, ciborium::de::Error<std::io::Error>>,
    bytes: &[u8],
) -> Result<T, WireError> {
    match decoded {
        Ok(m) if m.version() == PROTOCOL_VERSION => Ok(m),
        Ok(m) => Err(WireError::Version {
            found: m.version(),
            expected: PROTOCOL_VERSION,
        }),
        Err(e) => {
            // A message of another version may not parse at all; say which it is.
            match ciborium::from_reader::<VersionOnly, _>(bytes) {
                Ok(vo) if vo.v != PROTOCOL_VERSION => Err(WireError::Version {
                    found: vo.v,
                    expected: PROTOCOL_VERSION,
                }),
                _ => Err(WireError::Malformed(e.to_string())),
            }
        }
    }
}

/// The sequence number of a message that may not decode fully (to answer it anyway): the
/// map is read entry by entry up to `seq`, so a message damaged after it still gives it.
pub fn peek_seq(bytes: &[u8]) -> Option<u64> {
    struct SeqOnly(Option<u64>);
    struct SeqVisitor;
    impl<'de> serde::de::Visitor<'de> for SeqVisitor {
        type Value = SeqOnly;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a message map")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<SeqOnly, A::Error> {
            while let Some(key) = map.next_key::<String>()? {
                if key == "seq" {
                    return Ok(SeqOnly(map.next_value::<u64>().ok()));
                }
                map.next_value::<serde::de::IgnoredAny>()?;
            }
            Ok(SeqOnly(None))
        }
    }
    impl<'de> Deserialize<'de> for SeqOnly {
        fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            d.deserialize_map(SeqVisitor)
        }
    }
    ciborium::from_reader::<SeqOnly, _>(bytes)
        .ok()
        .and_then(|s| s.0)
}

pub trait HasVersion {
    fn version(&self) -> u32;
}
impl HasVersion for Request {
    fn version(&self) -> u32 {
        self.v
    }
}
impl HasVersion for Reply {
    fn version(&self) -> u32 {
        self.v
    }
}

/// `Vec<f64>` as one CBOR byte string of little-endian f64 (numpy: `frombuffer(b, '<f8')`).
pub mod f64_le_bytes {
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(data: &[f64], s: S) -> Result<S::Ok, S::Error> {
        #[cfg(target_endian = "little")]
        {
            s.serialize_bytes(bytemuck::cast_slice(data))
        }
        #[cfg(not(target_endian = "little"))]
        {
            let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
            s.serialize_bytes(&bytes)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        d.deserialize_byte_buf(super::LeBytes::<8, f64>(f64::from_le_bytes, "f64"))
    }
}

/// `Vec<u32>` as one CBOR byte string of little-endian u32.
pub mod u32_le_bytes {
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(data: &[u32], s: S) -> Result<S::Ok, S::Error> {
        #[cfg(target_endian = "little")]
        {
            s.serialize_bytes(bytemuck::cast_slice(data))
        }
        #[cfg(not(target_endian = "little"))]
        {
            let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
            s.serialize_bytes(&bytes)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u32>, D::Error> {
        d.deserialize_byte_buf(super::LeBytes::<4, u32>(u32::from_le_bytes, "u32"))
    }
}

/// Reads a byte string of little-endian numbers straight into their `Vec` (one copy). It
/// takes what `serde_bytes::ByteBuf` takes (bytes, a text, a sequence of u8), with the same
/// `expecting` text, so that the errors of a bad message stay as they were.
struct LeBytes<const N: usize, T>(fn([u8; N]) -> T, &'static str);

impl<'de, const N: usize, T> serde::de::Visitor<'de> for LeBytes<N, T> {
    type Value = Vec<T>;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("byte array")
    }

    fn visit_bytes<E: serde::de::Error>(self, bytes: &[u8]) -> Result<Vec<T>, E> {
        if !bytes.len().is_multiple_of(N) {
            return Err(E::custom(format!(
                "{} array of {} bytes is not a multiple of {N}",
                self.1,
                bytes.len()
            )));
        }
        let mut out = Vec::with_capacity(bytes.len() / N);
        // As fast as a memcpy once optimised (measured), and right on any byte order.
        out.extend(
            bytes
                .chunks_exact(N)
                .map(|c| (self.0)(<[u8; N]>::try_from(c).unwrap_or([0; N]))),
        );
        Ok(out)
    }

    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Vec<T>, E> {
        self.visit_bytes(v.as_bytes())
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
        let mut bytes = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(4096));
        while let Some(b) = seq.next_element::<u8>()? {
            bytes.push(b);
        }
        self.visit_bytes(&bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::value::{Field, Location};

    #[test]
    fn field_round_trips_bit_exact() {
        let data = vec![1.5, -0.0, f64::MIN_POSITIVE, 1e300, std::f64::consts::PI];
        let mut values = BTreeMap::new();
        values.insert(
            "p".to_string(),
            Value::Field(Field::scalar(Location::GridCells, 7, data)),
        );
        let req = Request {
            v: PROTOCOL_VERSION,
            seq: 3,
            sim_time: 0.25,
            call: Call::Set { values },
        };
        let bytes = encode(&req).unwrap();
        let back: Request = decode(&bytes).unwrap();
        assert_eq!(back, req);
    }

    #[test]
    fn f64_array_is_little_endian_bytes_on_the_wire() {
        let f = Field::scalar(Location::Free, 0, vec![1.0]);
        let bytes = encode(&f).unwrap();
        // CBOR byte string of length 8 (0x48) followed by 1.0 in little-endian.
        let needle = [0x48, 0, 0, 0, 0, 0, 0, 0xf0, 0x3f];
        assert!(
            bytes.windows(needle.len()).any(|w| w == needle),
            "{bytes:x?}"
        );
    }

    #[test]
    fn other_version_is_refused_not_misread() {
        let req = Request {
            v: 99,
            seq: 1,
            sim_time: 0.0,
            call: Call::Describe,
        };
        let bytes = encode(&req).unwrap();
        match decode::<Request>(&bytes) {
            Err(WireError::Version {
                found: 99,
                expected: PROTOCOL_VERSION,
            }) => {}
            other => panic!("expected a version error, got {other:?}"),
        }
    }

    #[test]
    fn garbage_is_malformed() {
        assert!(matches!(
            decode::<Request>(&[0xff, 0x00, 0x13]),
            Err(WireError::Malformed(_))
        ));
    }
}
