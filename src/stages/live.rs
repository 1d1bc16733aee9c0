//! `--mcap PATH` on the stepping stages: the MCAP trajectory written while the stage runs,
//! one frame at a time as the engine records them (see [`crate::io::mcap`]). The file
//! appears under its name, complete, when the stage has saved its snapshot; an interrupted
//! or failed stage leaves no partial file.

use super::Common;
use crate::error::{bail, Result};
use crate::io::mcap::McapSink;
use crate::model::System;

/// The MCAP being streamed, if `--mcap` was given.
pub struct Live(Option<McapSink>);

impl Live {
    /// Opens the stream (refusing an existing file without `--force`) and writes what the
    /// input already holds (frames of a continuation, its series and breaks).
    pub fn start(c: &Common, sys: &System) -> Result<Live> {
        let Some(path) = &c.mcap else {
            return Ok(Live(None));
        };
        if path.exists() && !c.force {
            bail!("{}: exists; pass --force to overwrite it", path.display());
        }
        let mut sink = McapSink::create(path)?;
        sink.push(sys)?;
        Ok(Live(Some(sink)))
    }

    /// After a step: writes the frame the engine just recorded, with the breaks and series
    /// rows before it.
    pub fn after_step(&mut self, sys: &System) -> Result<()> {
        if let Some(s) = self.0.as_mut() {
            if sys.frames.step.last() == Some(&sys.step) {
                s.push(sys)?;
            }
        }
        Ok(())
    }

    /// Writes the final state and moves the file into place.
    pub fn finish(self, sys: &System) -> Result<()> {
        match self.0 {
            Some(s) => s.finish(sys),
            None => Ok(()),
        }
    }
}
