//! SIGTERM and SIGINT during `zoo train` (and `zoo compare` and `zoo pbt`, which pass them on to
//! their training children, see [`forward`]): what a scheduler sends before it stops a job (Slurm on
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
//! SIGUSR1 is how a supervising zoo process (`zoo compare`, `zoo pbt`) passes its own stop on to
//! its children: the same graceful stop, counted as SIGTERM for the exit code, but never an
//! escalation, so a child that also received the original signal (Ctrl-C reaches the whole process
//! group; a scheduler may signal every process of a job) still stops once, after its checkpoint.
//!
//! signal-hook's iterator receives the signals on an ordinary thread (its handler only writes to
//! a pipe), so the reaction needs no code that must be async-signal-safe.

use signal_hook::consts::{SIGINT, SIGTERM, SIGUSR1};
use signal_hook::iterator::Signals;
use std::sync::atomic::{AtomicI32, Ordering};
use zoo_core::ZooError;

/// The signal the process stops for (0: none); a supervisor's stop request counts as SIGTERM.
static RECEIVED: AtomicI32 = AtomicI32::new(0);
/// The first SIGTERM / SIGINT received (0: none): a second one stops at once.
static REAL: AtomicI32 = AtomicI32::new(0);

fn name(signal: i32) -> &'static str {
    match signal {
        SIGTERM => "SIGTERM",
        SIGINT => "SIGINT",
        _ => "signal",
    }
}

/// Installs the SIGTERM / SIGINT handling described in the module documentation for the rest of
/// the process.
///
/// # Errors
/// The handler thread or the signal registration could not be set up.
pub fn stop_training_on_signals() -> Result<(), ZooError> {
    install()
        .map_err(|e| ZooError::Other(format!("cannot install the SIGTERM/SIGINT handler: {e}")))
}

fn install() -> std::io::Result<()> {
    let mut signals = Signals::new([SIGTERM, SIGINT, SIGUSR1])?;
    std::thread::Builder::new()
        .name("zoo-signals".into())
        .spawn(move || {
            for signal in signals.forever() {
                if signal == SIGUSR1 {
                    // A supervising zoo process (compare, pbt) passing on its own stop: a graceful
                    // stop, never an escalation, so a child that also got the signal directly
                    // (a terminal's Ctrl-C, a scheduler signalling every process) stops only once.
                    if RECEIVED
                        .compare_exchange(0, SIGTERM, Ordering::SeqCst, Ordering::SeqCst)
                        .is_ok()
                    {
                        eprintln!(
                            "zoo: stop requested by the supervising zoo process: stopping at the end of this iteration, after a checkpoint"
                        );
                        zoo_core::run::request_stop();
                    }
                    continue;
                }
                if REAL
                    .compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst)
                    .is_ok()
                {
                    RECEIVED.store(signal, Ordering::SeqCst);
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

/// Asks the zoo process `pid` (a child this process started) to stop after a checkpoint, with
/// SIGUSR1: a graceful stop that never escalates, even when the child also received the original
/// signal itself. Returns whether it was delivered.
pub fn forward(pid: u32) -> bool {
    let Ok(pid) = i32::try_from(pid) else {
        return false;
    };
    // SAFETY: kill(2) takes plain integers and touches no memory of this process.
    unsafe { libc::kill(pid, SIGUSR1) == 0 }
}

/// Passes this process's stop request on to its child processes, once (`zoo compare`'s and
/// `zoo pbt`'s supervision loops).
#[derive(Debug, Default)]
pub struct StopRelay {
    passed_on: bool,
}

impl StopRelay {
    /// Whether this process was asked to stop. The first time it was, [`forward`]s the request to
    /// every `(label, pid)` of `children` and calls `sent` for each one delivered.
    pub fn check<T>(
        &mut self,
        children: impl IntoIterator<Item = (T, u32)>,
        mut sent: impl FnMut(T, u32),
    ) -> bool {
        if !zoo_core::run::stop_requested() {
            return false;
        }
        if !self.passed_on {
            self.passed_on = true;
            for (label, pid) in children {
                if forward(pid) {
                    sent(label, pid);
                }
            }
        }
        true
    }
}

/// The exit code of a run stopped by a signal: `128 + signal number` (1 if no signal came).
#[must_use]
pub fn exit_code() -> u8 {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => 1,
        s => u8::try_from(128 + s).unwrap_or(1),
    }
}
