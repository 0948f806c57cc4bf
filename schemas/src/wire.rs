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
    /// Several calls in one message, executed in order; answered by one
    /// [`ReplyData::Batch`] that stops at the first error. A batch may not hold a batch.
    Batch {
        calls: Vec<Call>,
    },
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
            Call::Batch { .. } => "batch",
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
    /// The replies to a batch's calls, in order: all of them, or up to and including the
    /// first that is an error (its position names the call; the later calls were not made).
    Batch {
        replies: Vec<BatchReply>,
    },
}

/// One reply in a batch: exactly one of `ok` and `error`, as in [`Reply`] without its
/// version and sequence number.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchReply {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ok: Option<ReplyData>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<ModelError>,
}

impl BatchReply {
    pub fn into_result(self) -> Result<ReplyData, ModelError> {
        match (self.ok, self.error) {
            (_, Some(e)) => Err(e),
            (Some(d), None) => Ok(d),
            (None, None) => Err(ModelError::Protocol(
                "a reply in the batch has neither ok nor error".into(),
            )),
        }
    }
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

/// Where a component's time for one call went. Sent beside the reply (a zenoh attachment),
/// never in it: a reply's bytes stay a function of the call alone, so that replay can
/// compare them byte for byte, and the master can tell the bus's cost from the model's.
/// Optional: a component that sends none is timed by its round trips only.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CallTiming {
    /// In the model and the contract's checks: the call itself \[s\].
    pub work_s: f64,
    /// Decoding the call and encoding the reply \[s\].
    pub codec_s: f64,
}

impl CallTiming {
    /// The attachment's bytes: a CBOR map `{"work_s": f64, "codec_s": f64}`.
    pub fn encode(&self) -> Vec<u8> {
        // Two f64 in a map cannot fail to encode.
        encode(self).unwrap_or_default()
    }

    /// None for an attachment that is not a timing (or has a negative or non-finite time):
    /// a timing is a measurement, never a reason to refuse a reply.
    pub fn decode(bytes: &[u8]) -> Option<CallTiming> {
        let t: CallTiming = ciborium::from_reader(bytes).ok()?;
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        (ok(t.work_s) && ok(t.codec_s)).then_some(t)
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

/// The serde adapters of the fields' byte strings, where they always were (`wire::f64_le_bytes`).
pub use crate::le_bytes::{f64_le_bytes, u32_le_bytes};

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
