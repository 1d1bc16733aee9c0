//! Bit-identical results: any thread count, and N + M steps as one command or as a
//! continuation.

mod common;
use common::cli::*;

/// Sintering, its compress–relax cycles, the planes' reaction and the bonding included, on
/// 1 and 3 threads: 863 spheres and about 2,200 joints, so that the kernels' chunks of 512
/// (spheres and joint slots) split the work differently.
#[test]
fn sintering_gives_the_same_bits_on_any_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sets = [
        "domain.lx=24",
        "domain.ly=24",
        "silica.thickness=10",
        "seed=4",
        "sinter.drag=0.1",
        "abrasive.grains=2",
    ];
    let mut args = vec!["generate", "-o"];
    let g = at(d, "g.h5");
    args.push(&g);
    for s in &sets {
        args.extend(["--set", s]);
    }
    ssdem(&args);
    for threads in ["1", "3"] {
        ssdem(&[
            "sinter",
            &g,
            "-o",
            &at(d, &format!("s{threads}.h5")),
            "--threads",
            threads,
            "--quiet",
        ]);
    }
    let one = ssdem::io::read(&d.join("s1.h5")).unwrap();
    assert!(
        one.sys.particles.len() > 512 && one.sys.joints.len() > 4 * 512,
        "the work spans chunks"
    );
    assert_same_state(&d.join("s1.h5"), &d.join("s3.h5"));
}

#[test]
fn threads_and_continuations_give_the_same_bits() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    // compaction with other thread counts: same bits
    ssdem(&["compact", &at(d, "s.h5"), "-o", &at(d, "c4.h5"), "--threads", "4", "--quiet"]);
    ssdem(&["compact", &at(d, "s.h5"), "-o", &at(d, "c1.h5"), "--threads", "1", "--quiet"]);
    assert_same_state(&d.join("c1.h5"), &d.join("c4.h5"));
    assert_same_state(&d.join("c1.h5"), std::path::Path::new(&c));
    // abrasion: 1 thread against 4
    // (frames every 50 steps, at most 8 kept: the trajectory is thinned three times)
    let rec = ["--frame-every", "50", "--set", "output.max_frames=8"];
    ssdem(
        &[
            &["abrade", &c, "-o", &at(d, "a1.h5"), "--steps", "1200", "--threads", "1", "--quiet"][..],
            &rec,
        ]
        .concat(),
    );
    ssdem(
        &[
            &["abrade", &c, "-o", &at(d, "a4.h5"), "--steps", "1200", "--threads", "4", "--quiet"][..],
            &rec,
        ]
        .concat(),
    );
    assert_same_state(&d.join("a1.h5"), &d.join("a4.h5"));
    // 437 + 763 as a continuation, the second part on 2 threads (437 lies off the series'
    // grid: the first part's closing row is not carried on)
    ssdem(
        &[
            &["abrade", &c, "-o", &at(d, "h1.h5"), "--steps", "437", "--threads", "1", "--quiet"][..],
            &rec,
        ]
        .concat(),
    );
    let h1 = at(d, "h1.h5");
    let h2 = at(d, "h2.h5");
    ssdem(&[&["abrade", &h1, "-o", &h2, "--steps", "763", "--threads", "2", "--quiet"][..], &rec].concat());
    assert_same_state(&d.join("a1.h5"), &d.join("h2.h5"));
    // the same through an analysis of the first part: an analyze output continues as its input
    let h1a = at(d, "h1a.h5");
    ssdem(&["analyze", &h1, "-o", &h1a, "--quiet"]);
    let h2a = at(d, "h2a.h5");
    ssdem(
        &[
            &["abrade", &h1a, "-o", &h2a, "--steps", "763", "--threads", "2", "--quiet"][..],
            &rec,
        ]
        .concat(),
    );
    assert_same_state(&d.join("a1.h5"), &d.join("h2a.h5"));
    assert!(
        ssdem::io::read(&d.join("h2a.h5")).unwrap().analysis.is_none(),
        "the old analysis is not carried on"
    );
    let f = ssdem::io::read(&d.join("a1.h5")).unwrap().sys.frames;
    assert!(
        f.len() >= 4 && f.len() <= 8 && f.interval >= 200,
        "thinned frames: {} every {}",
        f.len(),
        f.interval
    );
    // a new recording cadence is no branch
    assert!(!ssdem(&["inspect", &h2]).contains("branched"));
    // the run did something: joints broke and the tool moved
    let a = ssdem::io::read(&d.join("a1.h5")).unwrap();
    assert!((a.sys.walls.tool_x - 1.2).abs() < 1e-9);
    assert!(!a.sys.events.is_empty(), "joints broke, so the comparison covers breaks");
    // a branch records its parent and says so
    ssdem(&[
        "abrade",
        &at(d, "h1.h5"),
        "-o",
        &at(d, "b.h5"),
        "--steps",
        "10",
        "--set",
        "abrade.pressure=2e-5",
        "--quiet",
    ]);
    let b = ssdem::io::read(&d.join("b.h5")).unwrap();
    assert!(b.provenance.branched && b.provenance.parent.ends_with("h1.h5"));
    assert_eq!(b.provenance.parent_sha256, ssdem::io::snapshot::sha256(&d.join("h1.h5")).unwrap());
    assert_eq!(b.scene.abrade.pressure, 2e-5);
    // the command it records runs again as given: arguments with spaces are quoted
    let spaced = at(d, "branch 2 (é).h5");
    let args = [
        "abrade",
        &at(d, "h1.h5"),
        "-o",
        &spaced,
        "--steps",
        "10",
        "--set",
        "output.milestones_detached=[5, 10]",
        "--quiet",
    ];
    ssdem(&args);
    let said = shell_words::split(&ssdem::io::read(std::path::Path::new(&spaced)).unwrap().provenance.command).unwrap();
    assert_eq!(said[1..], args, "{said:?}");
}

#[test]
fn skin_does_not_change_a_bit() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    ssdem(&[
        "abrade",
        &c,
        "-o",
        &at(d, "k1.h5"),
        "--steps",
        "600",
        "--quiet",
        "--set",
        "integration.skin=0.1",
    ]);
    ssdem(&[
        "abrade",
        &c,
        "-o",
        &at(d, "k2.h5"),
        "--steps",
        "600",
        "--quiet",
        "--set",
        "integration.skin=0.8",
    ]);
    assert_same_state(&d.join("k1.h5"), &d.join("k2.h5"));
}

/// The kernels' bits do not move between versions unless a change means them to: a bonded
/// block with breaking joints, stepped 200 times, must end in the state recorded here (the
/// SHA-256 of every position, velocity, orientation, angular velocity, force and torque).
/// The processor's instruction set does not enter: the AVX2 lanes and the scalar path give
/// the same bits. Neither does the thread count: 3,000 spheres and 8,000 joints split into
/// several chunks and segments, on one thread and on three. A change that moves bits on
/// purpose updates the digest and says so. (2026-12-22: the block is made as the shared scene
/// was, with overlapping joined pairs and unjoined neighbours, and breaks at the paper's
/// F̄_y = 1.38e-3, 3,094 of its 16,009 joints; the kernels were unchanged.)
#[test]
fn the_kernels_keep_their_bits_across_versions() {
    use ssdem::engine::sums::Mode;
    use ssdem::engine::Engine;
    use ssdem::physics::Laws;
    use ssdem::scene::Scene;
    use ssdem::stages::bench;
    // as the engine chooses at this size (no prefetching, per-joint sums), then with the
    // prefetching of large scenes in both modes of the sums: hints that must move no bit
    let modes = [(None, None), (Some(true), Some(Mode::PerJoint)), (Some(true), Some(Mode::Routed))];
    for ((prefetch, sums), threads) in modes.into_iter().flat_map(|m| [(m, 1), (m, 3)]) {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let (sys, drive) = bench::build(&bench::fcc_block(3_000, 2));
        let laws = Laws {
            fy: 1.38e-3,
            ..Laws::from_scene(&Scene::default())
        };
        let chunk = ssdem::engine::forces::CHUNK;
        assert!(
            sys.particles.len() > 4 * chunk && sys.joints.len() > 8 * chunk,
            "several chunks to share"
        );
        let e = pool.install(|| {
            let mut e = Engine::new(sys, laws, 0.1, 0.3, drive, u64::MAX);
            e.prefetch = prefetch;
            e.set_joint_sums(sums);
            e.prime();
            for _ in 0..200 {
                e.step();
            }
            e
        });
        assert!(e.n_broken > 20, "{} joints broke", e.n_broken);
        assert_eq!(
            (bench::state_digest(&e.sys.particles).as_str(), e.n_broken),
            ("941f06e8eae1c17c1b5d019fccb1e47b833f88ab37f00fb9120ebfe1f96803eb", 3094),
            "the kernels' bits moved (prefetch {prefetch:?}, sums {sums:?}, {threads} threads)"
        );
    }
}

/// A compaction stopped by `compact.max_steps` before it came to rest goes on from its output
/// (nothing inserted again, the quiet checks it had in a row carried on) and ends where one
/// run ends, to the bit: here stopped one check before rest, with two quiet checks in a row.
#[test]
fn a_compaction_continued_from_its_output_ends_as_one_run() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let (s, full) = (ssdem::io::read(&d.join("s.h5")).unwrap(), ssdem::io::read(&c).unwrap());
    let total = (full.sys.step - s.sys.step) as u64;
    let every = full.scene.compact.check_every;
    assert!(
        total.is_multiple_of(every) && total > every,
        "compaction came to rest at a check: {total}"
    );
    let first = at(d, "c_first.h5");
    let max = format!("compact.max_steps={}", total - every);
    let msg = ssdem(&["compact", &at(d, "s.h5"), "-o", &first, "--set", &max, "--quiet"]);
    assert!(msg.contains("NOT at rest") && msg.contains("the last check had"), "{msg}");
    assert_eq!(ssdem::io::read(std::path::Path::new(&first)).unwrap().sys.compact_calm, Some(2));
    // interrupted after its last check and resumed, it reports that check as well
    let resumed = at(d, "c_resumed.h5");
    let stop_at = (s.sys.step + (total - every) as i64 - 10).to_string();
    let args = ["compact", &at(d, "s.h5"), "-o", &resumed, "--set", &max, "--quiet"];
    let cut = std::process::Command::new(env!("CARGO_BIN_EXE_ssdem"))
        .args(args)
        .env(ssdem::stages::checkpoint::INTERRUPT_AT_STEP, &stop_at)
        .output()
        .unwrap();
    assert!(!cut.status.success());
    let resumed_msg = ssdem(&[&args[..], &["--resume"]].concat());
    let report = |m: &str| {
        m.lines()
            .find(|l| l.starts_with("compact: ") && l.contains(" steps, "))
            .map(|l| l.split("; upper wall").next().unwrap().to_string())
    };
    assert_eq!(report(&resumed_msg), report(&msg), "{resumed_msg}");
    let again = at(d, "c_again.h5");
    let msg = ssdem(&["compact", &first, "-o", &again, "--quiet"]);
    assert!(msg.contains(&format!("compact: {every} steps, at rest")), "{msg}");
    assert_same_state(&c, std::path::Path::new(&again));
    // continued once more, at rest: no step, the same state, and a file that reads (its
    // quiet checks had been counted on to 4, which the reader refuses)
    let rested = at(d, "c_rested.h5");
    let msg = ssdem(&["compact", &again, "-o", &rested, "--quiet"]);
    assert!(
        msg.contains("is at rest already (3 quiet checks in a row): no step was taken"),
        "{msg}"
    );
    assert_same_state(&c, std::path::Path::new(&rested));
    assert_eq!(ssdem::io::read(std::path::Path::new(&rested)).unwrap().sys.compact_calm, Some(3));
    // its grains stay as they were: a --set of the seed that placed them is refused, and
    // the same from a --config document is kept with a warning
    let e = ssdem_fails(&["compact", &first, "-o", &at(d, "c_seed.h5"), "--set", "seed=99", "--quiet"]);
    assert!(
        e.contains("--set seed = 99: expected") && e.contains("compact used") && e.lines().count() == 1,
        "{e}"
    );
    assert!(!std::path::Path::new(&at(d, "c_seed.h5")).exists());
    let cfg = at(d, "seed.json");
    std::fs::write(&cfg, r#"{"seed": 99}"#).unwrap();
    let msg = ssdem(&["compact", &first, "-o", &at(d, "c_seed.h5"), "--config", &cfg, "--quiet"]);
    assert!(msg.contains("warning: compact: seed = 99 has no effect"), "{msg}");
    // a --set of the same section that changes nothing used up is not blamed for the
    // config's change
    let ly = ssdem::io::read(std::path::Path::new(&first)).unwrap().scene.domain.ly;
    std::fs::write(&cfg, r#"{"domain": {"lx": 20}}"#).unwrap();
    let same = format!("domain={{\"ly\": {ly:?}}}");
    let msg = ssdem(&[
        "compact",
        &first,
        "-o",
        &at(d, "c_box.h5"),
        "--config",
        &cfg,
        "--set",
        &same,
        "--quiet",
    ]);
    assert!(
        msg.contains("warning: compact: domain.lx = 20") && !msg.contains("domain.ly"),
        "{msg}"
    );
}
