//! `run PIPELINE.json [--workdir DIR]`: takes a scene through a list of stages, skipping the
//! stages whose output is up to date (same stage, arguments and scene, made from the same
//! parent bytes), then prints a summary and runs the snapshot checker on every output.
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
    /// analyze: `--json`.
    #[serde(default)]
    pub json: Option<String>,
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
    /// The stages, in order.
    pub stages: Vec<StageSpec>,
}

fn key(spec: &StageSpec, scene: &Value, parent_sha: &str) -> String {
    use sha2::{Digest, Sha256};
    let doc = serde_json::json!({
        "stage": spec.stage, "in": spec.input, "set": spec.set, "steps": spec.steps,
        "until_time": spec.until_time, "until_detached": spec.until_detached, "json": spec.json,
        "scene": scene, "parent": parent_sha, "version": crate::VERSION,
    });
    Sha256::digest(doc.to_string().as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn up_to_date(out: &Path, key: &str, extra: Option<&Path>) -> bool {
    if extra.is_some_and(|p| !p.exists()) {
        return false;
    }
    match io::read(out) {
        Ok(s) => s.provenance.pipeline_key == key,
        Err(_) => false,
    }
}

/// `ssdem run PIPELINE.json [--workdir DIR]`.
pub fn run(pipeline: &Path, workdir: Option<&Path>, base: &Common) -> Result<()> {
    let text = std::fs::read_to_string(pipeline).with_context(|| format!("{}: cannot read", pipeline.display()))?;
    let pl: Pipeline = serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(&text))
        .map_err(|e| anyhow!("{}: key {:?}: {}", pipeline.display(), e.path().to_string(), e.inner()))?;
    let dir: PathBuf = workdir
        .map(Path::to_path_buf)
        .or_else(|| pl.workdir.as_ref().map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("work").join(pipeline.file_stem().unwrap_or_default()));
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create the work directory", dir.display()))?;
    let scene_path = dir.join("scene.json");
    let scene_text = serde_json::to_string_pretty(&pl.scene).expect("json");
    if std::fs::read_to_string(&scene_path).ok().as_deref() != Some(scene_text.as_str()) {
        io::atomic::write_atomically(&scene_path, |t| std::fs::write(t, &scene_text).context("cannot write scene.json"))?;
    }
    let started = std::time::Instant::now();
    let mut outputs: Vec<PathBuf> = Vec::new();
    let mut last_json: Option<PathBuf> = None;
    for (k, spec) in pl.stages.iter().enumerate() {
        let out = dir.join(&spec.out);
        let input = spec.input.as_ref().map(|i| dir.join(i));
        let parent_sha = match &input {
            Some(p) => {
                io::snapshot::sha256(p).with_context(|| format!("{}: stage {k} ({}) needs its input", pipeline.display(), spec.stage))?
            }
            None => String::new(),
        };
        let key = key(spec, &pl.scene, &parent_sha);
        let json_path = spec.json.as_ref().map(|j| dir.join(j));
        if spec.json.is_some() {
            last_json = json_path.clone();
        }
        outputs.push(out.clone());
        if up_to_date(&out, &key, json_path.as_deref()) {
            eprintln!("run: {} is up to date ({})", out.display(), spec.stage);
            continue;
        }
        let sets: Vec<String> = spec.set.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let mut c = Common {
            set: sets,
            force: true,
            pipeline_key: key,
            threads: if base.threads > 0 { base.threads } else { pl.threads },
            quiet: base.quiet,
            ..Default::default()
        };
        let inp = || {
            input
                .clone()
                .ok_or_else(|| anyhow!("{}: stage {k} ({}) needs \"in\"", pipeline.display(), spec.stage))
        };
        c.command = format!("ssdem run {} (stage {k}: {})", pipeline.display(), spec.stage);
        match spec.stage.as_str() {
            "generate" => {
                c.config = vec![scene_path.clone()];
                generate::run(&out, &c)?
            }
            "sinter" => sinter::run(&inp()?, &out, &c)?,
            "compact" => compact::run(&inp()?, &out, &c)?,
            "abrade" => {
                let stop = abrade::Stop {
                    steps: spec.steps,
                    until_time: spec.until_time,
                    until_detached: spec.until_detached,
                };
                abrade::run(&inp()?, &out, stop, &c)?
            }
            "analyze" => analyze::run(&inp()?, &out, json_path.as_deref(), &c)?,
            other => bail!(
                "{}: stage {k}: unknown stage {other:?} (expected generate, sinter, compact, abrade or analyze)",
                pipeline.display()
            ),
        }
    }
    if let Some(j) = last_json {
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&j)?)?;
        println!("summary ({}):", j.display());
        println!(
            "  joints per particle   {:.3}",
            v["joints_per_particle"].as_f64().unwrap_or(f64::NAN)
        );
        println!("  detached particles    {}", v["n_detached"]);
        println!("  broken joints         {}", v["n_broken"]);
        println!("  cracks (sub-surface)  {}", v["n_cracks"]);
        println!("  bulk density          {:.4}", v["bulk_density"].as_f64().unwrap_or(f64::NAN));
        println!(
            "  roughness thickness   {:.2}",
            v["roughness_thickness"].as_f64().unwrap_or(f64::NAN)
        );
        println!("  SSD thickness         {:.2}", v["ssd_thickness"].as_f64().unwrap_or(f64::NAN));
        println!("  decay length          {}", v["decay_length"]);
    }
    if !pl.check.is_empty() {
        let python = std::env::var("SSDEM_PYTHON").unwrap_or_else(|_| {
            if Path::new(".venv/bin/python").exists() {
                ".venv/bin/python".into()
            } else {
                "python3".into()
            }
        });
        let status = std::process::Command::new(&python)
            .arg(&pl.check)
            .args(&outputs)
            .status()
            .with_context(|| format!("cannot start the checker {python} {}", pl.check))?;
        if !status.success() {
            bail!("the snapshot checker {} failed on the outputs in {}", pl.check, dir.display());
        }
    }
    eprintln!("run: done in {:.1} s", started.elapsed().as_secs_f64());
    Ok(())
}
