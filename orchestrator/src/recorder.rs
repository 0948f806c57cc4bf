//! The MCAP log of a run: every call and reply, byte for byte, one channel per component and
//! direction, plus derived JSON channels for viewers.

use schemas::bus::Traffic;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot create the log {path}: {source}")]
    Create {
        path: String,
        source: std::io::Error,
    },
    #[error("writing the log: {0}")]
    Mcap(#[from] mcap::McapError),
}

/// JSON Schema of the CBOR call envelope (CBOR's data model is JSON's plus byte strings);
/// `schemas/WIRE.md` is the full description.
const REQUEST_SCHEMA: &str = r#"{"title":"dam.Request","description":"CBOR call envelope, see schemas/WIRE.md","type":"object","properties":{"v":{"type":"integer"},"seq":{"type":"integer"},"sim_time":{"type":"number"},"call":{"type":"object","properties":{"op":{"type":"string"}}}},"required":["v","seq","sim_time","call"]}"#;
const REPLY_SCHEMA: &str = r#"{"title":"dam.Reply","description":"CBOR reply envelope, see schemas/WIRE.md","type":"object","properties":{"v":{"type":"integer"},"seq":{"type":"integer"},"ok":{"type":"object"},"error":{"type":"object","properties":{"kind":{"type":"string"},"message":{"type":"string"}}}},"required":["v","seq"]}"#;

pub struct Recorder {
    writer: mcap::Writer<BufWriter<File>>,
    request_schema: u16,
    reply_schema: u16,
    channels: HashMap<(String, &'static str), u16>,
    json_channels: HashMap<String, u16>,
    sequence: u32,
    /// The first error met inside a traffic callback, reported at the next flush.
    deferred: Option<RecordError>,
    pub bytes_written: u64,
}

impl Recorder {
    pub fn create(
        path: &Path,
        compression: Option<mcap::Compression>,
    ) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.display().to_string(),
            source,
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
        Ok(Recorder {
            writer,
            request_schema,
            reply_schema,
            channels: HashMap::new(),
            json_channels: HashMap::new(),
            sequence: 0,
            deferred: None,
            bytes_written: 0,
        })
    }

    fn channel(&mut self, role: &str, direction: &'static str) -> Result<u16, RecordError> {
        if let Some(id) = self.channels.get(&(role.to_string(), direction)) {
            return Ok(*id);
        }
        let schema = if direction == "call" {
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
        let id = self
            .writer
            .add_channel(schema, &format!("/{role}/{direction}"), "cbor", &meta)?;
        self.channels.insert((role.to_string(), direction), id);
        Ok(id)
    }

    /// Record one message; errors are kept and returned by the next [`Self::flush`].
    pub fn record(&mut self, t: &Traffic<'_>) {
        if let Err(e) = self.try_record(t) {
            self.deferred.get_or_insert(e);
        }
    }

    fn try_record(&mut self, t: &Traffic<'_>) -> Result<(), RecordError> {
        let channel_id = self.channel(t.role, t.direction)?;
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: t.send_time_ns,
            publish_time: t.send_time_ns,
        };
        self.writer.write_to_known_channel(&header, t.bytes)?;
        self.bytes_written += t.bytes.len() as u64;
        Ok(())
    }

    /// A derived channel of JSON messages (time series, Foxglove messages); returns the
    /// bytes of the message. The schema is registered with the channel's first message.
    pub fn json(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &str,
        log_time: u64,
        value: &serde_json::Value,
    ) -> Result<u64, RecordError> {
        let id = match self.json_channels.get(topic) {
            Some(id) => *id,
            None => {
                let sid = self
                    .writer
                    .add_schema(schema_name, "jsonschema", schema.as_bytes())?;
                let id = self
                    .writer
                    .add_channel(sid, topic, "json", &BTreeMap::new())?;
                self.json_channels.insert(topic.to_string(), id);
                id
            }
        };
        self.sequence = self.sequence.wrapping_add(1);
        let data = serde_json::to_vec(value).unwrap_or_default();
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.writer.write_to_known_channel(&header, &data)?;
        self.bytes_written += data.len() as u64;
        Ok(data.len() as u64)
    }

    /// End the current chunk and write it out, so that a crash loses no completed step.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        if let Some(e) = self.deferred.take() {
            return Err(e);
        }
        self.writer.flush()?;
        Ok(())
    }

    pub fn finish(mut self) -> Result<(), RecordError> {
        if let Some(e) = self.deferred.take() {
            return Err(e);
        }
        self.writer.finish()?;
        Ok(())
    }
}

/// One message read back from a log.
pub struct LoggedMessage {
    pub topic: String,
    pub log_time: u64,
    pub data: Vec<u8>,
    /// The channel's message encoding (`cbor`, `json`).
    pub message_encoding: String,
    /// The channel's schema name and encoding (`foxglove.Grid`, `jsonschema`), if it has one.
    pub schema: Option<(String, String)>,
}

/// Every complete message of a log, also of a log whose writer was killed mid-run.
pub fn read_log(path: &Path) -> Result<(Vec<LoggedMessage>, bool), String> {
    let buf = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut out = Vec::new();
    let mut complete = true;
    let stream = mcap::MessageStream::new_with_options(
        &buf,
        enumset::enum_set!(mcap::read::Options::IgnoreEndMagic),
    )
    .map_err(|e| format!("{} is not an MCAP file: {e}", path.display()))?;
    for m in stream {
        match m {
            Ok(m) => out.push(LoggedMessage {
                topic: m.channel.topic.clone(),
                log_time: m.log_time,
                message_encoding: m.channel.message_encoding.clone(),
                schema: m
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| (s.name.clone(), s.encoding.clone())),
                data: m.data.into_owned(),
            }),
            Err(_) => {
                // A truncated tail (a killed writer): everything before it is good.
                complete = false;
                break;
            }
        }
    }
    Ok((out, complete))
}
