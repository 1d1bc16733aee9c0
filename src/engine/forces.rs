//! The force evaluation, designed for bit-identical results with any thread count:
//!
//! 1. every joint and every candidate contact pair is evaluated independently (in parallel)
//!    into its own slot of a per-pair buffer;
//! 2. each particle then sums the slots it takes part in, in a fixed order (its joints in
//!    joint-table order, then its contacts in ascending partner order), so no sum depends on
//!    how the work was split, on the skin, or on when the list was rebuilt.
//!
//! A contact pair out of reach contributes nothing (an exact +0), so a longer list changes
//! no bit.

#[cfg(target_arch = "x86_64")]
use super::lanes;
use crate::math::{a, separation, v, Vector3, V3};
use crate::model::{joints, Particles, Status};
use crate::physics::{contact, joint, walls, Laws};
use rayon::prelude::*;

/// Chunk length of the parallel loops (fixed, so chunking never depends on threads).
pub const CHUNK: usize = 512;

/// Per-joint result slot.
#[derive(Clone, Copy, Debug, Default)]
pub struct JointSlot {
    /// Force on i (contact part included when the pair overlaps).
    pub f: V3,
    /// Torque on i.
    pub ti: V3,
    /// Torque on j.
    pub tj: V3,
}

/// Plane walls of the sintering stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Planes {
    /// Height of the floor.
    pub lo: f64,
    /// Height of the ceiling.
    pub hi: f64,
    /// Velocity of the ceiling.
    pub v_hi: f64,
}

/// Whether the pair (i, j) takes part in nothing: a removed sphere, or two of one rigid part.
#[inline(always)]
fn inert(p: &Particles, i: usize, j: usize) -> bool {
    let (si, sj) = (p.status[i], p.status[j]);
    si == Status::Removed as u8 || sj == Status::Removed as u8 || (si == Status::Layer as u8 && sj == Status::Layer as u8)
}

/// Evaluates every joint into `slots`; intact silica joints that reach the yield force are
/// marked broken at `step` and flagged in `newly`. Returns the number of new breaks.
/// With `lanes`, on a processor with AVX2, blocks of four joints of one kind go through
/// [`super::lanes`], which gives the scalar path's bits; without, every joint takes the
/// scalar path (the reference the lanes are tested and benched against).
#[allow(clippy::too_many_arguments)]
pub fn joints_kernel(
    laws: &Laws,
    p: &Particles,
    j: &mut joints::Joints,
    step: i64,
    lx: f64,
    ly: f64,
    slots: &mut [JointSlot],
    newly: &mut [u8],
    lanes: bool,
) -> usize {
    let t = Table {
        pairs: &j.pairs,
        anchor_i: &j.anchor_i,
        anchor_j: &j.anchor_j,
        rest_length: &j.rest_length,
    };
    let kind = &j.kind;
    let lanes = lanes && lanes_available();
    slots
        .par_chunks_mut(CHUNK)
        .zip(newly.par_chunks_mut(CHUNK))
        .zip(j.broken.par_chunks_mut(CHUNK))
        .zip(j.broken_step.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(c, (((slot, new), broken), bstep))| {
            let mut ch = JointChunk {
                b0: c * CHUNK,
                slot,
                new,
                broken,
                bstep,
            };
            #[cfg(target_arch = "x86_64")]
            if lanes {
                // SAFETY: the processor has AVX2 (checked above)
                return unsafe { joint_chunk_avx2(laws, p, t, kind, step, lx, ly, &mut ch) };
            }
            joint_chunk(laws, p, t, kind, step, lx, ly, &mut ch, false)
        })
        .sum()
}

/// The read-only columns of the joint table that the kernel needs.
#[derive(Clone, Copy)]
pub struct Table<'a> {
    /// Particle pairs (i, j).
    pub pairs: &'a [[u32; 2]],
    /// Action points on i (body frame).
    pub anchor_i: &'a [V3],
    /// Action points on j (body frame).
    pub anchor_j: &'a [V3],
    /// Stress-free lengths.
    pub rest_length: &'a [f64],
}

/// Whether the processor can run the four-lane path (AVX2).
pub fn lanes_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    return false;
}

/// One chunk of the joint table's mutable columns and its output slots.
struct JointChunk<'a> {
    b0: usize,
    slot: &'a mut [JointSlot],
    new: &'a mut [u8],
    broken: &'a mut [u8],
    bstep: &'a mut [i64],
}

/// [`joint_chunk`] with the lanes, compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
fn joint_chunk_avx2(laws: &Laws, p: &Particles, t: Table, kind: &[u8], step: i64, lx: f64, ly: f64, ch: &mut JointChunk) -> usize {
    joint_chunk(laws, p, t, kind, step, lx, ly, ch, true)
}

/// Evaluates one chunk: blocks of one kind by lanes (when `lanes`), the rest one by one.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn joint_chunk(laws: &Laws, p: &Particles, t: Table, kind: &[u8], step: i64, lx: f64, ly: f64, ch: &mut JointChunk, lanes: bool) -> usize {
    let mut breaks = 0;
    let len = ch.slot.len();
    let mut mark = |ch: &mut JointChunk, k: usize| {
        ch.broken[k] = 1;
        ch.bstep[k] = step;
        ch.new[k] = 1;
        breaks += 1;
    };
    let mut k = 0;
    while k < len {
        let b = ch.b0 + k;
        #[cfg(target_arch = "x86_64")]
        if lanes && k + lanes::W <= len && kind[b + 1..b + lanes::W].iter().all(|&x| x == kind[b]) {
            let silica = kind[b] == joints::SILICA;
            // SAFETY: only reached from joint_chunk_avx2, on a processor with AVX2
            let broke = unsafe {
                lanes::block(
                    laws,
                    p,
                    t,
                    b,
                    &ch.broken[k..k + lanes::W],
                    lx,
                    ly,
                    silica,
                    &mut ch.slot[k..k + lanes::W],
                )
            };
            if let Some(broke) = broke {
                for (l, &br) in broke.iter().enumerate() {
                    if br {
                        mark(ch, k + l);
                    }
                }
                k += lanes::W;
                continue;
            }
        }
        let _ = lanes;
        if joint_one(laws, p, t, b, kind[b], lx, ly, ch.broken[k] == 0, &mut ch.slot[k]) {
            mark(ch, k);
        }
        k += 1;
    }
    breaks
}

/// The scalar path for joint `b` (intact or not) into `slot`; returns whether it broke now.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn joint_one(laws: &Laws, p: &Particles, t: Table, b: usize, kind: u8, lx: f64, ly: f64, intact: bool, slot: &mut JointSlot) -> bool {
    let [i, m] = t.pairs[b];
    let (i, m) = (i as usize, m as usize);
    if inert(p, i, m) {
        *slot = JointSlot::default();
        return false;
    }
    let d = separation(&p.pos[i], &p.pos[m], lx, ly);
    // one length and direction for both laws (as each would compute them)
    let d2 = d.norm_squared();
    let dist = d2.sqrt();
    let n = d / dist;
    let mut f = Vector3::zeros();
    let mut out = JointSlot::default();
    let mut broke = false;
    if intact {
        let g = joint::JointGeometry {
            d,
            qi: &p.quat[i],
            qj: &p.quat[m],
            anchor_i: &t.anchor_i[b],
            anchor_j: &t.anchor_j[b],
            rest: t.rest_length[b],
        };
        let r = joint::evaluate_at(laws, &g, kind == joints::SILICA, dist, &n);
        if r.broke {
            broke = true;
        } else {
            f = r.f_i;
            out.ti = a(&r.t_i);
            out.tj = a(&r.t_j);
        }
    }
    let sum = p.radius[i] + p.radius[m];
    if d2 < sum * sum && dist != 0.0 {
        // contact::force_on_i, on the geometry above
        let vrel = v(&p.vel[m]) - v(&p.vel[i]);
        f += contact::overlapping_on_i(laws, sum - dist, &n, &vrel, p.mass[i], p.mass[m]);
    }
    out.f = a(&f);
    *slot = out;
    broke
}

/// Evaluates every candidate contact pair into `slots` (force on i; zero out of reach).
pub fn contacts_kernel(laws: &Laws, p: &Particles, pairs: &[[u32; 2]], lx: f64, ly: f64, slots: &mut [V3], tslots: &mut [TorqueSlot]) {
    if laws.mu > 0.0 {
        return frictional_kernel(laws, p, pairs, lx, ly, slots, tslots);
    }
    slots.par_chunks_mut(CHUNK).enumerate().for_each(|(c, slot)| {
        for k in 0..slot.len() {
            let [i, m] = pairs[c * CHUNK + k];
            let (i, m) = (i as usize, m as usize);
            slot[k] = [0.0; 3];
            if inert(p, i, m) {
                continue;
            }
            let d = separation(&p.pos[i], &p.pos[m], lx, ly);
            let vrel = v(&p.vel[m]) - v(&p.vel[i]);
            if let Some(f) = contact::force_on_i(laws, &d, p.radius[i], p.radius[m], &vrel, p.mass[i], p.mass[m]) {
                slot[k] = a(&f);
            }
        }
    });
}

/// Per-contact torque slot of the frictional law: n × F_t and δ/2 (see
/// [`contact::Frictional`]); each sphere's torque is (R − δ/2)·(n × F_t).
pub type TorqueSlot = [f64; 4];

/// [`contacts_kernel`] with Coulomb friction: the force slots and the torque slots.
fn frictional_kernel(laws: &Laws, p: &Particles, pairs: &[[u32; 2]], lx: f64, ly: f64, slots: &mut [V3], tslots: &mut [TorqueSlot]) {
    slots
        .par_chunks_mut(CHUNK)
        .zip(tslots.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (slot, tslot))| {
            for k in 0..slot.len() {
                let [i, m] = pairs[c * CHUNK + k];
                let (i, m) = (i as usize, m as usize);
                slot[k] = [0.0; 3];
                tslot[k] = [0.0; 4];
                if inert(p, i, m) {
                    continue;
                }
                let d = separation(&p.pos[i], &p.pos[m], lx, ly);
                let vrel = v(&p.vel[m]) - v(&p.vel[i]);
                let (wi, wm) = (v(&p.omega[i]), v(&p.omega[m]));
                let (ri, rm) = (p.radius[i], p.radius[m]);
                if let Some(c) = contact::frictional_on_i(laws, &d, ri, rm, &vrel, &wi, &wm, p.mass[i], p.mass[m]) {
                    slot[k] = a(&c.f);
                    tslot[k] = [c.n_cross_ft[0], c.n_cross_ft[1], c.n_cross_ft[2], c.half_overlap];
                }
            }
        });
}

/// External terms of the sintering stage: plane walls and background drag.
#[derive(Clone, Copy, Debug)]
pub struct External {
    /// Plane walls, if any.
    pub planes: Option<Planes>,
    /// Drag rate on free spheres (force −drag·m·v).
    pub drag: f64,
}

/// Gathers the per-pair slots into each particle's force and torque, in the fixed order.
#[allow(clippy::too_many_arguments)]
pub fn gather(
    laws: &Laws,
    p: &mut Particles,
    jstart: &[u32],
    jentries: &[u32],
    jslots: &[JointSlot],
    cstart: &[u32],
    centries: &[u32],
    cslots: &[V3],
    tslots: &[TorqueSlot],
    ext: &External,
) {
    let Particles {
        force,
        torque,
        pos,
        vel,
        radius,
        mass,
        status,
        species,
        ..
    } = p;
    let (pos, vel, radius, mass, status, species) = (&*pos, &*vel, &*radius, &*mass, &*status, &*species);
    force
        .par_chunks_mut(CHUNK)
        .zip(torque.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (fch, tch))| {
            for k in 0..fch.len() {
                let i = c * CHUNK + k;
                let mut f = [0.0f64; 3];
                let mut t = [0.0f64; 3];
                if status[i] != Status::Removed as u8 {
                    for &e in &jentries[jstart[i] as usize..jstart[i + 1] as usize] {
                        let s = &jslots[(e >> 1) as usize];
                        if e & 1 == 0 {
                            for d in 0..3 {
                                f[d] += s.f[d];
                                t[d] += s.ti[d];
                            }
                        } else {
                            for d in 0..3 {
                                f[d] -= s.f[d];
                                t[d] += s.tj[d];
                            }
                        }
                    }
                    for &e in &centries[cstart[i] as usize..cstart[i + 1] as usize] {
                        let s = &cslots[(e >> 1) as usize];
                        if e & 1 == 0 {
                            for d in 0..3 {
                                f[d] += s[d];
                            }
                        } else {
                            for d in 0..3 {
                                f[d] -= s[d];
                            }
                        }
                    }
                    if !tslots.is_empty() {
                        // friction torques, in the same fixed order (empty when μ = 0)
                        for &e in &centries[cstart[i] as usize..cstart[i + 1] as usize] {
                            let s = &tslots[(e >> 1) as usize];
                            let arm = radius[i] - s[3];
                            for d in 0..3 {
                                t[d] += arm * s[d];
                            }
                        }
                    }
                    let free = status[i] == Status::Free as u8 && species[i] != crate::model::Species::Tool as u8;
                    if free {
                        if let Some(pl) = ext.planes {
                            f[2] += walls::plane_force(laws, pos[i][2], radius[i], mass[i], vel[i][2], pl.lo, 0.0, true);
                            f[2] += walls::plane_force(laws, pos[i][2], radius[i], mass[i], vel[i][2], pl.hi, pl.v_hi, false);
                        }
                        if ext.drag != 0.0 {
                            for d in 0..3 {
                                f[d] -= ext.drag * mass[i] * vel[i][d];
                            }
                        }
                    }
                }
                fch[k] = f;
                tch[k] = t;
            }
        });
}
