//! End to end: the quick pipeline through all five stages with the h5py checker on every
//! output and the main job's figures, its up-to-date skipping, snapshot round trips and clear
//! errors for bad input.

mod common;
use common::cli::*;

#[test]
fn quick_pipeline_runs_checks_and_skips_when_up_to_date() {
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("quick");
    let pipeline = concat!(env!("CARGO_MANIFEST_DIR"), "/pipelines/quick.json");
    std::env::set_current_dir(env!("CARGO_MANIFEST_DIR")).unwrap();
    // SAFETY of the environment: the checker is found through SSDEM_PYTHON
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ssdem"))
        .args(["run", pipeline, "--workdir", &work.display().to_string(), "--quiet"])
        .env("SSDEM_PYTHON", python())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "quick pipeline failed:\n{text}");
    for stage in ["generate", "sinter", "compact", "abrade", "analyze"] {
        assert!(
            text.contains(&format!("OK {}", work.join(format!("{stage}.h5")).display())),
            "checker did not pass {stage}:\n{text}"
        );
    }
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(work.join("summary.json")).unwrap()).unwrap();
    for key in [
        "step",
        "time",
        "n_detached",
        "n_broken",
        "joints_per_particle",
        "bulk_density",
        "roughness_thickness",
        "ssd_thickness",
        "decay_length",
        "decay_fit_r2",
        "decay_length_ml",
        "ssd_decay_length",
        "ssd_decay_fit_r2",
        "ssd_decay_length_ml",
        "ssd_depth_p90",
        "mean_surface",
        "crack_depth_p90",
    ] {
        // a number, finite (a NaN would be written as null)
        let v = summary.get(key).and_then(|v| v.as_f64());
        assert!(v.is_some_and(f64::is_finite), "summary's {key}: {:?}", summary.get(key));
    }
    let num = |key: &str| summary[key].as_f64().unwrap();
    assert!(num("n_detached") >= 150.0, "abraded until 150 detached: {}", num("n_detached"));
    assert!(num("time") > 0.0 && num("step") > 0.0);
    // (the roughness may be 0: the bins below the bulk reach 90 % of its density at once)
    assert!((0.0..40.0).contains(&num("roughness_thickness")), "{}", num("roughness_thickness"));
    for key in [
        "ssd_thickness",
        "decay_length",
        "decay_length_ml",
        "ssd_decay_length",
        "ssd_decay_length_ml",
        "crack_depth_p90",
    ] {
        assert!(
            num(key) > 0.0 && num(key) < 40.0,
            "{key}: {} (the body is about 16 thick)",
            num(key)
        );
    }
    for key in ["decay_fit_r2", "ssd_decay_fit_r2"] {
        assert!((0.0..=1.0).contains(&num(key)), "{key} {}", num(key));
    }
    // the profiles: one value per bin of depth, the depths rising by the bin (1 R)
    let profile = |key: &str| -> Vec<f64> {
        let a = summary["profiles"][key].as_array().unwrap_or_else(|| panic!("profiles lack {key}"));
        a.iter()
            .map(|v| v.as_f64().unwrap_or_else(|| panic!("profiles' {key}: {v}")))
            .collect()
    };
    let h = profile("h");
    assert!(h.len() >= 10 && h.windows(2).all(|w| (w[1] - w[0] - 1.0).abs() < 1e-9), "h {h:?}");
    for key in ["particle_density", "broken_density"] {
        let p = profile(key);
        assert_eq!(p.len(), h.len(), "{key} has one value per bin");
        assert!(p.iter().all(|&x| x.is_finite() && x >= 0.0), "{key} {p:?}");
        assert!(p.iter().any(|&x| x > 0.0), "{key} {p:?}");
    }
    let jpp = summary["joints_per_particle"].as_f64().unwrap();
    assert!((4.5..7.0).contains(&jpp), "joints per particle {jpp}");
    assert!(summary["n_broken"].as_u64().unwrap() > 0, "joints must break in the quick pipeline");
    let bulk = summary["bulk_density"].as_f64().unwrap();
    assert!((0.12..0.18).contains(&bulk), "bulk density {bulk}");
    // the Gibbs surface lies in the rough layer, a sphere or a few above the lowest centre
    let h_s = summary["mean_surface"].as_f64().unwrap();
    assert!((0.0..6.0).contains(&h_s), "mean surface {h_s}");
    // a second run does nothing
    let again = ssdem(&["run", pipeline, "--workdir", &work.display().to_string(), "--quiet"]);
    assert_eq!(again.matches("is up to date").count(), 5, "{again}");
    // a summary another command wrote over is not the analysis': the analysis is redone
    let own = std::fs::read_to_string(work.join("summary.json")).unwrap();
    std::fs::write(work.join("summary.json"), "{\"x\": 1}\n").unwrap();
    let again = ssdem(&["run", pipeline, "--workdir", &work.display().to_string(), "--quiet"]);
    assert_eq!(again.matches("is up to date").count(), 4, "{again}");
    assert_eq!(std::fs::read_to_string(work.join("summary.json")).unwrap(), own);
    // the main job's last step (scripts/quick.sh): the three figures and the text summary
    let drawn = script("plot_run.py", &[&work.display().to_string()]);
    for png in ["damage_vs_time.png", "broken_vs_detached.png", "profiles.png"] {
        assert!(drawn.contains(png), "{drawn}");
        assert!(work.join(png).metadata().unwrap().len() > 10_000, "{png} is too small");
    }
    for line in ["N_d (detached)  ", "mean surface    ", "crack depth p90 ", "decay length ML "] {
        assert!(drawn.contains(line), "no {line:?} in:\n{drawn}");
    }
}

#[test]
fn snapshot_round_trip_is_exact() {
    let (dir, c) = tiny_chain();
    let a = ssdem::io::read(&c).unwrap();
    let copy = dir.path().join("copy.h5");
    {
        let _no_spawn = files();
        ssdem::io::write(&copy, &a).unwrap();
    }
    let b = ssdem::io::read(&copy).unwrap();
    assert_same_state(&c, &copy);
    assert_eq!(a.sys.joints.anchor_i, b.sys.joints.anchor_i);
    assert_eq!(a.sys.joints.rest_length, b.sys.joints.rest_length);
    assert_eq!(a.sys.series, b.sys.series);
    assert_eq!(a.scene, b.scene);
    assert_eq!(a.provenance, b.provenance);
    assert_eq!(a.sys.walls, b.sys.walls);
    assert_eq!(a.sys.particles.grain, b.sys.particles.grain);
    // the checker passes on every stage of the tiny chain
    let files: Vec<String> = ["g.h5", "s.h5", "c.h5", "copy.h5"].iter().map(|f| at(dir.path(), f)).collect();
    let st = std::process::Command::new(python())
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/check_snapshot.py"))
        .args(&files)
        .status()
        .unwrap();
    assert!(st.success());
    // and fails each of these damaged copies, naming the damage
    let damage = r#"
import shutil, sys, h5py
src, d = sys.argv[1], sys.argv[2]
def copy(name, edit):
    p = f"{d}/{name}.h5"; shutil.copy(src, p)
    with h5py.File(p, "r+") as f: edit(f)
def setv(path, k, x):
    def edit(f):
        a = f[path][...]; a[k] = x; f[path][...] = a
    return edit
copy("unit", lambda f: f["ssdem/state/velocity"].attrs.__setitem__("unit", "R"))
copy("nounit", lambda f: f["particles/all/box/edges/value"].attrs.__delitem__("unit"))
copy("boxtime", setv("particles/all/box/edges/time", 0, -3.0))
copy("framestatus", setv("particles/all/status/value", (0, 0), 7))
copy("mass", setv("particles/all/mass", 0, 5.0))
def as_analyze(f):
    f["ssdem"].attrs["stage"] = "analyze"; f["ssdem/provenance"].attrs["stage"] = "analyze"
copy("noanalysis", as_analyze)
"#;
    let d = dir.path();
    let made = std::process::Command::new(python())
        .args(["-c", damage, &c.display().to_string(), &d.display().to_string()])
        .status()
        .unwrap();
    assert!(made.success());
    for (name, want) in [
        ("unit", "/ssdem/state/velocity: attribute unit = 'R', expected 'R/T'"),
        ("nounit", "/particles/all/box/edges/value: attribute unit missing"),
        ("boxtime", "/particles/all/box/edges/time: 1 times not >= 0"),
        ("framestatus", "/particles/all/status/value: 1 frames with statuses not in {0,1,2}"),
        ("mass", "/particles/all/mass: 1 masses not R^3"),
        ("noanalysis", "/ssdem/analysis: missing (an analyze output holds its analysis)"),
    ] {
        let out = std::process::Command::new(python())
            .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/check_snapshot.py"))
            .arg(d.join(format!("{name}.h5")))
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(!out.status.success() && text.contains(want), "{name}: {text}");
    }
}

#[test]
fn bad_input_gets_a_clear_error_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bad = d.join("bad.json");
    std::fs::write(&bad, "{\"contact\": {\"dampin\": 0.3}}").unwrap();
    let e = ssdem_fails(&["generate", "--config", &bad.display().to_string(), "-o", &at(d, "x.h5")]);
    assert!(e.contains("dampin") && e.contains("bad.json"), "{e}");
    std::fs::write(&bad, "{\"contact\": {\"damping\": 1.5}}").unwrap();
    let e = ssdem_fails(&["generate", "--config", &bad.display().to_string(), "-o", &at(d, "x.h5")]);
    assert!(e.contains("contact.damping"), "{e}");
    std::fs::write(&bad, "{not json").unwrap();
    let e = ssdem_fails(&["generate", "--config", &bad.display().to_string(), "-o", &at(d, "x.h5")]);
    assert!(e.contains("malformed JSON"), "{e}");
    // a key written twice is refused, not silently the last of the two
    std::fs::write(&bad, "{\"integration\": {\"dt\": 0.1,\n \"dt\": 0.5}}").unwrap();
    let e = ssdem_fails(&["generate", "--config", &bad.display().to_string(), "-o", &at(d, "x.h5")]);
    assert!(
        e.contains("bad.json") && e.contains("\"integration.dt\" appears twice") && e.contains("line 2"),
        "{e}"
    );
    for (set, key) in [
        ("integration.dt=-1", "integration.dt"),
        ("integration.dt=0", "integration.dt"),
        ("silica.radius_std=-0.1", "silica.radius_std"),
        (
            "silica.radius_clip=10",
            "silica.radius_clip = 10 (radius_std 0.1: smallest radius 0)",
        ),
        ("contact.damping=1", "contact.damping"),
        ("contact.damping=-0.2", "contact.damping"),
        ("silica.packing=0.8", "silica.packing"),
        ("silica.packing=0", "silica.packing"),
        ("abrade.pressure=-1e-6", "abrade.pressure"),
        ("abrasive.grains=500", "abrasive.grains"),
        ("integration.dt=\"fast\"", "integration.dt"),
        ("abrade.recirculate=3", "abrade.recirculate"),
        ("abrade.presure=1e-6", "presure"),
        ("compact.wall_drag=-1", "compact.wall_drag"),
        ("seed.x=1", "--set seed.x: seed is a value, not a section"),
        (
            "integration.dt=\"fast\"",
            "--set integration.dt=\"fast\": key \"integration.dt\": invalid type",
        ),
        ("compact.approach_speed=-0.1", "compact.approach_speed"),
        ("analyze.bin=1e-300", "analyze.bin = 1e-300: expected a bin width >= 0.001"),
        ("units.packing=0", "units.packing"),
        (
            "silica.thickness=0.5",
            "silica.thickness = 0.5: expected at least the largest silica sphere's diameter",
        ),
        ("output.milestones_detached=[100,50,50]", "expected distinct counts"),
        ("output.milestones_time=[10,10]", "expected distinct abrasion times"),
    ] {
        let e = ssdem_fails(&["generate", "-o", &at(d, "x.h5"), "--set", set]);
        assert!(e.contains(key) && e.lines().count() == 1, "--set {set}: {e}");
    }
    let e = ssdem_fails(&["generate", "-o", &at(d, "no/such/dir/x.h5")]);
    assert!(e.contains("does not exist"), "{e}");
    std::fs::create_dir(d.join("adir")).unwrap();
    let e = ssdem_fails(&["generate", "-o", &at(d, "adir"), "--force"]);
    assert!(e.contains("adir: is a directory; expected the name of a file"), "{e}");
    // a scene document given to `run`: named as such, with the command that takes it
    let scene = at(d, "scene.json");
    std::fs::write(&scene, "{\"seed\": 3}").unwrap();
    let e = ssdem_fails(&["run", &scene]);
    assert!(e.contains("no \"stages\": not a pipeline") && e.contains("--config"), "{e}");
    // thread counts far beyond the cores are refused, not started
    let e = ssdem_fails(&["generate", "-o", &at(d, "x.h5"), "--threads", "100000"]);
    assert!(e.contains("'--threads <N>': expected 0 (all cores) to"), "{e}");
    // a negative number is no option's value; clap's tip to pass it after "--" is left out
    let e = ssdem_fails(&["generate", "-o", &at(d, "x.h5"), "--threads", "-5"]);
    assert!(
        e.contains("no ssdem option takes a negative number") && !e.contains("'-- -5'"),
        "{e}"
    );
    // a LAMMPS import needs a body: a file with no silica (or no LAMMPS data at all) is refused
    std::fs::write(d.join("w.data"), "garbage\n").unwrap();
    let e = ssdem_fails(&["import", "lammps", &at(d, "w.data"), "-o", &at(d, "w.h5")]);
    assert!(e.contains("w.data: no silica") && e.contains("is it a LAMMPS data file?"), "{e}");
    let e = ssdem_fails(&["sinter", &bad.display().to_string(), "-o", &at(d, "y.h5")]);
    assert!(e.contains("not a readable HDF5"), "{e}");
    assert!(!d.join("x.h5").exists() && !d.join("y.h5").exists());
    // stage order
    ssdem(&[
        "generate",
        "-o",
        &at(d, "g.h5"),
        "--set",
        "domain.lx=12",
        "--set",
        "domain.ly=12",
        "--set",
        "silica.thickness=4",
        "--set",
        "abrasive.grains=1",
    ]);
    let e = ssdem_fails(&["abrade", &at(d, "g.h5"), "-o", &at(d, "a.h5")]);
    assert!(e.contains("abrade needs the output of compact or abrade"), "{e}");
    // no clobbering
    let e = ssdem_fails(&["generate", "-o", &at(d, "g.h5")]);
    assert!(e.contains("--force"), "{e}");
    // no temporary files left behind
    let leftovers: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

/// A pipeline that names a key twice, in its scene or in a stage, is refused before any
/// stage runs: JSON would keep the last value silently.
#[test]
fn a_pipeline_with_a_repeated_key_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pipeline = d.join("twice.json");
    for (text, path) in [
        (
            r#"{"scene": {"domain": {"lx": 16.0, "lx": 24.0}}, "stages": [{"stage": "generate", "out": "g.h5"}]}"#,
            "scene.domain.lx",
        ),
        (
            r#"{"stages": [{"stage": "generate", "out": "g.h5", "out": "h.h5"}]}"#,
            "stages[0].out",
        ),
    ] {
        std::fs::write(&pipeline, text).unwrap();
        let work = d.join("w");
        let e = ssdem_fails(&[
            "run",
            &pipeline.display().to_string(),
            "--workdir",
            &work.display().to_string(),
            "--quiet",
        ]);
        assert!(
            e.contains("twice.json") && e.contains(&format!("key {path:?} appears twice")),
            "{e}"
        );
        assert!(!work.exists(), "nothing is written for a refused pipeline");
    }
}

#[test]
fn sigterm_stops_the_whole_run_and_a_rerun_goes_on() {
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pipeline = d.join("two.json");
    std::fs::write(
        &pipeline,
        r#"{"seeds": [1, 2], "scene": {"domain": {"lx": 16.0, "ly": 16.0}, "silica": {"thickness": 10.0}, "abrasive": {"grains": 2}},
            "stages": [{"stage": "generate", "out": "g.h5"}, {"stage": "sinter", "in": "g.h5", "out": "s.h5"}]}"#,
    )
    .unwrap();
    let work = d.join("w");
    let args = [
        "run",
        &pipeline.display().to_string(),
        "--workdir",
        &work.display().to_string(),
        "--quiet",
        "--threads",
        "1",
    ]
    .map(String::from);
    let mut child = Command::new(env!("CARGO_BIN_EXE_ssdem"))
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // stop the run in the first sample's sintering
    let start = std::time::Instant::now();
    while !work.join("seed1/g.h5").exists() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended before its first stage did");
        assert!(start.elapsed().as_secs() < 60, "the first sample never started");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    // into the sintering (10 s), past the set-up of its signal handlers
    std::thread::sleep(std::time::Duration::from_millis(500));
    Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    let res = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success(), "an interrupted run exits non-zero:\n{err}");
    assert!(err.contains("interrupted"), "{err}");
    assert!(work.join("seed1/s.ckpt.h5").exists(), "the stage stopped at a checkpoint:\n{err}");
    assert!(
        !work.join("seed2").join("g.h5").exists(),
        "the second sample started after SIGTERM:\n{err}"
    );
    // the same command again finishes both samples
    let again = ssdem(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(work.join("seed1/s.h5").exists() && work.join("seed2/s.h5").exists(), "{again}");
}

/// `ssdem run` replaces a stage's out-of-date output, but a time step beyond the stability
/// limit is still refused, with the numbers, unless `ssdem run --force`.
#[test]
fn run_refuses_an_unstable_time_step_unless_forced() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let pipeline = d.join("unstable.json");
    let doc = serde_json::json!({
        "scene": {"seed": 3, "domain": {"lx": 12.0, "ly": 12.0}, "silica": {"thickness": 4.0},
                  "abrasive": {"grains": 1}, "integration": {"dt": 0.9}},
        "stages": [
            {"stage": "generate", "out": "generate.h5"},
            {"stage": "sinter", "in": "generate.h5", "out": "sinter.h5"}
        ]
    });
    std::fs::write(&pipeline, doc.to_string()).unwrap();
    let args = ["run", &pipeline.display().to_string(), "--workdir", &at(d, "w"), "--quiet"];
    let e = ssdem_fails(&args);
    assert!(e.contains("integration.dt = 0.9 exceeds the stability limit"), "{e}");
    assert!(!d.join("w/sinter.h5").exists());
    // forced, it steps (here until the blow-up check stops it, with the same numbers); run
    // takes the common options --resume and --checkpoint-every too
    let forced: Vec<&str> = args
        .iter()
        .copied()
        .chain(["--force", "--resume", "--checkpoint-every", "1000"])
        .collect();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_ssdem"))
        .args(&forced)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("exceeds the stability limit 0.136; running anyway"), "{err}");
    // at 6.6 times the limit it blows up, on any thread count (the same bits), and leaves
    // the diagnostic snapshot
    assert!(!out.status.success() && err.contains("numerical blow-up"), "{err}");
    assert!(d.join("w/sinter.blowup.h5").exists(), "{err}");
}

/// A sintering stopped by `sinter.max_steps` while the ceiling still comes down ends on a
/// frame step: its last frame is its final state (the squeeze after the step included), as
/// FORMAT.md and the checker require.
#[test]
fn a_sintering_stopped_while_squeezing_ends_with_its_state_as_last_frame() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/tiny.json");
    ssdem(&["generate", "--config", scene, "-o", &at(d, "g.h5")]);
    let err = ssdem(&[
        "sinter",
        &at(d, "g.h5"),
        "-o",
        &at(d, "s.h5"),
        "--set",
        "sinter.max_steps=2000",
        "--set",
        "output.frame_every=1000",
        "--quiet",
    ]);
    assert!(err.contains("sinter.max_steps reached"), "{err}");
    let ok = script("check_snapshot.py", &[&at(d, "s.h5")]);
    assert!(ok.starts_with("OK"), "{ok}");
    let s = ssdem::io::read(&d.join("s.h5")).unwrap();
    let f = &s.sys.frames;
    assert_eq!(f.step.last(), Some(&s.sys.step));
    assert_eq!(f.positions(f.len() - 1), &s.sys.particles.pos[..]);
}

/// A pipeline without `"scene"` runs on the defaults with its stages' sets: its generate stage
/// once wrote `null` as the sample's scene.json and then refused it.
#[test]
fn a_pipeline_without_a_scene_runs_on_the_defaults_and_its_sets() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let work = d.join("w");
    let pipeline = d.join("p.json");
    let doc = serde_json::json!({
        "workdir": work.display().to_string(), "check": "",
        "stages": [{"stage": "generate", "out": "g.h5",
                    "set": {"domain.lx": 12.0, "domain.ly": 12.0, "silica.thickness": 6.0, "abrasive.grains": 1}}]
    });
    std::fs::write(&pipeline, doc.to_string()).unwrap();
    ssdem(&["run", &pipeline.display().to_string(), "--quiet"]);
    let g = ssdem::io::read(&work.join("g.h5")).unwrap();
    assert_eq!((g.scene.domain.lx, g.scene.silica.thickness), (12.0, 6.0));
    assert_eq!(std::fs::read_to_string(work.join("scene.json")).unwrap().trim(), "{}");
}
