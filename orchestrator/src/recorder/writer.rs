//! The log's writer thread's side: the MCAP writer and its channels, the commands the
//! recorder queues for it, and the errors of writing the log.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;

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
pub(super) const REQUEST_SCHEMA: &str = r#"{"title":"dam.Request","description":"CBOR call envelope, see schemas/WIRE.md","type":"object","properties":{"v":{"type":"integer"},"seq":{"type":"integer"},"sim_time":{"type":"number"},"call":{"type":"object","properties":{"op":{"type":"string"}}}},"required":["v","seq","sim_time","call"]}"#;
pub(super) const REPLY_SCHEMA: &str = r#"{"title":"dam.Reply","description":"CBOR reply envelope, see schemas/WIRE.md","type":"object","properties":{"v":{"type":"integer"},"seq":{"type":"integer"},"ok":{"type":"object"},"error":{"type":"object","properties":{"kind":{"type":"string"},"message":{"type":"string"}}}},"required":["v","seq"]}"#;

/// Builds a derived JSON message on the writer thread; None writes nothing.
pub type BuildJson = Box<dyn FnOnce() -> Option<serde_json::Value> + Send>;

/// A derived JSON message as handed to the writer: encoded, or to be built there.
pub(super) enum JsonBody {
    Encoded(Vec<u8>),
    Deferred(BuildJson),
}

pub(super) enum Command {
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
pub(super) struct LogWriter {
    pub(super) writer: mcap::Writer<BufWriter<File>>,
    pub(super) request_schema: u16,
    pub(super) reply_schema: u16,
    pub(super) channels: HashMap<(String, &'static str), u16>,
    pub(super) json_channels: HashMap<String, u16>,
    pub(super) sequence: u32,
    pub(super) written: std::sync::Arc<std::sync::atomic::AtomicU64>,
    /// The compact encoding of the calls and replies ([`crate::log_codec`]); None writes
    /// them as plain CBOR.
    pub(super) codec: Option<crate::log_codec::CodecState>,
    /// The log file, for syncing it to disk (the writer owns another handle of it).
    pub(super) file: File,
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

    pub(super) fn apply(&mut self, command: Command) -> Result<(), RecordError> {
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

/// Keep `e` unless an earlier error is kept already.
pub(super) fn keep_first(slot: &std::sync::Mutex<Option<RecordError>>, e: RecordError) {
    if let Ok(mut slot) = slot.lock() {
        slot.get_or_insert(e);
    }
}
