//! The contact pass (2 of [`super`]): every candidate pair of the neighbour list into its own
//! slot, in parallel; a pair out of reach holds an exact +0.

use super::{inert, AHEAD, CHUNK};
#[cfg(target_arch = "x86_64")]
use crate::engine::lanes;
use crate::math::{a, separation, v, Vector3, V3};
use crate::model::Particles;
use crate::physics::{contact, Laws};
use rayon::prelude::*;

/// What a contact pass reads: the laws, the spheres, the candidate pairs of the neighbour
/// list, the periodic box, and whether to prefetch (see [`super::PREFETCH_FROM`]).
#[derive(Clone, Copy)]
pub struct Candidates<'a> {
    /// The force laws.
    pub laws: &'a Laws,
    /// The spheres.
    pub p: &'a Particles,
    /// The candidate pairs (i, m), i < m.
    pub pairs: &'a [[u32; 2]],
    /// Box length in x.
    pub lx: f64,
    /// Box length in y.
    pub ly: f64,
    /// Prefetch each pair's second sphere ahead.
    pub prefetch: bool,
}

/// The geometry of one overlapping candidate pair of a contact pass: the spheres' indices,
/// their separation x_m − x_i (minimum image) and relative velocity v_m − v_i.
struct PairGeometry {
    i: usize,
    m: usize,
    d: Vector3<f64>,
    vrel: Vector3<f64>,
}

impl Candidates<'_> {
    /// Candidate `c`'s geometry (prefetching the one `AHEAD` of it first, when asked);
    /// `None` for an inert pair or one out of reach (d² ≥ (R_i + R_m)², where the contact
    /// law adds nothing), whose slot holds +0. The velocities are read only for pairs that
    /// overlap, which most candidates of a bonded solid do not.
    #[inline(always)]
    fn geometry(&self, c: usize) -> Option<PairGeometry> {
        let p = self.p;
        if self.prefetch {
            prefetch_candidate(p, self.pairs, c + AHEAD);
        }
        let [i, m] = self.pairs[c];
        let (i, m) = (i as usize, m as usize);
        if inert(p, i, m) {
            return None;
        }
        let d = separation(&p.pos[i], &p.pos[m], self.lx, self.ly);
        // the contact law's own first test (contact::force_on_i), made before the reads
        let sum = p.radius[i] + p.radius[m];
        if d.norm_squared() >= sum * sum {
            return None;
        }
        let vrel = v(&p.vel[m]) - v(&p.vel[i]);
        Some(PairGeometry { i, m, d, vrel })
    }
}

/// Evaluates every candidate contact pair into `slots` (force on i; zero out of reach), and,
/// with Coulomb friction (μ > 0), its torque terms into `tslots`.
pub fn contacts_kernel(c: Candidates, slots: &mut [V3], tslots: &mut [TorqueSlot]) {
    if c.laws.mu > 0.0 {
        return frictional_kernel(c, slots, tslots);
    }
    let lanes = crate::lanes_available();
    slots.par_chunks_mut(CHUNK).enumerate().for_each(|(k0, slot)| {
        let c0 = k0 * CHUNK;
        c.each(c0, lanes, &mut PlainSlots(slot));
    });
}

impl Candidates<'_> {
    /// Candidate `c`'s slot: its force on i, or +0.
    #[inline(always)]
    pub(in crate::engine) fn one(&self, c: usize, slot: &mut V3) {
        let (laws, p) = (self.laws, self.p);
        *slot = [0.0; 3];
        let Some(g) = self.geometry(c) else { return };
        let (i, m) = (g.i, g.m);
        if let Some(f) = contact::force_on_i(laws, &g.d, p.radius[i], p.radius[m], &g.vrel, p.mass[i], p.mass[m]) {
            *slot = a(&f);
        }
    }

    /// Candidate `c`'s slots with Coulomb friction: its force on i and its torque terms, or +0.
    #[inline(always)]
    pub(in crate::engine) fn one_frictional(&self, c: usize, slot: &mut V3, tslot: &mut TorqueSlot) {
        let (laws, p) = (self.laws, self.p);
        *slot = [0.0; 3];
        *tslot = [0.0; 4];
        let Some(g) = self.geometry(c) else { return };
        let (i, m) = (g.i, g.m);
        let (wi, wm) = (v(&p.omega[i]), v(&p.omega[m]));
        let (ri, rm) = (p.radius[i], p.radius[m]);
        if let Some(f) = contact::frictional_on_i(laws, &g.d, ri, rm, &g.vrel, &wi, &wm, p.mass[i], p.mass[m]) {
            *slot = a(&f.f);
            *tslot = [f.n_cross_ft[0], f.n_cross_ft[1], f.n_cross_ft[2], f.half_overlap];
        }
    }

    /// Fills the chunk `slots` of the candidates from `c0`, in order. With `lanes` (a
    /// processor with AVX2), four at a time go through the lanes' reach test
    /// ([`crate::engine::contact_lanes`]): those out of reach, where the contact law adds
    /// nothing, get +0 without it; the others, and all without `lanes`, are evaluated by the
    /// scalar law, which gives those +0 too: the same bits.
    #[inline(always)]
    fn each(&self, c0: usize, lanes: bool, slots: &mut impl ChunkSlots) {
        #[cfg(target_arch = "x86_64")]
        if lanes {
            // SAFETY: `lanes` only where the processor has AVX2
            return unsafe { self.each_avx2(c0, slots) };
        }
        let _ = lanes;
        for k in 0..slots.len() {
            slots.near(self, c0 + k, k);
        }
    }

    /// [`Candidates::each`] with the lanes.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn each_avx2(&self, c0: usize, slots: &mut impl ChunkSlots) {
        let len = slots.len();
        let mut k = 0;
        const W: usize = lanes::W;
        while k + W <= len {
            let pairs: &[[u32; 2]; W] = self.pairs[c0 + k..c0 + k + W].try_into().unwrap();
            if self.prefetch {
                for l in 0..W {
                    prefetch_candidate(self.p, self.pairs, c0 + k + l + AHEAD);
                }
            }
            let far = crate::engine::contact_lanes::out_of_reach(self.p, pairs, self.lx, self.ly).unwrap_or(0);
            for l in 0..W {
                if far >> l & 1 != 0 {
                    slots.far(k + l);
                } else {
                    slots.near(self, c0 + k + l, k + l);
                }
            }
            k += W;
        }
        for k in k..len {
            slots.near(self, c0 + k, k);
        }
    }
}

/// Prefetches what testing candidate pair `c` (if any) reads of its second sphere first:
/// its status, position and radius (see [`super::PREFETCH_FROM`]; a hint, no bit changes).
#[inline(always)]
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
fn prefetch_candidate(p: &Particles, pairs: &[[u32; 2]], c: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(&[_, m]) = pairs.get(c) {
        use crate::simd::prefetch;
        let m = m as usize;
        prefetch(&p.status, m);
        prefetch(&p.pos, m);
        prefetch(&p.radius, m);
    }
}

/// A chunk of a contact pass's slots: what a candidate out of reach gets (+0), and how one
/// in reach is evaluated into them.
trait ChunkSlots {
    /// The chunk's length.
    fn len(&self) -> usize;
    /// Slot `k` of a candidate out of reach: +0.
    fn far(&mut self, k: usize);
    /// Slot `k` of candidate `c`, by the scalar law.
    fn near(&mut self, cand: &Candidates, c: usize, k: usize);
}

/// The force slots of the frictionless law.
struct PlainSlots<'a>(&'a mut [V3]);

impl ChunkSlots for PlainSlots<'_> {
    #[inline(always)]
    fn len(&self) -> usize {
        self.0.len()
    }
    #[inline(always)]
    fn far(&mut self, k: usize) {
        self.0[k] = [0.0; 3];
    }
    #[inline(always)]
    fn near(&mut self, cand: &Candidates, c: usize, k: usize) {
        cand.one(c, &mut self.0[k]);
    }
}

/// The force and torque slots of the frictional law.
struct FrictionalSlots<'a>(&'a mut [V3], &'a mut [TorqueSlot]);

impl ChunkSlots for FrictionalSlots<'_> {
    #[inline(always)]
    fn len(&self) -> usize {
        self.0.len()
    }
    #[inline(always)]
    fn far(&mut self, k: usize) {
        (self.0[k], self.1[k]) = ([0.0; 3], [0.0; 4]);
    }
    #[inline(always)]
    fn near(&mut self, cand: &Candidates, c: usize, k: usize) {
        cand.one_frictional(c, &mut self.0[k], &mut self.1[k]);
    }
}

/// Per-contact torque slot of the frictional law: n × F_t and δ/2 (see
/// [`contact::Frictional`]); each sphere's torque is (R − δ/2)·(n × F_t).
pub type TorqueSlot = [f64; 4];

/// [`contacts_kernel`] with Coulomb friction: the force slots and the torque slots, the
/// candidates out of reach found four at a time by the lanes, as without friction.
fn frictional_kernel(c: Candidates, slots: &mut [V3], tslots: &mut [TorqueSlot]) {
    let lanes = crate::lanes_available();
    slots
        .par_chunks_mut(CHUNK)
        .zip(tslots.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(k0, (slot, tslot))| {
            let c0 = k0 * CHUNK;
            c.each(c0, lanes, &mut FrictionalSlots(slot, tslot));
        });
}
