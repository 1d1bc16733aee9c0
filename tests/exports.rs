//! Viewing and sharing: trajectory frames, MCAP (every message against its stored schema),
//! XDMF (every reference present with its claimed shape), MDAnalysis's H5MD reader, and the
//! LAMMPS data round trip. The Python checkers need the venv of `scripts/setup.sh`.

mod common;
use common::cli::*;
use std::path::Path;

/// The tiny chain abraded 3,000 steps with a frame every 250 steps, streaming an MCAP.
fn abraded(d: &Path, c: &Path) -> (String, String) {
    let a = at(d, "a.h5");
    let live = at(d, "live.mcap");
    let c = c.display().to_string();
    ssdem(&[
        "abrade",
        &c,
        "-o",
        &a,
        "--steps",
        "3000",
        "--frame-every",
        "250",
        "--mcap",
        &live,
        "--quiet",
    ]);
    (a, live)
}

#[test]
fn frames_mcap_xdmf_and_mdanalysis_agree_with_the_snapshot() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let (a, live) = abraded(d, &c);
    let snap = ssdem::io::read(Path::new(&a)).unwrap();
    let frames = snap.sys.frames.len() + 1; // recorded, then the final state
    assert!(
        snap.sys.frames.len() >= 11,
        "frames every 250 steps over 3000: {}",
        snap.sys.frames.len()
    );
    assert!(snap.sys.frames.step.iter().all(|s| s % 250 == 0));
    let breaks = snap.sys.events.len().to_string();
    assert!(!snap.sys.events.is_empty(), "joints broke, so markers are checked");
    // MCAP: exported afterwards and streamed while running
    let m = at(d, "a.mcap");
    ssdem(&["export", "mcap", &a, "-o", &m, "--quiet"]);
    let out = script("check_mcap.py", &[&m, "--frames", &frames.to_string(), "--breaks", &breaks]);
    assert!(out.contains("all messages valid"), "{out}");
    // the stream holds what the export holds, message for message: the input's frames, at
    // compaction's own cadence, are not carried on, in the stream as in the snapshot
    assert_ne!(ssdem::io::read(&c).unwrap().sys.frames.base_every, 250, "the cadence changes");
    let out = script(
        "check_mcap.py",
        &[&live, "--frames", &frames.to_string(), "--breaks", &breaks, "--same-as", &m],
    );
    assert!(out.contains("all messages valid"), "{out}");
    assert!(!Path::new(&format!("{live}.lock")).exists());
    // an export interrupted (as by Ctrl-C) at a frame leaves no file, temporary or lock
    let cut = at(d, "cut.mcap");
    let second = snap.sys.frames.step[1].to_string();
    let out = run(std::process::Command::new(env!("CARGO_BIN_EXE_ssdem"))
        .args(["export", "mcap", &a, "-o", &cut, "--quiet"])
        .env(ssdem::stages::interrupt::INTERRUPT_AT_STEP, &second));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains(&format!("interrupted at the frame of step {second}")),
        "{e}"
    );
    assert!(!Path::new(&cut).exists());
    assert_eq!(temporaries_and_locks(d), Vec::<String>::new());
    // an existing output is refused
    let e = ssdem_fails(&["export", "mcap", &a, "-o", &m]);
    assert!(e.contains("exists; pass --force"), "{e}");
    // XDMF beside the snapshot
    ssdem(&["export", "xdmf", &a, "--quiet"]);
    let x = at(d, "a.xdmf");
    let out = script("check_xdmf.py", &[&x]);
    assert!(out.contains(&format!("{frames} frames")) && out.contains("all present"), "{out}");
    // a file name with XML's special characters stays well-formed XML
    let odd = d.join("a&b <1>.h5");
    std::fs::copy(&a, &odd).unwrap();
    ssdem(&["export", "xdmf", &odd.display().to_string(), "--quiet"]);
    let out = script("check_xdmf.py", &[&at(d, "a&b <1>.xdmf")]);
    assert!(out.contains("all present"), "{out}");
    // MDAnalysis's H5MD reader iterates the same frames
    let out = script("h5md_mdanalysis.py", &[&a, "--expect-frames", &frames.to_string()]);
    assert!(out.contains("all equal to the file"), "{out}");
    // inspect reports the frames and the lineage back to generate
    let info = ssdem(&["inspect", &a]);
    assert!(info.contains(&format!("{} recorded", frames - 1)), "{info}");
    assert!(info.contains("generate <- ") && info.contains("checksum matches"), "{info}");
}

/// The stream written while sintering holds the export's messages: each frame shows the
/// state after the step's squeeze of the slab, as the snapshot keeps it.
#[test]
fn a_stream_written_while_sintering_equals_its_export() {
    let (dir, _c) = tiny_chain();
    let d = dir.path();
    let (live, exported) = (at(d, "s.mcap"), at(d, "se.mcap"));
    ssdem(&["sinter", &at(d, "g.h5"), "-o", &at(d, "s2.h5"), "--mcap", &live, "--quiet"]);
    ssdem(&["export", "mcap", &at(d, "s2.h5"), "-o", &exported, "--quiet"]);
    let out = script("check_mcap.py", &[&live, "--same-as", &exported]);
    assert!(out.contains("all messages valid"), "{out}");
}

#[test]
fn an_interrupted_stream_leaves_no_mcap() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let live = at(d, "bad.mcap");
    // a blow-up stops the stage: no snapshot, no MCAP under its name
    let e = ssdem_fails(&[
        "abrade",
        &c.display().to_string(),
        "-o",
        &at(d, "bad.h5"),
        "--steps",
        "2000",
        "--set",
        "integration.dt=1.2",
        "--force",
        "--mcap",
        &live,
        "--quiet",
    ]);
    assert!(!e.contains("panicked"), "{e}");
    assert!(!Path::new(&live).exists());
    let leftovers: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.contains("bad.mcap"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn lammps_data_round_trip() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    // snapshot -> data -> snapshot: the same bodies, exactly
    let data = at(d, "c.data");
    ssdem(&["export", "lammps", &c, "-o", &data, "--quiet"]);
    let i = at(d, "i.h5");
    let msg = ssdem(&["import", "lammps", &data, "-o", &i]);
    assert!(msg.contains("a compact snapshot"), "{msg}");
    // the data holds no physics: the import says so, and names the scene the export wrote
    let kept = at(d, "c.scene.json");
    assert!(
        msg.contains("warning: import:") && msg.contains("holds no scene") && msg.contains(&format!("{kept} lies beside it")),
        "{msg}"
    );
    let (x, y) = (ssdem::io::read(Path::new(&c)).unwrap(), ssdem::io::read(Path::new(&i)).unwrap());
    // with it, the round trip keeps the scene too (the defaults differ from the tiny chain's)
    assert_ne!(x.scene.to_value(), y.scene.to_value());
    let ik = at(d, "ik.h5");
    let msg = ssdem(&["import", "lammps", &data, "-o", &ik, "--config", &kept]);
    assert!(!msg.contains("warning"), "{msg}");
    assert_eq!(ssdem::io::read(Path::new(&ik)).unwrap().scene.to_value(), x.scene.to_value());
    let (p, q) = (&x.sys.particles, &y.sys.particles);
    assert_eq!(p.len(), q.len());
    let bits = |v: &[[f64; 3]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&p.pos), bits(&q.pos), "positions");
    assert_eq!(bits(&p.vel), bits(&q.vel), "velocities");
    assert_eq!(p.radius, q.radius);
    assert_eq!((&p.species, &p.status, &p.grain), (&q.species, &q.status, &q.grain));
    for k in 0..p.len() {
        assert!(
            (p.mass[k] / q.mass[k] - 1.0).abs() < 1e-15,
            "mass {k}: {} against {}",
            p.mass[k],
            q.mass[k]
        );
    }
    assert_eq!(x.sys.joints.pairs, y.sys.joints.pairs);
    assert_eq!(x.sys.joints.kind, y.sys.joints.kind);
    assert_eq!((x.sys.lx, x.sys.ly), (y.sys.lx, y.sys.ly));
    assert!((x.sys.walls.upper_z - y.sys.walls.upper_z).abs() < 1e-12);
    // the upper wall weighs the first body, as compact made it (the masses sum within ulps)
    let (w, v) = (x.sys.walls.upper_mass, y.sys.walls.upper_mass);
    assert!((w / v - 1.0).abs() < 1e-12, "upper wall mass {w} against {v}");
    // data -> snapshot -> data: the same file (but its title line)
    let again = at(d, "i.data");
    ssdem(&["export", "lammps", &i, "-o", &again, "--quiet"]);
    let body = |f: &str| {
        std::fs::read_to_string(f)
            .unwrap()
            .lines()
            .skip(1)
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    let (b1, b2) = (body(&data), body(&again));
    let differing: Vec<_> = b1.iter().zip(&b2).filter(|(u, v)| u != v).collect();
    // only densities may move by an ulp (LAMMPS stores density, not mass)
    for (u, v) in &differing {
        let (u, v): (Vec<&str>, Vec<&str>) = (u.split_whitespace().collect(), v.split_whitespace().collect());
        assert_eq!(u.len(), v.len());
        for (k, (a, b)) in u.iter().zip(&v).enumerate() {
            if k != 4 {
                assert_eq!(a, b, "column {k}");
            }
        }
    }
    assert_eq!(b1.len(), b2.len());
    // silica alone (a sinter output, on the tiny chain's 12 × 12 box) imports as a sinter
    // snapshot whose grains fit the box, ready to compact
    let sd = at(d, "s.data");
    ssdem(&["export", "lammps", &at(d, "s.h5"), "-o", &sd, "--quiet"]);
    let si = at(d, "si.h5");
    assert!(ssdem(&["import", "lammps", &sd, "-o", &si]).contains("a sinter snapshot"));
    let grains = ssdem::io::read(Path::new(&si)).unwrap().scene.abrasive.grains;
    assert_eq!(grains, 1, "the default's 24 plates per 64 × 64, on 12 × 12");
    ssdem(&["compact", &si, "-o", &at(d, "sic.h5"), "--quiet", "--set", "compact.max_steps=500"]);
    // a loose sample (a generate output: no joint) imports as a generate snapshot, to sinter
    let gd = at(d, "g.data");
    ssdem(&["export", "lammps", &at(d, "g.h5"), "-o", &gd, "--quiet"]);
    let gi = at(d, "gi.h5");
    assert!(ssdem(&["import", "lammps", &gd, "-o", &gi]).contains("a generate snapshot"));
    let e = ssdem_fails(&["compact", &gi, "-o", &at(d, "gic.h5"), "--quiet"]);
    assert!(e.contains("generate"), "{e}");
    // the imported sample abrades and benches: its joints hold no stress (the data file keeps
    // none), so under P̄ it is not at rest until compacted on
    let e = ssdem_fails(&["abrade", &i, "-o", &at(d, "ia.h5"), "--steps", "200", "--quiet"]);
    assert!(e.contains("a compact output NOT at rest"), "{e}");
    let ic = at(d, "ic.h5");
    assert!(ssdem(&["compact", &i, "-o", &ic, "--quiet"]).contains(", at rest"));
    ssdem(&["abrade", &ic, "-o", &at(d, "ia.h5"), "--steps", "200", "--quiet"]);
    let out = ssdem(&["bench", "--scene", &i, "--steps", "50", "--threads", "1"]);
    assert!(out.contains("particle-steps/s"), "{out}");
}

#[test]
fn a_hand_written_lammps_file_imports_and_bad_ones_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // two bonded silica spheres in atom_style bpm/sphere: a sinter-stage sample
    let good = "two spheres\n\n2 atoms\n1 bonds\n1 atom types\n1 bond types\n\n0 12 xlo xhi\n0 12 ylo yhi\n0 6 zlo zhi\n\n\
                Atoms # bpm/sphere\n\n1 0 1 2.0 0.2387324146378430 5 6 3\n2 0 1 2.0 0.2387324146378430 6.9 6 3\n\n\
                Bonds\n\n1 1 1 2\n";
    let f = d.join("two.data");
    std::fs::write(&f, good).unwrap();
    let out = at(d, "two.h5");
    let msg = ssdem(&[
        "import",
        "lammps",
        &f.display().to_string(),
        "-o",
        &out,
        "--set",
        "abrasive.grains=1",
    ]);
    assert!(msg.contains("a sinter snapshot"), "{msg}");
    let s = ssdem::io::read(Path::new(&out)).unwrap();
    assert_eq!((s.sys.particles.len(), s.sys.joints.len()), (2, 1));
    assert!(
        (s.sys.joints.rest_length[0] - 1.9).abs() < 1e-12,
        "stress-free at the imported distance"
    );
    assert!(
        (s.sys.particles.mass[0] - 1.0).abs() < 1e-12,
        "density 3/(4π) and d = 2 give mass 1"
    );
    // a bond to a missing atom: the file, the line and the cause
    let bad = d.join("bad.data");
    std::fs::write(&bad, good.replace("1 1 1 2\n", "1 1 1 3\n")).unwrap();
    let e = ssdem_fails(&["import", "lammps", &bad.display().to_string(), "-o", &at(d, "bad.h5")]);
    assert!(e.contains("bad.data") && e.contains("line") && e.contains('3'), "{e}");
    assert!(!d.join("bad.h5").exists());
    // an atom type with no meaning here
    std::fs::write(&bad, good.replace("1 atom types", "5 atom types").replace("1 0 1 2.0", "1 0 5 2.0")).unwrap();
    let e = ssdem_fails(&["import", "lammps", &bad.display().to_string(), "-o", &at(d, "bad.h5")]);
    assert!(e.contains("atom type 5") && e.contains("expected 1 (silica)"), "{e}");
    // a coordinate far outside the box, a z below the floor, a sphere wider than the box
    for (bad_atom, want) in [
        (
            "1 0 1 2.0 0.2387324146378430 1e300 6 3",
            "atom 1: x = 1e300: expected a coordinate in [-12, 24]",
        ),
        (
            "1 0 1 2.0 0.2387324146378430 5 6 -1e9",
            "atom 1: z = -1000000000.0: expected a coordinate in [0, 6] (the box, z open)",
        ),
        (
            "1 0 1 1e300 0.2387324146378430 5 6 3",
            "atom 1: diameter = 1e300: expected at most a third of the box's shorter side (12)",
        ),
    ] {
        std::fs::write(&bad, good.replace("1 0 1 2.0 0.2387324146378430 5 6 3", bad_atom)).unwrap();
        let e = ssdem_fails(&["import", "lammps", &bad.display().to_string(), "-o", &at(d, "bad.h5")]);
        assert!(e.contains("bad.data") && e.contains(want), "{want}: {e}");
        assert!(!d.join("bad.h5").exists());
    }
}

/// The box (and the grains) of an imported sample come from its data file: a `--set` or
/// `--config` that says otherwise is refused, so that the snapshot reads back.
#[test]
fn an_import_takes_its_box_from_the_file_and_refuses_another() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let data = at(d, "c.data");
    ssdem(&["export", "lammps", &c.display().to_string(), "-o", &data, "--quiet"]);
    let out = at(d, "i.h5");
    let e = ssdem_fails(&["import", "lammps", &data, "-o", &out, "--set", "domain.lx=20"]);
    assert!(
        e.contains("c.data") && e.contains("domain.lx = 20: expected 12.0, the box of the file"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
    let e = ssdem_fails(&["import", "lammps", &data, "-o", &out, "--set", "abrasive.grains=3"]);
    assert!(e.contains("abrasive.grains = 3: expected 1"), "{e}");
    let cfg = at(d, "ly.json");
    std::fs::write(&cfg, r#"{"domain": {"ly": 20}}"#).unwrap();
    let e = ssdem_fails(&["import", "lammps", &data, "-o", &out, "--config", &cfg]);
    assert!(e.contains("domain.ly = 20: expected 12.0"), "{e}");
    assert!(!Path::new(&out).exists());
    // the same values are no contradiction
    ssdem(&[
        "import",
        "lammps",
        &data,
        "-o",
        &out,
        "--set",
        "domain.lx=12",
        "--set",
        "abrasive.grains=1",
    ]);
    let s = ssdem::io::read(Path::new(&out)).unwrap();
    assert_eq!((s.scene.domain.lx, s.scene.domain.ly, s.sys.lx), (12.0, 12.0, 12.0));
}

/// A snapshot with only FORMAT.md's names, as a collaborator's converter would write it (no
/// `format_version`, no joint rest lengths, no abrasion start), reads with MODEL.md's
/// defaults: abrading it gives the bits of abrading the file ssdem wrote.
#[test]
fn a_snapshot_with_only_the_format_names_abrades_as_the_full_one() {
    let (dir, c) = tiny_chain();
    let d = dir.path();
    // the names ssdem adds to FORMAT.md's, stripped with h5py
    let strip = "del f['/ssdem'].attrs['format_version']\n\
                 del f['/ssdem/joints/rest_length']\n\
                 for a in ('abrade_start_step', 'abrade_start_time', 'abrade_start_detached', 'compact_calm'):\n    \
                     f['/ssdem/state'].attrs.pop(a, None)\n\
                 f['/ssdem/provenance'].attrs.pop('state_stage', None)";
    // a copy of `from` named `to`, edited by the Python lines `code` on the file `f`
    let edit = |from: &Path, to: &str, code: &str| {
        std::fs::copy(from, d.join(to)).unwrap();
        let script = format!("import h5py, sys\nf = h5py.File(sys.argv[1], 'r+')\n{code}\nf.close()\n");
        let out = run(std::process::Command::new(python()).args(["-c", &script, &at(d, to)]));
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        d.join(to)
    };
    let bare = edit(&c, "bare.h5", strip);
    let full = ssdem::io::read(&c).unwrap();
    let read = ssdem::io::read(&bare).unwrap();
    assert_eq!(read.sys.joints.rest_length, full.sys.joints.rest_length, "R_i + R_j");
    assert_eq!(read.sys.abrade_start, (-1, 0.0));
    for (input, out) in [(&c, "a.h5"), (&bare, "b.h5")] {
        ssdem(&[
            "abrade",
            &input.display().to_string(),
            "-o",
            &at(d, out),
            "--steps",
            "300",
            "--quiet",
        ]);
    }
    assert_same_state(&d.join("a.h5"), &d.join("b.h5"));
    // the defaults hold for a bare file only, and "not abraded" only for a state before
    // abrasion: an abraded state without its start, or an ssdem file (it has a version)
    // without a name it writes, or with a state_stage not its own, is refused
    let refused = |from: &Path, to: &str, code: &str| {
        let path = edit(from, to, code);
        ssdem_fails(&["inspect", &path.display().to_string()])
    };
    let e = refused(&d.join("a.h5"), "bare_abraded.h5", strip);
    assert!(
        e.contains("abrade_start_step and abrade_start_time: missing") && e.contains("\"abrade\""),
        "{e}"
    );
    let e = refused(&c, "no_rest.h5", "del f['/ssdem/joints/rest_length']");
    assert!(e.contains("rest_length"), "{e}");
    let e = refused(
        &d.join("a.h5"),
        "posing.h5",
        "f['/ssdem/provenance'].attrs['state_stage'] = 'generate'",
    );
    assert!(e.contains("attribute state_stage: expected \"abrade\" (its own stage)"), "{e}");
    // and the h5py checker agrees
    let out = run(std::process::Command::new(python())
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/check_snapshot.py"))
        .arg(d.join("posing.h5")));
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        !out.status.success() && said.contains("state_stage = 'generate', expected 'abrade'"),
        "{said}"
    );
    // a file with neither the version nor the state is still no snapshot
    let out = run(std::process::Command::new(python()).args([
        "-c",
        "import h5py, sys\nf = h5py.File(sys.argv[1], 'w')\nf.create_group('ssdem')\n",
        &at(d, "empty.h5"),
    ]));
    assert!(out.status.success());
    let e = ssdem_fails(&["inspect", &at(d, "empty.h5")]);
    assert!(e.contains("not an ssdem snapshot of a known format"), "{e}");
}
