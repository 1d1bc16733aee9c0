//! `bench`: speed of the step loop, measured, never assumed.
//!
//! - `ssdem bench --scene FILE` loads the shared benchmark scene (see
//!   [`crate::io::bench_scene`]) and steps it with ssdem's own laws and integrator: type 1
//!   free; type 2 driven at (0.001, 0, 0) (as the tool); type 3 held at zero x, y velocity and
//!   pushed with F_z = −0.001 each — here as a layer rigid with an upper wall carrying
//!   −0.001·N₃ (one vertical degree of freedom for the group instead of one per sphere);
//!   joints stress-free at the given rest lengths, unbreakable for the measurement; K = 1,
//!   dt = 0.1, α = 0.3. Only the stepping loop is timed.
//! - `ssdem bench --scale` does the same on generated bonded FCC blocks of 1e4, 1e5 and 1e6
//!   spheres ([`fcc_block`]: made as the shared scene was, with its slight overlaps of joined
//!   spheres and its unjoined neighbours), one line each, and on 1e7 where
//!   the memory available holds it, judged from the 1e6 block's peak (else a line says why not).
//! - `ssdem bench --scene FILE --tile N` steps the scene repeated N × N times in x and y
//!   (N = 11 makes the 8k scene 968,000 spheres): the same structure, so the rate per sphere
//!   compares with the scene's own, while the FCC blocks have nearly twice its joints per
//!   sphere.

use super::Common;
use crate::engine::{Drive, Engine};
use crate::error::Result;
use crate::io::bench_scene::{self, BenchParticle, BenchScene};
use crate::math::separation;
use crate::model::{joints, Species, Status, System};
use crate::physics::{joint, Laws};
use crate::scene::Scene;
use rand::{Rng, SeedableRng};
use std::time::Instant;

/// The measured rate of one run.
#[derive(Clone, Debug)]
pub struct Rate {
    /// Particles.
    pub particles: usize,
    /// Joints.
    pub joints: usize,
    /// Joints between two spheres of the rigid layer (type 3): the engine skips them, since
    /// their forces are internal to one rigid body and cancel. Codes that move type 3 sphere
    /// by sphere evaluate them.
    pub layer_joints: usize,
    /// Steps timed.
    pub steps: u64,
    /// Wall seconds of the timed loop.
    pub seconds: f64,
    /// Peak resident bytes per particle (whole process, set-up included).
    pub bytes_per_particle: f64,
    /// Peak resident bytes per particle while stepping (the peak is reset after the set-up,
    /// whose scene and temporaries are freed first; Linux only, else 0).
    pub stepping_bytes_per_particle: f64,
    /// How the joint shares reached the spheres' sums (see [`crate::engine::sums`]).
    pub joint_sums: crate::engine::sums::Mode,
    /// Fraction of the joint shares that went through side slots (routed: spheres shared
    /// between segments of the joint table).
    pub shared_fraction: f64,
    /// SHA-256 of the final state's bits (positions, velocities, orientations, angular
    /// velocities, forces, torques): equal digests mean a change moved no bit.
    pub digest: String,
}

impl Rate {
    /// Particle-steps per second.
    pub fn particle_steps_per_s(&self) -> f64 {
        self.particles as f64 * self.steps as f64 / self.seconds
    }
}

/// A system and its drive from a benchmark scene.
pub fn build(b: &BenchScene) -> (System, Drive) {
    let mut sys = System {
        lx: b.lx,
        ly: b.ly,
        ..Default::default()
    };
    let mut pushed_mass = 0.0;
    let mut pushed = 0usize;
    for p in &b.particles {
        let species = if p.kind == 2 { Species::Tool } else { Species::Silica };
        let k = sys.particles.push(p.pos, p.radius, species, -1);
        sys.particles.mass[k] = p.mass;
        if p.kind == 3 {
            sys.particles.status[k] = Status::Layer as u8;
            pushed_mass += p.mass;
            pushed += 1;
        }
    }
    for &(i, j, rest) in &b.bonds {
        let p = &sys.particles;
        let d = separation(&p.pos[i], &p.pos[j], b.lx, b.ly);
        let n0 = d / d.norm();
        let (ai, aj) = joint::anchors(&n0, p.radius[i], p.radius[j], &p.quat[i], &p.quat[j]);
        sys.joints.push(i, j, joints::SILICA, ai, aj, rest);
    }
    let top = sys.particles.pos.iter().map(|x| x[2]).fold(0.0, f64::max);
    sys.walls.upper_z = top;
    sys.walls.upper_mass = pushed_mass.max(1.0);
    let drive = Drive {
        pressure: 1e-3 * pushed as f64 / (b.lx * b.ly),
        tool_velocity: 1e-3,
        ..Default::default()
    };
    (sys, drive)
}

/// The benchmark scene of a snapshot (for example one imported from LAMMPS): tool spheres as
/// type 2, the layer as type 3, other spheres as type 1 (removed ones left out), intact joints
/// with their rest lengths.
pub fn scene_of(sys: &System) -> BenchScene {
    let p = &sys.particles;
    let mut index = vec![usize::MAX; p.len()];
    let mut particles = Vec::new();
    for i in 0..p.len() {
        if p.status[i] == Status::Removed as u8 {
            continue;
        }
        index[i] = particles.len();
        let kind = if p.species[i] == Species::Tool as u8 {
            2
        } else if p.status[i] == Status::Layer as u8 {
            3
        } else {
            1
        };
        particles.push(BenchParticle {
            kind,
            radius: p.radius[i],
            mass: p.mass[i],
            pos: p.pos[i],
        });
    }
    let j = &sys.joints;
    let bonds = (0..j.len())
        .filter(|&b| j.broken[b] == 0)
        .map(|b| (index[j.pairs[b][0] as usize], index[j.pairs[b][1] as usize], j.rest_length[b]))
        .filter(|&(a, b, _)| a != usize::MAX && b != usize::MAX)
        .collect();
    BenchScene {
        lx: sys.lx,
        ly: sys.ly,
        particles,
        bonds,
    }
}

/// How far (each component, either way) `fcc_block` moves each sphere off its lattice site.
pub const FCC_JITTER: f64 = 0.002;

/// How much larger than 1 `fcc_block` draws a radius, at most: 1 … 1 + `FCC_RADIUS_SPREAD`.
/// With the jitter, joined pairs overlap by up to about 0.008 (0.002 from the radii, 0.004·√2
/// from the jitter), as the shared scene's do (median 6e-4, at most 4e-3).
pub const FCC_RADIUS_SPREAD: f64 = 0.001;

/// The share of the pairs within [`FCC_BOND_GAP`] that `fcc_block` leaves unjoined (drawn
/// with the seed): a lattice has no near neighbours outside its nearest ones, so these are
/// its contact candidates, as the shared scene's unjoined neighbours are.
pub const FCC_UNJOINED: f64 = 0.07;

/// The surface gap below which `fcc_block` joins two spheres, as the shared scene was made
/// (`../shared/bench/README.md`: every pair whose gap was under 0.02).
pub const FCC_BOND_GAP: f64 = 0.02;

/// A bonded FCC block of about `n` spheres, 12 thick, as a benchmark scene made the way the
/// shared 8k scene was: the spheres sit on an FCC lattice of nearest-neighbour distance 2,
/// each moved off its site by up to [`FCC_JITTER`] in every component, with radii
/// 1 … 1 + [`FCC_RADIUS_SPREAD`]; every pair whose surface gap is under [`FCC_BOND_GAP`] is
/// joined, stress-free at its length, but for a share [`FCC_UNJOINED`] drawn at random. Like
/// the shared scene's, most joined pairs overlap a little (so the joint kernel evaluates
/// their contact too), and the neighbours left unjoined are contact candidates. Type 2 below
/// z = 2, type 3 in the top layer.
pub fn fcc_block(n: usize, seed: u64) -> BenchScene {
    let a = 2.0 * 2f64.sqrt();
    let nz = 4usize;
    let nxy = ((n as f64 / (4.0 * nz as f64)).sqrt().round() as usize).max(3);
    let l = nxy as f64 * a;
    let basis = [[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut s = BenchScene {
        lx: l,
        ly: l,
        ..Default::default()
    };
    for k in 0..nz {
        for j in 0..nxy {
            for i in 0..nxy {
                for b in &basis {
                    let site = [
                        (i as f64 + b[0] + 0.25) * a,
                        (j as f64 + b[1] + 0.25) * a,
                        (k as f64 + b[2]) * a + 1.0,
                    ];
                    let kind = if site[2] < 2.0 {
                        2
                    } else if site[2] > (nz as f64 - 0.5) * a {
                        3
                    } else {
                        1
                    };
                    let mut pos = site;
                    for x in &mut pos {
                        *x += FCC_JITTER * (2.0 * rng.gen::<f64>() - 1.0);
                    }
                    let r = 1.0 + FCC_RADIUS_SPREAD * rng.gen::<f64>();
                    s.particles.push(BenchParticle {
                        kind,
                        radius: r,
                        mass: r * r * r,
                        pos,
                    });
                }
            }
        }
    }
    // every pair closer than the bond gap, surface to surface (found through the cell search)
    let pos: Vec<[f64; 3]> = s.particles.iter().map(|p| p.pos).collect();
    let rad: Vec<f64> = s.particles.iter().map(|p| p.radius).collect();
    let excl = crate::neighbors::Exclusions::new(vec![0; pos.len()], &[]);
    let mut nl = crate::neighbors::VerletList::new(FCC_BOND_GAP);
    nl.build(&pos, &rad, &vec![true; pos.len()], &excl, &[], l, l);
    for &[i, j] in &nl.pairs {
        let (i, j) = (i as usize, j as usize);
        let d = separation(&pos[i], &pos[j], l, l).norm();
        let unjoined = rng.gen::<f64>() < FCC_UNJOINED;
        if d - rad[i] - rad[j] < FCC_BOND_GAP && !unjoined {
            s.bonds.push((i, j, d));
        }
    }
    s
}

/// Peak resident set of this process in bytes (Linux), 0 if unknown.
pub fn peak_rss() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map(|kb| kb * 1024.0)
        .unwrap_or(0.0)
}

/// Resets the peak resident set to the current one (Linux `clear_refs` 5); false if it cannot.
fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Steps a benchmark scene under the laws, time step, scheme and switches of `scene` (joints
/// unbreakable); only the loop is timed. The scene is consumed so that the memory measured
/// while stepping is the engine's.
pub fn measure(b: BenchScene, steps: u64, scene: &Scene, joint_sums: Option<crate::engine::sums::Mode>) -> Rate {
    let (sys, drive) = build(&b);
    drop(b);
    let laws = Laws {
        fy: f64::INFINITY,
        ..Laws::from_scene(scene)
    };
    let (n, nj) = (sys.particles.len(), sys.joints.len());
    let layer = Status::Layer as u8;
    let st = &sys.particles.status;
    let layer_joints = sys
        .joints
        .pairs
        .iter()
        .filter(|&&[i, j]| st[i as usize] == layer && st[j as usize] == layer)
        .count();
    let mut e = Engine::new(sys, laws, scene.integration.dt, scene.integration.skin, drive, u64::MAX);
    e.scheme = crate::engine::Scheme::from_name(&scene.integration.scheme).unwrap_or(crate::engine::Scheme::Verlet);
    e.rotation = scene.integration.rotation;
    if joint_sums.is_some() {
        // the engine chose by the joint count when it was made
        e.set_joint_sums(joint_sums);
    }
    e.prime();
    let setup_peak = peak_rss();
    let reset = reset_peak_rss();
    let t = Instant::now();
    for _ in 0..steps {
        e.step();
    }
    let seconds = t.elapsed().as_secs_f64();
    let stepping = if reset { peak_rss() } else { 0.0 };
    let digest = state_digest(&e.sys.particles);
    Rate {
        digest,
        joint_sums: e.joint_routing().mode,
        shared_fraction: e.joint_routing().shared_fraction(),
        particles: n,
        joints: nj,
        layer_joints,
        steps,
        seconds,
        bytes_per_particle: setup_peak.max(peak_rss()) / n as f64,
        stepping_bytes_per_particle: stepping / n as f64,
    }
}

/// What `ssdem bench` measures.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// The benchmark scene (text) or a snapshot.
    pub scene: Option<std::path::PathBuf>,
    /// Also the generated blocks of 1e4, 1e5 and 1e6 spheres, and 1e7 if memory allows.
    pub scale: bool,
    /// Steps to time.
    pub steps: Option<u64>,
    /// The scene's physics terms one at a time off (or on, for the optional ones).
    pub terms: bool,
    /// `KEY=VALUE` settings of the laws, time step, scheme and switches (scene keys).
    pub set: Vec<String>,
    /// Renumber the spheres along a Morton curve first (see [`morton_numbered`]).
    pub morton: bool,
    /// The mode of the joint sums (`None`: by the joint count).
    pub joint_sums: Option<crate::engine::sums::Mode>,
    /// Repeat the scene `tile × tile` times in x and y first (see [`BenchScene::tiled`]); 0
    /// or 1 steps the scene itself.
    pub tile: usize,
}

/// The scene renumbered along the Morton curve of `generate` (cells one diameter of the
/// largest sphere wide), bonds listed in the new order: the numbering a sample made by
/// ssdem's own stages has. LAMMPS sorts its atoms spatially by default, too.
/// It consumes the scene, so that the unnumbered one is not kept while stepping.
pub fn morton_numbered(b: BenchScene) -> BenchScene {
    let pos: Vec<[f64; 3]> = b.particles.iter().map(|p| p.pos).collect();
    let cell = 2.0 * b.particles.iter().map(|p| p.radius).fold(0.0, f64::max);
    b.renumbered(&super::generate::morton_order(&pos, cell))
}

/// The physics-term variants of `bench --terms`: a label and the settings that make it.
pub const TERMS: &[(&str, &[&str])] = &[
    ("paper laws (α 0.3, γ̄ 0, joint shear, rotation)", &[]),
    ("damping off (α 0)", &["contact.damping=0"]),
    ("adhesion on (γ̄ 1e-4)", &["contact.adhesion=1e-4"]),
    ("joint shear off", &["joint.shear=false"]),
    ("rotation off", &["integration.rotation=false"]),
    ("Coulomb friction on (μ 0.3)", &["contact.friction=0.3"]),
    ("symplectic Euler", &["integration.scheme=\"euler\""]),
];

/// SHA-256 (hex) of the bits of every sphere's dynamic state and last forces.
pub fn state_digest(p: &crate::model::Particles) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for arr in [&p.pos, &p.vel, &p.omega, &p.force, &p.torque] {
        for x in arr.iter().flatten() {
            h.update(x.to_bits().to_le_bytes());
        }
    }
    for x in p.quat.iter().flatten() {
        h.update(x.to_bits().to_le_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// "per-joint", or "routed, X % through side slots".
fn sums_label(r: &Rate) -> String {
    match r.joint_sums {
        crate::engine::sums::Mode::PerJoint => "per-joint".into(),
        crate::engine::sums::Mode::Routed => format!("routed, {:.1} % through side slots", 100.0 * r.shared_fraction),
    }
}

fn print_rate(label: &str, r: &Rate, threads: usize) {
    crate::tell!(
        "bench {label}: {} particles, {} joints, {} steps, {threads} threads, {:.2} s",
        r.particles,
        r.joints,
        r.steps,
        r.seconds
    );
    crate::tell!("particle-steps/s: {:.4e}", r.particle_steps_per_s());
    crate::tell!(
        "joints evaluated: {} of {} ({} join two spheres of the rigid type-3 layer, whose forces cancel)",
        r.joints - r.layer_joints,
        r.joints,
        r.layer_joints
    );
    crate::tell!("peak bytes per particle: {:.0}", r.bytes_per_particle);
    crate::tell!("peak bytes per particle while stepping: {:.0}", r.stepping_bytes_per_particle);
    crate::tell!("joint sums: {}", sums_label(r));
    crate::tell!("state digest: {}", &r.digest[..16]);
}

/// Spheres of the blocks that `bench --scale` always runs.
pub const SCALE_SIZES: [usize; 3] = [10_000, 100_000, 1_000_000];

/// The block `bench --scale` adds when memory allows (the "1e7 if memory allows").
pub const SCALE_LARGEST: usize = 10_000_000;

/// How much more memory than the 1e6 block's peak per sphere, scaled to [`SCALE_LARGEST`],
/// must be available before that block is built.
pub const SCALE_HEADROOM: f64 = 1.2;

/// The memory available to a new allocation now, in bytes: Linux's `MemAvailable`, or less
/// where this process's control group (cgroup v2) allows less.
pub fn mem_available() -> Option<f64> {
    let host = meminfo_bytes("MemAvailable:")?;
    let read = |f: &str| -> Option<f64> { std::fs::read_to_string(format!("/sys/fs/cgroup/{f}")).ok()?.trim().parse().ok() };
    // memory.max is "max" where the group sets no limit
    match (read("memory.max"), read("memory.current")) {
        (Some(max), Some(current)) => Some(host.min((max - current).max(0.0))),
        _ => Some(host),
    }
}

/// A field of `/proc/meminfo` (given in kB there), in bytes.
fn meminfo_bytes(field: &str) -> Option<f64> {
    let t = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kb: f64 = t.lines().find(|l| l.starts_with(field))?.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// `ssdem bench [--scene FILE] [--scale] [--terms] [--steps S] [--set KEY=VALUE]`.
pub fn run(o: &Options, c: &Common) -> Result<()> {
    let laws_of = |extra: &[&str]| -> Result<Scene> {
        let mut set = o.set.clone();
        set.extend(extra.iter().map(|s| s.to_string()));
        crate::scene::resolve(None, &[], &set)
    };
    let base = laws_of(&[])?;
    c.in_pool(|| {
        let threads = rayon::current_num_threads();
        if let Some(path) = &o.scene {
            // the peak counts this run's set-up from its start (reading the scene included)
            reset_peak_rss();
            // an HDF5 snapshot (signature \x89HDF) or the text benchmark scene
            let hdf5 = std::fs::read(path).map(|b| b.starts_with(b"\x89HDF")).unwrap_or(false);
            let b = if hdf5 {
                scene_of(&crate::io::read(path)?.sys)
            } else {
                bench_scene::read(path)?
            };
            // each step consumes the scene before, so that only the one stepped is kept
            let b = if o.tile > 1 {
                let tiled = b.tiled(o.tile, o.tile);
                drop(b);
                tiled
            } else {
                b
            };
            let b = if o.morton { morton_numbered(b) } else { b };
            // 5,000 steps of the scene itself; as many particle-steps, at least 20 steps, tiled
            let copies = o.tile.max(1).pow(2) as u64;
            let steps = o.steps.unwrap_or((5000 / copies).max(20));
            if o.terms {
                for (label, sets) in TERMS {
                    let r = measure(b.clone(), steps, &laws_of(sets)?, o.joint_sums);
                    crate::tell!(
                        "terms {:<48} particle-steps/s: {:.4e}  ({} steps, {threads} threads, {:.2} s)",
                        label,
                        r.particle_steps_per_s(),
                        r.steps,
                        r.seconds
                    );
                }
            } else {
                print_rate(&path.display().to_string(), &measure(b, steps, &base, o.joint_sums), threads);
            }
        }
        if o.scale {
            let block = |n: usize| -> Rate {
                // this block's own peak, set-up included, not an earlier (larger) run's
                reset_peak_rss();
                let b = fcc_block(n, 1);
                let b = if o.morton { morton_numbered(b) } else { b };
                let s = o.steps.unwrap_or(((5e7 / n as f64) as u64).clamp(20, 5000));
                let r = measure(b, s, &base, o.joint_sums);
                crate::tell!(
                    "scale {:>8} particles ({} joints), {} steps, {} threads: particle-steps/s: {:.4e}  peak bytes per particle: {:.0} (while stepping: {:.0})  joint sums {}  digest {}",
                    r.particles,
                    r.joints,
                    r.steps,
                    threads,
                    r.particle_steps_per_s(),
                    r.bytes_per_particle,
                    r.stepping_bytes_per_particle,
                    sums_label(&r),
                    &r.digest[..16]
                );
                r
            };
            let mut last = None;
            for &n in &SCALE_SIZES {
                last = Some(block(n));
            }
            // the largest block only where the 1e6 block's peak, scaled, fits in the memory
            // available now (with SCALE_HEADROOM to spare)
            let per_sphere = last.map_or(0.0, |r| r.bytes_per_particle);
            let need = SCALE_LARGEST as f64 * per_sphere * SCALE_HEADROOM;
            match mem_available() {
                Some(avail) if per_sphere > 0.0 && avail >= need => {
                    block(SCALE_LARGEST);
                }
                _ if per_sphere <= 0.0 => {
                    crate::tell!("scale {SCALE_LARGEST:>8} particles skipped: the 1e6 block's peak memory could not be read")
                }
                avail => crate::tell!(
                    "scale {SCALE_LARGEST:>8} particles skipped: needs about {:.1} GB ({per_sphere:.0} B per sphere at 1e6, {SCALE_HEADROOM}× to spare), {} available",
                    need / 1e9,
                    avail.map_or("unknown".into(), |a| format!("{:.1} GB", a / 1e9))
                ),
            }
        }
        if o.scene.is_none() && !o.scale {
            crate::error::bail!("bench: give --scene FILE, --scale, or both");
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generated block is made as the shared scene was, so that it measures the same work:
    /// most joined pairs overlap (the joint kernel evaluates their contact too), every joint
    /// is at rest at its length, and nearest neighbours left unjoined are contact candidates
    /// within the skin.
    #[test]
    fn the_fcc_block_overlaps_at_its_joints_and_leaves_candidates() {
        let b = fcc_block(3_000, 1);
        let (sys, _) = build(&b);
        let p = &sys.particles;
        let n = p.len();
        let gap = |i: usize, j: usize| separation(&p.pos[i], &p.pos[j], sys.lx, sys.ly).norm() - p.radius[i] - p.radius[j];
        let mut overlapping = 0;
        for (k, &[i, j]) in sys.joints.pairs.iter().enumerate() {
            let (i, j) = (i as usize, j as usize);
            let d = separation(&p.pos[i], &p.pos[j], sys.lx, sys.ly).norm();
            assert_eq!(d, sys.joints.rest_length[k], "stress-free at its length");
            assert!(gap(i, j) < FCC_BOND_GAP);
            overlapping += usize::from(gap(i, j) < 0.0);
        }
        let nj = sys.joints.len();
        let per_sphere = nj as f64 / n as f64;
        assert!((4.5..6.0).contains(&per_sphere), "{per_sphere} joints per sphere");
        assert!(overlapping as f64 > 0.5 * nj as f64, "{overlapping} of {nj} joined pairs overlap");
        // unjoined nearest neighbours within the default skin (0.3): contact candidates
        let mut excl_pairs = sys.joints.pairs.clone();
        excl_pairs.sort_unstable();
        let mut candidates = 0;
        for i in 0..n {
            for j in i + 1..n {
                if gap(i, j) < 0.3 && excl_pairs.binary_search(&[i as u32, j as u32]).is_err() {
                    candidates += 1;
                }
            }
        }
        assert!(candidates as f64 > 0.02 * nj as f64, "{candidates} unjoined candidates");
    }

    /// The 1e7 block is judged by the memory available: on Linux it is read, positive and
    /// no more than the machine's total.
    #[test]
    fn memory_available_is_read_and_bounded_by_the_total() {
        if !std::path::Path::new("/proc/meminfo").exists() {
            return;
        }
        let avail = mem_available().expect("MemAvailable in /proc/meminfo");
        let total = meminfo_bytes("MemTotal:").expect("MemTotal in /proc/meminfo");
        assert!(avail > 0.0 && avail <= total, "{avail} of {total} B");
    }
}
