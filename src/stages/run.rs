//! `run PIPELINE.json [--workdir DIR] [--seed K ...] [--jobs J]`: takes a scene through a list
//! of stages, skipping the stages whose output is up to date (same stage, arguments and scene,
//! made from the same parent bytes), then prints a summary and runs the snapshot checker on
//! every output. An interrupted run (Ctrl-C, SIGTERM, a crash) is resumed by running it again:
//! finished stages are skipped and the interrupted one goes on from its checkpoint. After
//! SIGINT or SIGTERM no further stage or sample starts: the run stops as a whole. With
//! `"seeds"` the stages run once per independent sample, `--jobs` of them at a time.
//!
//! Pipeline document:
//! ```json
//! { "workdir": "work/quick", "scene": { ... partial scene ... }, "threads": 0,
//!   "check": "scripts/check_snapshot.py",
//!   "stages": [ {"stage": "generate", "out": "generate.h5"},
//!               {"stage": "sinter", "in": "generate.h5", "out": "sinter.h5"},
//!               {"stage": "abrade", "in": "compact.h5", "out": "abrade.h5",
//!                "steps": 1000, "set": {"abrade.velocity": 0.02}}, ... ] }
//! ```

use super::{abrade, analyze, compact, generate, sinter, Common};
use crate::error::{anyhow, bail, Context, Result};
use crate::io;
use serde::Deserialize;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

mod checks;
#[cfg(test)]
use checks::upstream;
use checks::{check_scenes, check_seeds, check_stages, STAGES};

/// One step of a pipeline.
#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct StageSpec {
    /// Subcommand name.
    pub stage: String,
    /// Input snapshot (relative to the workdir).
    #[serde(default, rename = "in")]
    pub input: Option<String>,
    /// Output snapshot (relative to the workdir).
    pub out: String,
    /// `--set` assignments as an object of dotted keys.
    #[serde(default)]
    pub set: serde_json::Map<String, Value>,
    /// abrade: `--steps`.
    #[serde(default)]
    pub steps: Option<u64>,
    /// abrade: `--until-time`.
    #[serde(default)]
    pub until_time: Option<f64>,
    /// abrade: `--until-detached`.
    #[serde(default)]
    pub until_detached: Option<usize>,
    /// abrade: `--until-abraded`.
    #[serde(default)]
    pub until_abraded: Option<usize>,
    /// abrade: `--until-all`.
    #[serde(default)]
    pub until_all: bool,
    /// analyze: `--json`.
    #[serde(default)]
    pub json: Option<String>,
    /// analyze: `--at-detached`.
    #[serde(default)]
    pub at_detached: Option<usize>,
    /// analyze: `--at-abraded`.
    #[serde(default)]
    pub at_abraded: Option<usize>,
    /// analyze: `--at-time`.
    #[serde(default)]
    pub at_time: Option<f64>,
}

/// A pipeline document.
#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// Free-form description.
    #[serde(default)]
    pub description: String,
    /// Where the outputs go (relative to the current directory).
    #[serde(default)]
    pub workdir: Option<String>,
    /// The scene (a partial document over the defaults).
    #[serde(default)]
    pub scene: Value,
    /// Threads for every stage (0: all cores).
    #[serde(default)]
    pub threads: usize,
    /// Path of the snapshot checker script run on every output (empty: none).
    #[serde(default)]
    pub check: String,
    /// Independent samples: the stages run once per seed, in `WORKDIR/seed<k>`, with the
    /// scene's `seed` set to k (empty: once, with the scene's seed, in `WORKDIR`).
    #[serde(default)]
    pub seeds: Vec<u64>,
    /// The stages, in order.
    pub stages: Vec<StageSpec>,
}

/// What `ssdem run` was asked for beyond the pipeline document.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Work directory overriding the pipeline's.
    pub workdir: Option<PathBuf>,
    /// Run only these of the pipeline's seeds (empty: all).
    pub seeds: Vec<u64>,
    /// Seeds run at once (each with its share of the threads); 0 or 1: one after another.
    pub jobs: usize,
}

fn key(spec: &StageSpec, scene: &Value, parent_sha: &str) -> String {
    use sha2::{Digest, Sha256};
    let mut doc = serde_json::json!({
        "stage": spec.stage, "in": spec.input, "set": spec.set, "steps": spec.steps,
        "until_time": spec.until_time, "until_detached": spec.until_detached, "json": spec.json,
        "scene": scene, "parent": parent_sha, "version": crate::VERSION,
    });
    // keys added later enter only when used, so that older work directories stay up to date
    if spec.until_all {
        doc["until_all"] = Value::Bool(true);
    }
    if let Some(n) = spec.at_detached {
        doc["at_detached"] = n.into();
    }
    if let Some(t) = spec.at_time {
        doc["at_time"] = t.into();
    }
    if let Some(n) = spec.until_abraded {
        doc["until_abraded"] = n.into();
    }
    if let Some(n) = spec.at_abraded {
        doc["at_abraded"] = n.into();
    }
    Sha256::digest(doc.to_string().as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Whether `out` was made by the stage with `key`, and the summary JSON `json`, if the stage
/// writes one, is the one its analysis holds (not one another command wrote there since).
fn up_to_date(out: &Path, key: &str, json: Option<&Path>) -> bool {
    match io::read(out) {
        Ok(s) if s.provenance.pipeline_key == key => match json {
            None => true,
            Some(j) => {
                let held = s.analysis.map(|a| format!("{}\n", a.summary));
                held.is_some() && std::fs::read_to_string(j).ok() == held
            }
        },
        _ => false,
    }
}

/// `ssdem run PIPELINE.json [--workdir DIR] [--seed K ...] [--jobs J]`.
pub fn run(pipeline: &Path, opts: &RunOptions, base: &Common) -> Result<()> {
    let text = crate::scene::merge::read_json_text(pipeline, "pipeline")?;
    // a repeated key is refused before the pipeline's types are read (serde would keep the last)
    let doc = crate::scene::json::parse(&text).map_err(|e| anyhow!("{}: malformed JSON: {e}", pipeline.display()))?;
    if doc.is_object() && doc.get("stages").is_none() {
        bail!(
            "{}: no \"stages\": not a pipeline; a scene document is given to a stage with --config (e.g. `ssdem generate --config {} -o OUT.h5`)",
            pipeline.display(),
            pipeline.display()
        );
    }
    let pl: Pipeline = serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(&text)).map_err(|e| {
        anyhow!(
            "{}: key {:?}: {}",
            pipeline.display(),
            e.path().to_string(),
            crate::scene::merge::plain_types(&e.inner().to_string())
        )
    })?;
    let root: PathBuf = opts
        .workdir
        .clone()
        .or_else(|| pl.workdir.as_ref().map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("work").join(pipeline.file_stem().unwrap_or_default()));
    if let Some(k) = opts.seeds.iter().find(|k| !pl.seeds.contains(k)) {
        if pl.seeds.is_empty() {
            bail!(
                "{}: --seed {k}: this pipeline lists no \"seeds\" (it runs one sample, of its scene's seed); list them to run several",
                pipeline.display()
            );
        }
        bail!(
            "{}: --seed {k}: expected one of the pipeline's seeds {:?}",
            pipeline.display(),
            pl.seeds
        );
    }
    if !pl.scene.is_object() && !pl.scene.is_null() {
        bail!(
            "{}: key \"scene\": expected an object (a partial scene document)",
            pipeline.display()
        );
    }
    check_stages(pipeline, &pl)?;
    check_seeds(pipeline, &pl)?;
    check_scenes(pipeline, &pl)?;
    let checker = checks::checker(pipeline, &pl.check)?;
    let started = std::time::Instant::now();
    // (work directory, scene) of each sample
    // no "scene": the defaults, with the stages' sets
    let scene = if pl.scene.is_null() {
        serde_json::json!({})
    } else {
        pl.scene.clone()
    };
    let runs: Vec<(PathBuf, Value)> = if pl.seeds.is_empty() {
        vec![(root.clone(), scene)]
    } else {
        pl.seeds
            .iter()
            .filter(|k| opts.seeds.is_empty() || opts.seeds.contains(k))
            .map(|&k| {
                let mut scene = scene.clone();
                scene["seed"] = k.into();
                (root.join(format!("seed{k}")), scene)
            })
            .collect()
    };
    // an "in" that no earlier stage makes must be there already, in every sample's directory
    let mut missing = Vec::new();
    for (k, s) in pl.stages.iter().enumerate() {
        let Some(i) = s.input.as_ref().filter(|i| !pl.stages[..k].iter().any(|e| &e.out == *i)) else {
            continue;
        };
        for (dir, _) in runs.iter().filter(|(dir, _)| !dir.join(i).exists()) {
            missing.push(format!(
                "stage {k} ({}): \"in\": {} does not exist, and no earlier stage makes {i}",
                s.stage,
                dir.join(i).display()
            ));
        }
    }
    if !missing.is_empty() {
        bail!("{}: {}", pipeline.display(), missing.join("; "));
    }
    // SIGINT or SIGTERM: the running stage writes its checkpoint and stops, and no further
    // stage or sample starts (the process's one flag, which the stages read too)
    let stop = super::interrupt::caught()?;
    let stop = &*stop;
    let jobs = opts.jobs.clamp(1, runs.len().max(1));
    let mut outputs: Vec<PathBuf> = Vec::new();
    let mut results: Vec<Result<Vec<PathBuf>>> = Vec::new();
    if jobs == 1 {
        for (dir, scene) in &runs {
            if stop.load(Ordering::SeqCst) {
                break;
            }
            results.push(run_stages(pipeline, &pl, dir, scene, base, None, stop));
        }
    } else {
        let cores = if base.threads > 0 {
            base.threads
        } else {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        };
        let c = Common {
            quiet: true,
            ..base.clone()
        };
        crate::say!("run: {} samples, {jobs} at a time, sharing {cores} thread(s)", runs.len());
        let next = AtomicUsize::new(0);
        let busy = AtomicUsize::new(jobs);
        let share = Share { cores, busy: &busy };
        results = std::thread::scope(|sc| {
            let workers: Vec<_> = (0..jobs)
                .map(|_| {
                    sc.spawn(|| {
                        let mut done = Vec::new();
                        loop {
                            let k = next.fetch_add(1, Ordering::SeqCst);
                            let Some((dir, scene)) = runs.get(k) else { break };
                            if stop.load(Ordering::SeqCst) {
                                break;
                            }
                            done.push(run_stages(pipeline, &pl, dir, scene, &c, Some(&share), stop));
                        }
                        // the workers still busy take this one's threads at their next stage
                        busy.fetch_sub(1, Ordering::SeqCst);
                        done
                    })
                })
                .collect();
            workers.into_iter().flat_map(|w| w.join().expect("worker")).collect()
        });
    }
    // every sample runs; the failures of all of them are reported together
    let mut errors = Vec::new();
    for r in results {
        match r {
            Ok(o) => outputs.extend(o),
            Err(e) => errors.push(format!("{e:#}")),
        }
    }
    if stop.load(Ordering::SeqCst) {
        errors.push("interrupted (SIGINT or SIGTERM): no further stage was started; run the same command again to go on".into());
    }
    if !errors.is_empty() {
        // one line (FORMAT.md): each failure was also printed as it happened
        bail!("{}: {}", pipeline.display(), errors.join("; "));
    }
    if let Some((python, script)) = &checker {
        let status = std::process::Command::new(python)
            .arg(script)
            .args(&outputs)
            .status()
            .with_context(|| format!("cannot start the checker {} {}", python.display(), script.display()))?;
        if !status.success() {
            bail!(
                "the snapshot checker {} failed on the outputs in {}",
                script.display(),
                root.display()
            );
        }
    }
    crate::say!("run: done in {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}

/// The cores shared by the samples run at once: each stage takes its share among the workers
/// still busy when it starts (results do not depend on the thread count).
struct Share<'a> {
    cores: usize,
    busy: &'a AtomicUsize,
}

/// Runs the stages of `pl` for one sample in `dir`; returns the outputs.
fn run_stages(
    pipeline: &Path,
    pl: &Pipeline,
    dir: &Path,
    scene: &Value,
    base: &Common,
    share: Option<&Share>,
    stop: &AtomicBool,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create the work directory", dir.display()))?;
    let scene_path = dir.join("scene.json");
    let scene_text = serde_json::to_string_pretty(scene).expect("json");
    if std::fs::read_to_string(&scene_path).ok().as_deref() != Some(scene_text.as_str()) {
        io::atomic::write_atomically(&scene_path, |t| std::fs::write(t, &scene_text).context("cannot write scene.json"))?;
    }
    let sample = Sample {
        pipeline,
        pl,
        dir,
        scene,
        base,
        share,
    };
    let mut outputs: Vec<PathBuf> = Vec::new();
    let mut last_json: Option<PathBuf> = None;
    // outputs that failed, or could not be made because their input failed
    let mut failed: Vec<PathBuf> = Vec::new();
    let mut errors: Vec<String> = Vec::new();
    let mut skipped = 0;
    for (k, spec) in pl.stages.iter().enumerate() {
        let out = dir.join(&spec.out);
        if stop.load(Ordering::SeqCst) {
            errors.push(format!("{}: not started (interrupted)", out.display()));
            break;
        }
        let input = spec.input.as_ref().map(|i| dir.join(i));
        if let Some(i) = input.as_ref().filter(|i| failed.contains(i)) {
            crate::say!("run: {} skipped: its input {} failed", out.display(), i.display());
            failed.push(out);
            skipped += 1;
            continue;
        }
        let stage = Stage {
            k,
            spec,
            out: &out,
            input: input.as_deref(),
        };
        match run_stage(&sample, &stage) {
            Ok(json) => {
                outputs.push(out);
                if json.is_some() {
                    last_json = json;
                }
            }
            Err(e) => {
                crate::say!("run: {} failed: {e:#}", out.display());
                errors.push(format!("{}: {e:#}", out.display()));
                failed.push(out);
            }
        }
    }
    if !errors.is_empty() {
        bail!(
            "{} stage(s) failed in {}{}: {}",
            errors.len(),
            dir.display(),
            match skipped {
                0 => String::new(),
                n => format!(" and {n} were skipped, as their input failed"),
            },
            errors.join("; ")
        );
    }
    if let Some(v) = last_json.and_then(|j| {
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&j).ok()?).ok()?;
        crate::tell!("summary ({}):", j.display());
        Some(v)
    }) {
        crate::tell!(
            "  joints per particle   {:.3}",
            v["joints_per_particle"].as_f64().unwrap_or(f64::NAN)
        );
        crate::tell!("  detached particles    {}", v["n_detached"]);
        crate::tell!("  broken joints         {}", v["n_broken"]);
        crate::tell!("  cracks (sub-surface)  {}", v["n_cracks"]);
        crate::tell!("  bulk density          {:.4}", v["bulk_density"].as_f64().unwrap_or(f64::NAN));
        crate::tell!(
            "  roughness thickness   {:.2}",
            v["roughness_thickness"].as_f64().unwrap_or(f64::NAN)
        );
        crate::tell!("  SSD thickness         {:.2}", v["ssd_thickness"].as_f64().unwrap_or(f64::NAN));
        crate::tell!("  mean surface h_s      {:.2}", v["mean_surface"].as_f64().unwrap_or(f64::NAN));
        crate::tell!(
            "  crack depth p90       {:.2} below h_s",
            v["crack_depth_p90"].as_f64().unwrap_or(f64::NAN)
        );
        let num = |key: &str| v[key].as_f64().unwrap_or(f64::NAN);
        crate::tell!("  decay length          {:.2} (R² {:.2})", num("decay_length"), num("decay_fit_r2"));
        crate::tell!(
            "  decay length (ML)     {:.2} ± {:.2}",
            num("decay_length_ml"),
            num("decay_length_ml_se")
        );
        crate::tell!(
            "  from h_r up           {:.2} (R² {:.2}); ML {:.2} ± {:.2}",
            num("ssd_decay_length"),
            num("ssd_decay_fit_r2"),
            num("ssd_decay_length_ml"),
            num("ssd_decay_length_ml_se")
        );
    }
    Ok(outputs)
}

/// One sample of a pipeline: where its stages run and with what.
#[derive(Clone, Copy)]
struct Sample<'a> {
    pipeline: &'a Path,
    pl: &'a Pipeline,
    dir: &'a Path,
    scene: &'a Value,
    base: &'a Common,
    share: Option<&'a Share<'a>>,
}

/// One stage of a sample: its index, specification, output and input.
#[derive(Clone, Copy)]
struct Stage<'a> {
    k: usize,
    spec: &'a StageSpec,
    out: &'a Path,
    input: Option<&'a Path>,
}

/// Runs a stage into its output unless it is up to date; returns its summary JSON path, if
/// any.
fn run_stage(sample: &Sample, stage: &Stage) -> Result<Option<PathBuf>> {
    let Sample { pipeline, dir, scene, .. } = *sample;
    let Stage { k, spec, out, input } = *stage;
    let parent_sha = match &input {
        Some(p) => {
            io::snapshot::sha256(p).with_context(|| format!("{}: stage {k} ({}) needs its input", pipeline.display(), spec.stage))?
        }
        None => String::new(),
    };
    let key = key(spec, scene, &parent_sha);
    let json_path = spec.json.as_ref().map(|j| dir.join(j));
    if let Some(parent) = out.parent() {
        std::fs::create_dir_all(parent).with_context(|| format!("{}: cannot create the directory", parent.display()))?;
    }
    if up_to_date(out, &key, json_path.as_deref()) {
        crate::say!("run: {} is up to date ({})", out.display(), spec.stage);
        return Ok(json_path);
    }
    let record = failure_path(out);
    if let Some(cause) = failed_before(&record, &key) {
        bail!(
            "failed before with the same inputs, not retried (remove {} to retry): {cause}",
            record.display()
        );
    }
    let result = run_command(sample, stage, key.clone(), json_path.as_deref());
    if let Err(e) = &result {
        if e.downcast_ref::<super::BlowUp>().is_some() {
            let doc = serde_json::json!({"key": key, "error": format!("{e:#}")});
            io::atomic::write_atomically(&record, |t| {
                std::fs::write(t, doc.to_string()).with_context(|| format!("{}: cannot write", record.display()))
            })?;
        }
    } else if record.exists() {
        std::fs::remove_file(&record).with_context(|| format!("{}: cannot remove", record.display()))?;
    }
    result.map(|()| json_path)
}

/// Where `run` records a deterministic failure of the stage making `out` (`OUT.failed.json`).
fn failure_path(out: &Path) -> PathBuf {
    super::beside(out, "failed.json")
}

/// The recorded failure of the same stage with the same key, if any.
fn failed_before(record: &Path, key: &str) -> Option<String> {
    let v: Value = serde_json::from_str(&std::fs::read_to_string(record).ok()?).ok()?;
    (v["key"].as_str() == Some(key)).then(|| v["error"].as_str().unwrap_or("").to_string())
}

/// Runs the command of a stage (not up to date) with the pipeline `key`.
fn run_command(sample: &Sample, stage: &Stage, key: String, json_path: Option<&Path>) -> Result<()> {
    let Sample {
        pipeline,
        pl,
        dir,
        base,
        share,
        ..
    } = *sample;
    let Stage { k, spec, out, input } = *stage;
    let sets: Vec<String> = spec.set.iter().map(|(k, v)| format!("{k}={v}")).collect();
    let mut c = Common {
        set: sets,
        // a stage not up to date replaces its output; a time step beyond the stability
        // limit is still refused unless `ssdem run --force`
        force: true,
        unstable: base.unstable,
        // an interrupted stage goes on from its checkpoint, to the same bits
        resume: true,
        checkpoint_every: base.checkpoint_every,
        pipeline_key: key,
        threads: match share {
            Some(sh) => (sh.cores / sh.busy.load(Ordering::SeqCst).max(1)).max(1),
            None if base.threads > 0 => base.threads,
            None => pl.threads,
        },
        quiet: base.quiet,
        ..Default::default()
    };
    let inp = || {
        input
            .map(Path::to_path_buf)
            .ok_or_else(|| anyhow!("{}: stage {k} ({}) needs \"in\"", pipeline.display(), spec.stage))
    };
    c.command = format!("ssdem run {} (stage {k}: {})", pipeline.display(), spec.stage);
    match spec.stage.as_str() {
        "generate" => {
            c.config = vec![dir.join("scene.json")];
            generate::run(out, &c)?
        }
        "sinter" => sinter::run(&inp()?, out, &c)?,
        "compact" => compact::run(&inp()?, out, &c)?,
        "abrade" => {
            let stop = abrade::Stop {
                steps: spec.steps,
                until_time: spec.until_time,
                until_detached: spec.until_detached,
                until_abraded: spec.until_abraded,
                all: spec.until_all,
            };
            abrade::run(&inp()?, out, stop, &c)?
        }
        "analyze" => {
            let at = analyze::At::from_args(spec.at_detached, spec.at_abraded, spec.at_time);
            analyze::run(&inp()?, out, json_path, at, &c)?
        }
        // check_stages refused it before any stage ran
        other => bail!(
            "{}: stage {k}: unknown stage {other:?} (expected one of {})",
            pipeline.display(),
            STAGES.join(", ")
        ),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pipeline(doc: serde_json::Value) -> Pipeline {
        serde_json::from_value(doc).unwrap()
    }

    fn error(doc: serde_json::Value) -> String {
        check_stages(Path::new("p.json"), &pipeline(doc)).unwrap_err().to_string()
    }

    #[test]
    fn a_stage_whose_input_holds_the_wrong_state_is_refused_before_any_runs() {
        let g = serde_json::json!({"stage": "generate", "out": "g.h5"});
        let s = serde_json::json!({"stage": "sinter", "in": "g.h5", "out": "s.h5"});
        let c = serde_json::json!({"stage": "compact", "in": "s.h5", "out": "c.h5"});
        let e = error(serde_json::json!({"stages": [g, s, {"stage": "abrade", "in": "s.h5", "out": "a.h5"}]}));
        assert!(
            e.contains("stage 2 (abrade): \"in\": s.h5 is made by stage 1 (sinter), which holds the state of a sinter output; abrade needs the output of compact or abrade"),
            "{e}"
        );
        let e = error(serde_json::json!({"stages": [g, {"stage": "compact", "in": "g.h5", "out": "c.h5"}]}));
        assert!(e.contains("compact needs the output of sinter or compact"), "{e}");
        // an analyze output holds its input's state: abrade takes an analysed compact output,
        // and sinter refuses it
        let a = serde_json::json!({"stage": "analyze", "in": "c.h5", "out": "x.h5"});
        let ok = serde_json::json!({"stages": [g, s, c, a, {"stage": "abrade", "in": "x.h5", "out": "a.h5"}]});
        check_stages(Path::new("p.json"), &pipeline(ok)).unwrap();
        let e = error(serde_json::json!({"stages": [g, s, c, a, {"stage": "sinter", "in": "x.h5", "out": "s2.h5"}]}));
        assert!(
            e.contains("x.h5 is made by stage 3 (analyze), which holds the state of a compact output"),
            "{e}"
        );
        // nor does analyze take the loose spheres of a generate output
        let e = error(serde_json::json!({"stages": [g, {"stage": "analyze", "in": "g.h5", "out": "x.h5"}]}));
        assert!(e.contains("analyze needs the output of sinter or compact or abrade"), "{e}");
        // an input from outside the pipeline is the stage's own to check when it runs
        let outside = serde_json::json!({"stages": [{"stage": "abrade", "in": "elsewhere.h5", "out": "a.h5"}]});
        check_stages(Path::new("p.json"), &pipeline(outside)).unwrap();
    }

    #[test]
    fn a_seed_listed_twice_is_refused() {
        let stages = serde_json::json!([{"stage": "generate", "out": "g.h5"}]);
        let twice = pipeline(serde_json::json!({"seeds": [1, 2, 1], "stages": stages}));
        let e = check_seeds(Path::new("p.json"), &twice).unwrap_err().to_string();
        assert!(e.contains("p.json: key \"seeds\": seed 1 is listed twice"), "{e}");
        let once = pipeline(serde_json::json!({"seeds": [1, 2, 3], "stages": stages}));
        assert!(check_seeds(Path::new("p.json"), &once).is_ok());
    }

    #[test]
    fn the_committed_pipelines_pass_the_checks() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "json") {
                // strict: no committed pipeline or scene repeats a key
                let doc: Value = crate::scene::json::parse(&std::fs::read_to_string(&path).unwrap())
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                if doc.get("stages").is_none() {
                    continue; // a scene (sweep-scene.json), not a pipeline
                }
                let pl: Pipeline = serde_json::from_value(doc).unwrap();
                check_stages(&path, &pl).unwrap();
                check_scenes(&path, &pl).unwrap();
                assert!(
                    Path::new(env!("CARGO_MANIFEST_DIR")).join(&pl.check).is_file(),
                    "{}",
                    path.display()
                );
                n += 1;
            }
        }
        assert!(n >= 10, "{n} pipelines");
    }

    #[test]
    fn every_stage_is_checked_before_any_runs() {
        let gen = serde_json::json!({"stage": "generate", "out": "g.h5"});
        let e = error(serde_json::json!({"stages": [gen, {"stage": "sintr", "in": "g.h5", "out": "s.h5"}]}));
        assert!(e.starts_with("p.json: stage 1 (sintr): unknown stage"), "{e}");
        let e = error(serde_json::json!({"stages": [gen, {"stage": "sinter", "out": "s.h5"}]}));
        assert!(e.contains("stage 1 (sinter): \"in\": missing"), "{e}");
        let e = error(serde_json::json!({"stages": [{"stage": "generate", "in": "x.h5", "out": "g.h5"}]}));
        assert!(e.contains("stage 0 (generate): \"in\""), "{e}");
        let e = error(serde_json::json!({"stages": [gen,
            {"stage": "analyze", "in": "g.h5", "out": "a.h5", "steps": 10}]}));
        assert!(e.contains("stage 1 (analyze): \"steps\": not a field of the analyze stage"), "{e}");
        let e = error(serde_json::json!({"stages": [{"stage": "generate", "out": "g.h5", "until_detached": 5}]}));
        assert!(e.contains("\"until_detached\": not a field of the generate stage"), "{e}");
        let e = error(serde_json::json!({"stages": [gen,
            {"stage": "analyze", "in": "g.h5", "out": "a.h5", "at_detached": 5, "at_time": 1.0}]}));
        assert!(e.contains("at most one analysis point"), "{e}");
        let e = error(serde_json::json!({"stages": [gen, {"stage": "sinter", "in": "g.h5", "out": "g.h5"}]}));
        assert!(e.contains("\"out\": g.h5 is made by an earlier stage too"), "{e}");
        // the values the command line refuses
        // (abrade's input from outside the pipeline: a generate output is no input of abrade)
        let ab = |field: &str, v: serde_json::Value| serde_json::json!({"stage": "abrade", "in": "c.h5", "out": "a.h5", field: v});
        let an_at = |field: &str, v: serde_json::Value| serde_json::json!({"stage": "analyze", "in": "g.h5", "out": "z.h5", field: v});
        for (stage, message) in [
            (
                ab("until_time", serde_json::json!(-5.0)),
                "\"until_time\": expected a finite abrasion time of at least 0, got -5",
            ),
            (
                an_at("at_time", serde_json::json!(-5.0)),
                "\"at_time\": expected a finite abrasion time",
            ),
            (
                an_at("at_detached", serde_json::json!(0)),
                "\"at_detached\": expected a count of at least 1",
            ),
            (
                an_at("at_abraded", serde_json::json!(0)),
                "\"at_abraded\": expected a count of at least 1",
            ),
        ] {
            let e = error(serde_json::json!({"stages": [gen, stage]}));
            assert!(e.contains(message), "{e}");
        }
        assert!(check_stages(
            Path::new("p.json"),
            &pipeline(serde_json::json!({"stages": [gen, ab("until_time", serde_json::json!(0.0))]}))
        )
        .is_ok());
        // a stage's seed in a pipeline of several samples would make them alike
        let seeded = serde_json::json!({"stage": "generate", "out": "g.h5", "set": {"seed": 9}});
        let e = error(serde_json::json!({"seeds": [1, 2], "stages": [seeded]}));
        assert!(e.contains("stage 0 (generate): \"set\": seed: the pipeline's \"seeds\""), "{e}");
        assert!(check_stages(Path::new("p.json"), &pipeline(serde_json::json!({"stages": [seeded]}))).is_ok());
        let e = error(serde_json::json!({"threads": 100000, "stages": [gen]}));
        assert!(e.contains("key \"threads\": expected 0 (all cores) to"), "{e}");
        // every problem in one message
        let e = error(serde_json::json!({"stages": [{"stage": "sintr", "out": "a"}, {"stage": "compact", "out": "b"}]}));
        assert!(e.contains("stage 0 (sintr)") && e.contains("stage 1 (compact)"), "{e}");
        // a summary over a snapshot, earlier or later, or over another summary
        let an = |json: &str| serde_json::json!({"stage": "analyze", "in": "g.h5", "out": format!("z{json}.h5"), "json": json});
        let e = error(serde_json::json!({"stages": [gen, an("g.h5")]}));
        assert!(e.contains("stage 1 (analyze): \"json\": g.h5 is the \"out\" of stage 0"), "{e}");
        let later = serde_json::json!({"stage": "sinter", "in": "g.h5", "out": "s.json"});
        let e = error(serde_json::json!({"stages": [gen, an("s.json"), later]}));
        assert!(e.contains("\"json\": s.json is the \"out\" of stage 2"), "{e}");
        let e =
            error(serde_json::json!({"stages": [gen, an("x.json"), {"stage": "analyze", "in": "g.h5", "out": "y.h5", "json": "x.json"}]}));
        assert!(
            e.contains("stage 2 (analyze): \"json\": x.json is written by an earlier stage too"),
            "{e}"
        );
        let e = error(serde_json::json!({"stages": [gen, an("scene.json")]}));
        assert!(e.contains("\"json\": scene.json is the file in which run keeps"), "{e}");
    }

    #[test]
    fn the_scene_and_every_set_are_checked_before_any_stage_runs() {
        let check = |doc: serde_json::Value| check_scenes(Path::new("p.json"), &pipeline(doc));
        let gen = serde_json::json!({"stage": "generate", "out": "g.h5"});
        let sinter = serde_json::json!({"stage": "sinter", "in": "g.h5", "out": "s.h5"});
        let abrade = |set: serde_json::Value| serde_json::json!({"stage": "abrade", "in": "s.h5", "out": "a.h5", "set": set});
        assert!(check(serde_json::json!({"stages": [gen, sinter, abrade(serde_json::json!({"abrade.velocity": 0.02}))]})).is_ok());
        let e = check(serde_json::json!({"stages": [gen, sinter, abrade(serde_json::json!({"abrade.velocty": 0.02}))]}))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("p.json: stage 2 (abrade): \"set\": abrade.velocty: unknown key"),
            "{e}"
        );
        let e = check(serde_json::json!({"scene": {"foo": 1}, "stages": [gen]}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.json: key \"scene\"") && e.contains("foo"), "{e}");
        let e = check(serde_json::json!({"stages": [gen, sinter, abrade(serde_json::json!({"abrade.pressure": -1.0}))]}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("stage 2 (abrade)") && e.contains("abrade.pressure"), "{e}");
        // a set upstream counts: the negative time step sinter's set gives is abrade's too
        let big = serde_json::json!({"stage": "sinter", "in": "g.h5", "out": "s.h5", "set": {"integration.dt": -0.1}});
        let e = check(serde_json::json!({"stages": [gen, big, abrade(serde_json::json!({}))]}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("stage 1 (sinter)") && e.contains("stage 2 (abrade)"), "{e}");
        // from a file no stage makes: keys and types, not the values the file will meet
        let from_file = |set: serde_json::Value| serde_json::json!({"stage": "abrade", "in": "c.h5", "out": "a.h5", "set": set});
        assert!(check(serde_json::json!({"stages": [from_file(serde_json::json!({"abrade.pressure": -1.0}))]})).is_ok());
        let e = check(serde_json::json!({"stages": [from_file(serde_json::json!({"abrade.velocty": 1.0}))]}))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("p.json: stage 0 (abrade): \"set\": abrade.velocty: unknown key"),
            "{e}"
        );
        // a key the stages upstream used up: refused before any stage runs, unless it keeps
        // the value they used (here the default box, 64)
        let compact = |set: serde_json::Value| serde_json::json!({"stage": "compact", "in": "s.h5", "out": "c.h5", "set": set});
        let e = check(serde_json::json!({"stages": [gen, sinter, compact(serde_json::json!({"domain.lx": 20.0, "abrasive.grains": 3}))]}))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("stage 2 (compact): \"set\": domain.lx = 20.0: expected 64.0, the value generate used to make its input")
                && !e.contains("abrasive.grains"),
            "{e}"
        );
        assert!(check(serde_json::json!({"stages": [gen, sinter, compact(serde_json::json!({"domain.lx": 64.0}))]})).is_ok());
        let seeded = serde_json::json!({"stage": "abrade", "in": "c.h5", "out": "a.h5", "set": {"seed": 8}});
        let e = check(serde_json::json!({"stages": [gen, sinter, compact(serde_json::json!({})), seeded]}))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("stage 3 (abrade): \"set\": seed = 8") && e.contains("compact used"),
            "{e}"
        );
    }

    #[test]
    fn a_stage_reads_the_nearest_earlier_stage_that_writes_its_input() {
        let st = |stage: &str, input: Option<&str>, out: &str| match input {
            Some(i) => serde_json::json!({"stage": stage, "in": i, "out": out}),
            None => serde_json::json!({"stage": stage, "out": out}),
        };
        let pl = pipeline(serde_json::json!({"stages": [
            st("generate", None, "g.h5"),
            st("sinter", Some("g.h5"), "s.h5"),
            st("compact", Some("s.h5"), "c.h5"),
            st("abrade", Some("s.h5"), "a.h5"),
            st("sinter", Some("g.h5"), "s.h5"),
            st("abrade", Some("s.h5"), "b.h5"),
            st("abrade", Some("x.h5"), "d.h5"),
        ]}));
        assert_eq!(upstream(&pl, 0), [0]);
        assert_eq!(upstream(&pl, 2), [0, 1, 2]);
        assert_eq!(upstream(&pl, 3), [0, 1, 3]);
        assert_eq!(upstream(&pl, 5), [0, 4, 5]);
        assert_eq!(upstream(&pl, 6), [6]);
    }

    #[test]
    fn a_scene_without_a_generate_stage_is_refused() {
        let abrade = serde_json::json!({"stage": "abrade", "in": "c.h5", "out": "a.h5", "steps": 10});
        let e = error(serde_json::json!({"scene": {"abrade": {"pressure": 1e-5}}, "stages": [abrade]}));
        assert!(e.contains("key \"scene\": only a generate stage reads"), "{e}");
        // without a scene, or with an empty one, such a pipeline is fine (it branches snapshots)
        for doc in [
            serde_json::json!({"stages": [abrade]}),
            serde_json::json!({"scene": {}, "seeds": [1, 2], "stages": [abrade]}),
        ] {
            check_stages(Path::new("p.json"), &pipeline(doc)).unwrap();
        }
    }
}
