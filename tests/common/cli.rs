//! Helpers to run the `ssdem` binary and compare snapshots bit for bit.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::{Mutex, MutexGuard};

/// A child inherits every descriptor that was not opened close-on-exec, and the HDF5 library
/// opens files without that flag. A child spawned while another test of the same binary has
/// a snapshot open for writing would keep that file's lock for its whole run, and a later
/// child opening the file would be refused ("unable to lock file"). Spawning ([`run`]) and
/// writing a file in the test process ([`files`]) therefore never overlap.
static FILES: Mutex<()> = Mutex::new(());

/// Holds off every spawn while the test process writes an HDF5 file (see [`FILES`]).
pub fn files() -> MutexGuard<'static, ()> {
    FILES.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs `cmd` to its end, its output captured; spawned while no test writes a file.
pub fn run(cmd: &mut Command) -> Output {
    let child = {
        let _no_writer = files();
        cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn()
    };
    child.and_then(|c| c.wait_with_output()).expect("the command runs")
}

/// The names of the temporary files (`.NAME.tmp…`) and output locks (`NAME.lock`) left in
/// `dir`: none once every writer has finished.
pub fn temporaries_and_locks(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.contains(".tmp") || n.ends_with(".lock"))
        .collect()
}

/// Runs ssdem with `args`; panics with its stderr when it fails.
pub fn ssdem(args: &[&str]) -> String {
    let out = run(Command::new(env!("CARGO_BIN_EXE_ssdem")).args(args));
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "ssdem {args:?} failed:\n{err}");
    err + &String::from_utf8_lossy(&out.stdout)
}

/// Runs ssdem expecting failure; returns stderr.
pub fn ssdem_fails(args: &[&str]) -> String {
    let out = run(Command::new(env!("CARGO_BIN_EXE_ssdem")).args(args));
    assert!(!out.status.success(), "ssdem {args:?} should have failed");
    String::from_utf8_lossy(&out.stderr).to_string()
}

/// A path in `dir` as a string.
pub fn at(dir: &Path, name: &str) -> String {
    dir.join(name).display().to_string()
}

/// The tiny scene's generate → sinter → compact chain in a fresh temporary directory.
pub fn tiny_chain() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/tiny.json");
    ssdem(&["generate", "--config", scene, "-o", &at(dir.path(), "g.h5")]);
    ssdem(&["sinter", &at(dir.path(), "g.h5"), "-o", &at(dir.path(), "s.h5"), "--quiet"]);
    ssdem(&["compact", &at(dir.path(), "s.h5"), "-o", &at(dir.path(), "c.h5"), "--quiet"]);
    let c = dir.path().join("c.h5");
    (dir, c)
}

fn bits3(v: &[[f64; 3]]) -> Vec<u64> {
    v.iter().flat_map(|r| r.iter().map(|x| x.to_bits())).collect()
}

/// Asserts that two snapshots hold the same state, joints, events, series, frames and
/// milestones, bit for bit.
pub fn assert_same_state(a: &Path, b: &Path) {
    let x = ssdem::io::read(a).expect("read a");
    let y = ssdem::io::read(b).expect("read b");
    let (p, q) = (&x.sys.particles, &y.sys.particles);
    assert_eq!(x.sys.step, y.sys.step, "step");
    assert_eq!(x.sys.time.to_bits(), y.sys.time.to_bits(), "time");
    for (name, u, v) in [
        ("position", &p.pos, &q.pos),
        ("velocity", &p.vel, &q.vel),
        ("angular_velocity", &p.omega, &q.omega),
        ("force", &p.force, &q.force),
        ("torque", &p.torque, &q.torque),
    ] {
        assert!(bits3(u) == bits3(v), "{name} differs between {} and {}", a.display(), b.display());
    }
    let qb = |v: &Vec<[f64; 4]>| v.iter().flat_map(|r| r.iter().map(|x| x.to_bits())).collect::<Vec<_>>();
    assert!(qb(&p.quat) == qb(&q.quat), "orientation differs");
    assert_eq!(p.status, q.status, "status");
    assert_eq!(x.sys.joints.pairs, y.sys.joints.pairs, "joint pairs");
    assert_eq!(x.sys.joints.broken, y.sys.joints.broken, "broken joints");
    assert_eq!(x.sys.joints.broken_step, y.sys.joints.broken_step, "break steps");
    assert_eq!(x.sys.events, y.sys.events, "events");
    let walls = |s: &ssdem::io::Snapshot| {
        let w = &s.sys.walls;
        [w.upper_z, w.upper_vz, w.upper_mass, w.tool_x, w.tool_vx].map(f64::to_bits)
    };
    assert_eq!(walls(&x), walls(&y), "walls (upper z, speed, mass; tool x, speed)");
    assert_eq!(
        (
            x.sys.abrade_start.0,
            x.sys.abrade_start.1.to_bits(),
            x.sys.abrade_start_detached,
            x.sys.compact_calm
        ),
        (
            y.sys.abrade_start.0,
            y.sys.abrade_start.1.to_bits(),
            y.sys.abrade_start_detached,
            y.sys.compact_calm
        ),
        "abrasion start and compaction rest count"
    );
    let (ja, jb) = (&x.sys.joints, &y.sys.joints);
    assert_eq!(ja.kind, jb.kind, "joint kinds");
    assert!(
        bits3(&ja.anchor_i) == bits3(&jb.anchor_i) && bits3(&ja.anchor_j) == bits3(&jb.anchor_j),
        "anchors"
    );
    let rest = |v: &Vec<f64>| v.iter().map(|r| r.to_bits()).collect::<Vec<_>>();
    assert!(rest(&ja.rest_length) == rest(&jb.rest_length), "rest lengths");
    assert_eq!((&p.grain, &p.species), (&q.grain, &q.species), "grains and species");
    assert!(
        rest(&p.radius) == rest(&q.radius) && rest(&p.mass) == rest(&q.mass),
        "radii and masses"
    );
    let (f, g) = (&x.sys.frames, &y.sys.frames);
    assert_eq!(
        (&f.step, f.interval, &f.status),
        (&g.step, g.interval, &g.status),
        "trajectory frames"
    );
    assert!(bits3(&f.position) == bits3(&g.position), "trajectory frame positions");
    let row = |r: &ssdem::model::SeriesRow| {
        let f = [r.time, r.upper_z, r.force_x, r.force_z, r.kinetic].map(f64::to_bits);
        (r.step, r.detached, r.broken, f)
    };
    let (sx, sy): (Vec<_>, Vec<_>) = (x.sys.series.iter().map(row).collect(), y.sys.series.iter().map(row).collect());
    assert!(sx == sy, "series differ ({} rows against {})", sx.len(), sy.len());
    let (m, n) = (&x.sys.milestones.list, &y.sys.milestones.list);
    assert_eq!(m.len(), n.len(), "milestones");
    for (u, v) in m.iter().zip(n) {
        assert_eq!(
            (u.mark, u.step, u.n_detached, u.n_broken),
            (v.mark, v.step, v.n_detached, v.n_broken),
            "milestone"
        );
        let at = |m: &ssdem::model::Milestone| [m.time, m.upper_z, m.tool_x].map(f64::to_bits);
        assert_eq!(at(u), at(v), "milestone time, upper wall and tool");
        assert!(bits3(&u.position) == bits3(&v.position), "milestone positions");
        assert_eq!(u.status, v.status, "milestone statuses");
    }
}

/// The Python with the checkers' packages: SSDEM_PYTHON, else the project's .venv, else python3.
pub fn python() -> String {
    std::env::var("SSDEM_PYTHON").unwrap_or_else(|_| {
        let venv = concat!(env!("CARGO_MANIFEST_DIR"), "/.venv/bin/python");
        if Path::new(venv).exists() {
            venv.to_string()
        } else {
            "python3".to_string()
        }
    })
}

/// Runs a script of `scripts/` with [`python`]; asserts success and returns its output.
pub fn script(name: &str, args: &[&str]) -> String {
    let path = format!("{}/scripts/{name}", env!("CARGO_MANIFEST_DIR"));
    let out = run(Command::new(python()).arg(&path).args(args));
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{name} {args:?} failed:\n{text}");
    text
}
