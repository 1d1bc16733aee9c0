//! Atomic outputs: write under a temporary name in the same directory, fsync, rename, fsync
//! the directory. A reader never sees a half-written file under the final name.

use crate::error::{Context, Result};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Temporary names handed out by this process so far (see [`temp_path`]).
static TEMPORARIES: AtomicU64 = AtomicU64::new(0);

/// A fresh temporary name for writing `path`: `.NAME.tmpPID-K` beside it, with K counted
/// per process, so that two writers (a snapshot and an MCAP stream, say) never share one,
/// even when they write the same final path.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    let k = TEMPORARIES.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.tmp{}-{k}", std::process::id()))
}

/// Removes the temporaries of `path` (`.NAME.tmpPID-K`, see [`temp_path`]) that processes
/// no longer running left behind: a run killed while it wrote a snapshot, a checkpoint or an
/// MCAP stream. Those of live processes, this one included, stay. The caller holds the
/// path's lock or is its only writer (a checkpoint's owner). Returns how many it removed.
pub fn remove_stale_temporaries(path: &Path) -> usize {
    let Some(name) = path.file_name().map(|s| s.to_string_lossy().to_string()) else {
        return 0;
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let prefix = format!(".{name}.tmp");
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().to_string();
        let Some((pid, k)) = file.strip_prefix(&prefix).and_then(|rest| rest.split_once('-')) else {
            continue;
        };
        let (Ok(pid), Ok(_)) = (pid.parse::<u32>(), k.parse::<u64>()) else {
            continue;
        };
        let alive = pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists();
        if !alive && std::fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Calls `write` on a temporary path, then moves the result to `path` durably. On error the
/// temporary file is removed and `path` is untouched.
pub fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let tmp = temp_path(path);
    let result = write(&tmp).and_then(|_| commit(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Moves the finished temporary file `tmp` (from [`temp_path`]) to `path` durably: fsync,
/// rename, fsync the directory. On error `tmp` is left for the caller to remove.
pub fn commit(tmp: &Path, path: &Path) -> Result<()> {
    std::fs::File::open(tmp)
        .and_then(|f| f.sync_all())
        .with_context(|| format!("{}: cannot flush to disk", tmp.display()))?;
    std::fs::rename(tmp, path).with_context(|| format!("{}: cannot move into place", path.display()))?;
    if let Some(dir) = path.parent() {
        let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// Where `path` lies, for comparing two paths: its canonical form when it exists, else the
/// canonical form of its directory joined with its file name (a file not written yet).
/// None when neither can be resolved.
pub fn resolved(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = std::fs::canonicalize(path) {
        return Some(p);
    }
    let name = path.file_name()?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    Some(std::fs::canonicalize(dir).ok()?.join(name))
}

/// Whether `a` and `b` name the same file, written or not (`x.h5`, `./x.h5`, `d/../x.h5`,
/// a link to it); paths that cannot be resolved are compared as written.
pub fn same_file(a: &Path, b: &Path) -> bool {
    a == b
        || match (resolved(a), resolved(b)) {
            (Some(x), Some(y)) => x == y,
            _ => false,
        }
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
    /// The lock file of `out`: `OUT.lock` beside it.
    pub fn lock_path(out: &Path) -> PathBuf {
        let name = out.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        out.with_file_name(format!("{name}.lock"))
    }

    /// The live ssdem process that holds the lock of `out`, if any. A lock whose pid runs
    /// another program (the pid was reused after the writer died) is stale: a process holds
    /// it only if it runs this executable or one named ssdem, or cannot be told apart.
    fn holder(out: &Path) -> Option<u32> {
        let pid: u32 = std::fs::read_to_string(Self::lock_path(out)).ok()?.trim().parse().ok()?;
        let proc = PathBuf::from(format!("/proc/{pid}"));
        if pid == std::process::id() || !proc.exists() {
            return None;
        }
        let Ok(cmdline) = std::fs::read(proc.join("cmdline")) else {
            return Some(pid); // cannot be read: taken as held
        };
        let argv0 = cmdline.split(|&b| b == 0).next().unwrap_or_default();
        let named_ssdem = String::from_utf8_lossy(argv0)
            .rsplit('/')
            .next()
            .is_some_and(|n| n.contains("ssdem"));
        let same_exe = std::fs::read_link(proc.join("exe"))
            .ok()
            .zip(std::env::current_exe().ok())
            .is_some_and(|(a, b)| a == b);
        (named_ssdem || same_exe).then_some(pid)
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
                    // this process now writes `out`: what dead writers of it left goes
                    remove_stale_temporaries(out);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_temporaries_of_dead_writers_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let own = std::process::id();
        // 999999999 lies beyond any pid_max: no such process runs
        let names = [
            ".out.h5.tmp999999999-0".to_string(),
            ".out.h5.tmp999999999-7".to_string(),
            format!(".out.h5.tmp{own}-3"),
            ".other.h5.tmp999999999-0".to_string(),
            ".out.h5.tmpx-0".to_string(),
            "out.h5".to_string(),
        ];
        for n in &names {
            std::fs::write(d.join(n), b"x").unwrap();
        }
        assert_eq!(remove_stale_temporaries(&d.join("out.h5")), 2);
        let mut left: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        left.sort();
        let mut want = names[2..].to_vec();
        want.sort();
        assert_eq!(left, want);
    }

    /// A lock names its writer's pid. Once that writer died, the pid may be reused by another
    /// program: such a lock is stale, and is taken over; a live ssdem's lock is not.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_lock_is_held_only_by_a_live_ssdem() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out.h5");
        let sleep = ["/bin/sleep", "/usr/bin/sleep"]
            .into_iter()
            .find(|p| Path::new(p).exists())
            .expect("sleep");
        let holder = dir.path().join("ssdem-holder");
        std::os::unix::fs::symlink(sleep, &holder).unwrap();
        let mut other = std::process::Command::new(sleep).arg("30").spawn().unwrap();
        let mut ssdem = std::process::Command::new(&holder).arg("30").spawn().unwrap();
        std::thread::sleep(std::time::Duration::from_millis(50));
        if ssdem.try_wait().unwrap().is_some() {
            // a multi-call sleep (busybox) that knows itself by its name only: no stand-in
            crate::say!("sleep runs under no other name here: the lock test is skipped");
            other.kill().unwrap();
            other.wait().unwrap();
            return;
        }
        std::fs::write(OutputLock::lock_path(&out), other.id().to_string()).unwrap();
        assert!(OutputLock::check(&out).is_ok(), "a lock with the pid of `sleep` is stale");
        drop(OutputLock::acquire(&out).unwrap());
        std::fs::write(OutputLock::lock_path(&out), ssdem.id().to_string()).unwrap();
        let e = OutputLock::check(&out).unwrap_err().to_string();
        assert!(e.contains(&format!("another ssdem (pid {})", ssdem.id())), "{e}");
        assert!(OutputLock::acquire(&out).is_err());
        for c in [&mut other, &mut ssdem] {
            c.kill().unwrap();
            c.wait().unwrap();
        }
        // its writer gone, the lock is taken over
        assert!(OutputLock::acquire(&out).is_ok());
    }

    #[test]
    fn two_writers_of_one_path_get_two_temporary_names() {
        let p = Path::new("dir/out.h5");
        let (a, b) = (temp_path(p), temp_path(p));
        assert_ne!(a, b);
        for t in [&a, &b] {
            assert_eq!(t.parent(), p.parent(), "beside the output, for the rename");
            assert!(
                t.file_name().unwrap().to_string_lossy().starts_with(".out.h5.tmp"),
                "{}",
                t.display()
            );
        }
    }

    #[test]
    fn same_file_resolves_paths_written_or_not() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir(d.join("sub")).unwrap();
        std::fs::write(d.join("in.h5"), "x").unwrap();
        assert!(same_file(&d.join("in.h5"), &d.join("sub/../in.h5")));
        // a file not written yet: its directory resolved, its name kept
        assert!(same_file(&d.join("new.h5"), &d.join("sub/../new.h5")));
        assert!(same_file(&d.join("new.h5"), &d.join("./new.h5")));
        assert!(!same_file(&d.join("new.h5"), &d.join("in.h5")));
        assert!(!same_file(&d.join("new.h5"), &d.join("sub/new.h5")));
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(d.join("in.h5"), d.join("link.h5")).unwrap();
            assert!(same_file(&d.join("link.h5"), &d.join("in.h5")));
        }
    }
}
