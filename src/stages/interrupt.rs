//! SIGINT and SIGTERM, caught: a long command (a stepping stage, an MCAP export) stops at the
//! next point where it can leave everything whole: a checkpoint written, or its temporary
//! file and lock removed. Without this the default action would kill the process mid-write.
//!
//! For tests, the environment variable `SSDEM_INTERRUPT_AT_STEP=N` acts as a signal that
//! arrives at step N (a stepping stage's step count, or the step of the frame an export
//! writes), so that an interruption at a chosen point is reproducible.

use crate::error::{anyhow, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The environment variable that interrupts a command at a given step (for tests).
pub const INTERRUPT_AT_STEP: &str = "SSDEM_INTERRUPT_AT_STEP";

/// Whether an interruption was asked for: a caught signal, or the test's step.
#[derive(Clone)]
pub struct Interrupt {
    caught: Arc<AtomicBool>,
    at_step: Option<i64>,
}

impl Interrupt {
    /// Catches SIGINT and SIGTERM from now on, and reads [`INTERRUPT_AT_STEP`].
    pub fn catch() -> Result<Interrupt> {
        let caught = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, Arc::clone(&caught)).map_err(|e| anyhow!("cannot catch signals: {e}"))?;
        }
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
