//! Explicit velocity Verlet for translation and rotation (§2.4; MODEL.md "Integration"), in
//! the order of LAMMPS's nve/sphere:
//!
//! ```text
//! v += ½·dt·F/m ;  ω += ½·dt·τ/I            (half kick)
//! x += dt·v     ;  q ← exp(½·dt·ω) ⊗ q      (drift; wrap x, y into the box)
//! F, τ = forces(x, v, q)                   (with the half-step velocities)
//! v += ½·dt·F/m ;  ω += ½·dt·τ/I            (half kick)
//! ```
//!
//! Free spheres follow it; the top layer (status 1) moves with the upper wall (vertical only,
//! no rotation); the tool's spheres move at (V̄_p, 0, 0), no rotation; removed spheres are
//! frozen. The upper wall's single degree of freedom follows the same kick–drift–kick under
//! the sum of the forces on its layer and −P̄·A.

use crate::math::{rotate_by, wrap, V3};
use crate::model::{Particles, Species, Status, Walls};
use crate::neighbors::verlet::{moved_beyond, Watch};
use rayon::prelude::*;

#[cfg(target_arch = "x86_64")]
mod lanes;

const CHUNK: usize = 1024;

/// Spheres per block of the lanes (`crate::simd::W`).
const BLOCK: usize = 4;

/// Half kick of every sphere. Free spheres take ½·dt·F/m and ½·dt·τ/I (the latter only with
/// `rotation`); the layer and the tool take the velocities of their walls (kick the walls
/// first).
pub fn half_kick(p: &mut Particles, walls: &Walls, dt: f64, rotation: bool) {
    let k = Kick::of(walls, dt, rotation);
    let lanes = crate::lanes_available();
    p.vel
        .par_chunks_mut(CHUNK)
        .zip(p.omega.par_chunks_mut(CHUNK))
        .zip(p.force.par_chunks(CHUNK))
        .zip(p.torque.par_chunks(CHUNK))
        .zip(p.mass.par_chunks(CHUNK))
        .zip(p.radius.par_chunks(CHUNK))
        .zip(p.status.par_chunks(CHUNK))
        .zip(p.species.par_chunks(CHUNK))
        .for_each(|(((((((vel, om), f), t), m), r), st), sp)| {
            let mut c = KickCols {
                vel,
                om,
                f,
                t,
                m,
                r,
                st,
                sp,
            };
            kick_cols(&mut c, &k, lanes)
        });
}

/// Half kick of one chunk's columns: by lanes where `lanes` ([`crate::lanes_available`]).
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn kick_cols(c: &mut KickCols, k: &Kick, lanes: bool) {
    #[cfg(target_arch = "x86_64")]
    if lanes {
        // SAFETY: the caller found AVX2 (lanes_available)
        return unsafe { kick_chunk_avx2(c, k) };
    }
    kick_chunk(c, k, false)
}

/// The end-of-step half kick for a pass that has just completed the spheres' forces
/// ([`crate::engine::forces::gather`]), chunk by chunk while they are in cache
/// ([`EndKick::chunk`]): free spheres and the tool as [`half_kick`]; the layer is left to
/// [`EndKick::layer`], as the wall's own kick needs the sum of the layer's forces first.
/// Together, the operations and the bits of [`half_kick`] after the wall's kick.
pub struct EndKick {
    k: Kick,
    lanes: bool,
}

impl EndKick {
    /// The kick of a step `dt` (the tool's velocity is the walls' now).
    pub fn new(walls: &Walls, dt: f64, rotation: bool) -> EndKick {
        EndKick {
            k: Kick {
                layer: false,
                ..Kick::of(walls, dt, rotation)
            },
            lanes: crate::lanes_available(),
        }
    }

    /// Kicks one chunk of spheres (all but the layer): their velocities, angular velocities,
    /// forces, torques, masses, radii, statuses and species.
    #[allow(clippy::too_many_arguments)]
    pub fn chunk(&self, vel: &mut [V3], om: &mut [V3], f: &[V3], t: &[V3], m: &[f64], r: &[f64], st: &[u8], sp: &[u8]) {
        let mut c = KickCols {
            vel,
            om,
            f,
            t,
            m,
            r,
            st,
            sp,
        };
        kick_cols(&mut c, &self.k, self.lanes)
    }

    /// The layer's spheres (`layer`: their indices) take the upper wall's velocity, once the
    /// wall is kicked.
    pub fn layer(p: &mut Particles, layer: &[u32], walls: &Walls) {
        for &i in layer {
            let i = i as usize;
            // as kick_block: the tool first, then the layer
            if p.species[i] != Species::Tool as u8 && p.status[i] == Status::Layer as u8 {
                p.vel[i] = [0.0, 0.0, walls.upper_vz];
                p.omega[i] = [0.0; 3];
            }
        }
    }
}

/// Half kick of the upper wall: v_w += ½·dt·(F_layer − P̄·A)/M_w.
pub fn wall_half_kick(walls: &mut Walls, dt: f64, layer_force_z: f64, pressure: f64, area: f64) {
    if walls.has_upper() {
        walls.upper_vz += 0.5 * dt * (layer_force_z - pressure * area) / walls.upper_mass;
    }
}

/// [`half_kick`], then the drift of every sphere and of the walls (orientations only with
/// `rotation`), in one pass over the spheres (kick the walls first). Each sphere is kicked,
/// then drifted with its new velocities: the operations, and so the bits, of a kick pass
/// followed by a drift pass, with the columns read once. A free silica sphere with
/// `removable[i]` set that crosses an x boundary is removed (re-circulating flow, §3.1.5);
/// reports how many were and, with a `watch` on the neighbour list, whether a sphere left
/// in the step moved beyond its reach (a rebuild is due).
#[allow(clippy::too_many_arguments)]
pub fn kick_drift(
    p: &mut Particles,
    walls: &mut Walls,
    dt: f64,
    lx: f64,
    ly: f64,
    removable: &[bool],
    rotation: bool,
    watch: Option<Watch>,
) -> Drifted {
    let k = Kick::of(walls, dt, rotation);
    let d = Drift::of(walls, dt, lx, ly, rotation);
    let lanes = crate::lanes_available();
    let n = p.len();
    // a watch of other spheres would tell nothing true (VerletList::watch checks the count)
    assert!(watch.is_none_or(|w| w.ref_pos.len() == n), "a watch made for another sphere count");
    let out = p
        .pos
        .par_chunks_mut(CHUNK)
        .zip(p.vel.par_chunks_mut(CHUNK))
        .zip(p.quat.par_chunks_mut(CHUNK))
        .zip(p.omega.par_chunks_mut(CHUNK))
        .zip(p.force.par_chunks(CHUNK))
        .zip(p.torque.par_chunks(CHUNK))
        .zip(p.mass.par_chunks(CHUNK))
        .zip(p.radius.par_chunks(CHUNK))
        .zip(p.status.par_chunks_mut(CHUNK))
        .zip(p.species.par_chunks(CHUNK))
        .zip(removable.par_chunks(CHUNK))
        .enumerate()
        .map(|(ci, ((((((((((pos, vel), quat), om), f), t), m), r), st), sp), rm))| {
            let watch = watch.map(|w| Watch {
                ref_pos: &w.ref_pos[ci * CHUNK..ci * CHUNK + pos.len()],
                lim2: w.lim2,
            });
            let mut c = KickDriftCols {
                pos,
                vel,
                quat,
                om,
                f,
                t,
                m,
                r,
                st,
                sp,
                rm,
                watch,
            };
            #[cfg(target_arch = "x86_64")]
            if lanes {
                // SAFETY: the processor has AVX2 (lanes_available)
                return unsafe { kick_drift_chunk_avx2(&mut c, &k, &d) };
            }
            kick_drift_chunk(&mut c, &k, &d, false)
        })
        .reduce(Drifted::default, |a, b| Drifted {
            removed: a.removed + b.removed,
            beyond_reach: a.beyond_reach || b.beyond_reach,
        });
    drift_walls(walls, dt);
    out
}

/// What a [`kick_drift`] pass reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Drifted {
    /// Spheres removed at an x boundary.
    pub removed: usize,
    /// Whether a sphere that is still in the step moved beyond the watched reach (false
    /// without a watch).
    pub beyond_reach: bool,
}

/// The walls' drift: the upper wall at its velocity, the tool at V̄_p.
fn drift_walls(walls: &mut Walls, dt: f64) {
    if walls.has_upper() {
        walls.upper_z += dt * walls.upper_vz;
    }
    walls.tool_x += dt * walls.tool_vx;
}

/// The blocks `k0 .. k0 + w` of a chunk of `n` spheres: w = [`BLOCK`] but for the last.
#[inline(always)]
fn blocks(n: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..n).step_by(BLOCK).map(move |k0| (k0, (n - k0).min(BLOCK)))
}

/// A displacement bound below which [`moved_beyond`] is false for sure: when |Δx|, |Δy| and
/// |Δz| all lie below it, the minimum image leaves them as they are (each is below half a
/// box length) and Δx² + Δy² + Δz², rounded three times, stays below `lim2` (each square
/// below lim2/3, with a margin of 2e-9 relative against the roundings of 1e-16).
#[inline(always)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
fn near_enough(lim2: f64, lx: f64, ly: f64) -> f64 {
    ((lim2 / 3.0).sqrt() * (1.0 - 1e-9)).min(0.5 * lx.min(ly))
}

/// Half kick of one chunk, block by block (by lanes when `lanes`).
#[inline(always)]
fn kick_chunk(c: &mut KickCols, k: &Kick, lanes: bool) {
    for (k0, w) in blocks(c.vel.len()) {
        kick_block(c, k0, w, k, lanes);
    }
}

/// One chunk's columns for [`kick_drift`].
struct KickDriftCols<'a> {
    pos: &'a mut [V3],
    vel: &'a mut [V3],
    quat: &'a mut [[f64; 4]],
    om: &'a mut [V3],
    f: &'a [V3],
    t: &'a [V3],
    m: &'a [f64],
    r: &'a [f64],
    st: &'a mut [u8],
    sp: &'a [u8],
    rm: &'a [bool],
    watch: Option<Watch<'a>>,
}

/// Half kick then drift of one chunk, block by block: a block is kicked, then drifted with
/// its kicked velocities, as the two passes would; each sphere left in the step is then
/// checked against the watch.
#[inline(always)]
fn kick_drift_chunk(c: &mut KickDriftCols, k: &Kick, d: &Drift, lanes: bool) -> Drifted {
    let mut out = Drifted::default();
    for (k0, w) in blocks(c.pos.len()) {
        let mut kick = KickCols {
            vel: c.vel,
            om: c.om,
            f: c.f,
            t: c.t,
            m: c.m,
            r: c.r,
            st: c.st,
            sp: c.sp,
        };
        kick_block(&mut kick, k0, w, k, lanes);
        let mut drift = DriftCols {
            pos: c.pos,
            vel: c.vel,
            quat: c.quat,
            om: c.om,
            st: c.st,
            sp: c.sp,
            rm: c.rm,
        };
        out.removed += drift_block(&mut drift, k0, w, d, lanes);
        if let Some(watch) = &c.watch {
            #[cfg(target_arch = "x86_64")]
            if lanes && w == BLOCK && !out.beyond_reach {
                let near = near_enough(watch.lim2, d.lx, d.ly);
                let rg = k0..k0 + BLOCK;
                // SAFETY: `lanes` only in the *_avx2 chunk functions, on a processor with AVX2
                if unsafe { lanes::all_near(c.pos[rg.clone()].try_into().unwrap(), watch.ref_pos[rg].try_into().unwrap(), near) } {
                    continue;
                }
            }
            for k in k0..k0 + w {
                // what VerletList::needs_rebuild tests of the active spheres
                out.beyond_reach |= c.st[k] != Status::Removed as u8 && moved_beyond(&c.pos[k], &watch.ref_pos[k], d.lx, d.ly, watch.lim2);
            }
        }
    }
    out
}

/// [`kick_chunk`] with the lanes, compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn kick_chunk_avx2(c: &mut KickCols, k: &Kick) {
    kick_chunk(c, k, true)
}

/// [`kick_drift_chunk`] with the lanes, compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn kick_drift_chunk_avx2(c: &mut KickDriftCols, k: &Kick, d: &Drift) -> Drifted {
    kick_drift_chunk(c, k, d, true)
}

/// The parameters of a half kick: ½·dt, the wall and tool velocities, and whether the
/// layer takes the wall's velocity here.
struct Kick {
    h: f64,
    vw: f64,
    vt: f64,
    rotation: bool,
    layer: bool,
}

impl Kick {
    fn of(walls: &Walls, dt: f64, rotation: bool) -> Kick {
        Kick {
            h: 0.5 * dt,
            vw: walls.upper_vz,
            vt: walls.tool_vx,
            rotation,
            layer: true,
        }
    }
}

/// One chunk's columns for a half kick.
struct KickCols<'a> {
    vel: &'a mut [V3],
    om: &'a mut [V3],
    f: &'a [V3],
    t: &'a [V3],
    m: &'a [f64],
    r: &'a [f64],
    st: &'a [u8],
    sp: &'a [u8],
}

/// Half kick of the spheres `k0 .. k0 + w` of a chunk: their factors ½·dt/m and ½·dt/I by
/// lanes (a whole block, when `lanes`; the same bits), the rest sphere by sphere.
#[inline(always)]
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn kick_block(c: &mut KickCols, k0: usize, w: usize, kick: &Kick, lanes: bool) {
    let Kick {
        h,
        vw,
        vt,
        rotation,
        layer,
    } = *kick;
    let KickCols {
        vel,
        om,
        f,
        t,
        m,
        r,
        st,
        sp,
    } = c;
    let mut factors = None;
    #[cfg(target_arch = "x86_64")]
    if lanes && w == BLOCK {
        let (m4, r4) = (m[k0..k0 + w].try_into().unwrap(), r[k0..k0 + w].try_into().unwrap());
        // SAFETY: `lanes` only in the *_avx2 chunk functions, on a processor with AVX2
        let (a, b) = unsafe { lanes::kick_factors(h, m4, r4) };
        if moving_freely(st, sp, k0) {
            // four free spheres: the loop below's operations, a row of components at a time
            let rg = k0..k0 + BLOCK;
            // SAFETY: as above
            unsafe {
                lanes::kick_rows((&mut vel[rg.clone()]).try_into().unwrap(), f[rg.clone()].try_into().unwrap(), &a);
                if rotation {
                    lanes::kick_rows((&mut om[rg.clone()]).try_into().unwrap(), t[rg].try_into().unwrap(), &b);
                }
            }
            return;
        }
        factors = Some((a, b));
    }
    for l in 0..w {
        let k = k0 + l;
        if sp[k] == Species::Tool as u8 {
            vel[k] = [vt, 0.0, 0.0];
            om[k] = [0.0; 3];
        } else if st[k] == Status::Layer as u8 {
            if layer {
                vel[k] = [0.0, 0.0, vw];
                om[k] = [0.0; 3];
            }
        } else if st[k] == Status::Free as u8 {
            let a = factors.map_or_else(|| h / m[k], |(a, _)| a[l]);
            for c in 0..3 {
                vel[k][c] += a * f[k][c];
            }
            if rotation {
                let b = factors.map_or_else(|| h / (0.4 * m[k] * r[k] * r[k]), |(_, b)| b[l]);
                for c in 0..3 {
                    om[k][c] += b * t[k][c];
                }
            }
        }
    }
}

/// Whether the four spheres from `k0` all move freely: status free ([`Status::Free`] is 0),
/// and none of the tool ([`Species::Tool`] is the only species with bit 1 set). Conservative:
/// a block it declines takes the sphere-by-sphere path, which gives the same bits.
#[inline(always)]
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
fn moving_freely(st: &[u8], sp: &[u8], k0: usize) -> bool {
    const _: () = assert!(Status::Free as u8 == 0 && Species::Tool as u8 & 2 != 0);
    const _: () = assert!(Species::Silica as u8 & 2 == 0 && Species::Abrasive as u8 & 2 == 0);
    let word = |a: &[u8]| u32::from_ne_bytes(a[k0..k0 + BLOCK].try_into().unwrap());
    word(st) == 0 && word(sp) & 0x0202_0202 == 0
}

/// The parameters of a drift: step, box, wall and tool velocities.
struct Drift {
    dt: f64,
    lx: f64,
    ly: f64,
    vw: f64,
    vt: f64,
    rotation: bool,
}

impl Drift {
    fn of(walls: &Walls, dt: f64, lx: f64, ly: f64, rotation: bool) -> Drift {
        Drift {
            dt,
            lx,
            ly,
            vw: walls.upper_vz,
            vt: walls.tool_vx,
            rotation,
        }
    }
}

/// One chunk's columns for a drift.
struct DriftCols<'a> {
    pos: &'a mut [V3],
    vel: &'a mut [V3],
    quat: &'a mut [[f64; 4]],
    om: &'a mut [V3],
    st: &'a mut [u8],
    sp: &'a [u8],
    rm: &'a [bool],
}

/// Drift of the spheres `k0 .. k0 + w` of a chunk: their orientations by lanes (a whole
/// block of which some move freely, when `lanes`; the same bits), the rest sphere by sphere.
/// Returns how many spheres were removed.
#[inline(always)]
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn drift_block(c: &mut DriftCols, k0: usize, w: usize, drift: &Drift, lanes: bool) -> usize {
    let Drift {
        dt,
        lx,
        ly,
        vw,
        vt,
        rotation,
    } = *drift;
    let DriftCols {
        pos,
        vel,
        quat,
        om,
        st,
        sp,
        rm,
    } = c;
    let mut removed = 0;
    let mut turned = None;
    #[cfg(target_arch = "x86_64")]
    if lanes && rotation && w == BLOCK && st[k0..k0 + w].contains(&(Status::Free as u8)) {
        let (q4, w4) = (quat[k0..k0 + w].try_into().unwrap(), om[k0..k0 + w].try_into().unwrap());
        // SAFETY: `lanes` only in the *_avx2 chunk functions, on a processor with AVX2
        turned = Some(unsafe { lanes::rotate_by(q4, w4, dt) });
    }
    #[cfg(target_arch = "x86_64")]
    if lanes && w == BLOCK && moving_freely(st, sp, k0) {
        // four free spheres: the loop below's operations, the positions a row of components
        // at a time, and the wraps only when a sphere may have crossed a boundary
        let rg = k0..k0 + BLOCK;
        // SAFETY: as above
        let inside = unsafe { lanes::drift_rows((&mut pos[rg.clone()]).try_into().unwrap(), vel[rg].try_into().unwrap(), dt, lx, ly) };
        for l in 0..w {
            let k = k0 + l;
            if rotation {
                quat[k] = turn_one(&quat[k], &om[k], turned.as_ref(), l, dt);
            }
            if !inside {
                removed += wrap_free(pos, vel, om, st, rm, k, lx, ly);
            }
        }
        return removed;
    }
    for l in 0..w {
        let k = k0 + l;
        if sp[k] == Species::Tool as u8 {
            pos[k][0] += dt * vt;
            wrap(&mut pos[k][0], lx);
        } else if st[k] == Status::Layer as u8 {
            pos[k][2] += dt * vw;
        } else if st[k] == Status::Free as u8 {
            let v: V3 = vel[k];
            for c in 0..3 {
                pos[k][c] += dt * v[c];
            }
            if rotation {
                quat[k] = turn_one(&quat[k], &om[k], turned.as_ref(), l, dt);
            }
            removed += wrap_free(pos, vel, om, st, rm, k, lx, ly);
        }
    }
    removed
}

/// The drift's new orientation of a free sphere in lane `l` of its block: the lanes' where
/// they are exact (`turned`), else [`rotate_by`] of `q` by `w`.
#[inline(always)]
fn turn_one(q: &[f64; 4], w: &V3, turned: Option<&([[f64; 4]; BLOCK], [bool; BLOCK])>, l: usize, dt: f64) -> [f64; 4] {
    match turned {
        Some((q4, exact)) if exact[l] => q4[l],
        _ => rotate_by(q, w, dt),
    }
}

/// Wraps free sphere `k` into the box in x and y; a removable one that crossed an x
/// boundary is removed (re-circulating flow, §3.1.5). Returns 1 when it was.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn wrap_free(pos: &mut [V3], vel: &mut [V3], om: &mut [V3], st: &mut [u8], rm: &[bool], k: usize, lx: f64, ly: f64) -> usize {
    let crossed = wrap(&mut pos[k][0], lx);
    wrap(&mut pos[k][1], ly);
    if crossed != 0 && rm[k] {
        st[k] = Status::Removed as u8;
        vel[k] = [0.0; 3];
        om[k] = [0.0; 3];
        return 1;
    }
    0
}

/// Kinetic energy of the free spheres (translation and rotation), summed in fixed chunks so
/// that it does not depend on the thread count.
pub fn kinetic_energy(p: &Particles) -> f64 {
    let parts: Vec<f64> = p
        .vel
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, vs)| {
            let mut e = 0.0;
            for (k, v) in vs.iter().enumerate() {
                let i = c * CHUNK + k;
                if p.is_free(i) {
                    let w = p.omega[i];
                    e += 0.5 * p.mass[i] * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
                    e += 0.5 * p.inertia(i) * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
                }
            }
            e
        })
        .collect();
    parts.iter().sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Particles, Species, Status, Walls};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Spheres of every kind the kick distinguishes (free, layer, removed; silica, abrasive,
    /// tool), with random motion and loads.
    fn mixed(n: usize) -> Particles {
        let mut r = ChaCha8Rng::seed_from_u64(11);
        let mut p = Particles::default();
        for _ in 0..n {
            let sp = [Species::Silica, Species::Abrasive, Species::Tool][r.gen_range(0..3)];
            let i = p.push([0.0; 3], r.gen_range(0.5..1.5), sp, -1);
            p.status[i] = [Status::Free, Status::Layer, Status::Removed][r.gen_range(0..3)] as u8;
            let mut v3 = || std::array::from_fn(|_| r.gen_range(-1.0..1.0));
            (p.vel[i], p.omega[i], p.force[i], p.torque[i]) = (v3(), v3(), v3(), v3());
        }
        p
    }

    /// An attached upper wall moving down and a moving tool.
    fn moving_walls() -> Walls {
        Walls {
            upper_vz: -0.3,
            upper_mass: 2.0,
            tool_vx: 0.01,
            ..Default::default()
        }
    }

    #[test]
    fn the_end_kick_in_chunks_gives_the_half_kicks_bits() {
        let walls = moving_walls();
        let p0 = mixed(3001);
        let layer: Vec<u32> = (0..p0.len() as u32)
            .filter(|&i| p0.status[i as usize] == Status::Layer as u8)
            .collect();
        for rotation in [true, false] {
            let mut want = p0.clone();
            half_kick(&mut want, &walls, 0.1, rotation);
            // any chunking, as the gather's chunks may differ from the integrator's
            for len in [512, 37] {
                let mut got = p0.clone();
                let k = EndKick::new(&walls, 0.1, rotation);
                let p = &mut got;
                for s in (0..p.len()).step_by(len) {
                    let r = s..(s + len).min(p.len());
                    let (vel, om) = (&mut p.vel[r.clone()], &mut p.omega[r.clone()]);
                    k.chunk(
                        vel,
                        om,
                        &p.force[r.clone()],
                        &p.torque[r.clone()],
                        &p.mass[r.clone()],
                        &p.radius[r.clone()],
                        &p.status[r.clone()],
                        &p.species[r],
                    );
                }
                EndKick::layer(p, &layer, &walls);
                let bits = |q: &Particles| q.vel.iter().chain(&q.omega).flat_map(|v| v.map(f64::to_bits)).collect::<Vec<u64>>();
                assert_eq!(bits(&got), bits(&want), "rotation {rotation}, chunks of {len}");
            }
        }
    }

    /// Runs of four free spheres (taken by rows of components), blocks with the layer, the
    /// tool or a removed sphere (sphere by sphere), spheres that cross the x and y boundaries
    /// (some removable), spins on both sides of the Taylor branch, and a watch whose test is
    /// decided by the lanes for most blocks and sphere by sphere for the others.
    fn runs(n: usize, seed: u64) -> (Particles, Vec<bool>, Vec<V3>) {
        let (lx, ly) = (20.0, 20.0);
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        let mut p = mixed(n);
        let mut ref_pos = Vec::with_capacity(n);
        for i in 0..n {
            if (i / 4) % 5 != 4 {
                p.status[i] = Status::Free as u8;
                p.species[i] = [Species::Silica, Species::Abrasive][i % 2] as u8;
            }
            let edge = i % 29 == 3;
            p.pos[i] = if edge {
                [
                    r.gen_range(-0.02..0.02f64).rem_euclid(lx),
                    r.gen_range(19.99..20.0),
                    r.gen_range(0.0..10.0),
                ]
            } else {
                [r.gen_range(0.0..lx), r.gen_range(0.0..ly), r.gen_range(0.0..10.0)]
            };
            p.vel[i] = if edge {
                [r.gen_range(-0.5..0.5), r.gen_range(0.0..0.5), 0.0]
            } else {
                std::array::from_fn(|_| r.gen_range(-0.01..0.01))
            };
            let s = [0.0, 1e-3, 0.3, 5.0][r.gen_range(0..4)];
            p.omega[i] = std::array::from_fn(|_| r.gen_range(-s..=s));
            let away = if i % 97 == 50 && i < CHUNK { 0.4 } else { 0.01 };
            ref_pos.push(std::array::from_fn(|c| p.pos[i][c] + r.gen_range(-away..away)));
        }
        let removable = (0..n).map(|_| r.gen_bool(0.5)).collect();
        (p, removable, ref_pos)
    }

    #[test]
    fn the_kick_and_drift_by_rows_give_the_sphere_by_sphere_bits() {
        if !crate::lanes_available() {
            crate::say!("no AVX2 here: the rows are never used");
            return;
        }
        let walls = moving_walls();
        let (lx, ly) = (20.0, 20.0);
        let bits = |q: &Particles| {
            let mut b: Vec<u64> = [&q.pos, &q.vel, &q.omega]
                .iter()
                .flat_map(|c| c.iter().flat_map(|v| v.map(f64::to_bits)))
                .collect();
            b.extend(q.quat.iter().flat_map(|v| v.map(f64::to_bits)));
            b.extend(q.status.iter().map(|&s| s as u64));
            b
        };
        let (p0, rm, ref_pos) = runs(4001, 3);
        let mut outcomes = [0usize; 2];
        for rotation in [true, false] {
            for lim2 in [0.3f64 * 0.3, 0.05 * 0.05, 1e-6] {
                let mut run = |lanes: bool| {
                    let mut p = p0.clone();
                    let k = Kick::of(&walls, 0.1, rotation);
                    let d = Drift::of(&walls, 0.1, lx, ly, rotation);
                    let mut all = Drifted::default();
                    for s in (0..p.len()).step_by(CHUNK) {
                        let rg = s..(s + CHUNK).min(p.len());
                        let mut c = KickDriftCols {
                            pos: &mut p.pos[rg.clone()],
                            vel: &mut p.vel[rg.clone()],
                            quat: &mut p.quat[rg.clone()],
                            om: &mut p.omega[rg.clone()],
                            f: &p.force[rg.clone()],
                            t: &p.torque[rg.clone()],
                            m: &p.mass[rg.clone()],
                            r: &p.radius[rg.clone()],
                            st: &mut p.status[rg.clone()],
                            sp: &p.species[rg.clone()],
                            rm: &rm[rg.clone()],
                            watch: Some(Watch {
                                ref_pos: &ref_pos[rg],
                                lim2,
                            }),
                        };
                        // SAFETY: AVX2 checked above
                        let out = if lanes {
                            unsafe { kick_drift_chunk_avx2(&mut c, &k, &d) }
                        } else {
                            kick_drift_chunk(&mut c, &k, &d, false)
                        };
                        all.removed += out.removed;
                        all.beyond_reach |= out.beyond_reach;
                        outcomes[out.beyond_reach as usize] += 1;
                    }
                    (p, all)
                };
                let (a, da) = run(false);
                let (b, db) = run(true);
                assert!(da.removed > 0, "some spheres crossed and were removed");
                assert_eq!(da, db, "rotation {rotation}, lim2 {lim2}");
                assert_eq!(bits(&a), bits(&b), "rotation {rotation}, lim2 {lim2}");
                // and the closing kick by rows
                let kick = |lanes: bool| {
                    let mut p = a.clone();
                    let k = Kick::of(&walls, 0.1, rotation);
                    let mut c = KickCols {
                        vel: &mut p.vel,
                        om: &mut p.omega,
                        f: &p.force,
                        t: &p.torque,
                        m: &p.mass,
                        r: &p.radius,
                        st: &p.status,
                        sp: &p.species,
                    };
                    kick_cols(&mut c, &k, lanes);
                    p
                };
                assert_eq!(bits(&kick(false)), bits(&kick(true)));
            }
        }
        assert!(
            outcomes[0] > 0 && outcomes[1] > 0,
            "chunks with and without a rebuild due: {outcomes:?}"
        );
    }

    #[test]
    fn the_drifts_watch_calls_the_rebuilds_the_list_would() {
        let walls = moving_walls();
        let (lx, ly) = (20.0, 20.0);
        let mut r = ChaCha8Rng::seed_from_u64(5);
        let mut p0 = mixed(3001);
        for i in 0..p0.len() {
            // some close to the x boundaries (crossing it removes a removable sphere)
            let x = if i % 10 == 0 {
                r.gen_range(0.0..0.02)
            } else {
                r.gen_range(0.0..lx)
            };
            p0.pos[i] = [x, r.gen_range(0.0..ly), r.gen_range(0.0..10.0)];
        }
        let removable: Vec<bool> = (0..p0.len()).map(|_| r.gen_bool(0.3)).collect();
        let (mut rebuilt, mut kept) = (0, 0);
        for skin in [0.05, 0.2, 0.5, 1.0, 2.0] {
            let mut nl = crate::neighbors::VerletList::new(skin);
            // the last build's positions, up to ±0.3 away (across the x boundary too)
            nl.ref_pos = p0
                .pos
                .iter()
                .map(|x| [(x[0] + r.gen_range(-0.3..0.3)).rem_euclid(lx), x[1], x[2]])
                .collect();
            let (mut p, mut w) = (p0.clone(), walls.clone());
            let n = p.len();
            let d = kick_drift(&mut p, &mut w, 0.1, lx, ly, &removable, true, nl.watch(n));
            let active: Vec<bool> = p.status.iter().map(|&s| s != Status::Removed as u8).collect();
            assert!(d.removed > 0);
            assert_eq!(d.beyond_reach, nl.needs_rebuild(&p.pos, &active, lx, ly), "skin {skin}");
            if d.beyond_reach {
                rebuilt += 1;
            } else {
                kept += 1;
            }
        }
        assert!(rebuilt > 0 && kept > 0, "both outcomes: {rebuilt} rebuilt, {kept} kept");
        // the spheres removed in the drift have left the list: their displacement does not
        // count, however large
        let mut nl = crate::neighbors::VerletList::new(1.0);
        nl.ref_pos = p0.pos.clone();
        let (mut p, mut w) = (p0.clone(), walls.clone());
        let n = p.len();
        kick_drift(&mut p, &mut w, 0.1, lx, ly, &removable, true, nl.watch(n));
        for i in 0..n {
            if p.status[i] == Status::Removed as u8 && p0.status[i] != Status::Removed as u8 {
                nl.ref_pos[i][2] += 5.0;
            }
        }
        let (mut p, mut w) = (p0.clone(), walls.clone());
        let d = kick_drift(&mut p, &mut w, 0.1, lx, ly, &removable, true, nl.watch(n));
        assert!(d.removed > 0 && !d.beyond_reach);
    }
}
