//! The MCAP log of a run: every call and reply, byte for byte, one channel per component and
//! direction, plus derived JSON channels for viewers.
//!
//! This file is the recorder the run calls: it queues each message for the writer thread
//! (`writer.rs`: the MCAP writer, its channels and the errors of writing). A resumed run's
//! log is continued from its checkpoint (`resume.rs`); `read.rs` reads a log back.

mod read;
mod resume;
mod writer;

pub(crate) use read::decode_message;
pub use read::{for_each_message, read_log, LoggedMessage};
pub use writer::{BuildJson, RecordError};

use schemas::bus::Traffic;
use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use writer::{keep_first, Command, JsonBody, LogWriter, REPLY_SCHEMA, REQUEST_SCHEMA};

/// The log's channel of checkpoint markers (a resumed run's log is cut at its last one).
pub const MARKER_TOPIC: &str = "/run/checkpoint";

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

/// Messages the writer thread may be behind by (a few coupling steps).
pub const QUEUE_MESSAGES: usize = 128;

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

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.close();
    }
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
