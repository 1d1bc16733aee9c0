//! `sinter` (§2.5, Fig. 4b): compress the loose sample between two plane walls to the target
//! packing, let it come to rest, then create a solid joint at every contact (surface gap
//! below `joint.bond_gap`; MODEL.md's choice 1e-3 R). No joint with any wall.
//!
//! The slab is compressed homogeneously along z (every free sphere's height and the ceiling
//! are scaled towards the floor each step, the ceiling descending at `sinter.wall_speed`, so
//! that no snow-plough forms under it) until the bulk packing (measured exactly, with
//! spherical segments, in the slab that leaves 2 R next to each wall) reaches
//! `silica.packing`. Whenever the ceiling's pressure exceeds `sinter.max_pressure` the
//! compression pauses until the sample is at rest; it resumes if the pressure has relaxed
//! below half the limit, otherwise the sample is jammed at that packing. A jammed sample is
//! then unloaded homogeneously too (the ceiling rises by a tenth of `sinter.wall_speed` per
//! unit time and every free sphere's height above the floor grows in the same ratio: the
//! compression run backwards, so that no gap opens under the ceiling) until its pressure
//! falls to `sinter.bond_pressure`, so that the contacts carry little load when the joints are
//! made: residual contact forces far above F̄_y would otherwise break joints as soon as the
//! sample is released. The joints themselves are not stress-free: MODEL.md's traction is
//! δ_nt = d − (R_i + R_j), so a pair joined across a surface gap g starts at K·g, up to
//! `joint.bond_gap`·K (1e-3, about 0.72 F̄_y at the defaults; 7 % of the joints of a
//! 48 × 48 × 30 body start above 0.3 F̄_y: README, "Choices and findings").
//! A background drag `sinter.drag` (this stage only) brings the sample to rest, so residual
//! contact forces stay of order max_pressure·(2R)², well under the yield force.

use super::checkpoint::{self, Checkpointer};
use super::{check_stepping_output, engine_for, inputs_of, load, require_stage, save, Common};
use crate::engine::{Drive, External, Planes};
use crate::error::Result;
use crate::math::separation;
use crate::model::{joints, Species, System};
use crate::neighbors::{Exclusions, VerletList};
use crate::physics::{joint, walls::sphere_volume_between};
use crate::progress::Progress;
use std::path::Path;

/// Solid fraction of the slab `[lo, hi]`.
pub fn slab_packing(sys: &System, lo: f64, hi: f64) -> f64 {
    if hi <= lo {
        return 0.0;
    }
    let p = &sys.particles;
    let v: f64 = (0..p.len()).map(|i| sphere_volume_between(p.pos[i][2], p.radius[i], lo, hi)).sum();
    v / (sys.lx * sys.ly * (hi - lo))
}

/// Creates a silica joint between every two silica spheres closer than `gap` (surface to
/// surface); returns the number made.
pub fn bond(sys: &mut System, gap: f64) -> usize {
    let p = &sys.particles;
    let n = p.len();
    let active: Vec<bool> = (0..n).map(|i| p.species[i] == Species::Silica as u8).collect();
    let excl = Exclusions::new(vec![0; n], &[]);
    let mut nl = VerletList::new(gap);
    nl.build(&p.pos, &p.radius, &active, &excl, &[], sys.lx, sys.ly);
    let mut made = 0;
    for &[i, j] in &nl.pairs {
        let (i, j) = (i as usize, j as usize);
        let d = separation(&p.pos[i], &p.pos[j], sys.lx, sys.ly);
        let dist = d.norm();
        if dist - p.radius[i] - p.radius[j] < gap {
            let n0 = d / dist;
            let (ai, aj) = joint::anchors(&n0, p.radius[i], p.radius[j], &p.quat[i], &p.quat[j]);
            let rest = p.radius[i] + p.radius[j];
            sys.joints.push(i, j, joints::SILICA, ai, aj, rest);
            made += 1;
        }
    }
    made
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Phase {
    Compress,
    Relax,
    Unload,
    Settle,
}

impl Phase {
    fn name(self) -> &'static str {
        match self {
            Phase::Compress => "compress",
            Phase::Relax => "relax",
            Phase::Unload => "unload",
            Phase::Settle => "settle",
        }
    }

    fn from_name(s: &str) -> Phase {
        match s {
            "relax" => Phase::Relax,
            "unload" => Phase::Unload,
            "settle" => Phase::Settle,
            _ => Phase::Compress,
        }
    }
}

/// Homogeneous compression along z: the ceiling comes down by `dz` and every free sphere's
/// height above the floor shrinks in the same ratio (a negative `dz`, the unloading, raises
/// the ceiling and stretches the heights alike).
fn squeeze(e: &mut crate::engine::Engine, dz: f64) {
    let pl = e.drive.external.planes.as_mut().expect("sintering planes");
    let ratio = 1.0 - dz / (pl.hi - pl.lo);
    pl.hi = pl.lo + (pl.hi - pl.lo) * ratio;
    let lo = pl.lo;
    let p = &mut e.sys.particles;
    for i in 0..p.len() {
        if p.is_free(i) {
            p.pos[i][2] = lo + (p.pos[i][2] - lo) * ratio;
        }
    }
    // a frame of this step shows the state after the squeeze (the last frame of a run that
    // stops here is its final state)
    e.sys.frames.refresh_last(e.sys.step, &e.sys.particles.pos);
}

/// FORMAT.md's continuation of a sinter output. A sintering runs to its own end (jammed or
/// packed, unloaded, settled, bonded), so it has nothing left to go on with, and sintering a
/// bonded body again would bond it twice: no step is taken, and the output holds the input's
/// state, with a warning, as compact does for a sample already at rest.
fn sintered_already(input: &Path, out: &Path, inp: super::Input, c: &Common) -> Result<()> {
    c.in_pool(|| {
        let (e, s, prov) = engine_for(inp.snap, Drive::default());
        let live = super::live::Live::start(c, &e.sys)?;
        crate::say!(
            "warning: sinter: {} is bonded already (a sintering runs to its own end, so there is nothing to continue; an interrupted one goes on from its checkpoint with --resume): no step was taken, and {} holds its state",
            input.display(),
            out.display()
        );
        save(out, &e, &s, prov)?;
        live.finish(&e.sys)?;
        crate::say!("sinter: 0 steps (bonded already); {} joints -> {}", e.sys.joints.len(), out.display());
        Ok(())
    })
}

/// `ssdem sinter IN.h5 -o OUT.h5`.
pub fn run(input: &Path, out: &Path, c: &Common) -> Result<()> {
    let _lock = check_stepping_output(out, input, c)?;
    let _mcap_lock = super::live::check(input, out, c)?;
    let mut inp = load(input, "sinter", c)?;
    require_stage(input, &inp, "sinter", inputs_of("sinter").unwrap_or_default())?;
    if inp.parent_stage == "sinter" {
        return sintered_already(input, out, inp, c);
    }
    let s = inp.snap.scene.clone();
    super::regime::check("sinter", &s, &inp.snap.sys, c)?;
    let key = checkpoint::command_key("sinter", &inp.snap.provenance, "", &s);
    let (_, top) = inp.snap.sys.z_extent();
    let mut planes = Planes {
        lo: 0.0,
        hi: top + 0.01,
        v_hi: 0.0,
    };
    // loop state (kept in checkpoints)
    let mut phase = Phase::Compress;
    let mut reason = String::from("sinter.max_steps reached");
    let mut cycles = 0u64;
    let mut start_step = inp.snap.sys.step;
    let mut resumed = false;
    if let Some((ck, s0, st)) = checkpoint::try_resume("sinter", out, &key, c)? {
        phase = Phase::from_name(st["phase"].as_str().unwrap_or("compress"));
        reason = st["reason"].as_str().unwrap_or_default().to_string();
        cycles = st["cycles"].as_u64().unwrap_or(0);
        // the walls' heights as bit patterns: exact whatever the JSON float parser does
        let bits = |k: &str, or: f64| st[k].as_u64().map(f64::from_bits).unwrap_or(or);
        planes = Planes {
            lo: bits("lo_bits", planes.lo),
            hi: bits("hi_bits", planes.hi),
            v_hi: 0.0,
        };
        inp.snap.sys = ck.sys;
        start_step = s0;
        resumed = true;
    }
    let drive = Drive {
        external: External {
            planes: Some(planes),
            drag: s.sinter.drag,
        },
        ..Default::default()
    };
    let mut ck = Checkpointer::new(out, c.checkpoint_every, &key, start_step)?;
    c.in_pool(|| {
        let (mut e, s, prov) = engine_for(inp.snap, drive);
        let mut live = super::live::Live::start(c, &e.sys)?;
        if !resumed {
            e.prime();
        }
        let n = e.sys.particles.len();
        // the steps this process runs (a resumed run's count starts at the checkpoint's)
        let run_from = e.sys.step;
        let area = e.sys.lx * e.sys.ly;
        let bar = Progress::new("sinter", Some(s.sinter.max_steps), c.quiet);
        let done = |e: &crate::engine::Engine| (e.sys.step - start_step) as u64;
        // Compress, and whenever the ceiling's pressure passes sinter.max_pressure, pause and
        // relax; resume if the pressure has fallen below half of it, stop (jammed) if not.
        let mut packing = 0.0;
        while done(&e) < s.sinter.max_steps {
            e.step();
            let steps = done(&e);
            if phase == Phase::Unload {
                squeeze(&mut e, -0.1 * s.sinter.wall_speed * s.integration.dt);
            }
            if phase == Phase::Compress {
                if e.ceiling_force / area >= s.sinter.max_pressure {
                    phase = Phase::Relax;
                    cycles += 1;
                } else {
                    squeeze(&mut e, s.sinter.wall_speed * s.integration.dt);
                }
            }
            // streamed after the squeeze, which refreshes the step's frame: the stream shows
            // what the snapshot keeps
            live.after_step(&e.sys)?;
            if steps.is_multiple_of(super::HEALTH_EVERY) {
                super::check_blow_up("sinter", out, &e, &s, &prov).inspect_err(|_| bar.finish_quiet())?;
            }
            // the unloading ends at its own cadence (sinter.unload_check_every); every
            // other phase is checked every 50 steps
            let unloading = phase == Phase::Unload && steps.is_multiple_of(s.sinter.unload_check_every);
            if steps.is_multiple_of(50) || unloading {
                if steps.is_multiple_of(50) {
                    // the unloading's own checks need only the pressure
                    let pl = e.drive.external.planes.expect("sintering planes");
                    packing = slab_packing(&e.sys, pl.lo + 2.0, pl.hi - 2.0);
                }
                let pressure = e.ceiling_force / area;
                let ke = e.kinetic() / n as f64;
                match phase {
                    Phase::Compress if packing >= s.silica.packing => {
                        phase = Phase::Settle;
                        reason = format!("target packing {} reached", s.silica.packing);
                    }
                    Phase::Relax if ke < s.sinter.rest_kinetic => {
                        if pressure < 0.5 * s.sinter.max_pressure {
                            phase = Phase::Compress;
                        } else {
                            reason = format!("jammed at wall pressure {pressure:.2e} after {cycles} compress–relax cycles");
                            phase = Phase::Unload;
                        }
                    }
                    Phase::Unload if unloading && pressure <= s.sinter.bond_pressure => {
                        reason.push_str(&format!(", unloaded to {pressure:.2e}"));
                        phase = Phase::Settle;
                    }
                    Phase::Settle if ke < s.sinter.rest_kinetic => break,
                    _ => {}
                }
                if steps.is_multiple_of(500) {
                    bar.update(steps, format!("packing {packing:.4}  p {pressure:.2e}  ke/N {ke:.1e}"));
                }
            }
            let interrupted = ck.interrupted(e.sys.step);
            if interrupted || ck.due(steps) {
                // a checkpoint never holds a blown-up state
                super::check_blow_up("sinter", out, &e, &s, &prov).inspect_err(|_| bar.finish_quiet())?;
                let pl = e.drive.external.planes.expect("sintering planes");
                let state = serde_json::json!({
                    "phase": phase.name(), "reason": reason, "cycles": cycles,
                    "lo": pl.lo, "hi": pl.hi, "lo_bits": pl.lo.to_bits(), "hi_bits": pl.hi.to_bits(),
                });
                ck.write_with(&e, &s, &prov, state)?;
                if interrupted {
                    bar.finish();
                    return Err(checkpoint::interrupted_error("sinter", e.sys.step, ck.path(), c));
                }
            }
        }
        let wall = bar.finish();
        // the last steps since the last check (the settling ends the loop anywhere)
        super::check_blow_up("sinter", out, &e, &s, &prov)?;
        let steps = done(&e);
        let pl = e.drive.external.planes.expect("planes");
        // the ceiling's pressure when the joints are made, after the settling
        let bonded_at = e.ceiling_force / area;
        let made = bond(&mut e.sys, s.joint.bond_gap);
        e.drive.external = External { planes: None, drag: 0.0 };
        e.topology_changed();
        // the stored forces are those of the stored state and laws: the joints just made, no
        // planes (compact evaluates them again after adding the tool and the grains)
        e.prime();
        e.record_series();
        let jpp = e.sys.joints_per_particle();
        // saved first: the report is the last thing a stage does, after its output exists
        save(out, &e, &s, prov)?;
        live.finish(&e.sys)?;
        ck.remove();
        crate::say!(
            "sinter: {steps} steps ({reason}); bulk packing {packing:.4}, slab {:.2} thick; bonded at wall pressure {bonded_at:.2e}; {made} joints, {jpp:.2} joints per particle; {} -> {}",
            pl.hi - pl.lo,
            super::run_rate(((e.sys.step - run_from) * n as i64) as f64, wall, e.sys.step - run_from, resumed),
            out.display()
        );
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// `bond` makes one silica joint for every two silica spheres whose surfaces are closer
    /// than the gap, across the periodic x and y boundaries too, and no other: checked against
    /// every pair and its nine periodic images, without the neighbour list or `separation`.
    #[test]
    fn bond_joins_every_close_silica_pair_once_and_no_other() {
        let (lx, ly, gap) = (9.0, 7.0, 0.3);
        let mut sys = System {
            lx,
            ly,
            ..Default::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for k in 0..90 {
            let species = if k % 10 == 0 { Species::Tool } else { Species::Silica };
            let x = [rng.gen_range(0.0..lx), rng.gen_range(0.0..ly), rng.gen_range(0.0..6.0)];
            sys.particles.push(x, rng.gen_range(0.5..0.7), species, -1);
            let i = sys.particles.len() - 1;
            // turned spheres: the anchors are in each sphere's own frame
            let h = 0.5f64.sqrt();
            sys.particles.quat[i] = if k % 3 == 0 { [h, 0.0, h, 0.0] } else { [1.0, 0.0, 0.0, 0.0] };
        }
        let made = bond(&mut sys, gap);
        let p = &sys.particles;
        // the shortest image of j seen from i, by trying the nine
        let shortest = |i: usize, j: usize| -> [f64; 3] {
            let mut best = [f64::INFINITY; 3];
            for sx in [-1.0, 0.0, 1.0] {
                for sy in [-1.0, 0.0, 1.0] {
                    let d = [
                        p.pos[j][0] + sx * lx - p.pos[i][0],
                        p.pos[j][1] + sy * ly - p.pos[i][1],
                        p.pos[j][2] - p.pos[i][2],
                    ];
                    if d.iter().map(|c| c * c).sum::<f64>() < best.iter().map(|c| c * c).sum::<f64>() {
                        best = d;
                    }
                }
            }
            best
        };
        let mut expected = std::collections::BTreeMap::new();
        let mut across = 0;
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let d = shortest(i, j);
                let dist = d.iter().map(|c| c * c).sum::<f64>().sqrt();
                let silica = p.species[i] == Species::Silica as u8 && p.species[j] == Species::Silica as u8;
                if silica && dist - p.radius[i] - p.radius[j] < gap {
                    expected.insert((i as u32, j as u32), d);
                    across += usize::from((p.pos[j][0] - p.pos[i][0] - d[0]).abs() > 1.0 || (p.pos[j][1] - p.pos[i][1] - d[1]).abs() > 1.0);
                }
            }
        }
        assert!(
            expected.len() > 40 && across > 3,
            "{} pairs, {across} across a boundary",
            expected.len()
        );
        assert_eq!(made, expected.len());
        let j = &sys.joints;
        let found: std::collections::BTreeSet<(u32, u32)> = j.pairs.iter().map(|&[a, b]| (a, b)).collect();
        assert_eq!(found.len(), j.len(), "no pair joined twice");
        assert_eq!(found, expected.keys().copied().collect(), "the joined pairs");
        for b in 0..j.len() {
            let [a, c] = j.pairs[b];
            let (ia, ic) = (a as usize, c as usize);
            assert_eq!(j.kind[b], joints::SILICA);
            assert_eq!(j.rest_length[b], p.radius[ia] + p.radius[ic], "stress-free at contact");
            // each anchor points from its sphere's centre towards the other, a radius long,
            // once turned by the sphere's orientation
            let d = expected[&(a, c)];
            let n = crate::math::Vector3::from(d).normalize();
            let world = |k: usize, anchor: &[f64; 3]| crate::math::q(&p.quat[k]) * crate::math::Vector3::from(*anchor);
            assert!((world(ia, &j.anchor_i[b]) - n * p.radius[ia]).norm() < 1e-12, "anchor on {a}");
            assert!((world(ic, &j.anchor_j[b]) + n * p.radius[ic]).norm() < 1e-12, "anchor on {c}");
        }
    }
}
