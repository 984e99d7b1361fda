//! SIGTERM and SIGINT during `zoo train` (and `zoo compare`, which passes them on to its training
//! children, see [`forward`]): what a scheduler sends before it stops a job (Slurm on
//! `scancel`, `scontrol requeue`, preemption and at the time limit; Kubernetes on pod deletion)
//! and what Ctrl-C sends.
//!
//! The first signal asks the training loop to stop at the end of its current iteration
//! ([`zoo_core::run::request_stop`]): it writes a checkpoint and the process exits with
//! `128 + signal number` (143 for SIGTERM, 130 for SIGINT, the shells' convention for "ended by
//! that signal"), so a scheduler counts the run as not finished and retries or requeues it, and
//! `--resume` (for a PBT member: its same command line) continues it. A second signal ends the
//! process at once, as without a handler; the last checkpoint written stays valid.
//!
//! signal-hook's iterator receives the signals on an ordinary thread (its handler only writes to
//! a pipe), so the reaction needs no code that must be async-signal-safe.

use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::iterator::Signals;
use std::sync::atomic::{AtomicI32, Ordering};

/// The first signal received (0: none).
static RECEIVED: AtomicI32 = AtomicI32::new(0);

fn name(signal: i32) -> &'static str {
    match signal {
        SIGTERM => "SIGTERM",
        SIGINT => "SIGINT",
        _ => "signal",
    }
}

/// Installs the SIGTERM / SIGINT handling described in the module documentation for the rest of
/// the process.
pub fn stop_training_on_signals() -> std::io::Result<()> {
    let mut signals = Signals::new([SIGTERM, SIGINT])?;
    std::thread::Builder::new()
        .name("zoo-signals".into())
        .spawn(move || {
            for signal in signals.forever() {
                if RECEIVED
                    .compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst)
                    .is_ok()
                {
                    eprintln!(
                        "zoo: {} received: stopping at the end of this iteration, after a checkpoint (send it again to stop at once)",
                        name(signal)
                    );
                    zoo_core::run::request_stop();
                } else {
                    eprintln!(
                        "zoo: {} received again: stopping now; the last checkpoint written stays valid",
                        name(signal)
                    );
                    // Ends the process by the signal itself, as if no handler were installed.
                    let _ = signal_hook::low_level::emulate_default_handler(signal);
                    std::process::exit(128 + signal);
                }
            }
        })?;
    Ok(())
}

/// The first SIGTERM / SIGINT received since [`stop_training_on_signals`], if any.
#[must_use]
pub fn received() -> Option<i32> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// Sends `signal` to the process `pid` (a child this process started). Returns whether it was
/// delivered.
pub fn forward(pid: u32, signal: i32) -> bool {
    let Ok(pid) = i32::try_from(pid) else {
        return false;
    };
    // SAFETY: kill(2) takes plain integers and touches no memory of this process.
    unsafe { libc::kill(pid, signal) == 0 }
}

/// The exit code of a run stopped by a signal: `128 + signal number` (1 if no signal came).
#[must_use]
pub fn exit_code() -> u8 {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => 1,
        s => u8::try_from(128 + s).unwrap_or(1),
    }
}
