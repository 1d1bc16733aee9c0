//! Nothing lost: `abrade` killed with SIGKILL at random moments and resumed each time, or
//! interrupted with SIGINT, ends with the same bits as an uninterrupted run.

mod common;
use common::cli::*;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

const STEPS: &str = "20000";

/// Starts `abrade` on `c` into `out`, waits for its first checkpoint `ckpt`, sends `signal`
/// and returns its stderr and whether it succeeded.
fn interrupted_run(c: &str, out: &str, ckpt: &Path, signal: &str) -> (bool, String) {
    let child = abrade_cmd(c, out).spawn().unwrap();
    wait_for(ckpt); // the signal handlers are in place before the first checkpoint
    Command::new("kill").args([signal, &child.id().to_string()]).status().unwrap();
    let res = child.wait_with_output().unwrap();
    (res.status.success(), String::from_utf8_lossy(&res.stderr).to_string())
}

/// Waits (up to a minute) until `path` exists: the child has got that far.
fn wait_for(path: &Path) {
    let start = std::time::Instant::now();
    while !path.exists() {
        assert!(start.elapsed() < Duration::from_secs(60), "{} never appeared", path.display());
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn abrade_cmd(c: &str, out: &str) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_ssdem"));
    cmd.args([
        "abrade",
        c,
        "-o",
        out,
        "--steps",
        STEPS,
        "--checkpoint-every",
        "300",
        "--resume",
        "--quiet",
        "--threads",
        "2",
    ]);
    cmd.stdout(Stdio::null()).stderr(Stdio::piped());
    cmd
}

#[test]
fn sigkill_at_random_moments_then_resume_gives_the_same_bits() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    ssdem(&["abrade", &c, "-o", &at(d, "ref.h5"), "--steps", STEPS, "--quiet"]);
    let out = at(d, "k.h5");
    let mut seed = 0x2545F4914F6CDD1Du64;
    let mut kills = 0;
    let mut base = 40.0f64;
    let ckpt_step = || ssdem::io::read(&d.join("k.ckpt.h5")).map(|s| s.sys.step).unwrap_or(-1);
    while kills < 10 {
        assert!(!d.join("k.h5").exists(), "finished before 10 kills: make the run longer");
        let before = ckpt_step();
        let mut child = abrade_cmd(&c, &out).spawn().unwrap();
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        std::thread::sleep(Duration::from_millis(base as u64 + seed % 120));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        kills += 1;
        // on a loaded machine a run may die before its first checkpoint: wait longer next time
        if ckpt_step() <= before {
            base *= 1.5;
        }
    }
    assert!(d.join("k.ckpt.h5").exists(), "a checkpoint survived the kills");
    // what a kill in the middle of a write leaves (999999999: no such process) goes once
    // the run resumes
    for left in [".k.h5.tmp999999999-0", ".k.ckpt.h5.tmp999999999-4"] {
        std::fs::write(d.join(left), b"partial").unwrap();
    }
    // the last run resumes from the checkpoint the kills left, past the input's step
    let (from, at_step) = (ssdem::io::read(Path::new(&c)).unwrap().sys.step, ckpt_step());
    assert!(at_step > from, "the checkpoint at step {at_step} is past the input's {from}");
    let last = run(&mut abrade_cmd(&c, &out));
    assert!(last.status.success());
    let said = String::from_utf8_lossy(&last.stderr);
    assert!(
        said.contains(&format!("abrade: resuming from {} at step {at_step}", at(d, "k.ckpt.h5"))),
        "{said}"
    );
    assert!(
        !d.join("k.ckpt.h5").exists(),
        "the checkpoint is removed once the output is written"
    );
    assert_same_state(&d.join("ref.h5"), &d.join("k.h5"));
    let left = temporaries_and_locks(d);
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn sigint_writes_a_checkpoint_and_says_how_to_resume() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    let said = ssdem(&["abrade", &c, "-o", &at(d, "ref.h5"), "--steps", STEPS, "--quiet"]);
    let out = at(d, "i.h5");
    let (ok, err) = interrupted_run(&c, &out, &d.join("i.ckpt.h5"), "-INT");
    assert!(!ok, "an interrupted run exits non-zero");
    assert!(err.contains("--resume"), "{err}");
    assert!(d.join("i.ckpt.h5").exists() && !d.join("i.h5").exists());
    let ckpt = at(d, "i.ckpt.h5");
    let bytes = std::fs::read(&ckpt).unwrap();
    // the checkpoint is no stage's input: it is an unfinished abrade
    let e = ssdem_fails(&["analyze", &ckpt, "-o", &at(d, "z.h5"), "--quiet"]);
    assert!(e.contains("a checkpoint of an unfinished abrade") && e.contains("--resume"), "{e}");
    assert!(ssdem(&["inspect", &ckpt]).contains("checkpoint   of an unfinished abrade"));
    // the same command without --resume would write over it: refused, the checkpoint kept
    let e = ssdem_fails(&["abrade", &c, "-o", &out, "--steps", STEPS, "--checkpoint-every", "300", "--quiet"]);
    assert!(
        e.contains("i.ckpt.h5: a checkpoint of an earlier, unfinished run of this command exists") && e.contains("--force"),
        "{e}"
    );
    assert_eq!(std::fs::read(&ckpt).unwrap(), bytes);
    let (from, at_step) = (
        ssdem::io::read(Path::new(&c)).unwrap().sys.step,
        ssdem::io::read(Path::new(&ckpt)).unwrap().sys.step,
    );
    assert!(at_step > from, "the checkpoint at step {at_step} is past the input's {from}");
    let resumed = run(&mut abrade_cmd(&c, &out));
    assert!(resumed.status.success());
    // it went on from the checkpoint, not from the input
    let again = String::from_utf8_lossy(&resumed.stderr);
    assert!(
        again.contains(&format!("abrade: resuming from {ckpt} at step {at_step}")),
        "{again}"
    );
    assert_same_state(&d.join("ref.h5"), &d.join("i.h5"));
    // the closing report speaks for the whole command, as the uninterrupted one does (all
    // but the rate and the output's name)
    let report = |text: &str| {
        let line = text
            .lines()
            .find(|l| l.starts_with("abrade: ") && l.contains(" steps to "))
            .unwrap_or_else(|| panic!("{text}"));
        line.split("); ").take(2).collect::<Vec<_>>().join("); ")
    };
    assert_eq!(report(&again), report(&said));
    // the rate is this process's, over the steps it ran; an uninterrupted run says no more
    let ran = ssdem::io::read(&d.join("i.h5")).unwrap().sys.step - at_step;
    assert!(again.contains(&format!("particle-steps/s (this run's {ran} steps)")), "{again}");
    assert!(!said.contains("this run's"), "{said}");
    assert!(report(&said).starts_with(&format!("abrade: {STEPS} steps")), "{said}");
    // --force discards this command's checkpoint and starts from the input
    std::fs::write(&ckpt, &bytes).unwrap();
    let said = ssdem(&[
        "abrade",
        &c,
        "-o",
        &out,
        "--steps",
        STEPS,
        "--checkpoint-every",
        "300",
        "--force",
        "--quiet",
    ]);
    assert!(said.contains("discarding the checkpoint of an earlier run"), "{said}");
    assert!(!Path::new(&ckpt).exists());
    assert_same_state(&d.join("ref.h5"), &d.join("i.h5"));
    // another command's checkpoint, which this one could not continue, is moved aside
    std::fs::write(d.join("f.ckpt.h5"), &bytes).unwrap();
    let said = ssdem(&["abrade", &c, "-o", &at(d, "f.h5"), "--steps", "300", "--quiet"]);
    assert!(
        said.contains("the checkpoint of another command") && said.contains("f.ckpt.h5.stale"),
        "{said}"
    );
    assert_eq!(std::fs::read(d.join("f.ckpt.h5.stale")).unwrap(), bytes);
    assert!(!d.join("f.ckpt.h5").exists() && d.join("f.h5").exists());
    // a second one goes beside it, not over it
    std::fs::write(d.join("f.ckpt.h5"), &bytes).unwrap();
    let said = ssdem(&["abrade", &c, "-o", &at(d, "f.h5"), "--steps", "300", "--force", "--quiet"]);
    assert!(said.contains("moved to") && said.contains("f.ckpt.h5.stale.2"), "{said}");
    for aside in ["f.ckpt.h5.stale", "f.ckpt.h5.stale.2"] {
        assert_eq!(std::fs::read(d.join(aside)).unwrap(), bytes, "{aside}");
    }
    // a file there that ssdem did not write as a checkpoint is neither moved nor written over
    for (name, text) in [("n1", b"notes".to_vec()), ("n2", std::fs::read(&c).unwrap())] {
        let there = d.join(format!("{name}.ckpt.h5"));
        std::fs::write(&there, &text).unwrap();
        let out = at(d, &format!("{name}.h5"));
        for resume in [&[][..], &["--resume"]] {
            let args = [&["abrade", &c, "-o", &out, "--steps", "300", "--quiet"][..], resume].concat();
            let e = ssdem_fails(&args);
            assert!(
                e.contains("is where this output's checkpoints go, but is no ssdem checkpoint"),
                "{e}"
            );
            assert_eq!(std::fs::read(&there).unwrap(), text);
        }
    }
    // nor is an input of that name
    let input = at(d, "k.ckpt.h5");
    std::fs::copy(&c, &input).unwrap();
    let e = ssdem_fails(&["abrade", &input, "-o", &at(d, "k.h5"), "--steps", "300", "--quiet"]);
    assert!(
        e.contains("the input") && e.contains("is where this output's checkpoints go"),
        "{e}"
    );
    assert!(Path::new(&input).exists());
    // a command that writes no checkpoint has no such rule: an export beside it is fine
    ssdem(&["export", "mcap", &input, "-o", &at(d, "k.mcap"), "--quiet"]);
    assert!(d.join("k.mcap").exists() && Path::new(&input).exists());
}

#[test]
fn a_checkpoint_of_another_command_is_refused() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    let out = at(d, "x.h5");
    let (ok, _) = interrupted_run(&c, &out, &d.join("x.ckpt.h5"), "-TERM");
    assert!(!ok && d.join("x.ckpt.h5").exists());
    let e = ssdem_fails(&["abrade", &c, "-o", &out, "--steps", "777", "--resume", "--quiet"]);
    // naming the command whose it is, and what differs
    assert!(
        e.contains("belongs to another command: the same input and scene, so its stop condition differs")
            && e.contains(&format!("--steps {STEPS}")),
        "{e}"
    );
    // the interrupted command again (abrade_cmd), with `extra`: refused
    let resume = |extra: &[&str]| {
        let res = run(abrade_cmd(&c, &out).args(extra));
        assert!(!res.status.success());
        String::from_utf8_lossy(&res.stderr).to_string()
    };
    let e = resume(&["--set", "abrade.velocity=0.02"]);
    assert!(e.contains("its scene differs: abrade.velocity 0.01 then, 0.02 now;"), "{e}");
    // the command it names already resumes: run again, not "with --resume" twice
    assert!(e.contains("--resume --quiet --threads 2`) again, or remove it"), "{e}");
    // another input: the command that wrote it can still continue it
    let other = at(d, "other.h5");
    let mut snap = ssdem::io::read(Path::new(&c)).unwrap();
    snap.provenance.command.push_str(" (other)");
    {
        let _no_spawn = files();
        ssdem::io::write(Path::new(&other), &snap).unwrap();
    }
    let res = run(&mut abrade_cmd(&other, &out));
    let e = String::from_utf8_lossy(&res.stderr);
    assert!(
        e.contains(&format!("it continues another input, {c} (this command's is {other})")) && e.contains("run the command that wrote it"),
        "{e}"
    );
    // another stage's checkpoint (one of compact, say, under this output's name)
    let ckpt = d.join("x.ckpt.h5");
    let kept = std::fs::read(&ckpt).unwrap();
    let mut snap = ssdem::io::read(&ckpt).unwrap();
    snap.provenance.stage = "compact".into();
    snap.provenance.state_stage = "compact".into();
    snap.provenance.resume_key = "0".repeat(64);
    {
        let _no_spawn = files();
        ssdem::io::write(&ckpt, &snap).unwrap();
    }
    let e = resume(&[]);
    assert!(e.contains("it is the checkpoint of a compact command, this is abrade"), "{e}");
    std::fs::write(&ckpt, kept).unwrap();
    // the input's bytes changed since: resuming the same command cannot help
    let mut snap = ssdem::io::read(Path::new(&c)).unwrap();
    snap.provenance.command.push_str(" (edited)");
    {
        let _no_spawn = files();
        ssdem::io::write(Path::new(&c), &snap).unwrap();
    }
    let e = resume(&[]);
    assert!(
        e.contains("its input has changed since (SHA-256")
            && e.contains("remove it to start from the input")
            && !e.contains("resume the command"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
}

/// A checkpoint records the executable that wrote it; resumed by another build, the stage
/// goes on but says that the result splices two builds.
#[test]
fn a_resume_by_another_build_says_so() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    let out = at(d, "x.h5");
    let ckpt = d.join("x.ckpt.h5");
    let (ok, _) = interrupted_run(&c, &out, &ckpt, "-TERM");
    assert!(!ok && ckpt.exists());
    let sha = ssdem::io::atomic::sha256_file(Path::new(env!("CARGO_BIN_EXE_ssdem"))).unwrap();
    assert_eq!(ssdem::io::read(&ckpt).unwrap().provenance.resume_binary, sha);
    {
        let _no_spawn = files();
        let f = hdf5::File::open_rw(&ckpt).unwrap();
        let pv = f.group("ssdem/provenance").unwrap();
        pv.delete_attr("resume_binary").unwrap();
        ssdem::io::h5util::attr_str(&pv, "resume_binary", "0123456789abcdef").unwrap();
    }
    let res = run(&mut abrade_cmd(&c, &out));
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(res.status.success(), "{err}");
    assert!(
        err.contains("written by another build of ssdem (executable SHA-256 0123456789ab…"),
        "{err}"
    );
}

#[test]
fn a_full_disk_gives_a_clear_error_and_keeps_the_previous_checkpoint() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    let out = at(d, "f.h5");
    // make a checkpoint, then interrupt
    interrupted_run(&c, &out, &d.join("f.ckpt.h5"), "-INT");
    let ckpt = d.join("f.ckpt.h5");
    let before = std::fs::read(&ckpt).unwrap();
    // resume under a file-size limit far below a checkpoint's size: every write fails
    let script = format!(
        "ulimit -f 16; exec {} abrade {c} -o {out} --steps {STEPS} --checkpoint-every 300 --resume --quiet",
        env!("CARGO_BIN_EXE_ssdem")
    );
    let res = run(Command::new("bash").args(["-c", &script]));
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success(), "writes beyond the limit must fail");
    assert!(err.contains("cannot write") && err.contains("f.ckpt.h5"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // one line, though HDF5's own message holds a newline
    assert_eq!(err.lines().filter(|l| l.starts_with("ssdem: error:")).count(), 1, "{err}");
    assert_eq!(err.lines().last().map(|l| l.starts_with("ssdem: error:")), Some(true), "{err}");
    assert_eq!(std::fs::read(&ckpt).unwrap(), before, "the previous checkpoint is intact");
    let tmp: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(tmp.is_empty(), "no temporary file left behind");
    assert!(!Path::new(&out).exists());
    // and the run still resumes to the right answer once space is back
    ssdem(&["abrade", &c, "-o", &at(d, "ref.h5"), "--steps", STEPS, "--quiet"]);
    assert!(abrade_cmd(&c, &out).status().unwrap().success());
    assert_same_state(&d.join("ref.h5"), Path::new(&out));
}

/// Kills `stage IN -o OUT` `kills` times at random moments, resuming each time, then lets it
/// finish; compares with an uninterrupted run.
fn kill_and_resume(stage: &str, input: &str, dir: &Path, kills: usize, seed: u64) {
    let reference = at(dir, &format!("{stage}-ref.h5"));
    ssdem(&[stage, input, "-o", &reference, "--quiet"]);
    let out = at(dir, &format!("{stage}-k.h5"));
    let cmd = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_ssdem"));
        c.args([stage, input, "-o", &out, "--checkpoint-every", "1000", "--resume", "--quiet"]);
        c.stdout(Stdio::null()).stderr(Stdio::piped());
        c
    };
    let mut s = seed;
    let mut checkpointed = false;
    let mut base = 60.0f64;
    let ckpt = dir.join(format!("{stage}-k.ckpt.h5"));
    let ckpt_step = || ssdem::io::read(&ckpt).map(|s| s.sys.step).unwrap_or(-1);
    for _ in 0..kills {
        if Path::new(&out).exists() {
            break;
        }
        let before = ckpt_step();
        let mut child = cmd().spawn().unwrap();
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        std::thread::sleep(Duration::from_millis(base as u64 + s % 400));
        let _ = child.kill();
        child.wait().unwrap();
        checkpointed |= ckpt.exists();
        if ckpt_step() <= before {
            base *= 1.5;
        }
    }
    assert!(checkpointed, "{stage}: no checkpoint was ever written: kill later");
    if !Path::new(&out).exists() {
        // the last run goes on from the checkpoint the kills left, when there is one
        let at_step = ckpt_step();
        let last = run(&mut cmd());
        assert!(last.status.success());
        let said = String::from_utf8_lossy(&last.stderr);
        if at_step >= 0 {
            let from = format!("{stage}: resuming from {} at step {at_step}", ckpt.display());
            assert!(said.contains(&from), "{said}");
            // its rate is over the steps it ran, not the whole command's
            let ran = ssdem::io::read(Path::new(&out)).unwrap().sys.step - at_step;
            assert!(said.contains(&format!("particle-steps/s (this run's {ran} steps)")), "{said}");
        }
    }
    assert_same_state(Path::new(&reference), Path::new(&out));
}

#[test]
fn sinter_and_compact_resume_after_sigkill_with_the_same_bits() {
    let (dir, _) = tiny_chain();
    let d = dir.path();
    kill_and_resume("sinter", &at(d, "g.h5"), d, 5, 0x9E3779B97F4A7C15);
    kill_and_resume("compact", &at(d, "s.h5"), d, 4, 0xD1B54A32D192ED03);
}

#[test]
fn two_processes_never_write_the_same_output() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    let out = at(d, "l.h5");
    let mut first = abrade_cmd(&c, &out).spawn().unwrap();
    wait_for(&d.join("l.h5.lock"));
    wait_for(&d.join("l.ckpt.h5.lock"));
    let e = ssdem_fails(&["abrade", &c, "-o", &out, "--steps", "10", "--quiet"]);
    assert!(e.contains("another ssdem") && e.contains(&first.id().to_string()), "{e}");
    // nor another output whose checkpoint has the same name (l.ckpt.h5)
    let e = ssdem_fails(&["abrade", &c, "-o", &at(d, "l.hdf5"), "--steps", "10", "--quiet"]);
    assert!(e.contains("its checkpoint") && e.contains(&first.id().to_string()), "{e}");
    assert!(!d.join("l.hdf5").exists());
    first.kill().unwrap();
    first.wait().unwrap();
    // the dead writer's lock is taken over
    ssdem(&["abrade", &c, "-o", &out, "--steps", "10", "--quiet", "--force"]);
}

/// `compact` interrupted at a step where it checks for rest, one check before the one that
/// ends it, and resumed, stops where the uninterrupted run stops, with the same bits: the
/// checkpoint holds that step's rest count.
#[test]
fn compact_interrupted_at_a_rest_check_resumes_to_the_same_bits() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let s = at(d, "s.h5");
    let end = ssdem::io::read(&c).unwrap().sys.step;
    // check_every is 500 by default; the run stopped at its third calm check
    let run = |out: &str, at_step: Option<i64>| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_ssdem"));
        cmd.args(["compact", &s, "-o", out, "--resume", "--quiet"]);
        if let Some(k) = at_step {
            cmd.env(ssdem::stages::checkpoint::INTERRUPT_AT_STEP, k.to_string());
        }
        common::cli::run(&mut cmd)
    };
    let out = at(d, "ci.h5");
    let res = run(&out, Some(end - 500));
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success() && err.contains("interrupted at step"), "{err}");
    assert!(d.join("ci.ckpt.h5").exists() && !d.join("ci.h5").exists());
    let at_step = ssdem::io::read(&d.join("ci.ckpt.h5")).unwrap().sys.step;
    let res = run(&out, None);
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(res.status.success(), "{err}");
    assert!(
        err.contains(&format!("compact: resuming from {} at step {at_step}", at(d, "ci.ckpt.h5"))),
        "{err}"
    );
    assert_same_state(&c, &d.join("ci.h5"));
}

/// Inside `ssdem run`, which always resumes, a checkpoint left by an interrupted stage whose
/// pipeline was then edited belongs to another command: it is moved aside with a warning and
/// the stage runs from its input, to the bits of a direct run, instead of stopping the run
/// until the file is removed by hand.
#[test]
fn run_sets_aside_the_checkpoint_of_an_edited_stage() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let start = ssdem::io::read(&c).unwrap().sys.step;
    let pipeline = d.join("p.json");
    let write = |steps: u64| {
        let doc = serde_json::json!({"stages": [
            {"stage": "abrade", "in": c.display().to_string(), "out": "a.h5", "steps": steps}]});
        std::fs::write(&pipeline, doc.to_string()).unwrap();
    };
    let p = pipeline.display().to_string();
    let w = at(d, "w");
    let args = ["run", &p, "--workdir", &w, "--quiet", "--threads", "1"];
    write(300);
    let res = run(Command::new(env!("CARGO_BIN_EXE_ssdem"))
        .args(args)
        .env(ssdem::stages::checkpoint::INTERRUPT_AT_STEP, (start + 100).to_string()));
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(
        !res.status.success() && err.contains("run the same command again to continue"),
        "{err}"
    );
    assert!(d.join("w/a.ckpt.h5").exists(), "{err}");
    write(400);
    let again = ssdem(&args);
    assert!(again.contains("warning: ") && again.contains("moved to"), "{again}");
    assert!(d.join("w/a.ckpt.h5.stale").exists() && !d.join("w/a.ckpt.h5").exists());
    let direct = at(d, "direct.h5");
    ssdem(&[
        "abrade",
        &c.display().to_string(),
        "-o",
        &direct,
        "--steps",
        "400",
        "--quiet",
        "--threads",
        "1",
    ]);
    assert_same_state(&d.join("direct.h5"), &d.join("w/a.h5"));
}

/// A continuation at another frame cadence restarts the trajectory: it says so, naming the
/// frames not carried on; at the input's cadence it carries them, silently.
#[test]
fn a_new_frame_cadence_warns_that_the_input_frames_are_not_carried() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let input = ssdem::io::read(&c).unwrap();
    let frames = &input.sys.frames;
    assert!(frames.len() > 1, "the chain records frames");
    let c = c.display().to_string();
    let other = (frames.base_every + 7).to_string();
    let err = ssdem(&[
        "abrade",
        &c,
        "-o",
        &at(d, "f1.h5"),
        "--steps",
        "100",
        "--frame-every",
        &other,
        "--quiet",
    ]);
    assert!(
        err.contains("warning: abrade: output.frame_every") && err.contains("are not carried on"),
        "{err}"
    );
    let kept = frames.base_every.to_string();
    let err = ssdem(&[
        "abrade",
        &c,
        "-o",
        &at(d, "f2.h5"),
        "--steps",
        "100",
        "--frame-every",
        &kept,
        "--quiet",
    ]);
    assert!(!err.contains("not carried on"), "{err}");
    let out = ssdem::io::read(&d.join("f2.h5")).unwrap();
    assert_eq!(
        out.sys.frames.step[..frames.len()],
        frames.step[..],
        "the input's frames carried on"
    );
}

/// A run killed on another machine sharing the directory leaves the output's lock and its
/// checkpoint's: both are named in the first refusal, so that the user removes them at once.
#[test]
fn the_locks_of_a_writer_on_another_machine_are_named_together() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let out = d.join("q.h5");
    for lock in ["q.h5.lock", "q.ckpt.h5.lock"] {
        std::fs::write(d.join(lock), "999999999@host-a").unwrap();
    }
    let res = run(Command::new(env!("CARGO_BIN_EXE_ssdem"))
        .args([
            "abrade",
            &c.display().to_string(),
            "-o",
            &out.display().to_string(),
            "--steps",
            "10",
            "--quiet",
        ])
        .env("SSDEM_HOST", "host-b"));
    let e = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success() && e.lines().count() == 1, "{e}");
    assert!(
        e.contains("(pid 999999999 on host host-a)")
            && e.contains(&format!("remove {}", d.join("q.h5.lock").display()))
            && e.contains(&format!(
                "its checkpoint's lock {} is there too",
                d.join("q.ckpt.h5.lock").display()
            )),
        "{e}"
    );
    assert!(!out.exists() && d.join("q.h5.lock").exists() && d.join("q.ckpt.h5.lock").exists());
    // any other refusal is said alone
    let e = ssdem_fails(&["abrade", &at(d, "nope.h5"), "-o", &out.display().to_string()]);
    assert!(e.contains("nope.h5: no such file") && !e.contains("there too"), "{e}");
}
