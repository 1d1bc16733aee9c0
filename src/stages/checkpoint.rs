//! Checkpoints of the stepping stages (`sinter`, `compact`, `abrade`): a complete snapshot written atomically beside
//! the output (`OUT.ckpt.h5`) every `--checkpoint-every` steps (default: every 5 minutes of
//! wall time) and when SIGINT or SIGTERM arrives; `--resume` continues the same command from
//! it. Because a snapshot holds the whole state (forces of the last evaluation included), the
//! resumed run ends with the same bits as an uninterrupted one.
//!
//! For tests, the environment variable `SSDEM_INTERRUPT_AT_STEP=N` acts as a SIGINT that
//! arrives during step N (the state's step count), so that an interruption at a chosen step
//! (a rest check, a milestone) can be resumed and compared with the uninterrupted run (see
//! [`super::interrupt`]).

use crate::engine::Engine;
use crate::error::{anyhow, bail, Context, Result};
use crate::io::{self, Provenance, Snapshot};
use crate::scene::Scene;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Default wall time between two checkpoints.
pub const DEFAULT_INTERVAL: Duration = Duration::from_secs(300);

/// The checkpoint file of an output.
pub fn path_for(out: &Path) -> PathBuf {
    super::beside(out, "ckpt.h5")
}

/// Identity of a command for `--resume` (the SHA-256 of the stage, its input's bytes, its stop
/// condition and the resolved scene), with its parts, so that a checkpoint of another command
/// can be refused with what differs.
pub struct CommandKey {
    /// The identity, stored in a checkpoint's provenance as `resume_key`.
    pub key: String,
    stage: String,
    input: String,
    input_sha: String,
    scene: serde_json::Value,
}

/// The [`CommandKey`] of a stage's command on the input that `input` (the output's
/// provenance: the input's path and SHA-256) describes.
pub fn command_key(stage: &str, input: &Provenance, stop: &str, scene: &Scene) -> CommandKey {
    use sha2::{Digest, Sha256};
    let input_sha = &input.parent_sha256;
    let doc = serde_json::json!({"stage": stage, "input": input_sha, "stop": stop, "scene": scene});
    let key = Sha256::digest(doc.to_string().as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    CommandKey {
        key,
        stage: stage.to_string(),
        input: input.parent.clone(),
        input_sha: input_sha.clone(),
        scene: scene.to_value(),
    }
}

/// What makes the checkpoint `snap` another command's than `key`, and whether resuming that
/// command could still continue it: its stage, its input (another file, or the same one
/// changed since), the scene keys that differ, another build, or else the stop condition.
fn what_differs(snap: &Snapshot, key: &CommandKey) -> (String, bool) {
    let short = |s: &str| s.chars().take(12).collect::<String>();
    let pv = &snap.provenance;
    if !pv.stage.is_empty() && pv.stage != key.stage {
        return (
            format!("it is the checkpoint of a {} command, this is {}", pv.stage, key.stage),
            true,
        );
    }
    if !pv.parent_sha256.is_empty() && pv.parent_sha256 != key.input_sha {
        let (then, now) = (Path::new(&pv.parent), Path::new(&key.input));
        if pv.parent != key.input && !crate::io::atomic::same_file(then, now) {
            return (
                format!("it continues another input, {} (this command's is {})", pv.parent, key.input),
                true,
            );
        }
        return (
            format!(
                "its input has changed since (SHA-256 {}… then, {}… now)",
                short(&pv.parent_sha256),
                short(&key.input_sha)
            ),
            false,
        );
    }
    let old = snap.scene.to_value();
    let changed = super::used_up::keep_used_up(&old, &mut key.scene.clone(), &super::used_up::sections(&old));
    if !changed.is_empty() {
        let each: Vec<String> = changed.iter().map(|(k, was, now)| format!("{k} {was} then, {now} now")).collect();
        return (format!("its scene differs: {}", each.join(", ")), true);
    }
    let wrote = &pv.resume_binary;
    if !wrote.is_empty() && !this_binary().is_empty() && wrote != this_binary() {
        return (
            "it was written by another build of ssdem, which identifies its commands otherwise".into(),
            false,
        );
    }
    if key.stage == "abrade" {
        return (
            "the same input and scene, so its stop condition differs (--steps, --until-*)".into(),
            true,
        );
    }
    ("its command differs in a way this build cannot name".into(), false)
}

/// The SHA-256 of this process's executable, read once ("" when it cannot be read).
pub fn this_binary() -> &'static str {
    static SHA: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    SHA.get_or_init(|| {
        std::env::current_exe()
            .ok()
            .and_then(|p| crate::io::atomic::sha256_file(&p).ok())
            .unwrap_or_default()
    })
}

/// The interruption error of a stage, saying how to resume.
pub fn interrupted_error(stage: &str, step: i64, path: &Path, c: &super::Common) -> crate::error::Error {
    // `ssdem run` always resumes: the same command goes on
    let how = if c.pipeline_key.is_empty() {
        "run the same command with --resume to continue"
    } else {
        "run the same command again to continue"
    };
    anyhow!("{stage}: interrupted at step {step}; checkpoint {} written; {how}", path.display())
}

/// Writes checkpoints for one command.
pub struct Checkpointer {
    path: PathBuf,
    every: Option<u64>,
    last: Instant,
    key: String,
    start_step: i64,
    interrupt: Interrupt,
}

use super::interrupt::Interrupt;
pub use super::interrupt::INTERRUPT_AT_STEP;

impl Checkpointer {
    /// Checkpoints of `out`, every `every` steps (None: every [`DEFAULT_INTERVAL`]); SIGINT
    /// and SIGTERM are caught from now on.
    pub fn new(out: &Path, every: Option<u64>, key: &CommandKey, start_step: i64) -> Result<Checkpointer> {
        let interrupt = Interrupt::catch()?;
        // the output's lock is held: the checkpoint's temporaries that dead runs left go too
        crate::io::atomic::remove_stale_temporaries(&path_for(out));
        Ok(Checkpointer {
            interrupt,
            path: path_for(out),
            every,
            last: Instant::now(),
            key: key.key.clone(),
            start_step,
        })
    }

    /// Path of the checkpoint file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether SIGINT or SIGTERM arrived, once the state is at `step` (or `step` is the one
    /// [`INTERRUPT_AT_STEP`] names).
    pub fn interrupted(&self, step: i64) -> bool {
        self.interrupt.at(step)
    }

    /// Whether a checkpoint is due after `steps` steps of this command.
    pub fn due(&self, steps: u64) -> bool {
        match self.every {
            Some(n) => n > 0 && steps.is_multiple_of(n),
            None => steps.is_multiple_of(100) && self.last.elapsed() >= DEFAULT_INTERVAL,
        }
    }

    /// Writes the engine's state as the checkpoint (atomically: the previous one stays
    /// intact until the new one is complete).
    pub fn write(&mut self, e: &Engine, scene: &Scene, provenance: &Provenance) -> Result<()> {
        self.write_with(e, scene, provenance, serde_json::Value::Null)
    }

    /// Writes a checkpoint that also keeps the stage's loop state.
    pub fn write_with(&mut self, e: &Engine, scene: &Scene, provenance: &Provenance, state: serde_json::Value) -> Result<()> {
        let mut prov = provenance.clone();
        prov.resume_key = self.key.clone();
        prov.resume_start_step = self.start_step;
        prov.resume_state = state.to_string();
        prov.resume_binary = this_binary().to_string();
        io::write(
            &self.path,
            &Snapshot {
                sys: e.sys.clone(),
                scene: scene.clone(),
                provenance: prov,
                analysis: None,
            },
        )?;
        self.last = Instant::now();
        Ok(())
    }

    /// Removes the checkpoint once the output is written.
    pub fn remove(&self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// With `--resume`, the checkpoint of `out` for the command `key`: its snapshot, the step at
/// which the command started and the stage's loop state; says what it resumes from. Without
/// it, a checkpoint left by an earlier run of the same command is refused (it can be
/// continued), or discarded with `--force`; another command's is moved aside.
///
/// A checkpoint of another command is an error on the command line, which names it. Inside
/// `ssdem run` (which always resumes) it is what an edited pipeline or a redone upstream stage
/// leaves: it is moved aside to `OUT.ckpt.h5.stale` with a warning, and the stage starts from
/// its input, so that the run goes on.
pub fn try_resume(stage: &str, out: &Path, key: &CommandKey, c: &super::Common) -> Result<Option<(Snapshot, i64, serde_json::Value)>> {
    let path = path_for(out);
    if !c.resume {
        // the run would write its own checkpoints over it: the work it holds is not
        // thrown away without being asked
        if path.exists() {
            let same = own(&path)?.provenance.resume_key == key.key;
            if !same {
                // another command's (or unreadable): this one could not continue it
                set_aside(&path, "the checkpoint of another command (other input, stop condition or scene)")?;
            } else if !c.force {
                return Err(anyhow!(
                    "{}: a checkpoint of an earlier, unfinished run of this command exists; continue it with --resume, or pass --force to discard it and start from the input",
                    path.display()
                ));
            } else {
                crate::say!("warning: {}: discarding the checkpoint of an earlier run (--force)", path.display());
                std::fs::remove_file(&path).with_context(|| format!("{}: cannot remove", path.display()))?;
            }
        }
        return Ok(None);
    }
    let found = match path.exists().then(|| own(&path)).transpose()? {
        Some(snap) if snap.provenance.resume_key != key.key && !c.pipeline_key.is_empty() => {
            set_aside(
                &path,
                "the checkpoint of another command (the pipeline or an earlier stage changed)",
            )?;
            None
        }
        Some(snap) => Some(checked(snap, &path, key)?),
        None => None,
    };
    match found {
        Some((snap, start)) => {
            // said even with --quiet: a log should show that the run went on from a checkpoint
            crate::say!("{stage}: resuming from {} at step {}", path.display(), snap.sys.step);
            let state = serde_json::from_str(&snap.provenance.resume_state).unwrap_or_default();
            Ok(Some((snap, start, state)))
        }
        None => {
            c.say(format!("{stage}: no checkpoint to resume from; starting from the input"));
            Ok(None)
        }
    }
}

/// The checkpoint at `path` (which exists): refused, and left alone, if it is not one that
/// ssdem wrote (another file under that name, or no snapshot at all), since it is moved
/// aside, continued or written over as one.
fn own(path: &Path) -> Result<Snapshot> {
    let what = match io::read(path) {
        Ok(snap) if !snap.provenance.resume_key.is_empty() => return Ok(snap),
        Ok(_) => "a stage's finished snapshot".to_string(),
        Err(e) => format!("{e:#}"),
    };
    bail!(
        "{}: is where this output's checkpoints go, but is no ssdem checkpoint ({what}); move it away or choose another -o",
        path.display()
    )
}

/// Moves the checkpoint at `path` aside to `OUT.ckpt.h5.stale` (or `.stale.2`, `.stale.3`, …,
/// the first name not taken), saying why (`what`): the stage then starts from its input,
/// and the work the checkpoint held, and that of any checkpoint set aside before, is kept.
fn set_aside(path: &Path, what: &str) -> Result<()> {
    let first = path.with_extension("h5.stale");
    let aside = std::iter::once(first.clone())
        .chain((2..).map(|k| path.with_extension(format!("h5.stale.{k}"))))
        .find(|p| !p.exists())
        .expect("a free name");
    std::fs::rename(path, &aside).with_context(|| format!("{}: cannot move aside", path.display()))?;
    crate::say!(
        "warning: {}: {what}; moved to {}, starting from the input",
        path.display(),
        aside.display()
    );
    Ok(())
}

/// The checkpoint at `path`, if there is one.
fn read(path: &Path) -> Result<Option<Snapshot>> {
    if !path.exists() {
        return Ok(None);
    }
    io::read(path).map(Some)
}

/// Loads the checkpoint of `out` if it belongs to the command `key`; returns the snapshot
/// and the step at which the command started (the loop state is in its provenance's
/// `resume_state`).
pub fn load(out: &Path, key: &CommandKey) -> Result<Option<(Snapshot, i64)>> {
    let path = path_for(out);
    read(&path)?.map(|snap| checked(snap, &path, key)).transpose()
}

/// A checkpoint's snapshot and start step, refused, with what differs, if it belongs to
/// another command than `key`.
fn checked(snap: Snapshot, path: &Path, key: &CommandKey) -> Result<(Snapshot, i64)> {
    if snap.provenance.resume_key != key.key {
        let by = &snap.provenance.command;
        let (why, resumable) = what_differs(&snap, key);
        let how = match (resumable, by.is_empty()) {
            (false, _) => "remove it to start from the input".to_string(),
            (true, true) => "resume the command that wrote it with --resume, or remove it to start from the input".to_string(),
            (true, false) => {
                let again = if by.split_whitespace().any(|a| a == "--resume") {
                    ""
                } else {
                    " with --resume"
                };
                format!("run the command that wrote it (`{by}`) again{again}, or remove it to start from the input")
            }
        };
        return Err(anyhow!(
            "{}: this checkpoint belongs to another command: {why}; {how}",
            path.display()
        ));
    }
    let wrote = &snap.provenance.resume_binary;
    if !wrote.is_empty() && !this_binary().is_empty() && wrote != this_binary() {
        crate::say!(
            "warning: {}: written by another build of ssdem (executable SHA-256 {}…, this one {}…); the result splices the two builds' step loops, and equals an uninterrupted run of neither to the bit unless they step alike",
            path.display(),
            &wrote[..wrote.len().min(12)],
            &this_binary()[..this_binary().len().min(12)]
        );
    }
    let start = snap.provenance.resume_start_step;
    Ok((snap, start))
}
