//! `export`: a snapshot in the formats collaborators' viewers read — MCAP for Foxglove
//! ([`crate::io::mcap`]) and XDMF for ParaView ([`crate::io::xdmf`]). Exports never change
//! the snapshot.

use super::Common;
use crate::error::{bail, Result};
use crate::io;
use std::path::Path;

fn refuse_existing(out: &Path, c: &Common) -> Result<()> {
    if out.exists() && !c.force {
        bail!("{}: exists; pass --force to overwrite it", out.display());
    }
    Ok(())
}

/// `ssdem export mcap IN.h5 -o OUT.mcap`.
pub fn mcap(input: &Path, out: &Path, c: &Common) -> Result<()> {
    refuse_existing(out, c)?;
    let snap = io::read(input)?;
    io::mcap::export(&snap.sys, out)?;
    c.say(format!(
        "export: {} frames, {} joint breaks, {} series rows -> {}",
        snap.sys.frames.len() + (snap.sys.frames.step.last() != Some(&snap.sys.step)) as usize,
        snap.sys.events.len(),
        snap.sys.series.len(),
        out.display()
    ));
    Ok(())
}

/// `ssdem export xdmf IN.h5`: writes `IN.xdmf` beside the snapshot.
pub fn xdmf(input: &Path, c: &Common) -> Result<()> {
    refuse_existing(&io::xdmf::path_for(input), c)?;
    let out = io::xdmf::export(input)?;
    c.say(format!("export: -> {}", out.display()));
    Ok(())
}
