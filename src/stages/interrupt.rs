//! SIGINT and SIGTERM, caught: a long command (a stepping stage, an MCAP export, `run`) stops
//! at the next point where it can leave everything whole: a checkpoint written, or its
//! temporary file and lock removed. Without this the default action would kill the process
//! mid-write. One flag serves the whole process, registered once, so that a signal that
//! arrives between two stages of `run` (while the next one loads its input, say) still
//! stops that stage; a second signal ends the process at once (status 130), for when the
//! first one's orderly stop takes too long. Commands that never look at the flag (generate,
//! analyze) keep the default action.
//!
//! For tests, the environment variable `SSDEM_INTERRUPT_AT_STEP=N` acts as a signal that
//! arrives at step N (a stepping stage's step count, or the step of the frame an export
//! writes), so that an interruption at a chosen point is reproducible.

use crate::error::{anyhow, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// The environment variable that interrupts a command at a given step (for tests).
pub const INTERRUPT_AT_STEP: &str = "SSDEM_INTERRUPT_AT_STEP";

/// The process's flag, once its handlers are registered.
static CAUGHT: Mutex<Option<Arc<AtomicBool>>> = Mutex::new(None);

/// The process-wide flag that SIGINT and SIGTERM set, its handlers registered on the first
/// call: the first signal sets it; a second one, with the flag set, ends the process.
pub fn caught() -> Result<Arc<AtomicBool>> {
    let mut held = CAUGHT.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(flag) = held.as_ref() {
        return Ok(Arc::clone(flag));
    }
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // first the exit on a second signal (it tests the flag before this signal sets it)
        signal_hook::flag::register_conditional_shutdown(sig, 130, Arc::clone(&flag))
            .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&flag)))
            .map_err(|e| anyhow!("cannot catch signals: {e}"))?;
    }
    *held = Some(Arc::clone(&flag));
    Ok(flag)
}

/// Whether an interruption was asked for: a caught signal, or the test's step.
#[derive(Clone)]
pub struct Interrupt {
    caught: Arc<AtomicBool>,
    at_step: Option<i64>,
}

impl Interrupt {
    /// Catches SIGINT and SIGTERM (see [`caught`]), and reads [`INTERRUPT_AT_STEP`].
    pub fn catch() -> Result<Interrupt> {
        let caught = caught()?;
        let at_step = match std::env::var(INTERRUPT_AT_STEP) {
            Ok(v) => Some(
                v.trim()
                    .parse()
                    .map_err(|_| anyhow!("environment variable {INTERRUPT_AT_STEP}: expected a step count, got {v:?}"))?,
            ),
            Err(_) => None,
        };
        Ok(Interrupt { caught, at_step })
    }

    /// Whether a signal arrived, once the command is at `step` (or `step` is the one
    /// [`INTERRUPT_AT_STEP`] names).
    pub fn at(&self, step: i64) -> bool {
        self.caught.load(Ordering::Relaxed) || self.at_step == Some(step)
    }
}
