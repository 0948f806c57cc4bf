//! A log read back: every complete message, decoded, also of a log whose writer was
//! killed mid-run.

use std::path::Path;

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
