//! `analyze` (§3.2): depth profiles, roughness and SSD thickness, the exponential decay of
//! broken-joint density, written into the output snapshot (`/ssdem/analysis`) and, with
//! `--json`, as the FORMAT.md summary.
//!
//! By default the final state is analysed. `--at-detached N`, `--at-abraded N` and
//! `--at-time T` analyse the state where the abrasion first reached N_d = N, N_d − N_d0 = N
//! or abrasion time T: exactly, from the milestone `abrade` kept for it
//! (`output.milestones_detached`, `output.milestones_abraded`, `output.milestones_time`),
//! or else, with a warning giving the lag, from the first trajectory frame at or after that
//! point, or the final state when no frame follows it. The summary says which (`at`: its
//! `source` is `milestone`, `frame` or `final_state`).

use super::{check_output, load, parent_described, Common};
use crate::analysis::{detach, profiles};
use crate::error::bail;
use crate::error::{Context, Result};
use crate::io::{self, snapshot::AnalysisData};
use crate::model::{joints, Mark, Milestone, System};
use serde_json::json;
use std::path::Path;

/// Which state `analyze` looks at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum At {
    /// The final state of the snapshot.
    Final,
    /// Where N_d first reached this count.
    Detached(usize),
    /// Where N_d − N_d0 first reached this count.
    Abraded(usize),
    /// Where the abrasion time first reached this value.
    Time(f64),
}

impl At {
    /// From `--at-detached`, `--at-abraded` and `--at-time` (at most one is given).
    pub fn from_args(detached: Option<usize>, abraded: Option<usize>, time: Option<f64>) -> At {
        match (detached, abraded, time) {
            (Some(n), _, _) => At::Detached(n),
            (None, Some(n), _) => At::Abraded(n),
            (None, None, Some(t)) => At::Time(t),
            _ => At::Final,
        }
    }
}

/// The state at `at` and a description of how it was found (the summary's `at`).
fn select(sys: &System, at: At, dt: f64, path: &Path) -> Result<(Option<System>, serde_json::Value)> {
    let mark = match at {
        At::Final => return Ok((None, json!({"point": "final", "exact": true, "step": sys.step}))),
        At::Detached(n) => Mark::Detached(n),
        At::Abraded(n) => Mark::Abraded(n),
        At::Time(t) => Mark::Time(t),
    };
    let fp = path.display();
    if let Some(m) = sys.milestones.get(mark) {
        let d = json!({"point": mark.label(), "exact": true, "source": "milestone", "step": m.step});
        return Ok((Some(sys.at_milestone(m)), d));
    }
    let recorded: Vec<String> = sys.milestones.list.iter().map(|m| m.mark.label()).collect();
    let t0 = sys.abrade_start.1;
    // the first step known to satisfy the condition: from the series (or the final state)
    let reached = |det: i64, time: f64| match mark {
        Mark::Detached(n) => det >= n as i64,
        Mark::Abraded(n) => sys.abrade_start_detached >= 0 && det - sys.abrade_start_detached >= n as i64,
        Mark::Time(t) => sys.abrade_start.0 >= 0 && time - t0 + 0.5 * dt >= t,
    };
    let first = sys
        .series
        .iter()
        .filter(|r| sys.abrade_start.0 >= 0 && r.step >= sys.abrade_start.0)
        .find(|r| reached(r.detached, r.time))
        .map(|r| r.step);
    let Some(first) = first else {
        bail!(
            "{fp}: the abrasion never reached {} (final: N_d from the series {}, abrasion time {:.1}); milestones recorded: {:?}",
            mark.label(),
            sys.series.last().map_or(0, |r| r.detached),
            sys.abrasion_time(),
            recorded
        );
    };
    let f = sys.frames.step.partition_point(|&s| s < first);
    // the nearest frame at or after it, else (no frame follows it, or the one that does is
    // the final state's own) the final state
    let from_frame = f < sys.frames.len() && sys.frames.step[f] != sys.step;
    let (step, time, position, status) = if from_frame {
        (
            sys.frames.step[f],
            sys.frames.time[f],
            sys.frames.positions(f).to_vec(),
            sys.frames.statuses(f).to_vec(),
        )
    } else {
        (sys.step, sys.time, sys.particles.pos.clone(), sys.particles.status.clone())
    };
    crate::say!(
        "analyze: warning: {fp} holds no milestone {} (recorded: {recorded:?}); the series first shows it at step {first}, and {} is step {step} ({} steps later). Add it to output.milestones_* before abrading for the exact state.",
        mark.label(),
        if from_frame { "the nearest frame at or after it" } else { "no frame follows it: the state taken is the final one, which" },
        step - first
    );
    // The walls at the frame: the upper wall from the series row of that step (else the
    // final one; the summary does not use it), the tool back from the final state at its
    // final speed (exact to rounding when V̄ stayed the same since the frame).
    let upper_z = sys.series.iter().find(|r| r.step == step).map_or(sys.walls.upper_z, |r| r.upper_z);
    let tool_x = sys.walls.tool_x - (sys.time - time) * sys.walls.tool_vx;
    let m = Milestone {
        mark,
        step,
        time,
        n_detached: 0,
        n_broken: 0,
        upper_z,
        tool_x,
        position,
        status,
    };
    // never exact: the series samples the steps (every output.series_every), so the run may
    // have reached the mark up to that many steps before `first`
    let source = if from_frame { "frame" } else { "final_state" };
    let d = json!({"point": mark.label(), "exact": false, "source": source, "step": step, "first_step_in_series": first});
    Ok((Some(sys.at_milestone(&m)), d))
}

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
    let pr = profiles::profiles(sys, &attached, s.analyze.bin, s.analyze.bulk_fraction, s.silica.top_layer);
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
        "n_detached_at_abrade_start": (sys.abrade_start_detached >= 0).then_some(sys.abrade_start_detached),
        "n_abraded": (sys.abrade_start_detached >= 0).then(|| sys.abraded(n_detached)),
        "n_removed": removed,
        "n_broken": n_broken_silica,
        "n_cracks": pr.n_cracks,
        "n_silica": sys.n_silica(),
        "joints_per_particle": sys.joints_per_particle(),
        "bulk_density": pr.bulk_density,
        "bulk_bins": pr.bulk_bins,
        "roughness_thickness": pr.roughness_thickness,
        "ssd_thickness": pr.ssd_thickness,
        "ssd_depth_p90": pr.ssd_depth_p90,
        "mean_surface": pr.mean_surface,
        "crack_depth_p90": pr.crack_depth_p90,
        "highest_crack": pr.highest_crack,
        "decay_length": num(pr.decay_length),
        "decay_fit_r2": num(pr.decay_fit_r2),
        "decay_length_ml": num(pr.decay_length_ml),
        "decay_length_ml_se": num(pr.decay_length_ml_se),
        "ssd_decay_length": num(pr.ssd_decay_length),
        "ssd_decay_fit_r2": num(pr.ssd_decay_fit_r2),
        "ssd_decay_length_ml": num(pr.ssd_decay_length_ml),
        "ssd_decay_length_ml_se": num(pr.ssd_decay_length_ml_se),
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

/// `ssdem analyze IN.h5 -o OUT.h5 [--json SUMMARY.json] [--at-detached N | --at-abraded N |
/// --at-time T]`.
pub fn run(input: &Path, out: &Path, json_out: Option<&Path>, at: At, c: &Common) -> Result<()> {
    let _lock = check_output(out, Some(input), c)?;
    // the summary obeys the output's rules: not over an existing file without --force, nor
    // over the input or the snapshot, into an existing directory, one writer at a time
    if let Some(j) = json_out {
        for (p, what) in [(out, "the snapshot output -o"), (input, "the input")] {
            if io::atomic::same_file(j, p) {
                bail!("{}: --json names {what} ({}); expected a file of its own", j.display(), p.display());
            }
        }
    }
    let _json_lock = json_out.map(|j| check_output(j, Some(input), c)).transpose()?;
    let inp = load(input, "analyze", c)?;
    // a generate output has no joints: nothing is attached, so there is no damage to measure
    if inp.parent_stage == "generate" {
        bail!(
            "{}: analyze needs a bonded body, the output of sinter, compact or abrade (this file {}: loose spheres, with no joints to break)",
            input.display(),
            parent_described(&inp)
        );
    }
    if ["sinter", "compact"].contains(&inp.parent_stage.as_str()) {
        crate::say!(
            "warning: analyze: {} holds the state of a {} output, before any abrasion: the profiles describe the body as {} left it (abrasion time 0, no N_d − N_d0)",
            input.display(),
            inp.parent_stage,
            inp.parent_stage
        );
    }
    let mut snap = inp.snap;
    // the state is the input's, unchanged: a later stage continues from it as from the input
    // (an analysis of an analyze output written before state_stage: unknown, left empty)
    if inp.parent_stage != "analyze" {
        snap.provenance.state_stage = inp.parent_stage;
    }
    let (state, point) = select(&snap.sys, at, snap.scene.integration.dt, input)?;
    let (mut summary, pr) = match state {
        Some(sys) => {
            let view = io::Snapshot {
                sys,
                scene: snap.scene.clone(),
                provenance: snap.provenance.clone(),
                analysis: None,
            };
            summarize(&view)
        }
        None => summarize(&snap),
    };
    summary["at"] = point;
    if pr.bulk_bins == 0 {
        crate::say!(
            "analyze: warning: {}: no bulk is left (the attached silica spans {} bins of {} R, all within the wall layer's reach): bulk_density, roughness_thickness, the SSD metrics and mean_surface describe the wall layer, not a body (summary: bulk_bins = 0)",
            input.display(),
            pr.h.len(),
            snap.scene.analyze.bin
        );
    }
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
    crate::say!(
        "analyze: {}abrasion time {:.1}; N_d = {}, N_bj = {}, cracks {}; bulk density {:.4}; roughness {:.1}; SSD thickness {:.1}; crack depth p90 {:.1} below the mean surface {:.2}; decay length {:.2} (R² {:.2}; maximum likelihood {:.2} ± {:.2}), from h_r up {:.2} (R² {:.2}) -> {}",
        if at == At::Final { String::new() } else { format!("{} (step {}): ", summary["at"]["point"].as_str().unwrap_or(""), summary["step"]) },
        summary["abrasion_time"].as_f64().unwrap_or(f64::NAN),
        summary["n_detached"],
        summary["n_broken"],
        pr.n_cracks,
        pr.bulk_density,
        pr.roughness_thickness,
        pr.ssd_thickness,
        pr.crack_depth_p90,
        pr.mean_surface,
        pr.decay_length,
        pr.decay_fit_r2,
        pr.decay_length_ml,
        pr.decay_length_ml_se,
        pr.ssd_decay_length,
        pr.ssd_decay_fit_r2,
        out.display()
    );
    Ok(())
}
