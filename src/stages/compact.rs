//! `compact` (§2.5, Fig. 4c–d): insert the tool and the abrasive grains under the first body,
//! attach the top layer to the upper wall, then bring the wall down under P̄ until at rest.
//!
//! - Tool: a square lattice of adjacent spheres of `tool.sphere_diameter` (MODEL.md choice),
//!   centres at z = its radius.
//! - Grains: `abrasive.grains` clumps of `abrasive.spheres_per_grain` spheres (the paper's
//!   2×2 plate), lying flat with a random in-plane angle (`abrasive.orientation = "flat"`,
//!   the state they reach under pressure) or with a uniformly random 3-D orientation
//!   (`"random"`, which takes far longer to compact); joints between their touching spheres
//!   are abrasive (unbreakable). Each grain is dropped onto the tool (onto other grains only
//!   where crowded) at the lowest landing among random places, without overlap by
//!   construction.
//! - The first body is lowered onto the grains, `compact.gap_margin` above contact; spheres
//!   whose centres lie within `silica.top_layer` of its top become the wall layer (status 1).
//! - "At rest": mean kinetic energy per mobile sphere < `compact.rest_kinetic`, wall speed <
//!   `compact.rest_speed` and |F_layer − P̄·A| < `compact.rest_force`·P̄·A, at three checks
//!   `compact.check_every` steps apart. The wall's approach speed is capped at
//!   `compact.approach_speed` so that the first body does not hit the grains.
//! - Continuation: on a compact output (one stopped by `compact.max_steps` before it came to
//!   rest, say) `compact` inserts nothing and goes on settling for up to `compact.max_steps`
//!   more steps, from the quiet checks it had in a row (`/ssdem/state` attribute
//!   `compact_calm`). Its checks fall every `compact.check_every` steps from its own start, so
//!   N then M steps give the bits of N + M in one run when N is a multiple of
//!   `compact.check_every`.

use super::checkpoint::{self, Checkpointer};
use super::{check_stepping_output, engine_for, inputs_of, load, require_stage, save, Common};
use crate::engine::Drive;
use crate::error::{bail, Result};
use crate::math::{a, q_store, Quaternion, UnitQuaternion, Vector3};
use crate::model::{grains, joints, Species, Status, System};
use crate::physics::joint;
use crate::progress::Progress;
use crate::scene::Scene;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// A uniformly random rotation (Shoemake's method).
fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.gen(), rng.gen(), rng.gen());
    let tau = 2.0 * std::f64::consts::PI;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    UnitQuaternion::new_normalize(Quaternion::new(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    ))
}

/// Adds the tool lattice (centres at z = its radius): MODEL.md's adjacent spheres, as many
/// per side as fit the periodic box to the nearest whole number, spaced evenly, so that the
/// lattice is periodic; where lx or ly is not a multiple of the diameter the spacing is
/// lx/nx (ly/ny), up to half a diameter per side from it (a 25-wide box of diameter 2: 13
/// spheres at 1.92, overlapping by 0.08).
pub fn add_tool(sys: &mut System, diameter: f64) {
    let r = 0.5 * diameter;
    let nx = (sys.lx / diameter).round().max(1.0) as usize;
    let ny = (sys.ly / diameter).round().max(1.0) as usize;
    let (sx, sy) = (sys.lx / nx as f64, sys.ly / ny as f64);
    for iy in 0..ny {
        for ix in 0..nx {
            sys.particles
                .push([(ix as f64 + 0.5) * sx, (iy as f64 + 0.5) * sy, r], r, Species::Tool, -1);
        }
    }
}

/// The lowest height shift at which the `moving` spheres (positions, radii) clear every
/// sphere of `fixed` from above: for each pair within horizontal reach, the vertical
/// separation must be at least sqrt((r_a + r_b)² − h²).
pub fn clearance(moving: &[([f64; 3], f64)], fixed: &[([f64; 3], f64)], lx: f64, ly: f64) -> f64 {
    let mut lift = f64::NEG_INFINITY;
    for (xm, rm) in moving {
        for (xf, rf) in fixed {
            let d = crate::math::separation(xf, xm, lx, ly);
            let reach = rm + rf;
            let h2 = d.x * d.x + d.y * d.y;
            if h2 < reach * reach {
                lift = lift.max(xf[2] + (reach * reach - h2).sqrt() - xm[2]);
            }
        }
    }
    lift
}

/// Drops the grains one by one onto the tool and the grains already there (no overlap by
/// construction), `margin` above the contact, each at the lowest landing found among random
/// places and angles.
pub fn add_grains(sys: &mut System, s: &Scene, margin: f64, rng: &mut ChaCha8Rng) -> Result<()> {
    let (n, d) = (s.abrasive.spheres_per_grain, s.abrasive.sphere_diameter);
    let r = 0.5 * d;
    let shape = grains::shape(n, d);
    let bonds = grains::bonds(n, d);
    let p = &sys.particles;
    let mut fixed: Vec<([f64; 3], f64)> = (0..p.len())
        .filter(|&i| p.species[i] == Species::Tool as u8)
        .map(|i| (p.pos[i], p.radius[i]))
        .collect();
    let tool_only = fixed.len();
    for g in 0..s.abrasive.grains {
        // lowest landing: among random places and angles, the first that rests on the tool
        // alone, else the lowest found (grains stack only where they must)
        let mut best: Option<(f64, UnitQuaternion<f64>, Vec<Vector3<f64>>)> = None;
        for _ in 0..2000 {
            let rot = if s.abrasive.orientation == "random" {
                random_rotation(rng)
            } else {
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rng.gen::<f64>() * std::f64::consts::TAU)
            };
            let c = Vector3::new(rng.gen::<f64>() * sys.lx, rng.gen::<f64>() * sys.ly, 0.0);
            let world: Vec<Vector3<f64>> = shape.iter().map(|o| rot * o + c).collect();
            let moving: Vec<([f64; 3], f64)> = world.iter().map(|w| (a(w), r)).collect();
            let floor = world.iter().map(|w| r - w.z).fold(f64::NEG_INFINITY, f64::max);
            let on_tool = clearance(&moving, &fixed[..tool_only], sys.lx, sys.ly).max(floor);
            let lift = clearance(&moving, &fixed, sys.lx, sys.ly).max(floor);
            let better = best.as_ref().is_none_or(|b| lift < b.0);
            if better {
                best = Some((lift, rot, world));
            }
            if lift <= on_tool {
                break;
            }
        }
        let Some((lift, rot, mut world)) = best else {
            bail!("compact: cannot place abrasive grain {g}");
        };
        let lift = lift + margin;
        for w in world.iter_mut() {
            w.z += lift;
        }
        let qs = q_store(&rot);
        let first = sys.particles.len();
        for w in &world {
            let mut x = a(w);
            crate::math::wrap(&mut x[0], sys.lx);
            crate::math::wrap(&mut x[1], sys.ly);
            let k = sys.particles.push(x, r, Species::Abrasive, g as i64);
            sys.particles.quat[k] = qs;
            fixed.push((x, r));
        }
        for &(u, v) in &bonds {
            let n0 = (world[v] - world[u]).normalize();
            let (ai, aj) = joint::anchors(&n0, r, r, &qs, &qs);
            sys.joints.push(first + u, first + v, joints::ABRASIVE, ai, aj, d);
        }
    }
    Ok(())
}

/// Inserts tool and grains under the first body, lowers it onto them, and attaches its top
/// layer to the upper wall.
pub fn insert(sys: &mut System, s: &Scene) -> Result<()> {
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed ^ 0x9e37_79b9_7f4a_7c15);
    let margin = s.compact.gap_margin;
    let n_silica = sys.particles.len();
    // move the first body far up, out of the way
    let (bottom, _) = sys.z_extent();
    let p = &mut sys.particles;
    for i in 0..n_silica {
        p.pos[i][2] += 1e3 - bottom;
    }
    add_tool(sys, s.tool.sphere_diameter);
    add_grains(sys, s, margin, &mut rng)?;
    // lower it onto the grains and the tool
    let p = &sys.particles;
    let moving: Vec<([f64; 3], f64)> = (0..n_silica).map(|i| (p.pos[i], p.radius[i])).collect();
    let fixed: Vec<([f64; 3], f64)> = (n_silica..p.len()).map(|i| (p.pos[i], p.radius[i])).collect();
    let shift = clearance(&moving, &fixed, sys.lx, sys.ly) + margin;
    let p = &mut sys.particles;
    let mut top = f64::NEG_INFINITY;
    for i in 0..n_silica {
        p.pos[i][2] += shift;
        top = top.max(p.pos[i][2] + p.radius[i]);
    }
    let mut mass = 0.0;
    for i in 0..n_silica {
        mass += p.mass[i];
        if p.pos[i][2] > top - s.silica.top_layer {
            p.status[i] = Status::Layer as u8;
        }
        p.vel[i] = [0.0; 3];
        p.omega[i] = [0.0; 3];
    }
    sys.walls.upper_z = top;
    sys.walls.upper_vz = 0.0;
    sys.walls.upper_mass = s.upper.mass.unwrap_or(mass);
    sys.walls.tool_x = 0.0;
    sys.walls.tool_vx = 0.0;
    Ok(())
}

/// |F_layer − P̄·A| / P̄·A, the wall's force imbalance of the rest test (0 without a load).
pub fn imbalance(layer_force_z: f64, load: f64) -> f64 {
    if load > 0.0 {
        (layer_force_z - load).abs() / load
    } else {
        0.0
    }
}

/// One check of the rest test: kinetic energy per free sphere, the wall's speed and its force
/// imbalance all under the scene's thresholds (`compact.rest_kinetic`, `rest_speed`,
/// `rest_force`). Three in a row are rest.
pub fn quiet(s: &Scene, ke: f64, speed: f64, imbalance: f64) -> bool {
    ke < s.compact.rest_kinetic && speed < s.compact.rest_speed && imbalance < s.compact.rest_force
}

/// The upper wall's drag rate while compacting: `compact.wall_drag`, lowered where it would
/// hold the approach below `compact.approach_speed`. Under P̄·A alone the drag −c·M_w·v gives
/// the wall the terminal speed P̄·A/(c·M_w); a heavy body (M_w grows with the thickness and
/// the box) would creep towards the grains far below the cap and end `compact.max_steps` still
/// falling, unloaded, so that the abrasion would start with a free fall onto the grains. The
/// rate is therefore c = min(`compact.wall_drag`, P̄·A/(M_w·`compact.approach_speed`)): the
/// approach runs at the cap, and the drag damps the wall's bounce on the grains once they
/// carry it.
pub fn approach_drag(s: &Scene, sys: &System, pressure: f64) -> f64 {
    let c = s.compact.wall_drag;
    let (cap, mass) = (s.compact.approach_speed, sys.walls.upper_mass);
    if cap > 0.0 && mass > 0.0 && pressure > 0.0 {
        c.min(pressure * sys.lx * sys.ly / (mass * cap))
    } else {
        c
    }
}

/// `ssdem compact IN.h5 -o OUT.h5`: compacts a sinter output, or continues a compact one.
pub fn run(input: &Path, out: &Path, c: &Common) -> Result<()> {
    let _lock = check_stepping_output(out, input, c)?;
    let _mcap_lock = super::live::check(input, out, c)?;
    let mut inp = load(input, "compact", c)?;
    require_stage(input, &inp, "compact", inputs_of("compact").unwrap_or_default())?;
    // a compact output goes on settling: its grains are in, its forces are those it stored,
    // and the quiet checks it had in a row carry on
    let continuing = inp.parent_stage == "compact";
    let s = inp.snap.scene.clone();
    super::regime::check("compact", &s, &inp.snap.sys, c)?;
    let key = checkpoint::command_key("compact", &inp.snap.provenance, "", &s);
    let mut start_step = inp.snap.sys.step;
    // loop state: steps are counted from start_step; `calm` checks in a row; breaks before
    let mut calm = if continuing { inp.snap.sys.compact_calm.unwrap_or(0) } else { 0 };
    let mut broken0: Option<usize> = None;
    // the last rest check's (ke/N, |v_wall|, imbalance), for a report that did not rest
    let mut last_check: Option<(f64, f64, f64)> = None;
    let mut resumed = false;
    if let Some((ck, s0, st)) = checkpoint::try_resume("compact", out, &key, c)? {
        calm = st["calm"].as_u64().unwrap_or(0) as u32;
        broken0 = st["broken0"].as_u64().map(|b| b as usize);
        last_check = serde_json::from_value(st["last"].clone()).ok();
        inp.snap.sys = ck.sys;
        start_step = s0;
        resumed = true;
    }
    if !resumed && !continuing {
        insert(&mut inp.snap.sys, &s)?;
    }
    let pressure = s.compact_pressure();
    let drive = Drive {
        pressure,
        max_wall_speed: s.compact.approach_speed,
        wall_drag: approach_drag(&s, &inp.snap.sys, pressure),
        ..Default::default()
    };
    let mut ck = Checkpointer::new(out, c.checkpoint_every, &key, start_step)?;
    c.in_pool(|| {
        let (mut e, s, prov) = engine_for(inp.snap, drive);
        if continuing {
            e.sys.drop_closing_row(e.series_every);
        }
        let mut live = super::live::Live::start(c, &e.sys)?;
        if !resumed && !continuing {
            e.prime();
        }
        // the steps this process runs (a resumed run's count starts at the checkpoint's)
        let run_from = e.sys.step;
        let area = e.sys.lx * e.sys.ly;
        let load = pressure * area;
        let n_mobile = (0..e.sys.particles.len()).filter(|&i| e.sys.particles.is_free(i)).count().max(1);
        let bar = Progress::new("compact", Some(s.compact.max_steps), c.quiet);
        let broken0 = broken0.unwrap_or(e.n_broken);
        let done = |e: &crate::engine::Engine| (e.sys.step - start_step) as u64;
        // a compact output that came to rest has nothing left to settle: no step is taken
        let mut at_rest = continuing && calm >= 3;
        if at_rest {
            crate::say!(
                "warning: compact: {} is at rest already ({calm} quiet checks in a row): no step was taken, and {} holds its state",
                input.display(),
                out.display()
            );
        }
        let mut last = last_check;
        while !at_rest && done(&e) < s.compact.max_steps {
            e.step();
            live.after_step(&e.sys)?;
            let steps = done(&e);
            let state = |calm: u32, last: Option<(f64, f64, f64)>| serde_json::json!({"calm": calm, "broken0": broken0, "last": last});
            let interrupted = ck.interrupted(e.sys.step);
            let saving = interrupted || ck.due(steps);
            // a checkpoint never holds a blown-up state
            if saving || steps.is_multiple_of(super::HEALTH_EVERY) {
                super::check_blow_up("compact", out, &e, &s, &prov).inspect_err(|_| bar.finish_quiet())?;
            }
            if steps.is_multiple_of(s.compact.check_every) {
                let ke = e.kinetic() / n_mobile as f64;
                let vz = e.sys.walls.upper_vz.abs();
                let imbalance = imbalance(e.layer_force_z, load);
                let quiet = quiet(&s, ke, vz, imbalance);
                calm = if quiet { calm + 1 } else { 0 };
                last = Some((ke, vz, imbalance));
                bar.update(steps, format!("ke/N {ke:.1e}  |v_wall| {vz:.1e}  imbalance {imbalance:.2}"));
                if calm >= 3 {
                    at_rest = true;
                    break;
                }
            }
            // after this step's rest check, so that a resumed run goes on from the same calm
            // count as an uninterrupted one
            if saving {
                ck.write_with(&e, &s, &prov, state(calm, last))?;
            }
            if interrupted {
                bar.finish();
                return Err(checkpoint::interrupted_error("compact", e.sys.step, ck.path(), c));
            }
        }
        let wall = bar.finish();
        // the last steps since the last check (the rest test or compact.max_steps ends the
        // loop anywhere)
        super::check_blow_up("compact", out, &e, &s, &prov)?;
        let steps = done(&e);
        e.record_series();
        let n = e.sys.particles.len();
        let status = match (at_rest, last) {
            (true, _) => "at rest".to_string(),
            (false, Some((ke, vz, im))) => format!(
                "NOT at rest (compact.max_steps reached; the last check had ke/N = {ke:.1e}, |v_wall| = {vz:.1e}, |F_wall − P̄·A| = {:.0}% of P̄·A, against the rest test's thresholds",
                100.0 * im
            ) + ")",
            (false, None) => "NOT at rest (compact.max_steps reached before any rest check; the rest test's thresholds)".to_string(),
        };
        // saved first: the report is the last thing a stage does, after its output exists
        e.sys.compact_calm = Some(calm);
        save(out, &e, &s, prov)?;
        live.finish(&e.sys)?;
        ck.remove();
        crate::say!(
            "compact: {steps} steps, {status}: ke/N < {:.0e}, |v_wall| < {:.0e}, |F_wall − P̄·A| < {:.0}% of P̄·A = {:.3e}, at 3 checks {} steps apart; upper wall at z = {:.3}, its drag {:.2e} per T; {} joints broke; {} -> {}",
            s.compact.rest_kinetic,
            s.compact.rest_speed,
            100.0 * s.compact.rest_force,
            load,
            s.compact.check_every,
            e.sys.walls.upper_z,
            e.drive.wall_drag,
            e.n_broken - broken0,
            super::run_rate(((e.sys.step - run_from) * n as i64) as f64, wall, e.sys.step - run_from, resumed),
            out.display()
        );
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The drag leaves the approach at the cap: a heavy body's rate is lowered so that its
    /// terminal speed under P̄·A, P̄·A/(c·M_w), is `compact.approach_speed`; a light one keeps
    /// `compact.wall_drag`, and without a cap or a pressure the drag is the scene's.
    #[test]
    fn the_drag_leaves_the_approach_at_the_cap() {
        let s = Scene::default();
        let mut sys = System {
            lx: 48.0,
            ly: 48.0,
            ..Default::default()
        };
        let (p, cap) = (s.abrade.pressure, s.compact.approach_speed);
        let load = p * 48.0 * 48.0;
        sys.walls.upper_mass = 1e4;
        let c = approach_drag(&s, &sys, p);
        assert!(c < s.compact.wall_drag, "{c}");
        let terminal = load / (c * sys.walls.upper_mass);
        assert!(
            (terminal - cap).abs() <= 1e-12 * cap,
            "terminal speed {terminal} against the cap {cap}"
        );
        // the scene's rate alone held a 48 × 48 body of about 1e4 (30 thick) at a third of the cap
        assert!(load / (s.compact.wall_drag * 1e4) < 0.35 * cap);
        sys.walls.upper_mass = 1.0;
        assert_eq!(approach_drag(&s, &sys, p), s.compact.wall_drag);
        assert_eq!(approach_drag(&s, &sys, 0.0), s.compact.wall_drag);
        let mut uncapped = s.clone();
        uncapped.compact.approach_speed = 0.0;
        sys.walls.upper_mass = 1e4;
        assert_eq!(approach_drag(&uncapped, &sys, p), s.compact.wall_drag);
    }
}
