//! Error handling: every failure is an [`anyhow::Error`] whose message names the file, the
//! key or dataset, and what was expected; `main` prints it on one line and exits non-zero.

pub use anyhow::{anyhow, bail, Context, Error, Result};
