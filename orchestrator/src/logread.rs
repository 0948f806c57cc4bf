//! Reading a run's log as a stream, for `inspect` and `replay`: one message at a time,
//! memory bounded by the largest chunk or message rather than the file, and an honest end:
//! complete, or truncated after so many messages (a killed writer, a copy cut short).
//!
//! Every message goes through [`LogReader::next_message`], the one place where a message of
//! the log becomes a [`LoggedMessage`].

use crate::recorder::LoggedMessage;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// The MCAP magic that starts (and ends) every MCAP file.
const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Largest record accepted \[bytes\]: far above the project's largest message (a fine fluid
/// field, tens of MB), low enough that a corrupt length cannot claim the machine's memory.
pub const RECORD_LENGTH_LIMIT: usize = 1 << 30;

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    // `cause`, not `source`: a source would be printed a second time by the error chain.
    #[error("cannot read {path}: {cause}")]
    Read {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// A FIFO, a device, a folder: refused before it is opened.
    #[error("cannot read the log: {0}")]
    NotRegular(crate::bounded::BoundedError),
    #[error("{path} is not an MCAP file: {why}")]
    NotMcap { path: PathBuf, why: String },
}

/// How the log ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum LogEnd {
    /// Read to its footer and end magic.
    Complete,
    /// Cut short or damaged: `messages` complete messages were read before `cause`.
    Truncated { messages: u64, cause: String },
}

pub struct LogReader {
    path: PathBuf,
    messages: mcap::io::MessageReader<BufReader<File>>,
    read: u64,
    last_log_time: Option<u64>,
    end: Option<LogEnd>,
    /// Compact messages back to their CBOR bytes (`log_codec`).
    decoder: crate::log_codec::LogDecoder,
}

impl LogReader {
    /// Open `path` as a log: an error if it cannot be read or does not start as an MCAP file
    /// (an empty file included).
    pub fn open(path: &Path) -> Result<Self, LogError> {
        let read_err = |cause| LogError::Read {
            path: path.to_path_buf(),
            cause,
        };
        check_log_file(path)?;
        let mut file = File::open(path).map_err(read_err)?;
        let mut magic = Vec::with_capacity(MCAP_MAGIC.len());
        (&mut file)
            .take(MCAP_MAGIC.len() as u64)
            .read_to_end(&mut magic)
            .map_err(read_err)?;
        if magic.as_slice() != MCAP_MAGIC {
            let why = if magic.is_empty() {
                "the file is empty".to_string()
            } else {
                "it does not start with the MCAP magic bytes".to_string()
            };
            return Err(LogError::NotMcap {
                path: path.to_path_buf(),
                why,
            });
        }
        // Read again from the start: the reader checks the magic itself.
        let file = File::open(path).map_err(read_err)?;
        let options = mcap::sans_io::LinearReaderOptions::default()
            .with_record_length_limit(RECORD_LENGTH_LIMIT);
        Ok(LogReader {
            path: path.to_path_buf(),
            messages: mcap::io::MessageReader::new_with_options(
                BufReader::with_capacity(1 << 20, file),
                options,
            ),
            read: 0,
            last_log_time: None,
            end: None,
            decoder: crate::log_codec::LogDecoder::new(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The next message of the log, None at its end (see [`Self::end`] for how it ended).
    pub fn next_message(&mut self) -> Option<LoggedMessage> {
        if self.end.is_some() {
            return None;
        }
        match self.messages.next() {
            Some(Ok(m)) => {
                let log_time = m.log_time;
                match crate::recorder::decode_message(&mut self.decoder, m) {
                    Ok(message) => {
                        self.read += 1;
                        self.last_log_time = Some(log_time);
                        Some(message)
                    }
                    Err(cause) => {
                        // A message that does not decode is damage: what came before stands.
                        self.end = Some(LogEnd::Truncated {
                            messages: self.read,
                            cause,
                        });
                        None
                    }
                }
            }
            Some(Err(e)) => {
                self.end = Some(LogEnd::Truncated {
                    messages: self.read,
                    cause: e.to_string(),
                });
                None
            }
            None => {
                self.end = Some(LogEnd::Complete);
                None
            }
        }
    }

    /// How the log ended; None until [`Self::next_message`] has returned None.
    pub fn end(&self) -> Option<&LogEnd> {
        self.end.as_ref()
    }

    /// Messages read so far.
    pub fn messages_read(&self) -> u64 {
        self.read
    }

    /// Log time of the last complete message [ns since the Unix epoch].
    pub fn last_log_time(&self) -> Option<u64> {
        self.last_log_time
    }
}

/// A log must be a regular file (a FIFO would block, /dev/zero never end). Its size is not
/// capped: it is read as a stream, one record of at most [`RECORD_LENGTH_LIMIT`] bytes at a
/// time.
pub fn check_log_file(path: &Path) -> Result<(), LogError> {
    match crate::bounded::check_regular(path, u64::MAX, "log") {
        Ok(_) => Ok(()),
        Err(crate::bounded::BoundedError::Io { path, cause }) => {
            Err(LogError::Read { path, cause })
        }
        Err(e) => Err(LogError::NotRegular(e)),
    }
}

impl LogEnd {
    pub fn is_complete(&self) -> bool {
        matches!(self, LogEnd::Complete)
    }

    /// One sentence for a report, or None when complete.
    pub fn describe(&self) -> Option<String> {
        match self {
            LogEnd::Complete => None,
            LogEnd::Truncated { messages, cause } => Some(format!(
                "the log is truncated: it ends after {messages} complete messages ({cause})"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recorder::Recorder;
    use schemas::bus::Traffic;

    /// The bytes of message `k` of [`write_log`].
    fn sent(k: usize) -> Vec<u8> {
        (0..10_000).map(|i| (i * 7 + k) as u8).collect()
    }

    /// A log of `n` messages, compact-encoded (the default with zstd).
    fn write_log(path: &Path, n: usize) {
        let mut r = Recorder::create(path, Some(mcap::Compression::Zstd)).unwrap();
        for k in 0..n {
            let bytes = sent(k);
            r.record(&Traffic {
                role: "fluid",
                direction: if k % 2 == 0 { "call" } else { "reply" },
                op: "do_step",
                send_time_ns: 1_000 + k as u64,
                sim_time: 0.0,
                bytes: &bytes,
            });
            r.flush().unwrap();
        }
        r.finish().unwrap();
    }

    fn read_all(path: &Path) -> (Vec<LoggedMessage>, LogEnd) {
        let mut r = LogReader::open(path).unwrap();
        let mut out = Vec::new();
        while let Some(m) = r.next_message() {
            out.push(m);
        }
        (out, r.end().cloned().unwrap())
    }

    /// A whole log is complete; the same log cut anywhere after its start is truncated and
    /// yields a prefix of the messages, each byte for byte; an empty file and a foreign one
    /// are not MCAP.
    #[test]
    fn truncation_is_reported_with_what_came_before() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        write_log(&path, 40);
        let (all, end) = read_all(&path);
        assert_eq!(all.len(), 40);
        assert_eq!(end, LogEnd::Complete);
        // Decoded: the bytes that were sent, whatever the log's encoding.
        for (k, m) in all.iter().enumerate() {
            assert_eq!(m.data, sent(k), "message {k} ({})", m.message_encoding);
        }
        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.path().join("cut.mcap");
        for len in [9, bytes.len() / 3, bytes.len() / 2, bytes.len() - 1] {
            std::fs::write(&cut, &bytes[..len]).unwrap();
            let (some, end) = read_all(&cut);
            let LogEnd::Truncated { messages, .. } = end else {
                panic!(
                    "a log cut at {len} of {} bytes read as complete",
                    bytes.len()
                )
            };
            assert_eq!(messages as usize, some.len());
            assert!(some.len() < 40 || len == bytes.len() - 1, "cut at {len}");
            for (a, b) in some.iter().zip(&all) {
                assert_eq!(a.data, b.data);
            }
        }
        std::fs::write(&cut, b"").unwrap();
        let e = LogReader::open(&cut).err().unwrap().to_string();
        assert!(e.contains("not an MCAP file") && e.contains("empty"), "{e}");
        std::fs::write(&cut, b"PK\x03\x04 a zip, not a log").unwrap();
        let e = LogReader::open(&cut).err().unwrap().to_string();
        assert!(e.contains("not an MCAP file"), "{e}");
    }
}
