//! The Snakemake sweep end to end on the tiny configuration: shared parents (one sample per
//! seed, one compaction per case), a leaf per pressure and velocity, the ensemble table, and
//! nothing left to do on a rerun.

use std::path::Path;
use std::process::Command;

fn snakemake() -> String {
    let venv = concat!(env!("CARGO_MANIFEST_DIR"), "/.venv/bin/snakemake");
    if Path::new(venv).exists() {
        venv.into()
    } else {
        "snakemake".into()
    }
}

fn run(workdir: &Path, extra: &[&str]) -> String {
    let out = Command::new(snakemake())
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["-s", "pipelines/Snakefile", "--configfile", "pipelines/sweep-tiny.yaml", "-c2"])
        .arg("--config")
        .arg(format!("workdir={}", workdir.display()))
        .arg(format!("ssdem={}", env!("CARGO_BIN_EXE_ssdem")))
        .args(extra)
        .output()
        .expect("snakemake runs (scripts/setup.sh installs it into .venv)");
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "snakemake failed:\n{text}");
    text
}

#[test]
fn tiny_sweep_aggregates_an_ensemble_table() {
    let dir = tempfile::tempdir().unwrap();
    let w = dir.path().join("sweep");
    run(&w, &[]);
    let table = std::fs::read_to_string(w.join("ensemble.csv")).unwrap();
    let mut lines = table.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "case",
        "pressure",
        "velocity",
        "n_seeds",
        "ssd_thickness_mean",
        "ssd_thickness_std",
        "ssd_thickness_ci95",
        "decay_length_mean",
    ] {
        assert!(header.contains(&col), "missing column {col}");
    }
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 4, "2 cases × 1 pressure × 2 velocities");
    let n_seeds = header.iter().position(|&c| c == "n_seeds").unwrap();
    let broken = header.iter().position(|&c| c == "n_broken_mean").unwrap();
    for r in &rows {
        assert_eq!(r[n_seeds], "2");
        assert!(r[broken].parse::<f64>().unwrap() > 0.0, "joints broke in {r:?}");
    }
    // shared parents: one sample per seed, one compaction per case and seed
    assert!(w.join("seed1/sinter.h5").exists() && w.join("seed2/Little/compact.h5").exists());
    assert!(w.join("ensemble.png").exists());
    // a rerun has nothing to do; a lost leaf is remade alone
    let dry = run(&w, &["-n"]);
    assert!(dry.contains("Nothing to be done"), "{dry}");
    std::fs::remove_file(w.join("seed2/Big/P1e-5_V2e-2/summary.json")).unwrap();
    std::fs::remove_file(w.join("ensemble.csv")).unwrap();
    let dry = run(&w, &["-n"]);
    assert!(
        dry.contains("analyze") && dry.contains("aggregate") && !dry.contains("sinter"),
        "{dry}"
    );
}

#[test]
fn slurm_profile_plans_the_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let plan = run(&dir.path().join("s"), &["-n", "-p", "--profile", "pipelines/profiles/slurm"]);
    for job in ["generate", "sinter", "compact", "abrade", "analyze", "aggregate"] {
        assert!(plan.contains(&format!("rule {job}:")), "{job} not planned:\n{plan}");
    }
    assert!(plan.contains("slurm_partition"), "{plan}");
    // the jobs keep ssdem's refusal of a time step beyond the stability limit (Snakemake
    // removes a job's outputs itself)
    assert!(
        plan.contains(" abrade ") && plan.contains("--resume"),
        "the shell commands are printed:\n{plan}"
    );
    assert!(!plan.contains("--force"), "{plan}");
}
