//! The sintering stage's unloading: a jammed sample is unloaded until the ceiling's pressure
//! falls to `sinter.bond_pressure`, then bonded. Checked every step (the default,
//! `sinter.unload_check_every = 1`) the unloading stops within a step of that pressure;
//! checked every 50 steps (as the samples made before the key, which the committed
//! studies pin) it can overshoot to zero, and the body is bonded with fewer joints
//! (docs/accuracy.md §6c).

mod common;
use common::cli::*;
use std::path::Path;

/// The pressure the unloading ended at and the joints per particle, from sinter's report.
fn unloaded(report: &str) -> (f64, f64) {
    let after = |key: &str| -> &str { report.split(key).nth(1).unwrap_or_else(|| panic!("no '{key}' in:\n{report}")) };
    let p = after("unloaded to ").split([')', ',']).next().unwrap();
    let jpp = after("joints, ").split(' ').next().unwrap();
    (p.parse().expect("a pressure"), jpp.parse().expect("joints per particle"))
}

/// `sinter g.h5 -o OUT --quiet EXTRA...` in `d`, as arguments.
fn sinter_args(d: &Path, out: &str, extra: &[&str]) -> Vec<String> {
    let mut v = vec!["sinter".to_string(), at(d, "g.h5"), "-o".into(), at(d, out), "--quiet".into()];
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn unloading_checked_every_step_ends_at_the_bond_pressure() {
    let dir = tempfile::tempdir().unwrap();
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/tiny.json");
    let d = dir.path();
    ssdem(&["generate", "--config", scene, "-o", &at(d, "g.h5")]);
    let bond_pressure = 5e-6; // the scene default
    let every_step = ssdem(&strs(&sinter_args(d, "s1.h5", &[])));
    let (p1, jpp1) = unloaded(&every_step);
    assert!(
        p1 <= bond_pressure && p1 >= 0.5 * bond_pressure,
        "unloaded to {p1}, not just under {bond_pressure}:\n{every_step}"
    );
    // the earlier cadence may stop far below; on this sample it stops at zero, and the
    // body loses joints
    let old = ssdem(&strs(&sinter_args(d, "s50.h5", &["--set", "sinter.unload_check_every=50"])));
    let (p50, jpp50) = unloaded(&old);
    assert!(p50 <= bond_pressure, "unloaded to {p50}:\n{old}");
    assert!(
        p50 < 0.5 * bond_pressure && jpp50 < jpp1,
        "checks every 50 steps no longer overshoot here ({p50}, {jpp50} against {jpp1}): update docs/accuracy.md §6c"
    );
    let e = ssdem_fails(&strs(&sinter_args(d, "s0.h5", &["--set", "sinter.unload_check_every=0"])));
    assert!(
        e.contains("sinter.unload_check_every") && e.contains("a number of steps > 0"),
        "{e}"
    );
}

/// sinter's output stores the forces of its own state: the joints it made included, the
/// planes it was compressed between gone (as any snapshot's forces are those of its state).
#[test]
fn the_stored_forces_are_those_of_the_bonded_state() {
    let (dir, _) = tiny_chain();
    let snap = ssdem::io::read(&dir.path().join("s.h5")).unwrap();
    assert!(!snap.sys.joints.is_empty());
    let (stored_f, stored_t) = (snap.sys.particles.force.clone(), snap.sys.particles.torque.clone());
    let (mut e, _, _) = ssdem::stages::engine_for(snap, ssdem::engine::Drive::default());
    e.prime();
    let bits = |v: &[[f64; 3]]| v.iter().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&e.sys.particles.force), bits(&stored_f), "forces");
    assert_eq!(bits(&e.sys.particles.torque), bits(&stored_t), "torques");
}
