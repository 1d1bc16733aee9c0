//! `--mcap PATH` on the stepping stages: the MCAP trajectory written while the stage runs,
//! one frame at a time as the engine records them (see [`crate::io::mcap`]). The file
//! appears under its name, complete, when the stage has saved its snapshot; an interrupted
//! or failed stage leaves no partial file. The stream never takes the place of the stage's
//! input, output, checkpoint or blow-up state ([`check`]).

use super::{check_output, checkpoint, diagnostic_path, Common};
use crate::error::{bail, Result};
use crate::io::atomic::{same_file, OutputLock};
use crate::io::mcap::McapSink;
use crate::model::System;
use std::path::Path;

/// Refuses an `--mcap` path that names (as written or once resolved, written yet or not)
/// the stage's input, its output, or the output's checkpoint, blow-up state or lock, the
/// checkpoint's lock, or whose own lock (`PATH.lock`) would be one of them; then applies
/// the output rules to it (see [`check_output`]) and returns its lock, to hold until the
/// stage ends (None without `--mcap`).
pub fn check(input: &Path, out: &Path, c: &Common) -> Result<Option<OutputLock>> {
    let Some(path) = &c.mcap else {
        return Ok(None);
    };
    let taken = [
        (input.to_path_buf(), "the input"),
        (out.to_path_buf(), "the output -o"),
        (checkpoint::path_for(out), "the output's checkpoint"),
        (diagnostic_path(out), "the output's blow-up state"),
        (OutputLock::lock_path(out), "the output's lock"),
        (OutputLock::lock_path(&checkpoint::path_for(out)), "the checkpoint's lock"),
    ];
    let own_lock = OutputLock::lock_path(path);
    for (p, what) in &taken {
        if same_file(path, p) {
            bail!(
                "{}: --mcap names {what} ({}); expected a file of its own",
                path.display(),
                p.display()
            );
        }
        if same_file(&own_lock, p) {
            bail!(
                "{}: --mcap's lock {} would be {what}; expected a file of its own",
                path.display(),
                own_lock.display()
            );
        }
    }
    check_output(path, None, c).map(Some)
}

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
