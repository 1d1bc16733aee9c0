//! Atomic outputs: write under a temporary name in the same directory, fsync, rename, fsync
//! the directory. A reader never sees a half-written file under the final name.
//!
//! The temporaries, the output locks and their pid files name their writer: its pid and the
//! machine it runs on (`PID@HOST`, see [`writer`]). A writer is known dead only when it ran on
//! this machine and no process of its pid runs here; the files of a writer on another machine
//! that shares the directory (a cluster's network file system) are never swept, and its lock
//! is held until it frees it or someone removes it by hand.

use crate::error::{Context, Result};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Temporary names handed out by this process so far (see [`temp_path`]).
static TEMPORARIES: AtomicU64 = AtomicU64::new(0);

/// This machine's name as the file names carry it: `SSDEM_HOST` where set (for a container
/// whose host name changes at every start), else the kernel's host name, with any character
/// but letters, digits, `.`, `_` and `-` made `_`; empty when it cannot be read.
fn host() -> &'static str {
    static HOST: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    HOST.get_or_init(|| {
        let name = std::env::var("SSDEM_HOST")
            .ok()
            .filter(|n| !n.trim().is_empty())
            .or_else(|| {
                ["/proc/sys/kernel/hostname", "/etc/hostname"]
                    .iter()
                    .find_map(|p| std::fs::read_to_string(p).ok().filter(|n| !n.trim().is_empty()))
            })
            .unwrap_or_default();
        name.trim()
            .chars()
            .take(64)
            .map(|c| if c.is_ascii_alphanumeric() || ".-_".contains(c) { c } else { '_' })
            .collect()
    })
}

/// This process as its files name it: `PID@HOST` (`PID` alone when the host is unknown).
pub fn writer() -> String {
    let me = std::process::id();
    match host() {
        "" => me.to_string(),
        h => format!("{me}@{h}"),
    }
}

/// The pid and host of a writer named `text` (`PID` or `PID@HOST`; a bare pid, or an empty
/// host, is one of this machine, as older ssdem wrote them). None when it names no writer.
fn parse_writer(text: &str) -> Option<(u32, Option<&str>)> {
    let (pid, host) = split_host(text);
    Some((pid.parse().ok()?, host))
}

/// `text` split at its `@`: what comes before, and the host after it (None when there is
/// none, or it is empty).
fn split_host(text: &str) -> (&str, Option<&str>) {
    match text.split_once('@') {
        Some((before, host)) => (before, Some(host).filter(|h| !h.is_empty())),
        None => (text, None),
    }
}

/// Whether the writer `pid` of `host` may still be running: a writer of another machine
/// cannot be seen from here and is taken as running, as is any when this machine shows no
/// processes (no `/proc`); one of this machine runs while `/proc/PID` exists.
fn may_run(pid: u32, host: Option<&str>) -> bool {
    let elsewhere = host.is_some_and(|h| h != self::host());
    elsewhere || pid == std::process::id() || !Path::new("/proc/self").exists() || Path::new(&format!("/proc/{pid}")).exists()
}

/// A fresh temporary name for writing `path`: `.NAME.tmpPID-K@HOST` beside it, with K
/// counted per process, so that two writers (a snapshot and an MCAP stream, say) never
/// share one, even when they write the same final path. What dead writers of `path` left is
/// removed first ([`remove_stale_temporaries`]), so that a side file (a `--json` summary, an
/// MCAP stream, an XDMF index) is swept like the output whose lock sweeps it.
pub fn temp_path(path: &Path) -> PathBuf {
    remove_stale_temporaries(path);
    let name = path.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    let k = TEMPORARIES.fetch_add(1, Ordering::Relaxed);
    let (me, host) = (std::process::id(), host());
    let at = if host.is_empty() { String::new() } else { format!("@{host}") };
    path.with_file_name(format!(".{name}.tmp{me}-{k}{at}"))
}

/// Removes the temporaries of `path` (`.NAME.tmpPID-K@HOST`, see [`temp_path`]) that
/// processes no longer running left behind: a run killed while it wrote a snapshot, a
/// checkpoint or an MCAP stream. Those of live processes, this one included, and those of
/// other machines stay (see [`may_run`]). Returns how many it removed.
pub fn remove_stale_temporaries(path: &Path) -> usize {
    remove_left_by_the_dead(path, "tmp", true)
}

/// Removes the files `.NAME.TAGPID@HOST` beside `path` (`.NAME.TAGPID-K@HOST` where
/// `counted`; `@HOST` absent in older names) whose writer no longer runs (see
/// [`remove_stale_temporaries`]). Returns how many.
fn remove_left_by_the_dead(path: &Path, tag: &str, counted: bool) -> usize {
    let Some(name) = path.file_name().map(|s| s.to_string_lossy().to_string()) else {
        return 0;
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let prefix = format!(".{name}.{tag}");
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().to_string();
        let Some(rest) = file.strip_prefix(&prefix) else {
            continue;
        };
        let (numbers, host) = split_host(rest);
        let pid = if counted {
            match numbers.split_once('-') {
                Some((pid, k)) if k.parse::<u64>().is_ok() => pid,
                _ => continue,
            }
        } else {
            numbers
        };
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        if !may_run(pid, host) && std::fs::remove_file(entry.path()).is_ok() {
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

/// A lock on an output path (`OUT.lock`, holding the writer, `PID@HOST`), so that two
/// processes never write the same output. Released on drop; a lock left by a dead process of
/// this machine is taken over.
pub struct OutputLock {
    path: PathBuf,
}

impl OutputLock {
    /// The lock file of `out`: `OUT.lock` beside it.
    pub fn lock_path(out: &Path) -> PathBuf {
        let name = out.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        out.with_file_name(format!("{name}.lock"))
    }

    /// Who holds the lock of `out`, if a live process does: "pid P", "pid P on host H", or
    /// "" for a lock whose writer is not readable, taken as held while it is young (see
    /// [`Self::holder_of`]).
    fn holder(out: &Path) -> Option<String> {
        let path = Self::lock_path(out);
        let text = std::fs::read_to_string(&path).ok()?;
        match Self::holder_of(text.trim()) {
            Some(held) => held,
            // no pid: a lock an older ssdem was still writing, or garbage; held while young
            None => {
                let age = std::fs::metadata(&path).and_then(|m| m.modified()).ok()?.elapsed().ok()?;
                (age < std::time::Duration::from_secs(10)).then(String::new)
            }
        }
    }

    /// The writer named `text` (`PID` or `PID@HOST`) if it holds a lock: Some(Some(who))
    /// when it is a live ssdem process other than this one, or one of another machine (which
    /// cannot be seen from here); Some(None) when it is not; None when `text` names no
    /// writer. A pid that runs another program (reused after the writer died) is stale: a
    /// process holds a lock only if it runs this executable or one named ssdem, or cannot be
    /// told apart.
    fn holder_of(text: &str) -> Option<Option<String>> {
        let (pid, host) = parse_writer(text)?;
        if let Some(h) = host.filter(|h| *h != self::host()) {
            return Some(Some(format!("pid {pid} on host {h}")));
        }
        Some(Self::runs_ssdem(pid).then(|| format!("pid {pid}")))
    }

    /// Whether `pid` is a live ssdem process of this machine other than this one.
    fn runs_ssdem(pid: u32) -> bool {
        let proc = PathBuf::from(format!("/proc/{pid}"));
        if pid == std::process::id() || !may_run(pid, None) {
            return false;
        }
        let Ok(cmdline) = std::fs::read(proc.join("cmdline")) else {
            return true; // cannot be read (or no /proc): taken as held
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
        named_ssdem || same_exe
    }

    /// Fails when a live process holds the lock of `out`.
    pub fn check(out: &Path) -> Result<()> {
        match Self::holder(out) {
            Some(who) if who.is_empty() => {
                anyhow::bail!("{}: another ssdem is writing this output (its lock is being taken)", out.display())
            }
            // one of another machine cannot be seen from here: the user must say it is gone
            Some(who) if who.contains(" on host ") => anyhow::bail!(
                "{}: another ssdem ({who}) is writing this output (if it no longer runs there, remove {})",
                out.display(),
                Self::lock_path(out).display()
            ),
            Some(who) => anyhow::bail!("{}: another ssdem ({who}) is writing this output", out.display()),
            None => Ok(()),
        }
    }

    /// Takes the lock of `out`.
    ///
    /// The writer (`PID@HOST`) is written to a file of this process's own first and then
    /// linked under the lock's name, which fails if the name exists: no reader ever sees a
    /// lock without its writer, and of two processes only one links. A stale lock is first
    /// renamed aside (one process gets it), and put back if what was taken turns out to be
    /// held after all.
    pub fn acquire(out: &Path) -> Result<OutputLock> {
        let path = Self::lock_path(out);
        let name = path.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        let me = writer();
        let mine = path.with_file_name(format!(".{name}.pid{me}"));
        let aside = path.with_file_name(format!(".{name}.stale{me}"));
        // what writers killed while taking or freeing a lock left: their pid files
        remove_left_by_the_dead(&path, "pid", false);
        remove_left_by_the_dead(&path, "stale", false);
        let write_mine = || std::fs::write(&mine, &me).with_context(|| format!("{}: cannot write the lock", path.display()));
        write_mine()?;
        let result = (|| {
            for _ in 0..3 {
                match std::fs::hard_link(&mine, &path) {
                    Ok(()) => {
                        // this process now writes `out`: what dead writers of it left goes
                        remove_stale_temporaries(out);
                        return Ok(OutputLock { path: path.clone() });
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                        Self::check(out)?;
                        // left by a process that no longer runs: taken aside by one process only
                        if std::fs::rename(&path, &aside).is_ok() {
                            let taken = std::fs::read_to_string(&aside).unwrap_or_default();
                            if let Some(Some(who)) = Self::holder_of(taken.trim()) {
                                // a live writer's fresh lock, taken in a race: given back
                                let _ = std::fs::hard_link(&aside, &path);
                                let _ = std::fs::remove_file(&aside);
                                anyhow::bail!("{}: another ssdem ({who}) is writing this output", out.display());
                            }
                            let _ = std::fs::remove_file(&aside);
                        }
                    }
                    // this process's own file gone (removed by hand, or by a process that could
                    // not see this one run): written again
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound && !mine.exists() => write_mine()?,
                    // a file system without hard links: create it in place, pid at once
                    Err(_) => {
                        use std::io::Write;
                        let mut f = std::fs::OpenOptions::new()
                            .write(true)
                            .create_new(true)
                            .open(&path)
                            .map_err(|e| anyhow::anyhow!("{}: cannot take the lock: {e}", path.display()))?;
                        write!(f, "{me}").with_context(|| format!("{}: cannot write the lock", path.display()))?;
                        remove_stale_temporaries(out);
                        return Ok(OutputLock { path: path.clone() });
                    }
                }
            }
            anyhow::bail!("{}: cannot take the lock", path.display())
        })();
        let _ = std::fs::remove_file(&mine);
        result
    }
}

impl Drop for OutputLock {
    /// Removes the lock if it is still this process's (never another writer's).
    fn drop(&mut self) {
        let ours = std::fs::read_to_string(&self.path).is_ok_and(|t| t.trim() == writer());
        if ours {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names of the files in `d`, sorted.
    fn names_in(d: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        names.sort();
        names
    }

    // the sweeping tests need /proc to tell a dead writer (elsewhere, none is swept)
    #[cfg(target_os = "linux")]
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
        let left = names_in(d);
        let mut want = names[2..].to_vec();
        want.sort();
        assert_eq!(left, want);
    }

    /// A temporary name is handed out only after the dead writers' temporaries of that path
    /// are gone, so side files that no lock covers (a `--json` summary, an MCAP stream) are
    /// swept too; taking a lock also removes the pid files of writers killed while taking one.
    #[cfg(target_os = "linux")]
    #[test]
    fn writing_a_path_sweeps_what_dead_writers_of_it_left() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let own = std::process::id();
        let h = host();
        let dead = [
            ".summary.json.tmp999999999-0".to_string(),
            format!(".summary.json.tmp999999999-1@{h}"),
            ".out.h5.lock.pid999999999".to_string(),
            format!(".out.h5.lock.pid999999999@{h}"),
            ".out.h5.lock.stale999999999".to_string(),
            format!(".out.h5.lock.stale999999999@{h}"),
        ];
        let kept = [
            format!(".summary.json.tmp{own}-900"),
            ".out.h5.lock.pidx".to_string(),
            format!(".out.h5.lock.pid999999999@{h}-elsewhere"),
        ];
        for n in dead.iter().chain(kept.iter()).cloned() {
            std::fs::write(d.join(n), b"x").unwrap();
        }
        write_atomically(&d.join("summary.json"), |t| Ok(std::fs::write(t, b"{}")?)).unwrap();
        drop(OutputLock::acquire(&d.join("out.h5")).unwrap());
        let left = names_in(d);
        let mut want: Vec<String> = kept.to_vec();
        want.push("summary.json".into());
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
        assert!(
            !e.contains("remove"),
            "a live writer of this machine is seen: no hint to remove its lock: {e}"
        );
        assert!(OutputLock::acquire(&out).is_err());
        for c in [&mut other, &mut ssdem] {
            c.kill().unwrap();
            c.wait().unwrap();
        }
        // its writer gone, the lock is taken over
        assert!(OutputLock::acquire(&out).is_ok());
    }

    #[test]
    fn a_lock_is_never_seen_without_its_pid_nor_removed_by_another() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out.h5");
        let lock = OutputLock::lock_path(&out);
        // a fresh lock with no pid yet (an older ssdem between creating and writing it): held
        std::fs::write(&lock, "").unwrap();
        let e = OutputLock::acquire(&out).err().expect("held").to_string();
        assert!(e.contains("another ssdem is writing this output"), "{e}");
        assert_eq!(std::fs::read_to_string(&lock).unwrap(), "", "left as it was");
        std::fs::remove_file(&lock).unwrap();
        // taken, the lock holds this pid, and nothing else is left beside it
        let held = OutputLock::acquire(&out).unwrap();
        assert_eq!(std::fs::read_to_string(&lock).unwrap(), writer());
        let names = names_in(dir.path());
        assert_eq!(names, vec!["out.h5.lock".to_string()], "{names:?}");
        // a lock that another writer took meanwhile is not removed when this one is dropped
        std::fs::write(&lock, "1").unwrap();
        drop(held);
        assert_eq!(std::fs::read_to_string(&lock).unwrap(), "1");
    }

    /// A writer of another machine sharing the directory cannot be seen from here: its
    /// temporaries stay and its lock is held (the error says how to free it); those of this
    /// machine's dead writers go, whether their names carry the host or not.
    #[cfg(target_os = "linux")]
    #[test]
    fn what_writers_of_other_machines_left_is_kept() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let here = host();
        let elsewhere = format!("{here}-elsewhere");
        let kept = format!(".out.h5.tmp999999999-0@{elsewhere}");
        for n in [
            kept.clone(),
            format!(".out.h5.tmp999999999-1@{here}"),
            ".out.h5.tmp999999999-2".into(),
        ] {
            std::fs::write(d.join(n), b"x").unwrap();
        }
        assert_eq!(remove_stale_temporaries(&d.join("out.h5")), 2);
        let left = names_in(d);
        assert_eq!(left, vec![kept], "{left:?}");
        let out = d.join("o.h5");
        let lock = OutputLock::lock_path(&out);
        std::fs::write(&lock, format!("999999999@{elsewhere}")).unwrap();
        let e = OutputLock::acquire(&out).err().expect("held").to_string();
        assert!(e.contains(&format!("(pid 999999999 on host {elsewhere})")), "{e}");
        assert!(e.contains(&format!("remove {}", lock.display())), "{e}");
        // the same pid on this machine is dead, with the host named or left empty: its lock is
        // taken over
        for dead in [format!("999999999@{here}"), "999999999@".to_string()] {
            std::fs::write(&lock, dead).unwrap();
            drop(OutputLock::acquire(&out).unwrap());
            assert!(!lock.exists());
        }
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
