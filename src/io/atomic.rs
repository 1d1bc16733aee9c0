//! Atomic outputs: write under a temporary name in the same directory, fsync, rename, fsync
//! the directory. A reader never sees a half-written file under the final name.

use crate::error::{Context, Result};
use std::path::{Path, PathBuf};

/// The temporary name used while `path` is being written.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp{}", std::process::id()))
}

/// Calls `write` on a temporary path, then moves the result to `path` durably. On error the
/// temporary file is removed and `path` is untouched.
pub fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = temp_path(path);
    let result = write(&tmp).and_then(|_| {
        std::fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .with_context(|| format!("{}: cannot flush to disk", tmp.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("{}: cannot move into place", path.display()))?;
        if let Some(dir) = path.parent() {
            let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
            if let Ok(d) = std::fs::File::open(dir) {
                let _ = d.sync_all();
            }
        }
        Ok(())
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// SHA-256 of a file, as lower-case hex.
pub fn sha256_file(path: &Path) -> Result<String> {
    use sha2::{Digest, Sha256};
    let mut f = std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let mut h = Sha256::new();
    std::io::copy(&mut f, &mut h).with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// A lock on an output path (`OUT.lock`, holding the writer's pid), so that two processes
/// never write the same output. Released on drop; a lock left by a dead process is taken
/// over.
pub struct OutputLock {
    path: PathBuf,
}

impl OutputLock {
    fn lock_path(out: &Path) -> PathBuf {
        let name = out.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        out.with_file_name(format!("{name}.lock"))
    }

    fn holder(out: &Path) -> Option<u32> {
        let pid: u32 = std::fs::read_to_string(Self::lock_path(out)).ok()?.trim().parse().ok()?;
        (pid != std::process::id() && Path::new(&format!("/proc/{pid}")).exists()).then_some(pid)
    }

    /// Fails when a live process holds the lock of `out`.
    pub fn check(out: &Path) -> Result<()> {
        if let Some(pid) = Self::holder(out) {
            anyhow::bail!("{}: another ssdem (pid {pid}) is writing this output", out.display());
        }
        Ok(())
    }

    /// Takes the lock of `out`.
    pub fn acquire(out: &Path) -> Result<OutputLock> {
        use std::io::Write;
        let path = Self::lock_path(out);
        for _ in 0..2 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    write!(f, "{}", std::process::id()).with_context(|| format!("{}: cannot write the lock", path.display()))?;
                    return Ok(OutputLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    Self::check(out)?;
                    // left by a process that no longer runs
                    let _ = std::fs::remove_file(&path);
                }
                Err(e) => return Err(anyhow::anyhow!("{}: cannot take the lock: {e}", path.display())),
            }
        }
        anyhow::bail!("{}: cannot take the lock", path.display())
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}
