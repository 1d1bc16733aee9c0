//! `inspect`: a readable summary of a snapshot (stage, lineage, counts, time, the last series
//! row, the scene's main keys).

use crate::error::Result;
use crate::io;
use std::path::Path;

/// `ssdem inspect FILE.h5`.
pub fn run(path: &Path) -> Result<()> {
    let snap = io::read(path)?;
    let sys = &snap.sys;
    let pv = &snap.provenance;
    let p = &sys.particles;
    let count = |f: &dyn Fn(usize) -> bool| (0..p.len()).filter(|&i| f(i)).count();
    println!("{}", path.display());
    println!(
        "  stage        {} (ssdem {}){}",
        pv.stage,
        pv.version,
        if pv.branched { ", branched" } else { "" }
    );
    println!("  parent       {}", if pv.parent.is_empty() { "-" } else { &pv.parent });
    if !pv.parent_sha256.is_empty() {
        println!("  parent sha   {}", pv.parent_sha256);
    }
    println!("  command      {}", pv.command);
    println!("  step, time   {}, {:.3}", sys.step, sys.time);
    println!("  box          {} × {} (periodic x, y)", sys.lx, sys.ly);
    println!(
        "  spheres      {} silica ({} layer, {} removed), {} abrasive, {} tool",
        sys.n_silica(),
        count(&|i| p.status[i] == 1),
        count(&|i| p.status[i] == 2),
        count(&|i| p.species[i] == 1),
        count(&|i| p.species[i] == 2)
    );
    println!(
        "  joints       {} ({} broken), {:.2} joints per silica particle; {} break events",
        sys.joints.len(),
        sys.joints.n_broken(),
        sys.joints_per_particle(),
        sys.events.len()
    );
    println!(
        "  walls        upper z {:.4} vz {:.3e} mass {:.1}; tool x {:.3} vx {:.3e}",
        sys.walls.upper_z, sys.walls.upper_vz, sys.walls.upper_mass, sys.walls.tool_x, sys.walls.tool_vx
    );
    if let Some(r) = sys.series.last() {
        println!(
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
    println!(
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
    let u = &s.units;
    println!(
        "  SI           P = {:.3e} Pa, V = {:.3} m/s, σ_y ≈ {:.3e} Pa (E = {:e} Pa, ρ = {} kg/m³){}",
        u.pressure_to_si(s.abrade.pressure),
        u.velocity_to_si(s.abrade.velocity),
        s.joint.yield_force * u.young_modulus / 2.0,
        u.young_modulus,
        u.density,
        u.time_unit_s().map(|t| format!(", T = {t:.3e} s")).unwrap_or_default()
    );
    if let Some(a) = &snap.analysis {
        println!(
            "  analysis     {} bins; summary: {}",
            a.h.len(),
            a.summary.lines().take(12).collect::<Vec<_>>().join(" ")
        );
    }
    Ok(())
}
