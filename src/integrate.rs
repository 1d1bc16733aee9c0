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
            #[cfg(target_arch = "x86_64")]
            if lanes {
                // SAFETY: the processor has AVX2 (lanes_available)
                return unsafe { kick_chunk_avx2(&mut c, &k) };
            }
            kick_chunk(&mut c, &k, false)
        });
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
/// returns how many were.
pub fn kick_drift(p: &mut Particles, walls: &mut Walls, dt: f64, lx: f64, ly: f64, removable: &[bool], rotation: bool) -> usize {
    let k = Kick::of(walls, dt, rotation);
    let d = Drift::of(walls, dt, lx, ly, rotation);
    let lanes = crate::lanes_available();
    let removed: usize = p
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
        .map(|((((((((((pos, vel), quat), om), f), t), m), r), st), sp), rm)| {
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
            };
            #[cfg(target_arch = "x86_64")]
            if lanes {
                // SAFETY: the processor has AVX2 (lanes_available)
                return unsafe { kick_drift_chunk_avx2(&mut c, &k, &d) };
            }
            kick_drift_chunk(&mut c, &k, &d, false)
        })
        .sum();
    drift_walls(walls, dt);
    removed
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
}

/// Half kick then drift of one chunk, block by block: a block is kicked, then drifted with
/// its kicked velocities, as the two passes would.
#[inline(always)]
fn kick_drift_chunk(c: &mut KickDriftCols, k: &Kick, d: &Drift, lanes: bool) -> usize {
    let mut removed = 0;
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
        removed += drift_block(&mut drift, k0, w, d, lanes);
    }
    removed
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
fn kick_drift_chunk_avx2(c: &mut KickDriftCols, k: &Kick, d: &Drift) -> usize {
    kick_drift_chunk(c, k, d, true)
}

/// The parameters of a half kick: ½·dt, the wall and tool velocities.
struct Kick {
    h: f64,
    vw: f64,
    vt: f64,
    rotation: bool,
}

impl Kick {
    fn of(walls: &Walls, dt: f64, rotation: bool) -> Kick {
        Kick {
            h: 0.5 * dt,
            vw: walls.upper_vz,
            vt: walls.tool_vx,
            rotation,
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
    let Kick { h, vw, vt, rotation } = *kick;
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
        factors = Some(unsafe { lanes::kick_factors(h, m4, r4) });
    }
    for l in 0..w {
        let k = k0 + l;
        if sp[k] == Species::Tool as u8 {
            vel[k] = [vt, 0.0, 0.0];
            om[k] = [0.0; 3];
        } else if st[k] == Status::Layer as u8 {
            vel[k] = [0.0, 0.0, vw];
            om[k] = [0.0; 3];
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
                quat[k] = match turned {
                    Some((q, exact)) if exact[l] => q[l],
                    _ => rotate_by(&quat[k], &om[k], dt),
                };
            }
            let crossed = wrap(&mut pos[k][0], lx);
            wrap(&mut pos[k][1], ly);
            if crossed != 0 && rm[k] {
                st[k] = Status::Removed as u8;
                vel[k] = [0.0; 3];
                om[k] = [0.0; 3];
                removed += 1;
            }
        }
    }
    removed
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
