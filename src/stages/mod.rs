//! The subcommands, one file each, around shared plumbing: resolve the scene, read the
//! input, run inside a thread pool of the requested size, write the output atomically with
//! its provenance.

pub mod abrade;
pub mod accuracy;
pub mod analyze;
pub mod bench;
pub mod checkpoint;
pub mod compact;
pub mod export;
pub mod generate;
pub mod import;
pub mod inspect;
pub mod interrupt;
pub mod live;
pub mod regime;
pub mod run;
pub mod sinter;
pub mod stability;
pub mod used_up;

use crate::engine::{Drive, Engine};
use crate::error::{bail, Context, Result};
use crate::io::{self, Provenance, Snapshot};
use crate::physics::Laws;
use crate::scene::{self, Scene};
use std::path::{Path, PathBuf};

/// Options common to every stage.
#[derive(Clone, Debug, Default)]
pub struct Common {
    /// Partial scene documents merged in order.
    pub config: Vec<PathBuf>,
    /// `KEY=VALUE` assignments applied after the configs.
    pub set: Vec<String>,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// No progress bars.
    pub quiet: bool,
    /// Overwrite an existing output.
    pub force: bool,
    /// Step even with a time step beyond the stability limit (see [`regime::check`]);
    /// `--force` on a stage's command line, `ssdem run --force` for a pipeline.
    pub unstable: bool,
    /// abrade: take a compact output that did not come to rest (`--unrested`; see
    /// `abrade::require_rest`). Never set by `run`: a pipeline compacts to rest.
    pub unrested: bool,
    /// The command line, for provenance.
    pub command: String,
    /// Pipeline key stored in the output (set by `run`).
    pub pipeline_key: String,
    /// Continue from the output's checkpoint, if any.
    pub resume: bool,
    /// Steps between checkpoints (None: every few minutes of wall time).
    pub checkpoint_every: Option<u64>,
    /// Stepping stages: also stream the trajectory to this MCAP file while running.
    pub mcap: Option<PathBuf>,
}

impl Common {
    /// Runs `f` inside a rayon pool with the requested number of threads.
    pub fn in_pool<T: Send>(&self, f: impl FnOnce() -> Result<T> + Send) -> Result<T> {
        let mut b = rayon::ThreadPoolBuilder::new();
        if self.threads > 0 {
            b = b.num_threads(self.threads);
        }
        let pool = b.build().context("cannot start the worker threads")?;
        pool.install(f)
    }

    /// Prints a line unless quiet.
    pub fn say(&self, msg: impl AsRef<str>) {
        if !self.quiet {
            crate::say!("{}", msg.as_ref());
        }
    }
}

/// A loaded input: its snapshot, the resolved scene and the provenance of the output.
pub struct Input {
    /// The input snapshot (its scene replaced by the resolved one).
    pub snap: Snapshot,
    /// The stage whose state the input holds: the stage that wrote it, or for an `analyze`
    /// output the stage whose state it analysed ([`Provenance::state_of`]), so that a stage
    /// continues from an analysed snapshot as from the snapshot itself.
    pub parent_stage: String,
    /// The stage that wrote the input (`analyze` for an analysed snapshot).
    pub parent_writer: String,
}

/// A checkpoint (`OUT.ckpt.h5`, its provenance holds `resume_key`) is the state of a stage
/// still under way, not its output: a sinter checkpoint has no joints yet, an abrade one
/// stops short of its stop condition. It is continued with `--resume`, never read as input.
fn refuse_checkpoint(path: &Path, snap: &Snapshot) -> Result<()> {
    if snap.provenance.resume_key.is_empty() {
        return Ok(());
    }
    bail!(
        "{}: a checkpoint of an unfinished {} (at step {}), not a stage's output: continue it with the same command and --resume (or `ssdem run` again), then use the output it writes",
        path.display(),
        snap.provenance.stage,
        snap.sys.step
    )
}

/// Reads `path`, resolves the scene from its document plus the configs and sets, and
/// prepares the provenance of the output of `stage`. A used-up key (see [`used_up`]) that a
/// `--set` changes is refused; one that a `--config` document changes is kept with a warning.
/// `analyze` refuses every key but its own ([`used_up::refused_in`]).
pub fn load(path: &Path, stage: &str, c: &Common) -> Result<Input> {
    let mut snap = io::read(path)?;
    refuse_checkpoint(path, &snap)?;
    let parent_stage = snap.provenance.state_of().to_string();
    let parent_writer = snap.provenance.stage.clone();
    let configs: Vec<&Path> = c.config.iter().map(|p| p.as_path()).collect();
    let old = snap.scene.to_value();
    let mut scene = scene::merge::resolve_named(Some(old.clone()), &format!("{}'s /ssdem/config", path.display()), &configs, &c.set)?;
    let mut new = scene.to_value();
    let refused = used_up::keep_used_up(&old, &mut new.clone(), &used_up::refused_in(stage, &old));
    if !refused.is_empty() {
        let what: Vec<String> = refused
            .iter()
            .map(|(key, was, asked)| match used_up::used_by(key) {
                Some(by) => format!("{key} = {asked}: expected {was}, the value {by} used to make this sample"),
                None => format!("{key} = {asked}: expected {was}, the input's value"),
            })
            .collect();
        bail!(
            "{}: {stage} only reads the state and changes only its own keys ({stage}.*), not those given by --set or --config: {}; leave them out",
            path.display(),
            what.join("; ")
        );
    }
    let used_up_keys = used_up::used_up_before(stage, &parent_stage);
    // a --set asks for its keys: if one cannot take effect, the stage refuses; a --config
    // document (a whole scene, say) may carry used-up keys, which are kept with a warning.
    // What the sets change is told against the document that the configs alone give.
    let set_changes = if c.set.is_empty() || used_up_keys.is_empty() {
        Vec::new()
    } else {
        let origin = format!("{}'s /ssdem/config", path.display());
        let configs_only = scene::merge::resolve_named(Some(old.clone()), &origin, &configs, &[])?;
        used_up::keep_used_up(&configs_only.to_value(), &mut new.clone(), &used_up_keys)
    };
    let by_set: Vec<String> = set_changes
        .into_iter()
        .map(|(key, was, asked)| {
            let by = used_up::used_by(&key).unwrap_or("an earlier stage");
            format!("--set {key} = {asked}: expected {was}, the value {by} used to make this sample")
        })
        .collect();
    if !by_set.is_empty() {
        bail!(
            "{}: {stage} cannot change what an earlier stage has used up: {}; leave it out, or change it where it is used (a new sample from that stage's input)",
            path.display(),
            by_set.join("; ")
        );
    }
    let kept = used_up::keep_used_up(&old, &mut new, &used_up_keys);
    if !kept.is_empty() {
        for (key, was, asked) in &kept {
            crate::say!(
                "warning: {stage}: {key} = {asked} has no effect: an earlier stage used {key} = {was} to make {}; the output keeps {was}",
                path.display()
            );
        }
        scene = scene::merge::from_value(new, &format!("{}: resolved scene", path.display()))?;
    }
    restart_frames(path, stage, &mut snap, &scene);
    // a changed recording cadence (`output`) is no branch: the physics is the same
    let mut same_physics = scene.clone();
    same_physics.output = snap.scene.output.clone();
    let branched = same_physics != snap.scene;
    snap.provenance = Provenance {
        stage: stage.to_string(),
        parent: path.display().to_string(),
        parent_sha256: io::snapshot::sha256(path)?,
        command: c.command.clone(),
        version: crate::VERSION.to_string(),
        pipeline_key: c.pipeline_key.clone(),
        branched,
        ..Default::default()
    };
    snap.scene = scene;
    Ok(Input {
        snap,
        parent_stage,
        parent_writer,
    })
}

/// When a continuing stage records frames at another cadence than the input's, warns and
/// drops the input's frames: the trajectory restarts at the new cadence (every frame lies on
/// multiples of one interval), so they are not carried into the output, nor into a live
/// `--mcap` stream, which thus equals the output's export and the stream of a resumed run.
/// Compact adds the grains, a new particle set, whose trajectory restarts anyway.
fn restart_frames(path: &Path, stage: &str, snap: &mut Snapshot, scene: &Scene) {
    let fr = &snap.sys.frames;
    let every = scene.output.frame_every;
    if matches!(stage, "sinter" | "abrade") && !fr.is_empty() && every != 0 && every != fr.base_every {
        crate::say!(
            "warning: {stage}: output.frame_every = {every} differs from the {} frames' {} in {}: the trajectory restarts at the new cadence and those frames (steps {} to {}) are not carried on; keep output.frame_every = {} to carry them",
            fr.len(),
            fr.base_every,
            path.display(),
            fr.step[0],
            fr.step[fr.len() - 1],
            fr.base_every
        );
        snap.sys.frames = crate::model::Frames {
            base_every: every,
            interval: every,
            n: fr.n,
            ..Default::default()
        };
    }
}

/// [`check_output`] for a stepping stage (sinter, compact, abrade), whose checkpoints go
/// beside its output: they must not be the input either, which the run would move, continue
/// or write over. Returns the output's lock and the checkpoint's.
pub fn check_stepping_output(
    out: &Path,
    input: &Path,
    c: &Common,
) -> Result<(crate::io::atomic::OutputLock, crate::io::atomic::OutputLock)> {
    if crate::io::atomic::same_file(input, &checkpoint::path_for(out)) {
        bail!(
            "{}: the input {} is where this output's checkpoints go; choose another -o",
            out.display(),
            input.display()
        );
    }
    // the checkpoint is named by the output's stem (`-o a.h5` and `-o a.hdf5` share
    // `a.ckpt.h5`): it has a lock of its own, so that two stages never share one
    let ckpt = checkpoint::path_for(out);
    let ckpt_lock_file = crate::io::atomic::OutputLock::lock_path(&ckpt);
    let lock = check_output(out, Some(input), c).map_err(|e| {
        // a writer of another machine that held the output held its checkpoint too: both
        // locks, which only the user can remove, are named at once
        let elsewhere = |e: &str| e.contains(" on host ");
        match crate::io::atomic::OutputLock::check(&ckpt) {
            Err(held) if elsewhere(&format!("{e:#}")) && elsewhere(&held.to_string()) => {
                anyhow::anyhow!("{e:#}; its checkpoint's lock {} is there too", ckpt_lock_file.display())
            }
            _ => e,
        }
    })?;
    let ckpt_lock = crate::io::atomic::OutputLock::acquire(&ckpt).map_err(|e| {
        anyhow::anyhow!(
            "{}: its checkpoint {} is held by another writer, which may be another stage writing an output of the same stem ({e})",
            out.display(),
            ckpt.display()
        )
    })?;
    Ok((lock, ckpt_lock))
}

/// Refuses a missing input, and an existing output without `--force`, an output that is the input or
/// a `--config` file (compared as resolved paths, see [`crate::io::atomic::same_file`]), and an output another
/// process is writing; returns the output's lock, held until the stage
/// ends.
pub fn check_output(out: &Path, input: Option<&Path>, c: &Common) -> Result<crate::io::atomic::OutputLock> {
    // a missing input is said first: --force would only lead to it
    if let Some(i) = input.filter(|i| !i.exists()) {
        bail!("{}: no such file", i.display());
    }
    if let Some(cfg) = c.config.iter().find(|cfg| !cfg.exists()) {
        bail!("{}: no such file (--config)", cfg.display());
    }
    if out.is_dir() {
        bail!("{}: is a directory; expected the name of a file to write", out.display());
    }
    if let Some(i) = input {
        if crate::io::atomic::same_file(i, out) {
            bail!(
                "{}: the output would replace the input {}; choose another -o",
                out.display(),
                i.display()
            );
        }
    }
    // a scene file given with --config is an input too, --force or not
    if let Some(cfg) = c.config.iter().find(|cfg| crate::io::atomic::same_file(cfg, out)) {
        bail!(
            "{}: the output would replace the --config file {}; choose another -o",
            out.display(),
            cfg.display()
        );
    }
    crate::io::atomic::OutputLock::check(out)?;
    if out.exists() && !c.force {
        bail!("{}: exists; pass --force to overwrite it", out.display());
    }
    if let Some(dir) = out.parent() {
        if !dir.as_os_str().is_empty() && !dir.is_dir() {
            bail!("{}: directory {} does not exist", out.display(), dir.display());
        }
    }
    crate::io::atomic::OutputLock::acquire(out)
}

/// An abrasion time to stop at or analyse (`--until-time`, `--at-time`, and the same fields
/// of a pipeline's stages): finite and at least 0.
pub fn abrasion_time(t: f64) -> std::result::Result<f64, String> {
    if t.is_finite() && t >= 0.0 {
        Ok(t)
    } else {
        Err(format!("expected a finite abrasion time of at least 0, got {t}"))
    }
}

/// A count of detached spheres that marks a state (`--at-detached`, `--at-abraded`, and the
/// same fields of a pipeline's stages): at least 1, as `output.milestones_*`.
pub fn state_count(n: usize) -> std::result::Result<usize, String> {
    if n == 0 {
        Err("expected a count of at least 1 (as output.milestones_detached and _abraded)".into())
    } else {
        Ok(n)
    }
}

/// A thread count (`--threads`, a pipeline's `"threads"`): 0 (all cores) up to
/// [`most_threads`].
pub fn thread_count(n: usize) -> std::result::Result<usize, String> {
    let most = most_threads();
    if n <= most {
        Ok(n)
    } else {
        Err(format!("expected 0 (all cores) to {most} threads ({}), got {n}", most_rule()))
    }
}

/// The most threads (or samples at once) a command starts: four per core, and at least 256.
/// Results do not depend on the count, and far beyond the cores a run only slows down
/// (10,000 threads take minutes to start).
pub fn most_threads() -> usize {
    cores().saturating_mul(4).max(256)
}

/// The cores this process may use.
fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// How [`most_threads`] is reckoned, for messages: "the larger of 256 and four per core, 8 here".
pub fn most_rule() -> String {
    format!("the larger of 256 and four per core, {} here", cores().saturating_mul(4))
}

/// An engine for a scene, with the scene's laws and time step.
pub fn engine_for(snap: Snapshot, drive: Drive) -> (Engine, Scene, Provenance) {
    let s = snap.scene.clone();
    let mut e = Engine::new(
        snap.sys,
        Laws::from_scene(&s),
        s.integration.dt,
        s.integration.skin,
        drive,
        s.output.series_every,
    );
    e.scheme = crate::engine::Scheme::from_name(&s.integration.scheme).expect("validated scheme");
    e.rotation = s.integration.rotation;
    e.frames = crate::model::Cadence {
        every: s.output.frame_every,
        max_frames: s.output.max_frames,
    };
    (e, s, snap.provenance)
}

/// Writes the engine's system as a snapshot.
pub fn save(out: &Path, e: &Engine, scene: &Scene, provenance: Provenance) -> Result<()> {
    io::write(
        out,
        &Snapshot {
            sys: e.sys.clone(),
            scene: scene.clone(),
            provenance,
            analysis: None,
        },
    )
}

/// The stages whose state each stage takes as its input (MODEL.md's order; a compact or
/// abrade output continues; analyze takes any bonded body), for [`require_stage`], analyze's
/// own check and `run`'s checks.
pub fn inputs_of(stage: &str) -> Option<&'static [&'static str]> {
    match stage {
        "sinter" => Some(&["generate", "sinter"]),
        "compact" => Some(&["sinter", "compact"]),
        "abrade" => Some(&["compact", "abrade"]),
        "analyze" => Some(&["sinter", "compact", "abrade"]),
        _ => None,
    }
}

/// Requires the input to come from one of `allowed` stages.
pub fn require_stage(path: &Path, inp: &Input, stage: &str, allowed: &[&str]) -> Result<()> {
    let got = &inp.parent_stage;
    if !allowed.contains(&got.as_str()) {
        bail!(
            "{}: {stage} needs the output of {} (this file {})",
            path.display(),
            allowed.join(" or "),
            parent_described(inp)
        );
    }
    Ok(())
}

/// What made an input, for a message: "is the output of sinter", or "is an analyze output
/// that holds the state of a sinter output".
pub fn parent_described(inp: &Input) -> String {
    if inp.parent_writer == inp.parent_stage {
        format!("is the output of {}", inp.parent_stage)
    } else {
        format!(
            "is {} {} output that holds the state of {} {} output",
            article(&inp.parent_writer),
            inp.parent_writer,
            article(&inp.parent_stage),
            inp.parent_stage
        )
    }
}

/// "a" or "an" before a stage's name in a message ("an abrade output").
pub fn article(word: &str) -> &'static str {
    match word.starts_with(['a', 'e', 'i', 'o', 'u']) {
        true => "an",
        false => "a",
    }
}

/// Stops a stage on a numerical blow-up: writes the state to `OUT.blowup.h5` and returns the
/// error naming the cause and the critical step.
pub fn check_blow_up(stage: &str, out: &Path, e: &Engine, scene: &Scene, prov: &Provenance) -> Result<()> {
    if let Some(cause) = e.blow_up() {
        let diag = diagnostic_path(out);
        save(&diag, e, scene, prov.clone())?;
        return Err(BlowUp(format!(
            "{stage}: numerical blow-up: {cause}; the state is in {}; the critical time step (stability limit) of the lightest sphere is about {:.3} (integration.dt = {}); lower integration.dt",
            diag.display(),
            regime::evaluate(stage, scene, &e.sys).limit,
            scene.integration.dt
        ))
        .into());
    }
    Ok(())
}

/// The error of a stepping stage stopped by a numerical blow-up: deterministic, so the same
/// command on the same input fails the same way (`run` records it and does not retry).
#[derive(Debug)]
pub struct BlowUp(pub String);

impl std::fmt::Display for BlowUp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BlowUp {}

/// Steps between two blow-up checks of a stepping stage.
pub const HEALTH_EVERY: u64 = 50;

/// Where a stage writes the state it had when it stopped on a numerical blow-up.
pub fn diagnostic_path(out: &Path) -> PathBuf {
    beside(out, "blowup.h5")
}

/// A file next to an output, named after its stem: `beside("a/abrade.h5", "ckpt.h5")` is
/// `a/abrade.ckpt.h5` (checkpoints, blow-up states, failure records).
pub fn beside(out: &Path, suffix: &str) -> PathBuf {
    let stem = out.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    out.with_file_name(format!("{stem}.{suffix}"))
}

/// A stepping stage's closing rate: the particle-steps this process ran over its wall time.
/// A resumed run's step count is the whole command's, so its rate says how many steps this
/// process ran (`steps_run`), which are the ones it timed.
pub fn run_rate(particle_steps: f64, seconds: f64, steps_run: i64, resumed: bool) -> String {
    match resumed {
        true => format!("{} (this run's {steps_run} steps)", rate(particle_steps, seconds)),
        false => rate(particle_steps, seconds),
    }
}

/// Formats a rate.
pub fn rate(particle_steps: f64, seconds: f64) -> String {
    if seconds > 0.0 {
        format!("{:.3e} particle-steps/s", particle_steps / seconds)
    } else {
        "n/a particle-steps/s".into()
    }
}
