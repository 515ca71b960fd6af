//! Ctrl-C: a flag that the SIGINT handler sets and the frame polls.
//!
//! The handler only stores `true` into an atomic (signal-safe); the frame checks the flag
//! between stages, between tiles and rounds of the triplet method, and the long stages skip
//! their remaining work once it is set, so an interrupted render returns
//! [`Error::interrupted`](crate::error::Error::interrupted) (exit 130) within a fraction of a
//! second. Outputs are staged only after the render (`output::Staged`), so nothing is written
//! and every earlier file stays as it was. A second Ctrl-C while the first is being honoured
//! exits at once with 130 (still before any output is staged under its final name).

use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::{Error, Result};

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Installs the SIGINT handler (the CLI calls this first thing; the library never does).
///
/// # Errors
/// An I/O-kind error if the handler cannot be registered.
pub fn install() -> Result<()> {
    let register = || -> std::io::Result<()> {
        // Order matters: the conditional exit runs first, so it fires only on a second signal.
        signal_hook::flag::register_conditional_shutdown(signal_hook::consts::SIGINT, 130, &INTERRUPTED)?;
        signal_hook::flag::register(signal_hook::consts::SIGINT, &INTERRUPTED)?;
        Ok(())
    };
    register().map_err(|e| Error::usage(format!("cannot install the Ctrl-C handler: {e}")))
}

/// True once Ctrl-C was pressed.
#[inline]
#[must_use]
pub fn requested() -> bool {
    INTERRUPTED.load(Ordering::Relaxed)
}

/// `Err(interrupted)` once Ctrl-C was pressed.
///
/// # Errors
/// [`Error::interrupted`] if the flag is set.
#[inline]
pub fn check() -> Result<()> {
    if requested() { Err(Error::interrupted()) } else { Ok(()) }
}
