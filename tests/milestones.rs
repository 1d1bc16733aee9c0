//! `analyze --at-detached N` / `--at-abraded N` / `--at-time T` (issue 8): the milestone
//! `abrade` keeps is the exact state where the run first reached the point, so analysing it
//! equals analysing a run stopped there; milestones survive continuation; `--until-all` waits for every condition;
//! a pipeline with `seeds` runs each sample in its own directory.

mod common;
use common::cli::*;

fn summary(path: &std::path::Path) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("at");
    v
}

/// `analyze IN -o NAME.h5 --json NAME.json EXTRA...` in `d`; returns the output.
fn analyze_at(d: &std::path::Path, input: &str, name: &str, extra: &[&str]) -> String {
    let (out, json) = (at(d, &format!("{name}.h5")), at(d, &format!("{name}.json")));
    ssdem(&[&["analyze", &at(d, input), "-o", &out, "--json", &json][..], extra].concat())
}

/// A summary's `at`: whether the state is exact, and where it came from.
fn at_source(z: &serde_json::Value) -> (Option<bool>, Option<&str>) {
    (z["at"]["exact"].as_bool(), z["at"]["source"].as_str())
}

#[test]
fn a_milestone_is_the_state_where_the_run_first_reached_it() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    let ms = ["--set", "output.milestones_detached=[5]", "--set", "output.milestones_time=[200]"];
    // run A stops at N_d = 5 (about t = 1750); run B goes on to t = 2500 and N_d = 5, in
    // two commands
    ssdem(
        &[
            &["abrade", &c, "-o", &at(d, "a.h5"), "--until-detached", "5", "--quiet"][..],
            &ms[..],
        ]
        .concat(),
    );
    let long = ["--until-detached", "5", "--until-time", "2500", "--until-all", "--quiet"];
    ssdem(
        &[
            &["abrade", &c, "-o", &at(d, "b1.h5"), "--steps", "3000"][..],
            &ms[..],
            &["--quiet"][..],
        ]
        .concat(),
    );
    ssdem(&[&["abrade", &at(d, "b1.h5"), "-o", &at(d, "b.h5")][..], &long[..]].concat());
    // a milestone added on a continuation whose input had passed it already is not recorded
    // at the continuation's first step: analyze takes the nearest frame, and says so
    let b1 = ssdem::io::read(&d.join("b1.h5")).unwrap();
    assert!(b1.sys.abrasion_time() > 100.0, "{}", b1.sys.abrasion_time());
    let err = ssdem(&[
        "abrade",
        &at(d, "b1.h5"),
        "-o",
        &at(d, "late.h5"),
        "--steps",
        "10",
        "--set",
        "output.milestones_time=[100, 200]",
        "--quiet",
    ]);
    assert!(err.contains("holds no milestone time_100, which its abrasion had passed"), "{err}");
    let late = ssdem::io::read(&d.join("late.h5")).unwrap();
    assert!(late.sys.milestones.get(ssdem::model::Mark::Time(100.0)).is_none());
    assert!(late.sys.milestones.get(ssdem::model::Mark::Time(200.0)).is_some());
    analyze_at(d, "late.h5", "zl", &["--at-time", "100"]);
    let zl: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("zl.json")).unwrap()).unwrap();
    assert_eq!(at_source(&zl), (Some(false), Some("frame")), "{zl}");
    // its tool travel is the frame's, not the final state's
    let frame_step = zl["at"]["step"].as_i64().unwrap();
    let travel = late.scene.abrade.velocity * (frame_step - late.sys.abrade_start.0) as f64 * late.scene.integration.dt;
    let got = zl["tool_travel"].as_f64().unwrap();
    assert!(
        (got - travel).abs() <= 1e-9 * travel && got < late.sys.walls.tool_x,
        "{got} against {travel}"
    );
    // with no frame after the mark (none at all here), the state taken is the final one, and
    // the summary's `at` says so: the analysis is the final state's
    ssdem(&[
        "abrade",
        &c,
        "-o",
        &at(d, "nf.h5"),
        "--steps",
        "400",
        "--set",
        "output.frame_every=0",
        "--quiet",
    ]);
    let warned = analyze_at(d, "nf.h5", "znf", &["--at-time", "1"]);
    assert!(warned.contains("no frame follows it: the state taken is the final one"), "{warned}");
    analyze_at(d, "nf.h5", "znf0", &[]);
    let znf: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("znf.json")).unwrap()).unwrap();
    let nf = ssdem::io::read(&d.join("nf.h5")).unwrap();
    assert_eq!(
        (at_source(&znf), znf["at"]["step"].as_i64()),
        ((Some(false), Some("final_state")), Some(nf.sys.step)),
        "{znf}"
    );
    assert_eq!(summary(&d.join("znf.json")), summary(&d.join("znf0.json")));
    ssdem(&[&["abrade", &c, "-o", &at(d, "u.h5")][..], &ms[..], &long[..]].concat());
    assert_same_state(&d.join("b.h5"), &d.join("u.h5"));
    let b = ssdem::io::read(&d.join("b.h5")).unwrap();
    assert!(
        b.sys.abrasion_time() >= 2499.9 && b.sys.abrasion_time() < 2500.1,
        "{}",
        b.sys.abrasion_time()
    );
    let a = ssdem::io::read(&d.join("a.h5")).unwrap();
    let m = b.sys.milestones.get(ssdem::model::Mark::Detached(5)).expect("milestone detached_5");
    assert_eq!(m.step, a.sys.step, "the milestone is at the step where run A stopped");
    analyze_at(d, "a.h5", "za", &[]);
    analyze_at(d, "b.h5", "zb", &["--at-detached", "5"]);
    assert_eq!(summary(&d.join("za.json")), summary(&d.join("zb.json")));
    // --at-time: the same as a run stopped by --until-time
    ssdem(&[&["abrade", &c, "-o", &at(d, "t.h5"), "--until-time", "200", "--quiet"][..], &ms[..]].concat());
    analyze_at(d, "t.h5", "zt", &[]);
    analyze_at(d, "b.h5", "zu", &["--at-time", "200"]);
    assert_eq!(summary(&d.join("zt.json")), summary(&d.join("zu.json")));
    // the h5py checker knows the milestones and refuses a broken one
    let ok = script("check_snapshot.py", &[&at(d, "b.h5")]);
    assert!(ok.starts_with("OK"), "{ok}");
    let bad = d.join("bad.h5");
    std::fs::copy(d.join("b.h5"), &bad).unwrap();
    {
        let _no_spawn = files();
        let f = hdf5::File::open_rw(&bad).unwrap();
        let ds = f.dataset("/ssdem/milestones/kind").unwrap();
        let mut k: Vec<u8> = ds.read_raw().unwrap();
        k[0] = 3;
        ds.write_raw(&k).unwrap();
    }
    let out = run(std::process::Command::new(python())
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/check_snapshot.py"))
        .arg(&bad));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success() && text.contains("/ssdem/milestones/kind"), "{text}");
    // `value` is a count or a time by kind: its units are named per kind, and the checker
    // refuses a file without them
    let no_units = d.join("no_units.h5");
    std::fs::copy(d.join("b.h5"), &no_units).unwrap();
    {
        let _no_spawn = files();
        let f = hdf5::File::open_rw(&no_units).unwrap();
        let ds = f.dataset("/ssdem/milestones/value").unwrap();
        let units: Vec<hdf5::types::VarLenUnicode> = ds.attr("unit_by_kind").unwrap().read_raw().unwrap();
        let units: Vec<&str> = units.iter().map(|u| u.as_str()).collect();
        assert_eq!(units, ["1", "T", "1"]);
        ds.delete_attr("unit_by_kind").unwrap();
    }
    let out = run(std::process::Command::new(python())
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/check_snapshot.py"))
        .arg(&no_units));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        !out.status.success() && text.contains("/ssdem/milestones/value: attribute unit_by_kind"),
        "{text}"
    );
    // a point never reached is a clear error; one without a milestone falls back to a frame
    let err = ssdem_fails(&["analyze", &at(d, "b.h5"), "-o", &at(d, "zx.h5"), "--at-detached", "100000"]);
    assert!(err.contains("never reached detached_100000"), "{err}");
    let warn = analyze_at(d, "b.h5", "zf", &["--at-time", "700"]);
    assert!(warn.contains("holds no milestone time_700"), "{warn}");
    let f: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("zf.json")).unwrap()).unwrap();
    assert_eq!(f["at"]["exact"], false);
    assert!(f["abrasion_time"].as_f64().unwrap() >= 699.9, "{}", f["abrasion_time"]);
}

/// N_d − N_d0 counts only what the abrasion detached: the tiny body has a sphere that never
/// bonded (N_d0 = 1), so `abraded_3` is N_d = 4, one sphere after `detached_3`.
#[test]
fn an_abraded_milestone_counts_from_the_detached_at_the_start() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    let ms = ["--set", "output.milestones_abraded=[3]", "--set", "output.milestones_detached=[3]"];
    ssdem(
        &[
            &["abrade", &c, "-o", &at(d, "a.h5"), "--until-abraded", "3", "--quiet"][..],
            &ms[..],
        ]
        .concat(),
    );
    // B: 2,000 steps, then continued from its snapshot until the abrasion detached 5
    ssdem(&[&["abrade", &c, "-o", &at(d, "b1.h5"), "--steps", "2000", "--quiet"][..], &ms[..]].concat());
    ssdem(&["abrade", &at(d, "b1.h5"), "-o", &at(d, "b.h5"), "--until-abraded", "5", "--quiet"]);
    let a = ssdem::io::read(&d.join("a.h5")).unwrap();
    let b = ssdem::io::read(&d.join("b.h5")).unwrap();
    let nd0 = a.sys.abrade_start_detached;
    assert_eq!(nd0, 1, "the tiny body starts with one loose sphere");
    assert_eq!(b.sys.abrade_start_detached, nd0, "N_d0 survives a continuation");
    let m = b.sys.milestones.get(ssdem::model::Mark::Abraded(3)).expect("milestone abraded_3");
    assert_eq!(m.step, a.sys.step, "the milestone is at the step where run A stopped");
    assert_eq!(m.n_detached, 4);
    let early = b.sys.milestones.get(ssdem::model::Mark::Detached(3)).expect("milestone detached_3");
    assert!(early.step < m.step && early.n_detached == 3, "{} {}", early.step, m.step);
    analyze_at(d, "a.h5", "za", &[]);
    analyze_at(d, "b.h5", "zb", &["--at-abraded", "3"]);
    let (za, zb) = (summary(&d.join("za.json")), summary(&d.join("zb.json")));
    assert_eq!(za, zb);
    assert_eq!((za["n_detached"].as_u64(), za["n_abraded"].as_u64()), (Some(4), Some(3)));
    assert_eq!(za["n_detached_at_abrade_start"], 1);
    let ok = script("check_snapshot.py", &[&at(d, "b.h5")]);
    assert!(ok.starts_with("OK"), "{ok}");
    let shown = ssdem(&["inspect", &at(d, "b.h5")]);
    assert!(shown.contains("N_d0 = 1 detached") && shown.contains("abraded_3 (step"), "{shown}");
    let err = ssdem_fails(&["analyze", &at(d, "b.h5"), "-o", &at(d, "zx.h5"), "--at-abraded", "100000"]);
    assert!(err.contains("never reached abraded_100000"), "{err}");
}

#[test]
fn a_pipeline_with_seeds_runs_each_sample_in_its_directory() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/tiny.json")).unwrap()).unwrap();
    let pipeline = serde_json::json!({
        "seeds": [1, 2],
        "scene": scene,
        "stages": [
            {"stage": "generate", "out": "g.h5"},
            {"stage": "sinter", "in": "g.h5", "out": "s.h5"},
            {"stage": "compact", "in": "s.h5", "out": "case/c.h5"},
            {"stage": "abrade", "in": "case/c.h5", "out": "case/a.h5", "until_time": 50.0, "until_detached": 1, "until_all": true},
            {"stage": "analyze", "in": "case/a.h5", "out": "case/z.h5", "at_time": 50.0, "json": "case/z.json"}
        ]
    });
    let p = d.join("p.json");
    std::fs::write(&p, pipeline.to_string()).unwrap();
    // a failing stage (a point never reached) stops only what depends on it
    let mut failing = pipeline.clone();
    let stages = failing["stages"].as_array_mut().unwrap();
    stages.insert(
        4,
        serde_json::json!({"stage": "analyze", "in": "case/a.h5", "out": "case/bad.h5", "at_detached": 100000}),
    );
    stages.insert(
        5,
        serde_json::json!({"stage": "analyze", "in": "case/bad.h5", "out": "case/worse.h5"}),
    );
    let pf = d.join("failing.json");
    std::fs::write(&pf, failing.to_string()).unwrap();
    let w = at(d, "w");
    let err = ssdem_fails(&["run", &pf.display().to_string(), "--workdir", &w, "--jobs", "2", "--quiet"]);
    assert_eq!(
        err.matches("never reached detached_100000").count(),
        4,
        "both seeds, reported and summarised:\n{err}"
    );
    assert!(err.contains("worse.h5 skipped: its input"), "{err}");
    for k in [1, 2] {
        assert!(d.join(format!("w/seed{k}/case/z.json")).exists(), "the independent stage ran");
    }
    ssdem(&["run", &p.display().to_string(), "--workdir", &w, "--jobs", "2", "--quiet"]);
    let g1 = ssdem::io::read(&d.join("w/seed1/g.h5")).unwrap();
    let g2 = ssdem::io::read(&d.join("w/seed2/g.h5")).unwrap();
    assert_eq!((g1.scene.seed, g2.scene.seed), (1, 2));
    assert_ne!(g1.sys.particles.pos, g2.sys.particles.pos, "independent samples");
    for k in [1, 2] {
        let z: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(format!("w/seed{k}/case/z.json"))).unwrap()).unwrap();
        assert_eq!(z["at"]["point"], "time_50");
    }
    let again = ssdem(&["run", &p.display().to_string(), "--workdir", &w, "--seed", "2", "--quiet"]);
    assert_eq!(again.matches("is up to date").count(), 5, "{again}");
    let err = ssdem_fails(&["run", &p.display().to_string(), "--workdir", &w, "--seed", "3"]);
    assert!(err.contains("--seed 3: expected one of the pipeline's seeds [1, 2]"), "{err}");
}

#[test]
fn a_blow_up_in_a_pipeline_is_recorded_and_not_retried() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/tiny.json")).unwrap()).unwrap();
    let pipeline = serde_json::json!({
        "scene": scene,
        "stages": [
            {"stage": "generate", "out": "g.h5"},
            {"stage": "sinter", "in": "g.h5", "out": "s.h5"},
            {"stage": "compact", "in": "s.h5", "out": "c.h5"},
            {"stage": "abrade", "in": "c.h5", "out": "a.h5", "steps": 2000, "set": {"integration.dt": 3.0}},
            {"stage": "abrade", "in": "c.h5", "out": "b.h5", "steps": 200}
        ]
    });
    let p = d.join("p.json");
    std::fs::write(&p, pipeline.to_string()).unwrap();
    let w = at(d, "w");
    // --force: dt = 3 is far beyond the stability limit, which run refuses without it
    let args = ["run", &p.display().to_string(), "--workdir", &w, "--quiet", "--force"];
    let first = ssdem_fails(&args);
    assert!(first.contains("numerical blow-up"), "{first}");
    assert!(d.join("w/a.failed.json").exists() && d.join("w/b.h5").exists(), "{first}");
    let again = ssdem_fails(&args);
    assert!(again.contains("failed before with the same inputs, not retried"), "{again}");
    assert_eq!(again.matches("is up to date").count(), 4, "{again}");
}

/// Without `--steps`, `abrade.steps` caps a run that stops on `--until-*`: an unreachable
/// target stops there, with a warning naming the cap and the target.
#[test]
fn an_unreachable_target_stops_at_the_step_cap_or_at_steps_and_says_so() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    let a = at(d, "a.h5");
    let out = ssdem(&[
        "abrade",
        &c,
        "-o",
        &a,
        "--until-detached",
        "1000000",
        "--set",
        "abrade.steps=40",
        "--quiet",
    ]);
    assert!(
        out.contains("stopped at the step cap abrade.steps = 40 before N_d = 1000000"),
        "{out}"
    );
    let start = ssdem::io::read(&d.join("a.h5")).unwrap().sys;
    assert_eq!(start.step - start.abrade_start.0, 40);
    // a target met before the cap: no warning
    let out = ssdem(&["abrade", &a, "-o", &at(d, "b.h5"), "--until-time", "6", "--quiet"]);
    assert!(!out.contains("step cap") && !out.contains("warning"), "{out}");
    // one the input had met already: no step, and said so, but no cap
    let out = ssdem(&["abrade", &a, "-o", &at(d, "b1.h5"), "--until-time", "1", "--quiet"]);
    assert!(
        !out.contains("step cap") && out.contains("had reached abrasion time 1 already"),
        "{out}"
    );
    // --steps caps a target too, and says so
    let out = ssdem(&[
        "abrade",
        &a,
        "-o",
        &at(d, "w1.h5"),
        "--until-detached",
        "1000000",
        "--steps",
        "30",
        "--quiet",
    ]);
    assert!(out.contains("warning: abrade: stopped at --steps 30 before N_d = 1000000"), "{out}");
    let out = ssdem(&["abrade", &a, "-o", &at(d, "w2.h5"), "--steps", "30", "--quiet"]);
    assert!(!out.contains("warning"), "--steps alone is the target: {out}");
}
