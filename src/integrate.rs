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
    let h = 0.5 * dt;
    let (vw, vt) = (walls.upper_vz, walls.tool_vx);
    let lanes = lanes_available();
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
            let c = KickChunk {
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
                // SAFETY: the processor has AVX2
                return unsafe { kick_chunk_avx2(c, h, vw, vt, rotation) };
            }
            kick_chunk(c, h, vw, vt, rotation, false)
        });
}

/// One chunk's columns for [`half_kick`].
struct KickChunk<'a> {
    vel: &'a mut [V3],
    om: &'a mut [V3],
    f: &'a [V3],
    t: &'a [V3],
    m: &'a [f64],
    r: &'a [f64],
    st: &'a [u8],
    sp: &'a [u8],
}

/// [`kick_chunk`] with the lanes, compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn kick_chunk_avx2(c: KickChunk, h: f64, vw: f64, vt: f64, rotation: bool) {
    kick_chunk(c, h, vw, vt, rotation, true)
}

/// Half kick of one chunk, four spheres at a time: their factors ½·dt/m and ½·dt/I by
/// lanes (when `lanes`; the same bits), the rest sphere by sphere.
#[inline(always)]
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn kick_chunk(c: KickChunk, h: f64, vw: f64, vt: f64, rotation: bool, lanes: bool) {
    let KickChunk {
        vel,
        om,
        f,
        t,
        m,
        r,
        st,
        sp,
    } = c;
    let n = vel.len();
    let mut k0 = 0;
    while k0 < n {
        let w = (n - k0).min(BLOCK);
        let mut factors = None;
        #[cfg(target_arch = "x86_64")]
        if lanes && w == BLOCK {
            let (m4, r4) = (m[k0..k0 + w].try_into().unwrap(), r[k0..k0 + w].try_into().unwrap());
            // SAFETY: only reached from kick_chunk_avx2, on a processor with AVX2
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
        k0 += w;
    }
}

/// Whether the processor can run the four-lane paths (AVX2).
fn lanes_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    return false;
}

/// Half kick of the upper wall: v_w += ½·dt·(F_layer − P̄·A)/M_w.
pub fn wall_half_kick(walls: &mut Walls, dt: f64, layer_force_z: f64, pressure: f64, area: f64) {
    if walls.has_upper() {
        walls.upper_vz += 0.5 * dt * (layer_force_z - pressure * area) / walls.upper_mass;
    }
}

/// Drift of every sphere and of the walls (orientations only with `rotation`). A free silica
/// sphere with `removable[i]` set that crosses an x boundary is removed (re-circulating flow,
/// §3.1.5); returns how many were.
pub fn drift(p: &mut Particles, walls: &mut Walls, dt: f64, lx: f64, ly: f64, removable: &[bool], rotation: bool) -> usize {
    let (vw, vt) = (walls.upper_vz, walls.tool_vx);
    let lanes = lanes_available();
    let removed: usize = p
        .pos
        .par_chunks_mut(CHUNK)
        .zip(p.vel.par_chunks_mut(CHUNK))
        .zip(p.quat.par_chunks_mut(CHUNK))
        .zip(p.omega.par_chunks_mut(CHUNK))
        .zip(p.status.par_chunks_mut(CHUNK))
        .zip(p.species.par_chunks(CHUNK))
        .zip(removable.par_chunks(CHUNK))
        .map(|((((((pos, vel), quat), om), st), sp), rm)| {
            let c = DriftChunk {
                pos,
                vel,
                quat,
                om,
                st,
                sp,
                rm,
            };
            let d = Drift {
                dt,
                lx,
                ly,
                vw,
                vt,
                rotation,
            };
            #[cfg(target_arch = "x86_64")]
            if lanes {
                // SAFETY: the processor has AVX2
                return unsafe { drift_chunk_avx2(c, &d) };
            }
            drift_chunk(c, &d, false)
        })
        .sum();
    if walls.has_upper() {
        walls.upper_z += dt * vw;
    }
    walls.tool_x += dt * vt;
    removed
}

/// One chunk's columns for [`drift`].
struct DriftChunk<'a> {
    pos: &'a mut [V3],
    vel: &'a mut [V3],
    quat: &'a mut [[f64; 4]],
    om: &'a mut [V3],
    st: &'a mut [u8],
    sp: &'a [u8],
    rm: &'a [bool],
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

/// [`drift_chunk`] with the lanes, compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn drift_chunk_avx2(c: DriftChunk, d: &Drift) -> usize {
    drift_chunk(c, d, true)
}

/// Drift of one chunk, four spheres at a time: their orientations by lanes (when `lanes`
/// and some of the four move freely; the same bits), the rest sphere by sphere. Returns
/// how many spheres were removed.
#[inline(always)]
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn drift_chunk(c: DriftChunk, d: &Drift, lanes: bool) -> usize {
    let DriftChunk {
        pos,
        vel,
        quat,
        om,
        st,
        sp,
        rm,
    } = c;
    let Drift {
        dt,
        lx,
        ly,
        vw,
        vt,
        rotation,
    } = *d;
    let mut removed = 0;
    let n = pos.len();
    let mut k0 = 0;
    while k0 < n {
        let w = (n - k0).min(BLOCK);
        let mut turned = None;
        #[cfg(target_arch = "x86_64")]
        if lanes && rotation && w == BLOCK && st[k0..k0 + w].contains(&(Status::Free as u8)) {
            let (q4, w4) = (quat[k0..k0 + w].try_into().unwrap(), om[k0..k0 + w].try_into().unwrap());
            // SAFETY: only reached from drift_chunk_avx2, on a processor with AVX2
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
        k0 += w;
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
