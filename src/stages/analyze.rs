//! `analyze` (§3.2): depth profiles, roughness and SSD thickness, the exponential decay of
//! broken-joint density, written into the output snapshot (`/ssdem/analysis`) and, with
//! `--json`, as the FORMAT.md summary.

use super::{check_output, load, Common};
use crate::analysis::{detach, profiles};
use crate::error::{Context, Result};
use crate::io::{self, snapshot::AnalysisData};
use crate::model::joints;
use serde_json::json;
use std::path::Path;

/// Builds the summary JSON of a snapshot's state.
pub fn summarize(snap: &io::Snapshot) -> (serde_json::Value, profiles::Profiles) {
    let sys = &snap.sys;
    let (start, entries) = sys.joints.adjacency(sys.particles.len());
    let mut attached = Vec::new();
    detach::attached(
        &sys.particles,
        &sys.joints.pairs,
        &sys.joints.kind,
        &sys.joints.broken,
        &start,
        &entries,
        &mut attached,
    );
    let n_detached = detach::count_detached(&sys.particles, &attached);
    let s = &snap.scene;
    let pr = profiles::profiles(sys, &attached, s.analyze.bin, s.analyze.bulk_fraction);
    let n_broken_silica = (0..sys.joints.len())
        .filter(|&b| sys.joints.broken[b] != 0 && sys.joints.kind[b] == joints::SILICA)
        .count();
    let removed = sys
        .particles
        .status
        .iter()
        .filter(|&&x| x == crate::model::Status::Removed as u8)
        .count();
    let num = |x: f64| if x.is_finite() { json!(x) } else { serde_json::Value::Null };
    let summary = json!({
        "step": sys.step,
        "time": sys.time,
        "abrasion_time": sys.abrasion_time(),
        "n_detached": n_detached,
        "n_removed": removed,
        "n_broken": n_broken_silica,
        "n_cracks": pr.n_cracks,
        "n_silica": sys.n_silica(),
        "joints_per_particle": sys.joints_per_particle(),
        "bulk_density": pr.bulk_density,
        "roughness_thickness": pr.roughness_thickness,
        "ssd_thickness": pr.ssd_thickness,
        "highest_crack": pr.highest_crack,
        "decay_length": num(pr.decay_length),
        "decay_fit_r2": num(pr.decay_fit_r2),
        "tool_travel": sys.walls.tool_x,
        "abrasive": {
            "grains": s.abrasive.grains,
            "sphere_diameter": s.abrasive.sphere_diameter,
            "spheres_per_grain": s.abrasive.spheres_per_grain,
        },
        "pressure": s.abrade.pressure,
        "velocity": s.abrade.velocity,
        "profiles": {
            "h": pr.h,
            "particle_density": pr.particle_density,
            "broken_density": pr.broken_density,
            "crack_density": pr.crack_density,
        },
    });
    (summary, pr)
}

/// `ssdem analyze IN.h5 -o OUT.h5 [--json SUMMARY.json]`.
pub fn run(input: &Path, out: &Path, json_out: Option<&Path>, c: &Common) -> Result<()> {
    let _lock = check_output(out, Some(input), c)?;
    let inp = load(input, "analyze", c)?;
    let mut snap = inp.snap;
    let (summary, pr) = summarize(&snap);
    let text = serde_json::to_string_pretty(&summary).expect("json");
    snap.analysis = Some(AnalysisData {
        h: pr.h.clone(),
        particle_density: pr.particle_density.clone(),
        broken_density: pr.broken_density.clone(),
        crack_density: pr.crack_density.clone(),
        summary: text.clone(),
    });
    io::write(out, &snap)?;
    if let Some(j) = json_out {
        io::atomic::write_atomically(j, |tmp| {
            std::fs::write(tmp, format!("{text}\n")).with_context(|| format!("{}: cannot write", j.display()))
        })?;
    }
    eprintln!(
        "analyze: abrasion time {:.1}; N_d = {}, N_bj = {}, cracks {}; bulk density {:.4}; roughness {:.1}; SSD thickness {:.1}; decay length {:.2} (R² {:.2}) -> {}",
        snap.sys.abrasion_time(),
        summary["n_detached"],
        summary["n_broken"],
        pr.n_cracks,
        pr.bulk_density,
        pr.roughness_thickness,
        pr.ssd_thickness,
        pr.decay_length,
        pr.decay_fit_r2,
        out.display()
    );
    Ok(())
}
