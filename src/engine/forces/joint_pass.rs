//! The joint pass (1 of [`super`]): every joint of the table, by segments in parallel, into
//! one slot per joint or routed to the spheres' sums ([`crate::engine::sums`]); four joints at
//! a time through the AVX2 lanes where they apply (`engine/lanes.rs`), with the same bits.

use super::{inert, JointSlot, AHEAD, CHUNK};
#[cfg(target_arch = "x86_64")]
use crate::engine::lanes;
use crate::engine::sums::{JointSums, Mode, SideSlot, SlotBlock, BLOCK};
use crate::math::{a, separation, v, Vector3, V3};
use crate::model::{joints, Particles};
use crate::physics::{contact, joint, Laws};
use rayon::prelude::*;

/// Evaluates every joint into `sums` (see [`crate::engine::sums`]): into one slot per joint, or
/// routed, where `p.force` and `p.torque` start from zero and end with every owned sphere's
/// joint sums, and shared spheres' shares wait in side slots; [`super::gather`] completes both.
/// Intact silica joints that reach the yield force are marked broken at `step` and flagged
/// in `newly`. Returns the number of new breaks.
///
/// With `lanes`, on a processor with AVX2, blocks of four joints of one kind go through
/// the joint lanes (`engine/lanes.rs`), which give the scalar path's bits; without, every joint takes the
/// scalar path (the reference the lanes are tested and benched against). The lanes use
/// `pre`, the pairs' constants, when it was made for these laws and sets
/// ([`PairConstants::fits`]); the bits are the same either way.
///
/// # Panics
/// When `sums` was built for another joint table or particle count.
///
/// # Safety
/// `sums` must have been built ([`JointSums::new`], [`JointSums::with_mode`]) from exactly
/// the pairs `j.pairs` now holds. Routed sums let each segment write the sums of the
/// spheres it owns from its own thread; with another table of the same length two segments
/// could write one sphere's sum at once. The counts are checked (a panic), the pairs are
/// not (that would cost a pass over the table every step).
#[allow(clippy::too_many_arguments)]
pub unsafe fn joints_kernel(
    laws: &Laws,
    p: &mut Particles,
    j: &mut joints::Joints,
    step: i64,
    lx: f64,
    ly: f64,
    sums: &mut JointSums,
    newly: &mut [u8],
    lanes: bool,
    prefetch: bool,
    pre: Option<&PairConstants>,
) -> usize {
    let n = p.len();
    assert!(
        sums.n_joints == j.len() && sums.n_particles == n && newly.len() == j.len(),
        "joint sums built for {} joints and {} spheres, used with {} and {}",
        sums.n_joints,
        sums.n_particles,
        j.len(),
        n
    );
    // the sums are written through pointers below: take them out of the particle set so
    // that the set is only read meanwhile (moving a Vec allocates nothing)
    let mut force = std::mem::take(&mut p.force);
    let mut torque = std::mem::take(&mut p.torque);
    assert!(force.len() == n && torque.len() == n);
    let routed = sums.mode == Mode::Routed;
    if routed {
        // one parallel pass for both (each pass costs a fork and a join)
        force.par_chunks_mut(CHUNK).zip(torque.par_chunks_mut(CHUNK)).for_each(|(f, t)| {
            f.fill([0.0; 3]);
            t.fill([0.0; 3]);
        });
    }
    let sums_out = Sums {
        force: Ptr(force.as_mut_ptr()),
        torque: Ptr(torque.as_mut_ptr()),
        slots: Ptr(sums.slots.as_mut_ptr()),
        per_joint: Ptr(sums.per_joint.as_mut_ptr()),
        n,
    };
    let t = Table {
        pairs: &j.pairs,
        anchor_i: &j.anchor_i,
        anchor_j: &j.anchor_j,
        rest_length: &j.rest_length,
        pre: pre.filter(|c| c.fits(laws, j.len(), n)),
    };
    let kind = &j.kind;
    // the lanes evaluate the frictionless and the frictional contact law alike (lanes.rs)
    let lanes = lanes && crate::lanes_available();
    let (seg, side, first) = (sums.seg, &sums.side, &sums.first);
    let pr: &Particles = p;
    let breaks = newly
        .par_chunks_mut(seg)
        .zip(j.broken.par_chunks_mut(seg))
        .zip(j.broken_step.par_chunks_mut(seg))
        .enumerate()
        .map(|(s, ((new, broken), bstep))| {
            let b0 = s * seg;
            let out = if routed {
                let (lo, hi) = (first[s] as usize, first[s + 1] as usize);
                // SAFETY: segment s alone writes the side slots first[s] .. first[s + 1]
                // (JointSums::new counts them in joint order) and the sums of the spheres
                // it owns (all of whose joints lie in it)
                Dest::Routed(unsafe { sums_out.segment(lo, hi, &side[b0..b0 + new.len()]) })
            } else {
                // SAFETY: segment s alone writes the slots of its joints
                Dest::PerJoint(unsafe { sums_out.per_joint(b0, new.len()) })
            };
            let mut ch = JointChunk {
                ahead: prefetch,
                b0,
                new,
                broken,
                bstep,
                out,
            };
            #[cfg(target_arch = "x86_64")]
            if lanes {
                // SAFETY: the processor has AVX2 (checked above)
                return unsafe { joint_chunk_avx2(laws, pr, t, kind, step, lx, ly, &mut ch) };
            }
            joint_chunk(laws, pr, t, kind, step, lx, ly, &mut ch, false)
        })
        .sum();
    p.force = force;
    p.torque = torque;
    breaks
}

/// Two lanes of a row (its x and y).
#[cfg(target_arch = "x86_64")]
type Row2 = std::arch::x86_64::__m128d;

/// A raw pointer that segments share; each writes only what it owns (see [`JointSums`]).
#[derive(Clone, Copy)]
struct Ptr<T>(*mut T);
// SAFETY: the pointers are written only at indices that a single segment owns
unsafe impl<T> Send for Ptr<T> {}
unsafe impl<T> Sync for Ptr<T> {}

/// Where the segments write: the spheres' sums and the side slots, or the per-joint slots.
#[derive(Clone, Copy)]
struct Sums {
    force: Ptr<V3>,
    torque: Ptr<V3>,
    slots: Ptr<SideSlot>,
    per_joint: Ptr<SlotBlock>,
    n: usize,
}

impl Sums {
    /// The writer of one routed segment, whose side flags are `side` and side slots
    /// `lo .. hi`.
    ///
    /// # Safety
    /// No other live writer may own those slots or the spheres this segment owns.
    unsafe fn segment<'a>(&self, lo: usize, hi: usize, side: &'a [u8]) -> SegmentOut<'a> {
        SegmentOut {
            force: self.force,
            torque: self.torque,
            n: self.n,
            // SAFETY: the caller's guarantee; lo .. hi lies within the slots by construction
            slots: unsafe { std::slice::from_raw_parts_mut(self.slots.0.add(lo), hi - lo) },
            next: 0,
            side,
        }
    }

    /// The per-joint slots of joints `b0 .. b0 + len` (`b0` a multiple of [`BLOCK`]), as
    /// whole blocks.
    ///
    /// # Safety
    /// No other live writer may hold them; they must lie within the slots.
    unsafe fn per_joint<'a>(&self, b0: usize, len: usize) -> &'a mut [SlotBlock] {
        debug_assert_eq!(b0 % BLOCK, 0);
        // SAFETY: the caller's guarantee
        unsafe { std::slice::from_raw_parts_mut(self.per_joint.0.add(b0 / BLOCK), len.div_ceil(BLOCK)) }
    }
}

/// Where one segment's results go.
enum Dest<'a> {
    /// Into each joint's own slot (the segment's blocks of four).
    PerJoint(&'a mut [SlotBlock]),
    /// Routed to the spheres' sums and side slots.
    Routed(SegmentOut<'a>),
}

impl Dest<'_> {
    /// Asks the processor to fetch what evaluating a joint with far sphere `m` will read of
    /// it (its position, orientation, velocity, mass, radius and status, and its angular
    /// velocity with `friction`) and, routed, the sums its share will be added to. A hint
    /// only: nothing is read, and no bit changes.
    #[inline(always)]
    #[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
    fn prefetch_far_end(&self, p: &Particles, m: usize, friction: bool) {
        #[cfg(target_arch = "x86_64")]
        {
            use crate::simd::prefetch;
            if m >= p.len() {
                return;
            }
            prefetch(&p.pos, m);
            prefetch(&p.quat, m);
            prefetch(&p.vel, m);
            prefetch(&p.mass, m);
            prefetch(&p.radius, m);
            prefetch(&p.status, m);
            if friction {
                prefetch(&p.omega, m);
            }
            if let Dest::Routed(o) = self {
                if m < o.n {
                    // SAFETY: m < n, the length of both sums; the pointers are only hinted
                    unsafe {
                        crate::simd::prefetch_ptr(o.force.0.add(m));
                        crate::simd::prefetch_ptr(o.torque.0.add(m));
                    }
                }
            }
        }
    }

    /// Stores the result `s` of the segment's joint `k` (spheres `pair`).
    #[inline(always)]
    fn emit(&mut self, k: usize, pair: [u32; 2], s: JointSlot) {
        match self {
            Dest::PerJoint(blocks) => blocks[k / BLOCK].set(k % BLOCK, &s),
            Dest::Routed(out) => out.emit(k, pair, s),
        }
    }

    /// The slot block of the segment's joints `k .. k + BLOCK` when they fill one and go to
    /// per-joint slots: the lanes store their results there directly.
    #[inline(always)]
    fn whole_block(&mut self, k: usize) -> Option<&mut SlotBlock> {
        match self {
            Dest::PerJoint(blocks) if k.is_multiple_of(BLOCK) => Some(&mut blocks[k / BLOCK]),
            _ => None,
        }
    }

    /// Stores the lanes' results of the segment's joints `k .. k + BLOCK` (spheres `pairs`),
    /// which they left in `spare`, joint by joint. Routed, each row is read back whole, as
    /// the lanes stored it, and split in registers: loads of its single values would wait
    /// until the wide stores reach the cache.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    fn emit_block(&mut self, k: usize, pairs: &[[u32; 2]], spare: &SlotBlock) {
        use std::arch::x86_64::*;
        for (l, &pair) in pairs.iter().enumerate().take(BLOCK) {
            match self {
                Dest::Routed(out) => {
                    let row = |q: usize| {
                        // SAFETY: a row is four f64, aligned to 32 bytes with its block
                        let r = unsafe { _mm256_load_pd(spare.j[l].r[q].as_ptr()) };
                        (_mm256_castpd256_pd128(r), _mm_cvtsd_f64(_mm256_extractf128_pd::<1>(r)))
                    };
                    out.emit_rows(k + l, pair, row(0), row(1), row(2))
                }
                Dest::PerJoint(_) => self.emit(k + l, pair, spare.get(l)),
            }
        }
    }
}

/// One segment's writer: shares of owned spheres go into their sums, those of shared
/// spheres into the next side slot.
struct SegmentOut<'a> {
    force: Ptr<V3>,
    torque: Ptr<V3>,
    n: usize,
    slots: &'a mut [SideSlot],
    next: usize,
    side: &'a [u8],
}

impl SegmentOut<'_> {
    /// Writes the next side slot, value by value (a wide copy of values just stored one by
    /// one would wait for the stores).
    #[inline(always)]
    #[allow(clippy::manual_memcpy)]
    fn side_slot(&mut self, f: &V3, t: &V3) {
        let d = &mut self.slots[self.next];
        for c in 0..3 {
            d.f[c] = f[c];
            d.t[c] = t[c];
        }
        self.next += 1;
    }

    /// [`SegmentOut::emit`] of a result held in registers, each row as its (x, y) pair and
    /// its z: the force on i `f`, the torques `ti` and `tj`. The sums of x and y are taken
    /// two lanes at a time, each lane the scalar addition or subtraction, so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn emit_rows(&mut self, k: usize, [i, m]: [u32; 2], f: (Row2, f64), ti: (Row2, f64), tj: (Row2, f64)) {
        use std::arch::x86_64::*;
        let (i, m) = (i as usize, m as usize);
        assert!(i < self.n && m < self.n);
        let side = self.side[k];
        // SAFETY: a sum holds three f64 (i, m < n, the sums' length); SSE2 is part of x86_64
        let add = |dst: *mut V3, (xy, z): (Row2, f64), sub: bool| unsafe {
            let d = dst as *mut f64;
            let a = _mm_loadu_pd(d);
            _mm_storeu_pd(d, if sub { _mm_sub_pd(a, xy) } else { _mm_add_pd(a, xy) });
            *d.add(2) = if sub { *d.add(2) - z } else { *d.add(2) + z };
        };
        let put = |dst: &mut V3, (xy, z): (Row2, f64)| {
            // SAFETY: as above
            unsafe { _mm_storeu_pd(dst.as_mut_ptr(), xy) };
            dst[2] = z;
        };
        // one side's share: to its side slot when the sphere `q` is shared, otherwise into
        // its sums (the force on j is −f)
        let mut share = |shared: bool, q: usize, t: (Row2, f64), on_j: bool| {
            if shared {
                let d = &mut self.slots[self.next];
                put(&mut d.f, f);
                put(&mut d.t, t);
                self.next += 1;
            } else {
                // SAFETY: this segment owns sphere q (below n)
                add(unsafe { self.force.0.add(q) }, f, on_j);
                add(unsafe { self.torque.0.add(q) }, t, false);
            }
        };
        share(side & 1 != 0, i, ti, false);
        share(side & 2 != 0, m, tj, true);
    }

    /// Routes the result `s` of the segment's joint `k` (spheres `i`, `m`).
    #[inline(always)]
    fn emit(&mut self, k: usize, [i, m]: [u32; 2], s: JointSlot) {
        let (i, m) = (i as usize, m as usize);
        assert!(i < self.n && m < self.n);
        let side = self.side[k];
        if side & 1 != 0 {
            self.side_slot(&s.f, &s.ti);
        } else {
            // SAFETY: i < n, and this segment owns sphere i
            let (f, t) = unsafe { (&mut *self.force.0.add(i), &mut *self.torque.0.add(i)) };
            for d in 0..3 {
                f[d] += s.f[d];
                t[d] += s.ti[d];
            }
        }
        if side & 2 != 0 {
            self.side_slot(&s.f, &s.tj);
        } else {
            // SAFETY: m < n, and this segment owns sphere m
            let (f, t) = unsafe { (&mut *self.force.0.add(m), &mut *self.torque.0.add(m)) };
            for d in 0..3 {
                f[d] -= s.f[d];
                t[d] += s.tj[d];
            }
        }
    }
}

/// What the contact law of each bonded pair takes from its spheres alone, computed once per
/// joint table instead of per evaluation: the damping coefficient 2α·√(K·M_ij) (eq. 3–4, the
/// operations of [`contact::overlapping_on_i`] in its order, so the same bits) and the reach
/// R_i + R_j. The lanes load them instead of gathering both spheres' masses and radii and
/// waiting on a quotient and a root. Kept with per-joint slots only (8 + 8 B per joint);
/// routed tables, which save memory, compute them as they go.
#[derive(Clone, Debug, Default)]
pub struct PairConstants {
    /// 2α·√(K·M_ij) per joint.
    pub damping: Vec<f64>,
    /// R_i + R_j per joint.
    pub reach: Vec<f64>,
    /// α and K they were made with (bits), and the particle count.
    made_for: (u64, u64, usize),
}

impl PairConstants {
    /// The constants of the joints `pairs` among the spheres `p` under `laws` (NaN for a
    /// pair index out of range, which the kernel reports instead of using).
    pub fn new(laws: &Laws, p: &Particles, pairs: &[[u32; 2]]) -> PairConstants {
        let at = |v: &[f64], i: u32| v.get(i as usize).copied().unwrap_or(f64::NAN);
        let (damping, reach) = pairs
            .iter()
            .map(|&[i, m]| {
                let (mi, mj) = (at(&p.mass, i), at(&p.mass, m));
                let mij = mi * mj / (mi + mj);
                (2.0 * laws.alpha * (laws.k * mij).sqrt(), at(&p.radius, i) + at(&p.radius, m))
            })
            .unzip();
        PairConstants {
            damping,
            reach,
            made_for: (laws.alpha.to_bits(), laws.k.to_bits(), p.len()),
        }
    }

    /// Whether they were made for these laws, this many joints and spheres.
    pub fn fits(&self, laws: &Laws, n_joints: usize, n: usize) -> bool {
        self.made_for == (laws.alpha.to_bits(), laws.k.to_bits(), n) && self.damping.len() == n_joints
    }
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
    /// The pairs' constants, when kept.
    pub pre: Option<&'a PairConstants>,
}

/// One segment of the joint table's mutable columns and its writer.
struct JointChunk<'a> {
    /// Whether the far spheres of the joints ahead are prefetched ([`super::PREFETCH_FROM`]).
    ahead: bool,
    b0: usize,
    new: &'a mut [u8],
    broken: &'a mut [u8],
    bstep: &'a mut [i64],
    out: Dest<'a>,
}

impl JointChunk<'_> {
    /// Marks the segment's joint `k` broken at `step`.
    fn mark(&mut self, k: usize, step: i64) {
        self.broken[k] = 1;
        self.bstep[k] = step;
        self.new[k] = 1;
    }
}

/// [`joint_chunk`] with the lanes, compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
fn joint_chunk_avx2(laws: &Laws, p: &Particles, t: Table, kind: &[u8], step: i64, lx: f64, ly: f64, ch: &mut JointChunk) -> usize {
    joint_chunk(laws, p, t, kind, step, lx, ly, ch, true)
}

/// Evaluates one segment in joint order: blocks of one kind by lanes (when `lanes`), the
/// rest one by one.
#[allow(clippy::too_many_arguments)]
#[cfg_attr(not(target_arch = "x86_64"), allow(unused_variables))]
#[inline(always)]
fn joint_chunk(laws: &Laws, p: &Particles, t: Table, kind: &[u8], step: i64, lx: f64, ly: f64, ch: &mut JointChunk, lanes: bool) -> usize {
    let mut breaks = 0;
    let len = ch.new.len();
    let mut k = 0;
    // where the lanes store a block that does not fill a slot block, or is routed
    #[cfg(target_arch = "x86_64")]
    let mut spare = SlotBlock::default();
    while k < len {
        let b = ch.b0 + k;
        #[cfg(target_arch = "x86_64")]
        if ch.ahead {
            for a in b + AHEAD..(b + AHEAD + lanes::W).min(ch.b0 + len) {
                ch.out.prefetch_far_end(p, t.pairs[a][1] as usize, laws.mu > 0.0);
            }
        }
        #[cfg(target_arch = "x86_64")]
        if lanes && k + lanes::W <= len && kind[b + 1..b + lanes::W].iter().all(|&x| x == kind[b]) {
            let silica = kind[b] == joints::SILICA;
            // SAFETY: only reached from joint_chunk_avx2, on a processor with AVX2
            let (dst, whole) = match ch.out.whole_block(k) {
                Some(dst) => (dst, true),
                None => (&mut spare, false),
            };
            let block = unsafe { lanes::block(laws, p, t, b, &ch.broken[k..k + lanes::W], lx, ly, silica, dst) };
            if let Some(broke) = block {
                if !whole {
                    // SAFETY: as above
                    unsafe { ch.out.emit_block(k, &t.pairs[b..b + lanes::W], &spare) };
                }
                for (l, &broke) in broke.iter().enumerate() {
                    if broke {
                        ch.mark(k + l, step);
                        breaks += 1;
                    }
                }
                k += lanes::W;
                continue;
            }
        }
        let (broke, slot) = joint_one(laws, p, t, b, kind[b], lx, ly, ch.broken[k] == 0);
        if broke {
            ch.mark(k, step);
            breaks += 1;
        }
        ch.out.emit(k, t.pairs[b], slot);
        k += 1;
    }
    breaks
}

/// The scalar path for joint `b` (intact or not): what it adds, and whether it broke now.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(in crate::engine) fn joint_one(
    laws: &Laws,
    p: &Particles,
    t: Table,
    b: usize,
    kind: u8,
    lx: f64,
    ly: f64,
    intact: bool,
) -> (bool, JointSlot) {
    let [i, m] = t.pairs[b];
    let (i, m) = (i as usize, m as usize);
    if inert(p, i, m) {
        return (false, JointSlot::default());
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
        let vrel = v(&p.vel[m]) - v(&p.vel[i]);
        if laws.mu > 0.0 {
            // the contact law with Coulomb friction, as for a pair without a joint: crack
            // faces (broken joints) and bonded pairs in compression slide against it too
            let (ri, rm) = (p.radius[i], p.radius[m]);
            let (wi, wm) = (v(&p.omega[i]), v(&p.omega[m]));
            if let Some(c) = contact::frictional_on_i(laws, &d, ri, rm, &vrel, &wi, &wm, p.mass[i], p.mass[m]) {
                f += c.f;
                for k in 0..3 {
                    out.ti[k] += (ri - c.half_overlap) * c.n_cross_ft[k];
                    out.tj[k] += (rm - c.half_overlap) * c.n_cross_ft[k];
                }
            }
        } else {
            // contact::force_on_i, on the geometry above
            f += contact::overlapping_on_i(laws, sum - dist, &n, &vrel, p.mass[i], p.mass[m]);
        }
    }
    out.f = a(&f);
    (broke, out)
}
