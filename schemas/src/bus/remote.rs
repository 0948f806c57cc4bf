//! The proxy for a component on the bus: calls alone and in batches, with their sequence
//! numbers, timeouts, the death probe and the costs counted.

use super::{now_ns, payload_bytes, z, BusError, CallStats, Traffic};
use crate::keys;
use crate::wire::{
    self, BatchReply, Call, CallTiming, Reply, ReplyData, Request, PROTOCOL_VERSION,
};
use std::time::{Duration, Instant};
use zenoh::{Session, Wait};

/// What a batch returned: the replies of the calls that succeeded, in order, and the error
/// that stopped it, if any.
#[derive(Debug)]
pub struct BatchOutcome {
    pub replies: Vec<ReplyData>,
    pub error: Option<BusError>,
}

/// A proxy for a component on the bus.
pub struct RemoteComponent {
    session: Session,
    role: String,
    key: String,
    seq: u64,
    /// Longest wait for a reply; a `do_step` may take long, so it has its own.
    pub timeout: Duration,
    pub step_timeout: Duration,
    /// Polled while waiting for a reply: Some(cause) when the component is known dead, so
    /// that a crash is reported at once instead of after the timeout.
    death_probe: Option<DeathProbe>,
    stats: CallStats,
}

/// Tells why a component is dead, or None while it lives.
pub type DeathProbe = Box<dyn Fn() -> Option<String> + Send + Sync>;

impl RemoteComponent {
    pub fn new(session: &Session, run: &str, role: &str) -> Self {
        RemoteComponent {
            session: session.clone(),
            role: role.to_string(),
            key: keys::rpc(run, role),
            seq: 0,
            timeout: Duration::from_secs(30),
            step_timeout: Duration::from_secs(600),
            death_probe: None,
            stats: CallStats::default(),
        }
    }

    /// What this proxy's calls have cost so far.
    pub fn stats(&self) -> CallStats {
        self.stats
    }

    pub fn set_death_probe(&mut self, probe: DeathProbe) {
        self.death_probe = Some(probe);
    }

    fn dead(&self) -> Option<String> {
        self.death_probe.as_ref().and_then(|p| p())
    }

    pub fn role(&self) -> &str {
        &self.role
    }

    /// The sequence number of the last call sent.
    pub fn last_seq(&self) -> u64 {
        self.seq
    }

    /// Number the next call `last + 1`: a run resumed from a checkpoint keeps each role's
    /// sequence across the interruption.
    pub fn continue_after(&mut self, last: u64) {
        self.seq = last;
    }

    /// Wait until the component's queryable answers (it may still be starting).
    pub fn wait_ready(&mut self, within: Duration) -> Result<crate::ComponentInfo, BusError> {
        let start = Instant::now();
        loop {
            let saved = self.timeout;
            self.timeout = Duration::from_millis(500);
            let r = self.call(Call::Describe, 0.0, &mut |_| {});
            self.timeout = saved;
            match r {
                Ok(ReplyData::Info(info)) => return Ok(info),
                Ok(_) => {
                    return Err(BusError::BadReply {
                        role: self.role.clone(),
                        op: "describe".into(),
                        message: "describe did not return a description".into(),
                    })
                }
                Err(BusError::Timeout { .. } | BusError::NoReply { .. })
                    if start.elapsed() < within =>
                {
                    std::thread::sleep(Duration::from_millis(50))
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// Send one call and wait for its reply. `record` sees the call and the reply bytes.
    pub fn call(
        &mut self,
        call: Call,
        sim_time: f64,
        record: &mut dyn FnMut(Traffic<'_>),
    ) -> Result<ReplyData, BusError> {
        self.seq += 1;
        let op = call.op();
        let request = Request {
            v: PROTOCOL_VERSION,
            seq: self.seq,
            sim_time,
            call,
        };
        let encoding = Instant::now();
        let bytes = wire::encode(&request).map_err(|e| BusError::BadReply {
            role: self.role.clone(),
            op: op.into(),
            message: e.to_string(),
        })?;
        let mut codec = encoding.elapsed();
        let reply_bytes = self.call_bytes(op, bytes, sim_time, record)?;
        let decoding = Instant::now();
        let reply: Result<Reply, _> = wire::decode(&reply_bytes);
        codec += decoding.elapsed();
        self.stats.master_codec_s += codec.as_secs_f64();
        let reply = reply.map_err(|e| BusError::BadReply {
            role: self.role.clone(),
            op: op.into(),
            message: e.to_string(),
        })?;
        // Calls are one at a time: a reply for another call is no answer to this one. (An
        // error with seq 0 is a component that could not read the call at all: its error
        // says why.)
        let unreadable_call = reply.seq == 0 && reply.error.is_some();
        if reply.seq != self.seq && !unreadable_call {
            return Err(BusError::BadReply {
                role: self.role.clone(),
                op: op.into(),
                message: format!(
                    "the reply carries sequence number {} but the call was number {}",
                    reply.seq, self.seq
                ),
            });
        }
        reply.into_result().map_err(|error| BusError::Remote {
            role: self.role.clone(),
            op: op.into(),
            place: String::new(),
            error,
        })
    }

    /// Send `calls` in one `batch` message and wait for its reply (schemas/WIRE.md "Batches").
    /// Each call takes its own sequence number, and `record` sees each call and its reply as
    /// if they had been sent alone (call, reply, call, reply, ...), with the sim time given
    /// beside each call: the log of a batched run reads as that of single calls. Returns the
    /// replies in order; on an error, those before it with the error (of the call that
    /// failed, named by its op and position, or of the whole message).
    pub fn call_batch(
        &mut self,
        calls: Vec<(Call, f64)>,
        record: &mut dyn FnMut(Traffic<'_>),
    ) -> BatchOutcome {
        match self.try_batch(calls, record) {
            Ok(replies) => BatchOutcome {
                replies,
                error: None,
            },
            Err((replies, e)) => BatchOutcome {
                replies,
                error: Some(e),
            },
        }
    }

    #[allow(clippy::result_large_err)]
    fn try_batch(
        &mut self,
        calls: Vec<(Call, f64)>,
        record: &mut dyn FnMut(Traffic<'_>),
    ) -> Result<Vec<ReplyData>, (Vec<ReplyData>, BusError)> {
        let n = calls.len();
        if n == 0 {
            return Ok(Vec::new());
        }
        let first = self.seq + 1;
        self.seq += n as u64;
        let batch_sim_time = calls.last().map_or(0.0, |c| c.1);
        let encoding = Instant::now();
        let bad = |role: &str, op: &str, message: String| BusError::BadReply {
            role: role.into(),
            op: op.into(),
            message,
        };
        // The calls as the log keeps them: each in its own envelope.
        let mut logged: Vec<(&'static str, f64, Vec<u8>)> = Vec::with_capacity(n);
        let mut inner = Vec::with_capacity(n);
        for (k, (call, sim_time)) in calls.into_iter().enumerate() {
            let op = call.op();
            let request = Request {
                v: PROTOCOL_VERSION,
                seq: first + k as u64,
                sim_time,
                call,
            };
            let bytes = wire::encode(&request)
                .map_err(|e| (Vec::new(), bad(&self.role, op, e.to_string())))?;
            logged.push((op, sim_time, bytes));
            inner.push(request.call);
        }
        let ops: Vec<&'static str> = logged.iter().map(|l| l.0).collect();
        let request = Request {
            v: PROTOCOL_VERSION,
            seq: first,
            sim_time: batch_sim_time,
            call: Call::Batch { calls: inner },
        };
        let bytes = wire::encode(&request)
            .map_err(|e| (Vec::new(), bad(&self.role, "batch", e.to_string())))?;
        let mut codec = encoding.elapsed();
        let timeout = if ops.contains(&"do_step") {
            self.step_timeout
        } else {
            self.timeout
        };
        let sent_ns = now_ns();
        let sent = self.send("batch", bytes, timeout).map_err(|e| {
            // Sent, not answered: the log shows the calls without replies.
            for (op, sim_time, bytes) in &logged {
                record(Traffic {
                    role: &self.role,
                    direction: "call",
                    op,
                    send_time_ns: sent_ns,
                    sim_time: *sim_time,
                    bytes,
                });
            }
            (Vec::new(), e)
        })?;
        self.stats.calls += n as u64 - 1;
        let received_ns = now_ns();
        let decoding = Instant::now();
        let reply: Result<Reply, _> = wire::decode(&sent);
        codec += decoding.elapsed();
        let reply = reply.map_err(|e| (Vec::new(), bad(&self.role, "batch", e.to_string())));
        let reply = match reply {
            Ok(r) => r,
            Err(e) => {
                self.stats.master_codec_s += codec.as_secs_f64();
                return Err(e);
            }
        };
        let unreadable_call = reply.seq == 0 && reply.error.is_some();
        if reply.seq != first && !unreadable_call {
            self.stats.master_codec_s += codec.as_secs_f64();
            return Err((
                Vec::new(),
                bad(
                    &self.role,
                    "batch",
                    format!(
                        "the reply carries sequence number {} but the batch was number {first}",
                        reply.seq
                    ),
                ),
            ));
        }
        let items = match reply.into_result() {
            Ok(ReplyData::Batch { replies }) => replies,
            Ok(other) => {
                self.stats.master_codec_s += codec.as_secs_f64();
                return Err((
                    Vec::new(),
                    bad(
                        &self.role,
                        "batch",
                        format!("a batch answered with {other:?}"),
                    ),
                ));
            }
            Err(error) => {
                self.stats.master_codec_s += codec.as_secs_f64();
                return Err((
                    Vec::new(),
                    BusError::Remote {
                        role: self.role.clone(),
                        op: "batch".into(),
                        place: String::new(),
                        error,
                    },
                ));
            }
        };
        let complete = items.len() == n && items.iter().all(|i| i.error.is_none());
        let stopped = items.len() <= n
            && items.last().is_some_and(|i| i.error.is_some())
            && items[..items.len() - 1].iter().all(|i| i.error.is_none());
        if !(complete || stopped) {
            self.stats.master_codec_s += codec.as_secs_f64();
            return Err((
                Vec::new(),
                bad(
                    &self.role,
                    "batch",
                    format!(
                        "{} replies to a batch of {n} calls (all of them, or up to the first error)",
                        items.len()
                    ),
                ),
            ));
        }
        let mut out = Vec::with_capacity(items.len());
        let mut failure = None;
        for (k, (item, (op, sim_time, call_bytes))) in items.into_iter().zip(&logged).enumerate() {
            let BatchReply { ok, error } = item;
            let single = Reply {
                v: PROTOCOL_VERSION,
                seq: first + k as u64,
                ok,
                error,
            };
            let encoding = Instant::now();
            let reply_bytes = wire::encode(&single).unwrap_or_default();
            codec += encoding.elapsed();
            record(Traffic {
                role: &self.role,
                direction: "call",
                op,
                send_time_ns: sent_ns,
                sim_time: *sim_time,
                bytes: call_bytes,
            });
            record(Traffic {
                role: &self.role,
                direction: "reply",
                op,
                send_time_ns: received_ns,
                sim_time: *sim_time,
                bytes: &reply_bytes,
            });
            match single.into_result() {
                Ok(data) => out.push(data),
                Err(error) => {
                    failure = Some(BusError::Remote {
                        role: self.role.clone(),
                        op: op.to_string(),
                        place: format!(" (call {} of {n} of a batch)", k + 1),
                        error,
                    })
                }
            }
        }
        self.stats.master_codec_s += codec.as_secs_f64();
        match failure {
            None => Ok(out),
            Some(e) => Err((out, e)),
        }
    }

    /// Send encoded request bytes; return the reply bytes (used by replay, which resends
    /// recorded bytes verbatim).
    pub fn call_bytes(
        &mut self,
        op: &'static str,
        bytes: Vec<u8>,
        sim_time: f64,
        record: &mut dyn FnMut(Traffic<'_>),
    ) -> Result<Vec<u8>, BusError> {
        let timeout = if op == "do_step" {
            self.step_timeout
        } else {
            self.timeout
        };
        record(Traffic {
            role: &self.role,
            direction: "call",
            op,
            send_time_ns: now_ns(),
            sim_time,
            bytes: &bytes,
        });
        let out = self.send(op, bytes, timeout)?;
        record(Traffic {
            role: &self.role,
            direction: "reply",
            op,
            send_time_ns: now_ns(),
            sim_time,
            bytes: &out,
        });
        Ok(out)
    }

    /// One message out, its reply's bytes back, counted and timed as one round trip.
    fn send(&mut self, op: &str, bytes: Vec<u8>, timeout: Duration) -> Result<Vec<u8>, BusError> {
        let sent = Instant::now();
        let replies = self
            .session
            .get(&self.key)
            .payload(bytes)
            // One component answers: deliver its reply at once, without waiting for the
            // query to be finalised (consolidation would hold it until then).
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(timeout)
            .wait()
            .map_err(z)?;
        let start = Instant::now();
        let reply = loop {
            match replies.recv_timeout(Duration::from_millis(50)) {
                Ok(Some(r)) => break r,
                Ok(None) => {}
                // The reply channel closed without a reply: nobody answers the key, or the
                // component's session went away. A dying process may take a moment to be
                // reaped: give the probe up to a second to name the cause.
                Err(_) => {
                    let closed = Instant::now();
                    loop {
                        if let Some(cause) = self.dead() {
                            return Err(BusError::Died {
                                role: self.role.clone(),
                                op: op.into(),
                                cause,
                            });
                        }
                        if self.death_probe.is_none() || closed.elapsed() > Duration::from_secs(1) {
                            break;
                        }
                        std::thread::sleep(Duration::from_millis(20));
                    }
                    return Err(BusError::NoReply {
                        role: self.role.clone(),
                        op: op.into(),
                    });
                }
            }
            if let Some(cause) = self.dead() {
                return Err(BusError::Died {
                    role: self.role.clone(),
                    op: op.into(),
                    cause,
                });
            }
            if start.elapsed() > timeout + Duration::from_millis(200) {
                return Err(BusError::Timeout {
                    role: self.role.clone(),
                    op: op.into(),
                    timeout,
                });
            }
        };
        let (out, timing) = match reply.result() {
            Ok(sample) => (
                payload_bytes(sample.payload()),
                sample
                    .attachment()
                    .and_then(|a| CallTiming::decode(&a.to_bytes())),
            ),
            // zenoh answers a query that expired with an error reply of its own.
            Err(e) if payload_bytes(e.payload()) == b"Timeout" => {
                if let Some(cause) = self.dead() {
                    return Err(BusError::Died {
                        role: self.role.clone(),
                        op: op.into(),
                        cause,
                    });
                }
                return Err(BusError::Timeout {
                    role: self.role.clone(),
                    op: op.into(),
                    timeout,
                });
            }
            Err(e) => {
                return Err(BusError::BadReply {
                    role: self.role.clone(),
                    op: op.into(),
                    message: String::from_utf8_lossy(&payload_bytes(e.payload())).into_owned(),
                })
            }
        };
        let round_trip = sent.elapsed().as_secs_f64();
        self.stats.calls += 1;
        self.stats.round_trips += 1;
        self.stats.round_trip_s += round_trip;
        if let Some(t) = timing {
            self.stats.timed_calls += 1;
            self.stats.timed_round_trip_s += round_trip;
            self.stats.work_s += t.work_s;
            self.stats.component_codec_s += t.codec_s;
        }
        Ok(out)
    }
}
