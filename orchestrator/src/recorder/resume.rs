//! A resumed run's log: a new log that starts with the messages of the interrupted run's
//! log up to its checkpoint's marker, written again through a recorder that the resumed
//! run continues.

use super::writer::{Command, JsonBody, RecordError};
use super::{Recorder, MARKER_TOPIC};
use std::path::Path;

impl Recorder {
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
}
