//! The MCAP log of a run: every call and reply, byte for byte, one channel per component and
//! direction, plus derived JSON channels for viewers.

use schemas::bus::Traffic;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// The log's channel of checkpoint markers (a resumed run's log is cut at its last one).
pub const MARKER_TOPIC: &str = "/run/checkpoint";

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot create the log {path}: {cause}")]
    Create { path: String, cause: std::io::Error },
    #[error("writing the log: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error("the log's writer thread stopped")]
    Writer,
    #[error("continuing the log {path}: {message}")]
    Continue { path: String, message: String },
}

/// JSON Schema of the CBOR call envelope (CBOR's data model is JSON's plus byte strings);
/// `schemas/WIRE.md` is the full description.
const REQUEST_SCHEMA: &str = r#"{"title":"dam.Request","description":"CBOR call envelope, see schemas/WIRE.md","type":"object","properties":{"v":{"type":"integer"},"seq":{"type":"integer"},"sim_time":{"type":"number"},"call":{"type":"object","properties":{"op":{"type":"string"}}}},"required":["v","seq","sim_time","call"]}"#;
const REPLY_SCHEMA: &str = r#"{"title":"dam.Reply","description":"CBOR reply envelope, see schemas/WIRE.md","type":"object","properties":{"v":{"type":"integer"},"seq":{"type":"integer"},"ok":{"type":"object"},"error":{"type":"object","properties":{"kind":{"type":"string"},"message":{"type":"string"}}}},"required":["v","seq"]}"#;

/// The log of a run. Messages are handed to a writer thread, which owns the MCAP writer:
/// compressing a coupling step's chunk (zstd, the step's 2 MB of calls and replies in Case
/// A) then overlaps with the components' next step instead of holding the coupling loop.
/// The thread also builds the derived messages handed to it unbuilt ([`Self::json_deferred`]:
/// a Foxglove frame takes 20-30 ms to encode, which would otherwise hold the loop). The
/// queue is first in, first out, and the thread numbers the messages as it takes them, so
/// sequence numbers follow call order and the log is the same as written in-line. A
/// bounded queue holds the writer back to [`QUEUE_MESSAGES`] messages behind.
pub struct Recorder {
    queue: Option<std::sync::mpsc::SyncSender<Command>>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// The writer thread's first error, reported at the next flush.
    error: std::sync::Arc<std::sync::Mutex<Option<RecordError>>>,
    /// Message bytes written so far (uncompressed), counted by the writer thread.
    written: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

/// Builds a derived JSON message on the writer thread; None writes nothing.
pub type BuildJson = Box<dyn FnOnce() -> Option<serde_json::Value> + Send>;

/// A derived JSON message as handed to the writer: encoded, or to be built there.
enum JsonBody {
    Encoded(Vec<u8>),
    Deferred(BuildJson),
}

/// Messages the writer thread may be behind by (a few coupling steps).
pub const QUEUE_MESSAGES: usize = 128;

enum Command {
    Traffic {
        role: String,
        direction: &'static str,
        time_ns: u64,
        bytes: Vec<u8>,
    },
    Json {
        topic: String,
        schema_name: String,
        schema: String,
        time_ns: u64,
        body: JsonBody,
    },
    Flush,
    /// Flush, sync the file to disk, and say so.
    Sync(std::sync::mpsc::Sender<Result<(), RecordError>>),
    Finish(std::sync::mpsc::Sender<Result<(), RecordError>>),
}

/// The writer thread's side: the MCAP writer and its channel ids.
struct LogWriter {
    writer: mcap::Writer<BufWriter<File>>,
    request_schema: u16,
    reply_schema: u16,
    channels: HashMap<(String, &'static str), u16>,
    json_channels: HashMap<String, u16>,
    sequence: u32,
    written: std::sync::Arc<std::sync::atomic::AtomicU64>,
    /// The compact encoding of the calls and replies ([`crate::log_codec`]); None writes
    /// them as plain CBOR.
    codec: Option<crate::log_codec::CodecState>,
    /// The log file, for syncing it to disk (the writer owns another handle of it).
    file: File,
}

impl LogWriter {
    fn channel(&mut self, role: &str, direction: &'static str) -> Result<u16, RecordError> {
        if let Some(id) = self.channels.get(&(role.to_string(), direction)) {
            return Ok(*id);
        }
        let schema = if direction.ends_with("call") {
            self.request_schema
        } else {
            self.reply_schema
        };
        let mut meta = BTreeMap::new();
        meta.insert("role".to_string(), role.to_string());
        meta.insert("direction".to_string(), direction.to_string());
        meta.insert(
            "protocol_version".to_string(),
            schemas::PROTOCOL_VERSION.to_string(),
        );
        let encoding = if self.codec.is_some() {
            crate::log_codec::MESSAGE_ENCODING
        } else {
            "cbor"
        };
        let id =
            self.writer
                .add_channel(schema, &format!("/{role}/{direction}"), encoding, &meta)?;
        self.channels.insert((role.to_string(), direction), id);
        Ok(id)
    }

    fn json_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &str,
    ) -> Result<u16, RecordError> {
        if let Some(id) = self.json_channels.get(topic) {
            return Ok(*id);
        }
        let sid = self
            .writer
            .add_schema(schema_name, "jsonschema", schema.as_bytes())?;
        let id = self
            .writer
            .add_channel(sid, topic, "json", &BTreeMap::new())?;
        self.json_channels.insert(topic.to_string(), id);
        Ok(id)
    }

    /// Write one message; `original` is its length before the compact encoding (the bytes
    /// counted as written).
    fn write(
        &mut self,
        channel_id: u16,
        time_ns: u64,
        bytes: &[u8],
        original: usize,
    ) -> Result<(), RecordError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.writer.write_to_known_channel(&header, bytes)?;
        self.written
            .fetch_add(original as u64, std::sync::atomic::Ordering::Relaxed);
        Ok(())
    }

    fn apply(&mut self, command: Command) -> Result<(), RecordError> {
        match command {
            Command::Traffic {
                role,
                direction,
                time_ns,
                bytes,
            } => {
                let id = self.channel(&role, direction)?;
                match &mut self.codec {
                    Some(codec) => {
                        let compact = codec.encode(&format!("/{role}/{direction}"), &bytes);
                        self.write(id, time_ns, &compact, bytes.len())
                    }
                    None => self.write(id, time_ns, &bytes, bytes.len()),
                }
            }
            Command::Json {
                topic,
                schema_name,
                schema,
                time_ns,
                body,
            } => {
                let bytes = match body {
                    JsonBody::Encoded(bytes) => bytes,
                    JsonBody::Deferred(build) => match build() {
                        Some(value) => serde_json::to_vec(&value).unwrap_or_default(),
                        None => return Ok(()),
                    },
                };
                let id = self.json_channel(&topic, &schema_name, &schema)?;
                self.write(id, time_ns, &bytes, bytes.len())
            }
            Command::Flush => Ok(self.writer.flush()?),
            Command::Sync(done) => {
                let synced = self
                    .writer
                    .flush()
                    .map_err(RecordError::from)
                    .and_then(|_| {
                        self.file.sync_data().map_err(|cause| RecordError::Create {
                            path: "the log".into(),
                            cause,
                        })
                    });
                let _ = done.send(synced);
                Ok(())
            }
            // Handled by the loop.
            Command::Finish(_) => Ok(()),
        }
    }
}

impl Recorder {
    pub fn create(
        path: &Path,
        compression: Option<mcap::Compression>,
    ) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|cause| RecordError::Create {
            path: path.display().to_string(),
            cause,
        })?;
        let sync_handle = file.try_clone().map_err(|cause| RecordError::Create {
            path: path.display().to_string(),
            cause,
        })?;
        let mut writer = mcap::WriteOptions::new()
            .compression(compression)
            .profile("")
            .library(concat!(
                "rockfill-dam orchestrator ",
                env!("CARGO_PKG_VERSION")
            ))
            .create(BufWriter::with_capacity(1 << 20, file))?;
        let request_schema =
            writer.add_schema("dam.Request", "jsonschema", REQUEST_SCHEMA.as_bytes())?;
        let reply_schema = writer.add_schema("dam.Reply", "jsonschema", REPLY_SCHEMA.as_bytes())?;
        let mut log = LogWriter {
            writer,
            request_schema,
            reply_schema,
            channels: HashMap::new(),
            json_channels: HashMap::new(),
            sequence: 0,
            written: std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0)),
            codec: compression.map(|_| crate::log_codec::CodecState::new()),
            file: sync_handle,
        };
        let written = log.written.clone();
        let error = std::sync::Arc::new(std::sync::Mutex::new(None));
        let thread_error = error.clone();
        let (queue, commands) = std::sync::mpsc::sync_channel::<Command>(QUEUE_MESSAGES);
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || {
                let keep = |e: RecordError| keep_first(&thread_error, e);
                for command in commands {
                    if let Command::Finish(done) = command {
                        let _ =
                            done.send(log.writer.finish().map(|_| ()).map_err(RecordError::from));
                        return;
                    }
                    if let Err(e) = log.apply(command) {
                        keep(e);
                    }
                }
                // The recorder went away without finishing: close the file properly all
                // the same (the writer's drop would, without reporting).
                if let Err(e) = log.writer.finish() {
                    keep(e.into());
                }
            })
            .map_err(|cause| RecordError::Create {
                path: path.display().to_string(),
                cause,
            })?;
        Ok(Recorder {
            queue: Some(queue),
            thread: Some(thread),
            error,
            written,
        })
    }

    fn send(&mut self, command: Command) {
        let sent = self.queue.as_ref().map(|q| q.send(command).is_ok());
        if sent != Some(true) {
            self.keep(RecordError::Writer);
        }
    }

    fn keep(&self, e: RecordError) {
        keep_first(&self.error, e);
    }

    fn take_error(&self) -> Option<RecordError> {
        self.error.lock().ok().and_then(|mut slot| slot.take())
    }

    /// Record one message; errors are kept and returned by the next [`Self::flush`].
    pub fn record(&mut self, t: &Traffic<'_>) {
        self.send(Command::Traffic {
            role: t.role.to_string(),
            direction: t.direction,
            time_ns: t.send_time_ns,
            bytes: t.bytes.to_vec(),
        });
    }

    /// A derived channel of JSON messages (the time series); errors are kept like those of
    /// [`Self::record`]. The schema is registered with the channel's first message.
    pub fn json(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &str,
        log_time: u64,
        value: &serde_json::Value,
    ) {
        let bytes = serde_json::to_vec(value).unwrap_or_default();
        self.send(Command::Json {
            topic: topic.to_string(),
            schema_name: schema_name.to_string(),
            schema: schema.to_string(),
            time_ns: log_time,
            body: JsonBody::Encoded(bytes),
        });
    }

    /// Like [`Self::json`], but the message is built by the writer thread, in its turn
    /// (for the Foxglove frames, whose encoding would hold the loop); `build` returning
    /// None writes nothing.
    pub fn json_deferred(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: String,
        log_time: u64,
        build: BuildJson,
    ) {
        self.send(Command::Json {
            topic: topic.to_string(),
            schema_name: schema_name.to_string(),
            schema,
            time_ns: log_time,
            body: JsonBody::Deferred(build),
        });
    }

    /// End the current chunk and have it written out, so that a crash of a component loses
    /// no completed step. The writer thread does it behind the run; an error it met is
    /// returned here (the first one, at the next flush after it).
    pub fn flush(&mut self) -> Result<(), RecordError> {
        if let Some(e) = self.take_error() {
            return Err(e);
        }
        self.send(Command::Flush);
        Ok(())
    }

    /// Write out everything queued and sync the file to disk; returns when it is there (a
    /// checkpoint is valid only with the log up to its marker on disk).
    pub fn sync(&mut self) -> Result<(), RecordError> {
        if let Some(e) = self.take_error() {
            return Err(e);
        }
        let (done, result) = std::sync::mpsc::channel();
        self.send(Command::Sync(done));
        result.recv().unwrap_or(Err(RecordError::Writer))
    }

    /// A new log at `path` that starts with the messages of the log `source` up to and
    /// including the marker of checkpoint `number` (on [`MARKER_TOPIC`]),
    /// written again through this recorder (so the compact encoding's state is that of the
    /// messages copied); the run that resumes from the checkpoint continues it. Returns
    /// the recorder, synced.
    pub fn continue_from(
        path: &Path,
        source: &Path,
        compression: Option<mcap::Compression>,
        number: u64,
    ) -> Result<Self, RecordError> {
        let fail = |message: String| RecordError::Continue {
            path: source.display().to_string(),
            message,
        };
        // A regular file, as `logread::check_log_file` wants (the log reader depends on
        // this module, not the other way).
        crate::bounded::check_regular(source, u64::MAX, "log").map_err(|e| fail(e.to_string()))?;
        let buf = std::fs::read(source).map_err(|e| fail(e.to_string()))?;
        let stream = mcap::MessageStream::new_with_options(
            &buf,
            enumset::enum_set!(mcap::read::Options::IgnoreEndMagic),
        )
        .map_err(|e| fail(format!("not an MCAP file: {e}")))?;
        let mut recorder = Recorder::create(path, compression)?;
        let mut decoder = crate::log_codec::LogDecoder::new();
        let mut found = false;
        for m in stream {
            // A truncated tail (the killed run's last chunk) ends the copy.
            let Ok(m) = m else { break };
            let topic = m.channel.topic.clone();
            let (bytes, encoding) = decoder
                .decode(&topic, &m.channel.message_encoding, m.data)
                .map_err(|e| fail(format!("message {}: {e}", m.sequence)))?;
            let parts: Vec<&str> = topic.trim_start_matches('/').split('/').collect();
            let direction = match parts.get(1..) {
                Some(["call"]) => Some("call"),
                Some(["reply"]) => Some("reply"),
                Some(["restore", "call"]) => Some("restore/call"),
                Some(["restore", "reply"]) => Some("restore/reply"),
                _ => None,
            };
            match (direction, encoding.as_str()) {
                (Some(direction), "cbor") => recorder.send(Command::Traffic {
                    role: parts[0].to_string(),
                    direction,
                    time_ns: m.log_time,
                    bytes,
                }),
                (_, "json") => {
                    let (schema_name, schema) = m
                        .channel
                        .schema
                        .as_ref()
                        .map(|s| {
                            (
                                s.name.clone(),
                                String::from_utf8_lossy(&s.data).into_owned(),
                            )
                        })
                        .unwrap_or_default();
                    let marker = topic == MARKER_TOPIC
                        && serde_json::from_slice::<serde_json::Value>(&bytes)
                            .ok()
                            .and_then(|v| v["checkpoint"].as_u64())
                            == Some(number);
                    recorder.send(Command::Json {
                        topic,
                        schema_name,
                        schema,
                        time_ns: m.log_time,
                        body: JsonBody::Encoded(bytes),
                    });
                    if marker {
                        found = true;
                        break;
                    }
                }
                (_, other) => {
                    return Err(fail(format!(
                        "a message of encoding `{other}` on `{topic}`, which this program does not write"
                    )))
                }
            }
        }
        if !found {
            return Err(fail(format!(
                "the log ends before the marker of checkpoint {number}"
            )));
        }
        recorder.sync()?;
        Ok(recorder)
    }

    /// Record a message on `/ROLE/restore/call` or `/ROLE/restore/reply`: the calls that
    /// bring a fresh component to a checkpoint's state.
    pub fn record_restore(&mut self, t: &Traffic<'_>) {
        self.send(Command::Traffic {
            role: t.role.to_string(),
            direction: if t.direction == "call" {
                "restore/call"
            } else {
                "restore/reply"
            },
            time_ns: t.send_time_ns,
            bytes: t.bytes.to_vec(),
        });
    }

    /// Write out everything queued and close the log (its summary and index); returns the
    /// message bytes written (uncompressed).
    pub fn finish(mut self) -> Result<u64, RecordError> {
        let result = self.close();
        match self.take_error() {
            Some(e) => Err(e),
            None => result.map(|_| self.written.load(std::sync::atomic::Ordering::Relaxed)),
        }
    }

    fn close(&mut self) -> Result<(), RecordError> {
        let Some(queue) = self.queue.take() else {
            return Ok(());
        };
        let (done, result) = std::sync::mpsc::channel();
        let finished = if queue.send(Command::Finish(done)).is_ok() {
            result.recv().unwrap_or(Err(RecordError::Writer))
        } else {
            Err(RecordError::Writer)
        };
        drop(queue);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
        finished
    }
}

/// Keep `e` unless an earlier error is kept already.
fn keep_first(slot: &std::sync::Mutex<Option<RecordError>>, e: RecordError) {
    if let Ok(mut slot) = slot.lock() {
        slot.get_or_insert(e);
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// One message read back from a log.
pub struct LoggedMessage {
    pub topic: String,
    pub log_time: u64,
    /// The writer's message number, 1, 2, ... in the order written.
    pub sequence: u32,
    pub data: Vec<u8>,
    /// The channel's message encoding (`cbor`, `json`); a compact-encoded message
    /// ([`crate::log_codec`]) is decoded, its bytes and encoding are the CBOR ones.
    pub message_encoding: String,
    /// The channel's schema name and encoding (`foxglove.Grid`, `jsonschema`), if it has one.
    pub schema: Option<(String, String)>,
}

/// Every complete message of a log, also of a log whose writer was killed mid-run; the
/// flag is false for a log cut short.
pub fn read_log(path: &Path) -> Result<(Vec<LoggedMessage>, bool), String> {
    let mut out = Vec::new();
    let complete = for_each_message(path, |m| {
        out.push(m);
        Ok(true)
    })?;
    Ok((out, complete))
}

/// Hand every complete message of a log to `f`, in file order, decoded (a compact message
/// as its CBOR bytes), until `f` returns false; returns false for a log cut short (a
/// killed writer: everything before its tail is read).
pub fn for_each_message(
    path: &Path,
    mut f: impl FnMut(LoggedMessage) -> Result<bool, String>,
) -> Result<bool, String> {
    crate::bounded::check_regular(path, u64::MAX, "log").map_err(|e| e.to_string())?;
    let buf = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let stream = mcap::MessageStream::new_with_options(
        &buf,
        enumset::enum_set!(mcap::read::Options::IgnoreEndMagic),
    )
    .map_err(|e| format!("{} is not an MCAP file: {e}", path.display()))?;
    let mut decoder = crate::log_codec::LogDecoder::new();
    for m in stream {
        let Ok(m) = m else {
            // A truncated tail (a killed writer): everything before it is good.
            return Ok(false);
        };
        let message =
            decode_message(&mut decoder, m).map_err(|e| format!("{}: {e}", path.display()))?;
        if !f(message)? {
            break;
        }
    }
    Ok(true)
}

/// One message of a log as its sender wrote it, decoded by `decoder` (which must see the
/// log's messages in file order); the error names the message.
pub(crate) fn decode_message(
    decoder: &mut crate::log_codec::LogDecoder,
    m: mcap::Message<'_>,
) -> Result<LoggedMessage, String> {
    let (data, message_encoding) = decoder
        .decode(&m.channel.topic, &m.channel.message_encoding, m.data)
        .map_err(|e| format!("message {} of {}: {e}", m.sequence, m.channel.topic))?;
    Ok(LoggedMessage {
        topic: m.channel.topic.clone(),
        log_time: m.log_time,
        sequence: m.sequence,
        message_encoding,
        schema: m
            .channel
            .schema
            .as_ref()
            .map(|s| (s.name.clone(), s.encoding.clone())),
        data,
    })
}

#[cfg(test)]
mod tests {
    use super::{read_log, Recorder};
    use schemas::bus::Traffic;

    /// The writer thread writes what it is given, in the order given, byte for byte: calls
    /// and replies of two roles interleaved with a JSON channel and deferred JSON messages
    /// (one of which builds nothing), across flushes, more messages than the queue holds.
    /// Times are those of the calls; sequence numbers count the messages written.
    #[test]
    fn the_log_holds_every_message_in_call_order() {
        let dir = std::env::temp_dir().join(format!("dam-recorder-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let mut recorder = Recorder::create(&path, Some(mcap::Compression::Zstd)).unwrap();
        let mut expected = Vec::new();
        let n = 3 * super::QUEUE_MESSAGES;
        for k in 0..n {
            let role = if k % 3 == 0 { "solid" } else { "fluid" };
            let direction = if k % 2 == 0 { "call" } else { "reply" };
            // Sizes from empty to 300 kB (a fluid field), contents that tell them apart.
            let bytes: Vec<u8> = (0..(k * 997) % 300_000).map(|i| (i + k) as u8).collect();
            recorder.record(&Traffic {
                role,
                direction,
                op: "do_step",
                send_time_ns: 1_000 + k as u64,
                sim_time: 0.1 * k as f64,
                bytes: &bytes,
            });
            expected.push((format!("/{role}/{direction}"), 1_000 + k as u64, bytes));
            if k % 40 == 0 {
                let value = serde_json::json!({ "k": k });
                recorder.json("/report/timeseries", "row", "{}", 5_000 + k as u64, &value);
                expected.push((
                    "/report/timeseries".into(),
                    5_000 + k as u64,
                    serde_json::to_vec(&value).unwrap(),
                ));
                recorder.flush().unwrap();
            }
            if k % 50 == 7 {
                let value = serde_json::json!({ "frame": k, "data": "x".repeat(k) });
                let built = value.clone();
                recorder.json_deferred(
                    "/foxglove/fluid",
                    "frame",
                    "{}".into(),
                    9_000 + k as u64,
                    Box::new(move || Some(built)),
                );
                expected.push((
                    "/foxglove/fluid".into(),
                    9_000 + k as u64,
                    serde_json::to_vec(&value).unwrap(),
                ));
                recorder.json_deferred(
                    "/foxglove/solid",
                    "frame",
                    "{}".into(),
                    9_500,
                    Box::new(|| None),
                );
            }
        }
        let total: u64 = expected.iter().map(|(_, _, b)| b.len() as u64).sum();
        assert_eq!(recorder.finish().unwrap(), total);
        let (messages, complete) = read_log(&path).unwrap();
        assert!(complete, "the log should be closed properly");
        assert_eq!(messages.len(), expected.len());
        for (k, (m, (topic, time, bytes))) in messages.iter().zip(&expected).enumerate() {
            assert_eq!(m.sequence as usize, k + 1);
            assert_eq!(&m.topic, topic);
            assert_eq!(m.log_time, *time);
            assert_eq!(&m.data, bytes);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A recorder dropped without `finish` (a run ending on an error) still closes its log.
    #[test]
    fn a_dropped_recorder_closes_its_log() {
        let dir = std::env::temp_dir().join(format!("dam-recorder-drop-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        {
            let mut recorder = Recorder::create(&path, None).unwrap();
            recorder.record(&Traffic {
                role: "fluid",
                direction: "call",
                op: "get",
                send_time_ns: 7,
                sim_time: 0.0,
                bytes: b"abc",
            });
        }
        let (messages, complete) = read_log(&path).unwrap();
        assert!(complete);
        assert_eq!(messages.len(), 1);
        assert_eq!(messages[0].data, b"abc");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
