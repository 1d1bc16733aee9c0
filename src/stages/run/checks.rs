//! The checks of a pipeline document made before any of its stages runs ([`super::run`]):
//! seeds, stages and the scene changes their `"set"`s make, each refused with the pipeline
//! file, the stage and what was expected named.

use super::Pipeline;
use crate::error::{bail, Result};
use std::path::{Path, PathBuf};

/// Refuses a seed listed twice: its samples would share one work directory, and the second
/// would only find the first's outputs up to date.
pub(super) fn check_seeds(pipeline: &Path, pl: &Pipeline) -> Result<()> {
    for (i, k) in pl.seeds.iter().enumerate() {
        if pl.seeds[..i].contains(k) {
            bail!(
                "{}: key \"seeds\": seed {k} is listed twice; expected each seed once",
                pipeline.display()
            );
        }
    }
    Ok(())
}

/// The stages a pipeline may name.
pub(super) const STAGES: [&str; 5] = ["generate", "sinter", "compact", "abrade", "analyze"];

/// Checks every stage before any runs, so that a mistake is reported at once and not when the
/// stage is reached, hours later, or never (a stage whose input failed is skipped): a known
/// stage name, an `"in"` for every stage but generate and none for it, only the fields the
/// stage uses, at most one analysis point (as the CLI), no output made twice; and a `"scene"`
/// only with a generate stage, the one stage that reads it (the others take the scene of
/// their input and the changes of their `"set"`).
pub(super) fn check_stages(pipeline: &Path, pl: &Pipeline) -> Result<()> {
    let mut errs: Vec<String> = Vec::new();
    for (k, s) in pl.stages.iter().enumerate() {
        let name = s.stage.as_str();
        let mut bad = |what: String| errs.push(format!("stage {k} ({name}): {what}"));
        if !STAGES.contains(&name) {
            bad(format!("unknown stage; expected one of {}", STAGES.join(", ")));
            continue;
        }
        match (name, &s.input) {
            ("generate", Some(_)) => bad("\"in\": generate makes a new sample and takes no input".into()),
            (n, None) if n != "generate" => bad("\"in\": missing; expected the input snapshot".into()),
            _ => {}
        }
        let given = [
            ("steps", s.steps.is_some()),
            ("until_time", s.until_time.is_some()),
            ("until_detached", s.until_detached.is_some()),
            ("until_abraded", s.until_abraded.is_some()),
            ("until_all", s.until_all),
            ("json", s.json.is_some()),
            ("at_detached", s.at_detached.is_some()),
            ("at_abraded", s.at_abraded.is_some()),
            ("at_time", s.at_time.is_some()),
        ];
        let allowed: &[&str] = match name {
            "abrade" => &["steps", "until_time", "until_detached", "until_abraded", "until_all"],
            "analyze" => &["json", "at_detached", "at_abraded", "at_time"],
            _ => &[],
        };
        for (field, _) in given.iter().filter(|(f, g)| *g && !allowed.contains(f)) {
            let expected = if allowed.is_empty() {
                "stage, in, out and set".to_string()
            } else {
                format!("stage, in, out, set, {}", allowed.join(", "))
            };
            bad(format!("\"{field}\": not a field of the {name} stage (its fields: {expected})"));
        }
        if given[6..].iter().filter(|(_, g)| *g).count() > 1 {
            bad("\"at_detached\", \"at_abraded\", \"at_time\": expected at most one analysis point".into());
        }
        // the values the command line refuses
        for (field, t) in [("until_time", s.until_time), ("at_time", s.at_time)] {
            if let Some(Err(e)) = t.map(crate::stages::abrasion_time) {
                bad(format!("\"{field}\": {e}"));
            }
        }
        for (field, n) in [("at_detached", s.at_detached), ("at_abraded", s.at_abraded)] {
            if let Some(Err(e)) = n.map(crate::stages::state_count) {
                bad(format!("\"{field}\": {e}"));
            }
        }
        // each sample's seed is the pipeline's to give
        if !pl.seeds.is_empty() && s.set.contains_key("seed") {
            bad("\"set\": seed: the pipeline's \"seeds\" give each sample its own; a stage's seed would make the samples alike".into());
        }
        if pl.stages[..k].iter().any(|e| e.out == s.out) {
            bad(format!("\"out\": {} is made by an earlier stage too", s.out));
        }
        // an input made by an earlier stage must hold a state this stage takes
        if let (Some(allowed), Some(up)) = (crate::stages::inputs_of(name), producer(pl, k)) {
            if let Some(state) = state_made(pl, up).filter(|st| !allowed.contains(st)) {
                bad(format!(
                    "\"in\": {} is made by stage {up} ({}), which holds the state of {} {state} output; {name} needs the output of {}",
                    pl.stages[up].out,
                    pl.stages[up].stage,
                    crate::stages::article(state),
                    allowed.join(" or ")
                ));
            }
        }
        // run writes the sample's scene there
        for (field, name) in [("out", Some(&s.out)), ("json", s.json.as_ref())] {
            if name.is_some_and(|n| n == "scene.json") {
                bad(format!(
                    "\"{field}\": scene.json is the file in which run keeps each sample's scene; choose another name"
                ));
            }
        }
        if let Some(j) = &s.json {
            if let Some(e) = pl.stages.iter().position(|e| &e.out == j) {
                bad(format!("\"json\": {j} is the \"out\" of stage {e}; expected a file of its own"));
            }
            if pl.stages[..k].iter().any(|e| e.json.as_ref() == Some(j)) {
                bad(format!("\"json\": {j} is written by an earlier stage too"));
            }
        }
    }
    if let Err(e) = crate::stages::thread_count(pl.threads) {
        errs.push(format!("key \"threads\": {e}"));
    }
    let scene_given = pl.scene.as_object().is_some_and(|o| !o.is_empty());
    if scene_given && !pl.stages.iter().any(|s| s.stage == "generate") {
        errs.push(
            "key \"scene\": only a generate stage reads the pipeline's scene, and this pipeline has none; give the changes in each stage's \"set\"".into(),
        );
    }
    if !errs.is_empty() {
        bail!("{}: {}", pipeline.display(), errs.join("; "));
    }
    Ok(())
}

/// Resolves, before any stage runs, the pipeline's `"scene"` and each stage's `"set"` on top
/// of the sets of the stages that made its input, as the stages will: an unknown key, a value
/// of the wrong type or out of range is reported at once, naming the pipeline and the stage,
/// and not when the stage is reached after the ones before it have run. (The sets of a
/// stage whose input no stage makes are checked for their keys and types only: the values
/// they meet are that file's, and so are the keys its stages have used up, which the stage
/// refuses to change when it is reached.) A stage's set of a key that the stages upstream
/// used up is refused here too ([`used_up_sets`]).
pub(super) fn check_scenes(pipeline: &Path, pl: &Pipeline) -> Result<()> {
    let mut doc = crate::scene::Scene::default().to_value();
    if pl.scene.is_object() {
        crate::scene::merge::merge_patch(&mut doc, &pl.scene);
    }
    let origin = format!("{}: key \"scene\"", pipeline.display());
    crate::scene::merge::resolve_named(Some(doc.clone()), &origin, &[], &[])?;
    let mut errs = Vec::new();
    for (k, s) in pl.stages.iter().enumerate() {
        // the sets of this stage and of the stages upstream of it, oldest first
        let chain = upstream(pl, k);
        let sets: Vec<String> = chain
            .iter()
            .flat_map(|&c| pl.stages[c].set.iter().map(|(key, v)| format!("{key}={v}")))
            .collect();
        // a chain that starts from a file no stage makes takes that file's scene, unknown
        // here: its sets are checked for their keys and types only
        let external = pl.stages[chain[0]].input.is_some();
        let checked = if external {
            let mut d = doc.clone();
            sets.iter().try_for_each(|set| {
                crate::scene::merge::apply_set(&mut d, set)?;
                crate::scene::merge::from_value(d.clone(), &format!("--set {set}")).map(drop)
            })
        } else {
            crate::scene::merge::resolve_named(Some(doc.clone()), &origin, &[], &sets).map(drop)
        };
        if let Err(e) = checked {
            errs.push(format!(
                "stage {k} ({}): \"set\": {}",
                s.stage,
                format!("{e:#}").replace("--set ", "")
            ));
        } else if !external {
            errs.extend(used_up_sets(pl, k, &doc, &origin, &sets));
        }
    }
    if !errs.is_empty() {
        bail!("{}: {}", pipeline.display(), errs.join("; "));
    }
    Ok(())
}

/// The keys that stage `k`'s own `"set"` changes although the stages that made its input used
/// them up (the stage refuses such a `--set`: [`crate::stages::load`]), given the pipeline's
/// scene `doc` and the sets of the chain up to and including `k`, `sets`.
fn used_up_sets(pl: &Pipeline, k: usize, doc: &serde_json::Value, origin: &str, sets: &[String]) -> Vec<String> {
    let stage = pl.stages[k].stage.as_str();
    let Some(parent) = producer(pl, k).and_then(|up| state_made(pl, up)) else {
        return Vec::new();
    };
    let keys = crate::stages::used_up::used_up_before(stage, parent);
    let own = pl.stages[k].set.len();
    let resolved = |sets: &[String]| crate::scene::merge::resolve_named(Some(doc.clone()), origin, &[], sets).map(|s| s.to_value());
    let (Ok(before), Ok(mut after)) = (resolved(&sets[..sets.len() - own]), resolved(sets)) else {
        return Vec::new();
    };
    crate::stages::used_up::keep_used_up(&before, &mut after, &keys)
        .into_iter()
        .map(|(key, was, asked)| {
            let by = crate::stages::used_up::used_by(&key).unwrap_or("an earlier stage");
            format!("stage {k} ({stage}): \"set\": {key} = {asked}: expected {was}, the value {by} used to make its input; set it on that stage instead")
        })
        .collect()
}

/// Stage `k` and the stages whose outputs it reads, directly or through others, oldest
/// first: each stage's `in` is the `out` of the nearest stage before it that writes it.
pub(super) fn upstream(pl: &Pipeline, k: usize) -> Vec<usize> {
    let mut chain = vec![k];
    let mut at = k;
    while let Some(up) = producer(pl, at) {
        chain.push(up);
        at = up;
    }
    chain.reverse();
    chain
}

/// The earlier stage that makes stage `k`'s input, if one does.
fn producer(pl: &Pipeline, k: usize) -> Option<usize> {
    let input = pl.stages[k].input.as_ref()?;
    pl.stages[..k].iter().rposition(|e| &e.out == input)
}

/// The stage whose state stage `k`'s output holds: its own, but for analyze, which keeps its
/// input's (`None` when that input comes from outside the pipeline or the stage is unknown).
fn state_made(pl: &Pipeline, k: usize) -> Option<&str> {
    let stage = pl.stages[k].stage.as_str();
    match stage {
        "analyze" => producer(pl, k).and_then(|up| state_made(pl, up)),
        _ if STAGES.contains(&stage) => Some(stage),
        _ => None,
    }
}

/// The pipeline's snapshot checker (`"check"`, a path relative to the current directory, as
/// `"workdir"` is), found before any stage runs, and the Python that runs it; `None` when the
/// pipeline names none. The Python is `$SSDEM_PYTHON`, or else the first `.venv/bin/python` in
/// the checker's directory or one above it (the one `scripts/setup.sh` makes), or else
/// `python3`.
pub(super) fn checker(pipeline: &Path, check: &str) -> Result<Option<(PathBuf, PathBuf)>> {
    if check.is_empty() {
        return Ok(None);
    }
    let script = PathBuf::from(check);
    if !script.is_file() {
        bail!(
            "{}: key \"check\": {check} not found from the current directory (paths in a pipeline are relative to it, as \"workdir\" is); run ssdem from the folder they are relative to (the repository root for pipelines/), or set \"check\": \"\"",
            pipeline.display()
        );
    }
    let python = match std::env::var_os("SSDEM_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => std::fs::canonicalize(&script)
            .ok()
            .and_then(|s| s.ancestors().skip(1).map(|d| d.join(".venv/bin/python")).find(|p| p.is_file()))
            .unwrap_or_else(|| PathBuf::from("python3")),
    };
    Ok(Some((python, script)))
}
