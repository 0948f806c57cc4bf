//! What crosses the bus, as the master sees it: each message for the recorder, and what a
//! proxy's calls cost.

use std::time::{SystemTime, UNIX_EPOCH};

/// One message crossing the bus, as the recorder sees it.
pub struct Traffic<'a> {
    pub role: &'a str,
    /// "call" (master to component) or "reply".
    pub direction: &'static str,
    pub op: &'static str,
    /// Wall-clock send time, nanoseconds since the Unix epoch.
    pub send_time_ns: u64,
    pub sim_time: f64,
    pub bytes: &'a [u8],
}

pub fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// What a proxy's calls cost: measured on the master's side, and split into the component's
/// own time and the bus's where the component sends its
/// [`CallTiming`](crate::wire::CallTiming) with the reply.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CallStats {
    /// The calls of the contract, each call of a batch counted.
    pub calls: u64,
    /// Messages sent and answered: a batch is one, whatever it holds.
    pub round_trips: u64,
    /// Calls whose reply came with a timing.
    pub timed_calls: u64,
    /// From handing each call to zenoh to holding its reply's bytes \[s\].
    pub round_trip_s: f64,
    /// The round trips of the timed calls alone \[s\].
    pub timed_round_trip_s: f64,
    /// The component's time in its model, over the timed calls \[s\].
    pub work_s: f64,
    /// The component's decoding of calls and encoding of replies, over the timed calls \[s\].
    pub component_codec_s: f64,
    /// The master's encoding of calls and decoding of replies \[s\].
    pub master_codec_s: f64,
}

impl CallStats {
    /// What the transport (zenoh, loopback TCP, the scheduling of the two processes) adds:
    /// the timed round trips less the component's own time \[s\].
    pub fn transport_s(&self) -> f64 {
        (self.timed_round_trip_s - self.work_s - self.component_codec_s).max(0.0)
    }
}
