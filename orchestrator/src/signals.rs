//! SIGINT (Ctrl-C), SIGTERM and SIGHUP all stop a run the same way: the current coupling
//! step ends, every output is written, and `summary.json` says "interrupted". A second
//! signal stops at once. Before a run's loop has begun (reading the case, starting the
//! components, waiting for them on the bus) there is no step to finish: the first signal
//! stops at once, with status [`ABORT_STATUS`].

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

/// Exit status after a second signal: 128 + SIGINT, as a shell reports an interrupted job.
pub const ABORT_STATUS: i32 = 130;

static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// Whether a run's loop has begun, so that a signal can wait for the step's end.
static LOOP_STARTED: AtomicBool = AtomicBool::new(false);

/// Called when a run's loop begins: from then on the first signal finishes the step.
pub fn loop_started() {
    LOOP_STARTED.store(true, Ordering::SeqCst);
}

/// The process's one interruption flag, with the handler installed on first use (ctrlc's
/// `termination` feature covers SIGINT, SIGTERM and SIGHUP with one handler).
pub fn interrupt_flag() -> Arc<AtomicBool> {
    FLAG.get_or_init(|| {
        let interrupted = Arc::new(AtomicBool::new(false));
        let flag = interrupted.clone();
        let installed = ctrlc::set_handler(move || {
            if flag.swap(true, Ordering::SeqCst) {
                eprintln!("second interruption: stopping at once");
                crate::launch::kill_all();
                std::process::exit(ABORT_STATUS);
            }
            if !LOOP_STARTED.load(Ordering::SeqCst) {
                eprintln!("interrupted before the run's loop began: stopping at once");
                crate::launch::kill_all();
                std::process::exit(ABORT_STATUS);
            }
            eprintln!(
                "interrupted (Ctrl-C, SIGTERM or SIGHUP): finishing the current step, then writing the outputs (again to abort)"
            );
        });
        if let Err(e) = installed {
            eprintln!("warning: no handler for Ctrl-C/SIGTERM/SIGHUP: {e}");
        }
        interrupted
    })
    .clone()
}
