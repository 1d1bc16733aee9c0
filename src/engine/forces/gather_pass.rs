//! The gather (3 of [`super`]): each sphere adds its joint sums, then its contact slots, in a
//! fixed order, then the external terms, and, in the step loop, takes its closing half kick.

use super::{Planes, TorqueSlot, CHUNK};
use crate::engine::sums::{flip_sign, JointSums};
use crate::integrate::EndKick;
use crate::math::V3;
use crate::model::{Particles, Status};
use crate::physics::{walls, Laws};
use rayon::prelude::*;

/// External terms of the sintering stage: plane walls and background drag.
#[derive(Clone, Copy, Debug)]
pub struct External {
    /// Plane walls, if any.
    pub planes: Option<Planes>,
    /// Drag rate on free spheres (force −drag·m·v).
    pub drag: f64,
}

/// Completes each particle's force and torque from the sums [`super::joints_kernel`] left: its side
/// slots, then its contact slots, in the fixed order, then the external terms. With `kick`,
/// each chunk of spheres then takes the step's closing half kick (all but the layer; see
/// [`EndKick`]) while its forces are in cache.
#[allow(clippy::too_many_arguments)]
pub fn gather(
    laws: &Laws,
    p: &mut Particles,
    sums: &JointSums,
    cstart: &[u32],
    centries: &[u32],
    cslots: &[V3],
    tslots: &[TorqueSlot],
    ext: &External,
    kick: Option<&EndKick>,
) {
    let Particles {
        force,
        torque,
        pos,
        vel,
        omega,
        radius,
        mass,
        status,
        species,
        ..
    } = p;
    let (pos, radius, mass, status, species) = (&*pos, &*radius, &*mass, &*status, &*species);
    let sources = Sources {
        laws,
        sums,
        cstart,
        centries,
        cslots,
        tslots,
        ext,
        pos,
        radius,
        mass,
        status,
        species,
    };
    force
        .par_chunks_mut(CHUNK)
        .zip(torque.par_chunks_mut(CHUNK))
        .zip(vel.par_chunks_mut(CHUNK))
        .zip(omega.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (((fch, tch), vch), och))| {
            let i0 = c * CHUNK;
            sources.complete(i0, fch, tch, vch);
            if let Some(kick) = kick {
                // the chunk's forces are complete and still in cache
                let r = i0..i0 + fch.len();
                kick.chunk(
                    vch,
                    och,
                    fch,
                    tch,
                    &mass[r.clone()],
                    &radius[r.clone()],
                    &status[r.clone()],
                    &species[r],
                );
            }
        });
}

/// What [`gather`] reads to complete each sphere's sums.
struct Sources<'a> {
    laws: &'a Laws,
    sums: &'a JointSums,
    cstart: &'a [u32],
    centries: &'a [u32],
    cslots: &'a [V3],
    tslots: &'a [TorqueSlot],
    ext: &'a External,
    pos: &'a [V3],
    radius: &'a [f64],
    mass: &'a [f64],
    status: &'a [u8],
    species: &'a [u8],
}

impl Sources<'_> {
    /// Completes the force and torque of the chunk of spheres from `i0` (`fch`, `tch`, with
    /// their velocities `vel`): the joint sums, then the contacts in their fixed order, then
    /// the external terms. Not inlined, so that profiles show it apart.
    #[inline(never)]
    fn complete(&self, i0: usize, fch: &mut [V3], tch: &mut [V3], vel: &[V3]) {
        #[cfg(target_arch = "x86_64")]
        if crate::lanes_available() {
            // SAFETY: the processor has AVX2
            return unsafe { self.complete_avx2(i0, fch, tch, vel) };
        }
        self.complete_with(i0, fch, tch, vel, false)
    }

    /// [`Sources::complete`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn complete_avx2(&self, i0: usize, fch: &mut [V3], tch: &mut [V3], vel: &[V3]) {
        self.complete_with(i0, fch, tch, vel, true)
    }

    /// [`Sources::complete`], by lanes where `lanes`.
    #[inline(always)]
    fn complete_with(&self, i0: usize, fch: &mut [V3], tch: &mut [V3], vel: &[V3], lanes: bool) {
        let n = fch.len();
        // the chunk's columns, sliced once
        let r = i0..i0 + n;
        let (status, species) = (&self.status[r.clone()], &self.species[r.clone()]);
        let (pos, radius, mass) = (&self.pos[r.clone()], &self.radius[r.clone()], &self.mass[r]);
        let cstart = &self.cstart[i0..=i0 + n];
        let (tch, vel) = (&mut tch[..n], &vel[..n]);
        let (planes, drag) = (self.ext.planes, self.ext.drag);
        for k in 0..n {
            let mut f = [0.0f64; 3];
            let mut t = [0.0f64; 3];
            if status[k] != Status::Removed as u8 {
                // the joint sums (routed: those the kernel left, then the side slots)
                f = fch[k];
                t = tch[k];
                #[cfg(target_arch = "x86_64")]
                if lanes {
                    // SAFETY: `lanes` only from complete_avx2, on a processor with AVX2
                    unsafe { self.sums.finish_avx2(i0 + k, &mut f, &mut t) };
                } else {
                    self.sums.finish(i0 + k, &mut f, &mut t);
                }
                #[cfg(not(target_arch = "x86_64"))]
                self.sums.finish(i0 + k, &mut f, &mut t);
                let contacts = &self.centries[cstart[k] as usize..cstart[k + 1] as usize];
                for &e in contacts {
                    // + on side i, − on side j, without a branch (sums::flip_sign)
                    let s = &self.cslots[(e >> 1) as usize];
                    let flip = ((e & 1) as u64) << 63;
                    for d in 0..3 {
                        f[d] += flip_sign(s[d], flip);
                    }
                }
                if !self.tslots.is_empty() {
                    // friction torques, in the same fixed order (empty when μ = 0)
                    for &e in contacts {
                        let s = &self.tslots[(e >> 1) as usize];
                        let arm = radius[k] - s[3];
                        for d in 0..3 {
                            t[d] += arm * s[d];
                        }
                    }
                }
                let free = status[k] == Status::Free as u8 && species[k] != crate::model::Species::Tool as u8;
                if free {
                    if let Some(pl) = planes {
                        let (z, vz) = (pos[k][2], vel[k][2]);
                        f[2] += walls::plane_force(self.laws, z, radius[k], mass[k], vz, pl.lo, 0.0, true);
                        f[2] += walls::plane_force(self.laws, z, radius[k], mass[k], vz, pl.hi, pl.v_hi, false);
                    }
                    if drag != 0.0 {
                        for d in 0..3 {
                            f[d] -= drag * mass[k] * vel[k][d];
                        }
                    }
                }
            }
            fch[k] = f;
            tch[k] = t;
        }
    }
}
