//! `export`: a snapshot in the formats collaborators' viewers read — MCAP for Foxglove
//! ([`crate::io::mcap`]) and XDMF for ParaView ([`crate::io::xdmf`]). Exports never change
//! the snapshot.

use super::{check_output, Common};
use crate::error::{bail, Result};
use crate::io;
use std::path::Path;

/// `ssdem export mcap IN.h5 -o OUT.mcap`. The output obeys the rules of every output (see
/// [`check_output`]): never the input, not over an existing file without `--force`. SIGINT
/// or SIGTERM stops it at the next frame and leaves no file behind.
pub fn mcap(input: &Path, out: &Path, c: &Common) -> Result<()> {
    let _lock = check_output(out, Some(input), c)?;
    // Ctrl-C stops at the next frame, with the temporary file and the lock removed
    let interrupt = super::interrupt::Interrupt::catch()?;
    let snap = io::read(input)?;
    io::mcap::export(&snap.sys, out, move |step| interrupt.at(step))?;
    let frames = snap.sys.frames.len() + (snap.sys.frames.step.last() != Some(&snap.sys.step)) as usize;
    c.say(format!(
        "export: {frames} frame{}, {} joint breaks, {} series rows -> {}",
        if frames == 1 { "" } else { "s" },
        snap.sys.events.len(),
        snap.sys.series.len(),
        out.display()
    ));
    Ok(())
}

/// `ssdem export xdmf IN.h5`: writes `IN.xdmf` beside the snapshot.
pub fn xdmf(input: &Path, c: &Common) -> Result<()> {
    let out = io::xdmf::path_for(input);
    if io::atomic::same_file(&out, input) {
        bail!(
            "{}: export xdmf writes IN.xdmf beside the snapshot, which here is the snapshot itself; expected a snapshot named *.h5",
            input.display()
        );
    }
    // XDMF names a dataset FILE:/PATH, split at the first colon
    if input.exists() && input.file_name().is_some_and(|n| n.to_string_lossy().contains(':')) {
        bail!(
            "{}: export xdmf cannot name this file in its references (FILE:/dataset, split at the first ':'); expected a snapshot name without ':' (copy or link it under another name)",
            input.display()
        );
    }
    let _lock = check_output(&out, Some(input), c)?;
    let out = io::xdmf::export(input)?;
    c.say(format!("export: -> {}", out.display()));
    Ok(())
}
