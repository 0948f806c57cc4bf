//! The compact encoding of the calls and replies in `run.mcap` (`schemas/WIRE.md`, "The
//! log's compact encoding"): the same CBOR bytes, recoverable byte for byte, with each large
//! byte string (a field's f64 or u32 array, a state) taken out of the message and stored
//!
//! - as a copy of one of the last [`HISTORY`] large byte strings of the log (the same field
//!   moved from one component to the next: the mapper's porosity reply is the fluid's
//!   porosity call), or else
//! - XORed with the previous byte string at the same place of the same channel's previous
//!   message, when that one has the same length (a field one coupling step later: the bits
//!   that did not change become zeros), then
//! - byte-shuffled by the width of its elements (all first bytes of the f64s, then all
//!   second bytes, ...), so that the zeros and the slowly varying sign and exponent bytes
//!   stand together for the log's zstd.
//!
//! f64 fields compress poorly as they are (their low mantissa bytes are noise to zstd);
//! after the XOR and the shuffle the bytes that did not change are runs of zeros.
//!
//! The decoder keeps the same state as the encoder, built from the messages in the order
//! they stand in the file: a log is decoded from its start.

use std::collections::HashMap;

/// The message encoding of a channel whose messages are compact-encoded CBOR.
pub const MESSAGE_ENCODING: &str = "dam-compact-cbor";
/// First byte of a compact message: the format's version.
pub const FORMAT_VERSION: u8 = 1;
/// First byte of a message stored whole (one the encoder's CBOR walker does not read).
pub const STORED_WHOLE: u8 = 0;
/// Byte strings at least this long are taken out of the message \[bytes\].
pub const MIN_EXTRACTED: u64 = 64;
/// How many of the log's latest large byte strings a copy may refer to.
pub const HISTORY: usize = 32;

/// How one extracted byte string is stored.
const MODE_RAW: u8 = 0;
const MODE_XOR: u8 = 1;
const MODE_COPY: u8 = 2;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CodecError {
    #[error("a compact message of format version {0} (this program reads versions 0 and 1)")]
    Version(u8),
    #[error("a compact message is cut short or malformed: {0}")]
    Malformed(&'static str),
    #[error("a compact message refers to a byte string the log does not hold before it: {0}")]
    Reference(&'static str),
}

/// A large byte string found in a message: where its content starts and ends, its place
/// in the message (the map keys and array indices leading to it), and the width of its
/// elements (8 in a `field`, 4 in `indices`, else 1).
struct Extracted {
    start: usize,
    end: usize,
    path: String,
    width: u8,
}

/// What the encoder and the decoder remember between messages.
#[derive(Default)]
pub struct CodecState {
    /// The latest byte string at each place of each channel: (topic, path) -> bytes.
    previous: HashMap<(String, String), Vec<u8>>,
    /// The log's latest large byte strings, newest last.
    history: std::collections::VecDeque<std::sync::Arc<Vec<u8>>>,
}

impl CodecState {
    pub fn new() -> Self {
        Self::default()
    }

    fn remember(&mut self, topic: &str, path: &str, bytes: std::sync::Arc<Vec<u8>>) {
        if self.history.len() == HISTORY {
            self.history.pop_front();
        }
        self.history.push_back(bytes.clone());
        match self
            .previous
            .get_mut(&(topic.to_string(), path.to_string()))
        {
            Some(slot) => {
                slot.clear();
                slot.extend_from_slice(&bytes);
            }
            None => {
                self.previous
                    .insert((topic.to_string(), path.to_string()), bytes.to_vec());
            }
        }
    }

    /// Encode one message of `topic`. A message that is not CBOR this walker reads (another
    /// program's, or a malformed one) is stored whole, with no byte string taken out.
    pub fn encode(&mut self, topic: &str, message: &[u8]) -> Vec<u8> {
        let Ok(extracted) = find_large_byte_strings(message) else {
            let mut whole = Vec::with_capacity(message.len() + 1);
            whole.push(STORED_WHOLE);
            whole.extend_from_slice(message);
            return whole;
        };
        let mut header = vec![FORMAT_VERSION];
        put_varint(&mut header, extracted.len() as u64);
        let mut skeleton = Vec::with_capacity(message.len().min(4096));
        let mut payloads = Vec::new();
        let mut from = 0;
        for e in &extracted {
            skeleton.extend_from_slice(&message[from..e.start]);
            from = e.end;
            let raw = &message[e.start..e.end];
            let copy = self
                .history
                .iter()
                .rev()
                .position(|h| h.len() == raw.len() && h.as_slice() == raw);
            if let Some(back) = copy {
                header.push(MODE_COPY);
                header.push(e.width);
                put_varint(&mut header, back as u64 + 1);
            } else {
                let key = (topic.to_string(), e.path.clone());
                match self.previous.get(&key).filter(|p| p.len() == raw.len()) {
                    Some(prev) => {
                        header.push(MODE_XOR);
                        header.push(e.width);
                        let delta: Vec<u8> = raw.iter().zip(prev).map(|(a, b)| a ^ b).collect();
                        shuffle_into(&mut payloads, &delta, e.width as usize);
                    }
                    None => {
                        header.push(MODE_RAW);
                        header.push(e.width);
                        shuffle_into(&mut payloads, raw, e.width as usize);
                    }
                }
            }
            self.remember(topic, &e.path, std::sync::Arc::new(raw.to_vec()));
        }
        skeleton.extend_from_slice(&message[from..]);
        put_varint(&mut header, skeleton.len() as u64);
        header.extend_from_slice(&skeleton);
        header.extend_from_slice(&payloads);
        header
    }

    /// The original bytes of a compact message of `topic`.
    pub fn decode(&mut self, topic: &str, compact: &[u8]) -> Result<Vec<u8>, CodecError> {
        let mut r = Reader {
            bytes: compact,
            at: 0,
        };
        let version = r.byte()?;
        if version == STORED_WHOLE {
            return Ok(compact[1..].to_vec());
        }
        if version != FORMAT_VERSION {
            return Err(CodecError::Version(version));
        }
        let n = r.varint()? as usize;
        let mut entries = Vec::with_capacity(n.min(1024));
        for _ in 0..n {
            let mode = r.byte()?;
            let width = r.byte()?;
            let back = if mode == MODE_COPY { r.varint()? } else { 0 };
            if mode > MODE_COPY || !matches!(width, 1 | 2 | 4 | 8) {
                return Err(CodecError::Malformed("an unknown mode or element width"));
            }
            entries.push((mode, width, back));
        }
        let skeleton_len = r.varint()? as usize;
        let skeleton = r.take(skeleton_len)?;
        let found = find_large_byte_strings_in_skeleton(skeleton)?;
        if found.len() != entries.len() {
            return Err(CodecError::Malformed(
                "the count of byte strings differs from the skeleton's",
            ));
        }
        let mut out = Vec::with_capacity(skeleton_len + compact.len());
        let mut from = 0;
        for (e, (mode, width, back)) in found.iter().zip(entries) {
            // In the skeleton a large byte string's content is absent: e.start == e.end is
            // the point where it goes, `e.width` here its length.
            out.extend_from_slice(&skeleton[from..e.start]);
            from = e.start;
            let len = e.end;
            let raw: Vec<u8> = match mode {
                MODE_COPY => {
                    let back = back as usize;
                    if back == 0 || back > self.history.len() {
                        return Err(CodecError::Reference(
                            "a copy further back than the history",
                        ));
                    }
                    let h = &self.history[self.history.len() - back];
                    if h.len() != len {
                        return Err(CodecError::Reference("a copy of another length"));
                    }
                    h.as_slice().to_vec()
                }
                _ => {
                    let stored = r.take(len)?;
                    let mut raw = unshuffle(stored, width as usize);
                    if mode == MODE_XOR {
                        let key = (topic.to_string(), e.path.clone());
                        let prev = self.previous.get(&key).filter(|p| p.len() == len).ok_or(
                            CodecError::Reference(
                                "a delta against a byte string of another length or none",
                            ),
                        )?;
                        raw.iter_mut().zip(prev).for_each(|(a, b)| *a ^= b);
                    }
                    raw
                }
            };
            out.extend_from_slice(&raw);
            self.remember(topic, &e.path, std::sync::Arc::new(raw));
        }
        out.extend_from_slice(&skeleton[from..]);
        if r.at != compact.len() {
            return Err(CodecError::Malformed(
                "bytes left after the last byte string",
            ));
        }
        Ok(out)
    }
}

/// Reads the messages of a log in file order: a compact-encoded message is decoded to its
/// CBOR bytes, any other is passed on as it is.
#[derive(Default)]
pub struct LogDecoder {
    state: CodecState,
}

impl LogDecoder {
    pub fn new() -> Self {
        Self::default()
    }

    /// The bytes and message encoding of one message as written by its sender, from the
    /// message as it stands in the log (`data`, on a channel of `topic` and
    /// `message_encoding`).
    pub fn decode(
        &mut self,
        topic: &str,
        message_encoding: &str,
        data: std::borrow::Cow<'_, [u8]>,
    ) -> Result<(Vec<u8>, String), CodecError> {
        if message_encoding == MESSAGE_ENCODING {
            Ok((self.state.decode(topic, &data)?, "cbor".to_string()))
        } else {
            Ok((data.into_owned(), message_encoding.to_string()))
        }
    }
}

/// `bytes` into `out`, byte-shuffled by `width`: byte 0 of every element, then byte 1, ...
/// A tail shorter than one element follows unshuffled.
fn shuffle_into(out: &mut Vec<u8>, bytes: &[u8], width: usize) {
    if width <= 1 {
        out.extend_from_slice(bytes);
        return;
    }
    let n = bytes.len() / width;
    let start = out.len();
    out.resize(start + bytes.len(), 0);
    let dst = &mut out[start..];
    for (i, element) in bytes.chunks_exact(width).enumerate() {
        for (b, v) in element.iter().enumerate() {
            dst[b * n + i] = *v;
        }
    }
    dst[n * width..].copy_from_slice(&bytes[n * width..]);
}

fn unshuffle(stored: &[u8], width: usize) -> Vec<u8> {
    if width <= 1 {
        return stored.to_vec();
    }
    let n = stored.len() / width;
    let mut out = vec![0u8; stored.len()];
    for (i, element) in out.chunks_exact_mut(width).enumerate() {
        for (b, v) in element.iter_mut().enumerate() {
            *v = stored[b * n + i];
        }
    }
    out[n * width..].copy_from_slice(&stored[n * width..]);
    out
}

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    loop {
        let byte = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(byte);
            return;
        }
        out.push(byte | 0x80);
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn byte(&mut self) -> Result<u8, CodecError> {
        let b = *self
            .bytes
            .get(self.at)
            .ok_or(CodecError::Malformed("cut short"))?;
        self.at += 1;
        Ok(b)
    }

    fn varint(&mut self) -> Result<u64, CodecError> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = self.byte()?;
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(CodecError::Malformed("a varint longer than 64 bits"))
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], CodecError> {
        let end = self
            .at
            .checked_add(n)
            .filter(|e| *e <= self.bytes.len())
            .ok_or(CodecError::Malformed("cut short"))?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
}

/// The large byte strings of a CBOR message (their content's range), in order.
fn find_large_byte_strings(message: &[u8]) -> Result<Vec<Extracted>, CodecError> {
    let mut w = Walker {
        r: Reader {
            bytes: message,
            at: 0,
        },
        skeleton: false,
        found: Vec::new(),
        path: Vec::new(),
    };
    w.item(None)?;
    if w.r.at != message.len() {
        return Err(CodecError::Malformed("bytes after the CBOR item"));
    }
    Ok(w.found)
}

/// The same in a skeleton, where a large byte string's content is absent: `start` is where
/// it goes and `end` holds its length.
fn find_large_byte_strings_in_skeleton(skeleton: &[u8]) -> Result<Vec<Extracted>, CodecError> {
    let mut w = Walker {
        r: Reader {
            bytes: skeleton,
            at: 0,
        },
        skeleton: true,
        found: Vec::new(),
        path: Vec::new(),
    };
    w.item(None)?;
    if w.r.at != skeleton.len() {
        return Err(CodecError::Malformed(
            "bytes after the skeleton's CBOR item",
        ));
    }
    Ok(w.found)
}

/// A CBOR walker (RFC 8949) that notes the large definite-length byte strings and where
/// they stand. Indefinite-length items are walked; their chunks are never extracted.
struct Walker<'a> {
    r: Reader<'a>,
    skeleton: bool,
    found: Vec<Extracted>,
    path: Vec<String>,
}

/// Deeper than this, a message is not walked (and is stored whole).
const MAX_DEPTH: usize = 64;

impl<'a> Walker<'a> {
    /// The initial byte's major type and argument; None for an indefinite length.
    fn head(&mut self) -> Result<(u8, Option<u64>, u8), CodecError> {
        let initial = self.r.byte()?;
        let major = initial >> 5;
        let info = initial & 0x1f;
        let arg = match info {
            0..=23 => Some(u64::from(info)),
            24 => Some(u64::from(self.r.byte()?)),
            25 => Some(u64::from(u16::from_be_bytes(
                self.r.take(2)?.try_into().unwrap_or_default(),
            ))),
            26 => Some(u64::from(u32::from_be_bytes(
                self.r.take(4)?.try_into().unwrap_or_default(),
            ))),
            27 => Some(u64::from_be_bytes(
                self.r.take(8)?.try_into().unwrap_or_default(),
            )),
            31 => None,
            _ => return Err(CodecError::Malformed("a reserved additional information")),
        };
        Ok((major, arg, info))
    }

    /// Walk one item; `kind` is the `kind` text of the map it is a value of, if any.
    /// Returns the item's text when it is a definite text string (a map key).
    fn item(&mut self, kind: Option<&str>) -> Result<Option<String>, CodecError> {
        if self.path.len() > MAX_DEPTH {
            return Err(CodecError::Malformed("nested too deep"));
        }
        let (major, arg, info) = self.head()?;
        match (major, arg) {
            (0 | 1, Some(_)) => Ok(None),
            (2, Some(len)) => {
                let start = self.r.at;
                if len >= MIN_EXTRACTED {
                    let width = match kind {
                        Some("field") => 8,
                        Some("indices") => 4,
                        _ => 1,
                    };
                    let path = self.path.join("/");
                    if self.skeleton {
                        self.found.push(Extracted {
                            start,
                            end: usize::try_from(len)
                                .map_err(|_| CodecError::Malformed("a byte string too long"))?,
                            path,
                            width,
                        });
                    } else {
                        self.r.take(
                            usize::try_from(len)
                                .map_err(|_| CodecError::Malformed("a byte string too long"))?,
                        )?;
                        self.found.push(Extracted {
                            start,
                            end: self.r.at,
                            path,
                            width,
                        });
                    }
                } else {
                    self.r.take(len as usize)?;
                }
                Ok(None)
            }
            (3, Some(len)) => {
                let s = self.r.take(
                    usize::try_from(len).map_err(|_| CodecError::Malformed("a text too long"))?,
                )?;
                Ok(std::str::from_utf8(s).ok().map(str::to_string))
            }
            (2 | 3, None) => {
                // Chunks of definite strings of the same major type, up to a break.
                loop {
                    if self.r.bytes.get(self.r.at) == Some(&0xff) {
                        self.r.at += 1;
                        return Ok(None);
                    }
                    let (m, a, _) = self.head()?;
                    match (m == major, a) {
                        (true, Some(len)) => {
                            self.r.take(len as usize)?;
                        }
                        _ => return Err(CodecError::Malformed("a bad chunk of a string")),
                    }
                }
            }
            (4, len) => {
                let mut i = 0u64;
                loop {
                    match len {
                        Some(n) if i >= n => break,
                        None if self.r.bytes.get(self.r.at) == Some(&0xff) => {
                            self.r.at += 1;
                            break;
                        }
                        _ => {}
                    }
                    self.path.push(i.to_string());
                    self.item(None)?;
                    self.path.pop();
                    i += 1;
                }
                Ok(None)
            }
            (5, len) => {
                let mut i = 0u64;
                let mut map_kind: Option<String> = None;
                loop {
                    match len {
                        Some(n) if i >= n => break,
                        None if self.r.bytes.get(self.r.at) == Some(&0xff) => {
                            self.r.at += 1;
                            break;
                        }
                        _ => {}
                    }
                    self.path.push("?".into());
                    let key = self.item(None)?;
                    self.path.pop();
                    let name = key.clone().unwrap_or_else(|| "?".into());
                    self.path.push(name);
                    let value = self.item(map_kind.as_deref())?;
                    self.path.pop();
                    if key.as_deref() == Some("kind") {
                        map_kind = value;
                    }
                    i += 1;
                }
                Ok(None)
            }
            (6, Some(_)) => {
                self.item(kind)?;
                Ok(None)
            }
            (7, _) => match info {
                0..=24 => Ok(None),
                25..=27 => Ok(None),
                _ => Err(CodecError::Malformed("a bad simple value")),
            },
            _ => Err(CodecError::Malformed(
                "an indefinite length where none may be",
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use schemas::wire::{self, Reply, ReplyData, Request};
    use schemas::{Call, Field, IndexField, Location, Value};
    use std::collections::BTreeMap;

    fn field_reply(seq: u64, pressure: Vec<f64>, triangles: Vec<u32>) -> Vec<u8> {
        let mut values = BTreeMap::new();
        values.insert(
            "pressure".to_string(),
            Value::Field(Field::scalar(Location::GridCells, 0, pressure)),
        );
        values.insert(
            "triangles".to_string(),
            Value::Indices(IndexField {
                location: Location::SolidTriangles,
                mesh_version: 1,
                components: 3,
                data: triangles,
            }),
        );
        values.insert("stored_volume".to_string(), Value::f64(0.25));
        wire::encode(&Reply::ok(seq, ReplyData::Values { values })).unwrap()
    }

    /// A sequence of messages: fields that change a little from one step to the next, one
    /// whose length changes, one moved on to another channel unchanged, an error reply, a
    /// state, and bytes that are not CBOR. Each decodes to the very bytes encoded, in a
    /// fresh decoder reading the messages in the same order.
    #[test]
    fn every_message_decodes_to_its_bytes() {
        let mut enc = CodecState::new();
        let mut log: Vec<(String, Vec<u8>, Vec<u8>)> = Vec::new();
        let mut push = |enc: &mut CodecState, topic: &str, bytes: Vec<u8>| {
            let compact = enc.encode(topic, &bytes);
            log.push((topic.to_string(), bytes, compact));
        };
        for step in 0..6u64 {
            let n = if step < 4 { 500 } else { 510 };
            let pressure: Vec<f64> = (0..n)
                .map(|i| 9810.0 * (0.3 - 1e-3 * i as f64) + 1e-4 * (step * step) as f64)
                .collect();
            let triangles: Vec<u32> = (0..300).map(|i| (i * 7 + step as u32 / 3) % 500).collect();
            push(
                &mut enc,
                "/fluid/reply",
                field_reply(step * 3 + 1, pressure.clone(), triangles),
            );
            let mut values = BTreeMap::new();
            values.insert(
                "pressure".to_string(),
                Value::Field(Field::scalar(Location::GridCells, 0, pressure)),
            );
            push(
                &mut enc,
                "/mapper/call",
                wire::encode(&Request {
                    v: 1,
                    seq: step + 10,
                    sim_time: 0.1 * step as f64,
                    call: Call::Set { values },
                })
                .unwrap(),
            );
        }
        push(
            &mut enc,
            "/solid/reply",
            wire::encode(&Reply::ok(
                40,
                ReplyData::State {
                    state: (0..1000).map(|i| (i % 251) as u8).collect(),
                },
            ))
            .unwrap(),
        );
        push(
            &mut enc,
            "/solid/reply",
            wire::encode(&Reply::error(
                41,
                schemas::ModelError::StepFailed("no convergence at t = 3 s".into()),
            ))
            .unwrap(),
        );
        push(&mut enc, "/solid/reply", vec![0xff, 0x00, 0x13, 0x5b]);
        push(&mut enc, "/solid/reply", Vec::new());
        // The set call carries the reply's pressure: stored as a copy.
        let (_, call, compact) = &log[1];
        assert!(compact.len() < 200, "{} of {}", compact.len(), call.len());
        let mut dec = CodecState::new();
        for (topic, bytes, compact) in &log {
            assert_eq!(&dec.decode(topic, compact).unwrap(), bytes, "{topic}");
        }
    }

    #[test]
    fn shuffle_groups_bytes_by_position_and_keeps_the_tail() {
        let bytes: Vec<u8> = (0..19).collect();
        let mut out = Vec::new();
        shuffle_into(&mut out, &bytes, 8);
        assert_eq!(&out[..4], &[0, 8, 1, 9]);
        assert_eq!(&out[16..], &[16, 17, 18]);
        assert_eq!(unshuffle(&out, 8), bytes);
    }

    /// A compact message cut short, of another version, or referring to what the decoder
    /// has not seen is an error, never a panic or wrong bytes.
    #[test]
    fn a_damaged_or_out_of_order_message_is_refused() {
        let mut enc = CodecState::new();
        let a = field_reply(1, vec![1.0; 100], vec![1; 90]);
        let b = field_reply(2, vec![1.5; 100], vec![1; 90]);
        let ca = enc.encode("/fluid/reply", &a);
        let cb = enc.encode("/fluid/reply", &b);
        // b without a: its triangles are a copy, its pressure a delta, of what a held.
        assert!(matches!(
            CodecState::new().decode("/fluid/reply", &cb),
            Err(CodecError::Reference(_))
        ));
        for cut in [0, 1, 5, ca.len() / 2, ca.len() - 1] {
            assert!(CodecState::new()
                .decode("/fluid/reply", &ca[..cut])
                .is_err());
        }
        let mut other = ca.clone();
        other[0] = 2;
        assert_eq!(
            CodecState::new().decode("/fluid/reply", &other),
            Err(CodecError::Version(2))
        );
        let mut dec = CodecState::new();
        assert_eq!(dec.decode("/fluid/reply", &ca).unwrap(), a);
        assert_eq!(dec.decode("/fluid/reply", &cb).unwrap(), b);
    }
}
