//! `inspect`: a readable summary of a snapshot (stage, lineage, counts, time, the last series
//! row, the scene's main keys).

use crate::error::{Context, Result};
use crate::io;
use crate::io::Provenance;
use std::path::{Path, PathBuf};

/// The physics terms a scene uses, each said on or off with its value.
pub fn terms(s: &crate::scene::Scene) -> Vec<String> {
    let on = |b: bool| if b { "on" } else { "off" };
    vec![
        format!(
            "contact: repulsion K {} (on); damping α {} ({}); adhesion γ̄ {} ({}); Coulomb friction μ {} ({})",
            s.contact.stiffness,
            s.contact.damping,
            on(s.contact.damping > 0.0),
            s.contact.adhesion,
            on(s.contact.adhesion > 0.0),
            s.contact.friction,
            on(s.contact.friction > 0.0)
        ),
        format!(
            "joints: traction K_n {} (on); shear K_s {} ({}); brittle break at F̄_y {:e} (on); abrasive joints' shear law {}",
            s.joint.normal_stiffness,
            s.joint.shear_stiffness,
            on(s.joint.shear),
            s.joint.yield_force,
            s.joint.abrasive_law
        ),
        format!(
            "motion: {} dt {}; rotation ({}); debris removal at the x boundaries ({})",
            if s.integration.scheme == "euler" {
                "symplectic Euler"
            } else {
                "velocity Verlet"
            },
            s.integration.dt,
            on(s.integration.rotation),
            on(s.abrade.recirculate)
        ),
    ]
}

/// The ancestors of a snapshot, nearest first, as far as their files can be found (a parent
/// path is taken as written, else relative to the child's directory): stage, path, and
/// whether the file still has the recorded checksum.
fn lineage(path: &Path, pv: &Provenance) -> Vec<String> {
    let mut out = Vec::new();
    let mut child_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut next = (pv.parent.clone(), pv.parent_sha256.clone());
    for _ in 0..64 {
        let (parent, sha) = std::mem::take(&mut next);
        if parent.is_empty() {
            break;
        }
        let as_written = PathBuf::from(&parent);
        let beside = child_dir.join(as_written.file_name().unwrap_or_default());
        let found = [as_written, beside].into_iter().find(|p| p.is_file());
        let Some(p) = found else {
            out.push(format!("{parent} (not found here)"));
            break;
        };
        let same = io::snapshot::sha256(&p).map(|h| h == sha).unwrap_or(false);
        let check = if same {
            "checksum matches"
        } else {
            "CHANGED since the child was made"
        };
        match io::read(&p) {
            Ok(s) => {
                out.push(format!("{} <- {} ({check})", s.provenance.stage, p.display()));
                next = (s.provenance.parent.clone(), s.provenance.parent_sha256.clone());
                child_dir = p.parent().map(Path::to_path_buf).unwrap_or_default();
            }
            Err(_) => {
                out.push(format!("{} ({check}; not a snapshot: an imported file)", p.display()));
                break;
            }
        }
    }
    out
}

/// `ssdem inspect FILE.h5`.
pub fn run(path: &Path) -> Result<()> {
    let snap = io::read(path)?;
    let sys = &snap.sys;
    let pv = &snap.provenance;
    let p = &sys.particles;
    let count = |f: &dyn Fn(usize) -> bool| (0..p.len()).filter(|&i| f(i)).count();
    // the report is written at once at the end, so that a reader that stops early
    // (`ssdem inspect X.h5 | head`) ends it quietly
    let mut o = String::new();
    macro_rules! say {
        ($($t:tt)*) => {{
            use std::fmt::Write as _;
            let _ = writeln!(o, $($t)*);
        }};
    }
    say!("{}", path.display());
    say!(
        "  stage        {} (ssdem {}){}{}",
        pv.stage,
        pv.version,
        if pv.branched { ", branched" } else { "" },
        if pv.state_of() != pv.stage {
            format!(
                "; holds the state of {} {} output, which later stages take as such",
                super::article(pv.state_of()),
                pv.state_of()
            )
        } else {
            String::new()
        }
    );
    if !pv.resume_key.is_empty() {
        say!(
            "  checkpoint   of an unfinished {} (begun at step {}): continue it with the same command and --resume; no stage reads it as input",
            pv.stage,
            pv.resume_start_step
        );
    }
    say!("  parent       {}", if pv.parent.is_empty() { "-" } else { &pv.parent });
    if !pv.parent_sha256.is_empty() {
        say!("  parent sha   {}", pv.parent_sha256);
    }
    for line in lineage(path, pv) {
        say!("  lineage      {line}");
    }
    say!("  command      {}", pv.command);
    say!("  step, time   {}, {:.3}", sys.step, sys.time);
    say!("  box          {} × {} (periodic x, y)", sys.lx, sys.ly);
    say!(
        "  spheres      {} silica ({} layer, {} removed), {} abrasive, {} tool",
        sys.n_silica(),
        count(&|i| p.status[i] == 1),
        count(&|i| p.status[i] == 2),
        count(&|i| p.species[i] == 1),
        count(&|i| p.species[i] == 2)
    );
    say!(
        "  joints       {} ({} broken), {:.2} joints per silica particle; {} break events",
        sys.joints.len(),
        sys.joints.n_broken(),
        sys.joints_per_particle(),
        sys.events.len()
    );
    say!(
        "  walls        upper z {:.4} vz {:.3e} mass {:.1}; tool x {:.3} vx {:.3e}",
        sys.walls.upper_z,
        sys.walls.upper_vz,
        sys.walls.upper_mass,
        sys.walls.tool_x,
        sys.walls.tool_vx
    );
    if sys.abrade_start.0 >= 0 {
        let nd0 = if sys.abrade_start_detached >= 0 {
            sys.abrade_start_detached.to_string()
        } else {
            "unknown".into()
        };
        let ms: Vec<String> = sys
            .milestones
            .list
            .iter()
            .map(|m| format!("{} (step {})", m.mark.label(), m.step))
            .collect();
        say!(
            "  abrasion     from step {} (t {:.3}), abrasion time {:.1}; N_d0 = {nd0} detached at its start; milestones: {}",
            sys.abrade_start.0,
            sys.abrade_start.1,
            sys.abrasion_time(),
            if ms.is_empty() { "none".to_string() } else { ms.join(", ") }
        );
    }
    let fr = &sys.frames;
    if fr.is_empty() {
        say!(
            "  frames       the final state only (output.frame_every {})",
            snap.scene.output.frame_every
        );
    } else {
        say!(
            "  frames       {} recorded, steps {}..{} every {} (asked {}), and the final state",
            fr.len(),
            fr.step[0],
            fr.step[fr.len() - 1],
            fr.interval,
            fr.base_every
        );
    }
    if let Some(r) = sys.series.last() {
        say!(
            "  last series  step {} t {:.1}: detached {}, broken {}, upper z {:.4}, tool force ({:.3e}, {:.3e}), kinetic {:.3e} ({} rows)",
            r.step,
            r.time,
            r.detached,
            r.broken,
            r.upper_z,
            r.force_x,
            r.force_z,
            r.kinetic,
            sys.series.len()
        );
    }
    let s = &snap.scene;
    say!(
        "  scene        seed {}; P̄ {:e} V̄ {:e} F̄_y {:e} α {} γ̄ {} dt {}; abrasive {} × {} spheres of d = {}; recirculate {}",
        s.seed,
        s.abrade.pressure,
        s.abrade.velocity,
        s.joint.yield_force,
        s.contact.damping,
        s.contact.adhesion,
        s.integration.dt,
        s.abrasive.grains,
        s.abrasive.spheres_per_grain,
        s.abrasive.sphere_diameter,
        s.abrade.recirculate
    );
    for line in terms(s) {
        say!("  physics      {line}");
    }
    let u = &s.units;
    say!(
        "  SI           P = {:.3e} Pa, V = {:.3} m/s, σ_y ≈ {:.3e} Pa (E = {:e} Pa, ρ = {} kg/m³){}",
        u.pressure_to_si(s.abrade.pressure),
        u.velocity_to_si(s.abrade.velocity),
        s.joint.yield_force * u.young_modulus / 2.0,
        u.young_modulus,
        u.density,
        u.time_unit_s().map(|t| format!(", T = {t:.3e} s")).unwrap_or_default()
    );
    if let Some(a) = &snap.analysis {
        say!("  analysis     {} bins; {}", a.h.len(), analysis_line(&a.summary));
    }
    use std::io::Write as _;
    match std::io::stdout().lock().write_all(o.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.context("cannot write the report to stdout"),
    }
}

/// The analysis summary's results in one line: where it was taken and the SSD metrics
/// (FORMAT.md's summary keys; `analyze --json` writes them all).
fn analysis_line(summary: &str) -> String {
    let Ok(s) = serde_json::from_str::<serde_json::Value>(summary) else {
        return "summary: not readable as JSON".into();
    };
    let num = |k: &str, digits: usize| s[k].as_f64().map_or("–".to_string(), |x| format!("{x:.digits$}"));
    let at = match (s["at"]["point"].as_str(), s["at"]["source"].as_str()) {
        (None | Some("final"), _) => "at the final state".into(),
        (Some(p), Some(src)) => format!("at {p} ({src})"),
        (Some(p), None) => format!("at {p}"),
    };
    let abraded = match s["n_abraded"].as_u64() {
        Some(k) => format!(" ({k} by the abrasion)"),
        None => String::new(),
    };
    format!(
        "{at}: abrasion time {}; N_d {}{abraded}; N_bj {}; cracks {}; SSD thickness {} R; crack depth p90 {} R below the mean surface; ML decay length {} ± {} R ({} R from h_r up); bulk density {}",
        num("abrasion_time", 1),
        s["n_detached"],
        s["n_broken"],
        s["n_cracks"],
        num("ssd_thickness", 2),
        num("crack_depth_p90", 2),
        num("decay_length_ml", 2),
        num("decay_length_ml_se", 2),
        num("ssd_decay_length_ml", 2),
        num("bulk_density", 4)
    )
}
