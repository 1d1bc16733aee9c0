//! Where each joint's force goes: straight into its spheres' sums, or through a side slot.
//!
//! A sphere's force is the sum of its joints' shares in joint-table order (then its contacts,
//! see [`super::forces::gather`]). The joint table is cut into segments of consecutive joints
//! whose length depends only on the number of joints, never on the threads. A sphere whose
//! joints all lie in one segment is *owned* by it: that segment adds the shares straight into
//! the sphere's sums, in joint order, and no other segment touches them, so segments run in
//! parallel. A sphere whose joints span segments is *shared*: each of its shares is written
//! to a side slot, and the gather adds them in joint order. Either way a sphere sees the same
//! additions in the same order, so the bits are those of a per-joint buffer summed by each
//! sphere, for any thread count; only the slots of shared spheres are stored and read back.
//!
//! Spheres numbered along a space-filling curve (`silica.order = "morton"`) with joints in
//! the same order make most spheres owned (see [`JointSums::shared_fraction`]).
//!
//! The routing saves memory: one slot of 96 B per joint becomes 48 B per shared share
//! (about 6 % of them on a million spheres), about 350 B per sphere. Where memory does not
//! matter it costs time, though (up to 7 % on one thread and 23 % on two on the 8k
//! benchmark scene): below
//! [`ROUTED_FROM_JOINTS`] joints, every joint keeps its own slot ([`Mode::PerJoint`]) and
//! each sphere adds its joints' slots in joint order. Both modes give the same bits. The
//! per-joint slots are rows of four values ([`SlotRows`]), kept four joints to a
//! [`SlotBlock`], which the kernel's lanes store whole.

use super::forces::{JointSlot, CHUNK};
use crate::math::V3;

/// Joints per [`SlotBlock`] (the kernel's lanes).
pub const BLOCK: usize = 4;

/// One joint's slot as three rows of four values, `[x, y, z, 0]`: its force on i, its
/// torque on i and its torque on j. A sphere adds a row with two-lane (SSE2) additions,
/// the fourth lane a +0 that nothing reads; each lane is the scalar addition, so the sums
/// are the same bits.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub struct SlotRows {
    /// Force on i, torque on i, torque on j; the fourth value of each row is padding.
    pub r: [[f64; 4]; 3],
}

/// The slots of four consecutive joints. The kernel's lanes hold them component by
/// component and store a block with twelve aligned vector stores after a transpose
/// (`simd::rows_of`); the blocks lie end to end, so joint b's rows are the b-th
/// [`SlotRows`] of the table.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(32))]
pub struct SlotBlock {
    /// The four joints' rows, joint 4k + l in `j[l]`.
    pub j: [SlotRows; BLOCK],
}

impl SlotBlock {
    /// Stores joint slot `s` in lane `l`.
    #[inline(always)]
    pub fn set(&mut self, l: usize, s: &JointSlot) {
        let row = |v: &V3| [v[0], v[1], v[2], 0.0];
        self.j[l].r = [row(&s.f), row(&s.ti), row(&s.tj)];
    }

    /// The joint slot in lane `l`.
    pub fn get(&self, l: usize) -> JointSlot {
        let r = |o: usize| {
            let x = &self.j[l].r[o];
            [x[0], x[1], x[2]]
        };
        JointSlot {
            f: r(0),
            ti: r(1),
            tj: r(2),
        }
    }
}

/// The joint count from which [`JointSums::new`] routes the shares ([`Mode::Routed`]).
pub const ROUTED_FROM_JOINTS: usize = 1 << 20;

/// How the joint shares reach their spheres' sums.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Mode {
    /// One slot per joint; each sphere adds its joints' slots (fastest while data fit in
    /// cache).
    #[default]
    PerJoint,
    /// Owned spheres' shares straight into their sums, shared ones through side slots
    /// (least memory).
    Routed,
}

impl Mode {
    /// The mode [`JointSums::new`] takes for a table of `n_joints`.
    pub fn for_joints(n_joints: usize) -> Mode {
        if n_joints >= ROUTED_FROM_JOINTS {
            Mode::Routed
        } else {
            Mode::PerJoint
        }
    }
}

/// A shared sphere's share of one joint: the joint's force as evaluated on i (added on side
/// i, subtracted on side j, as a per-joint buffer would be) and the torque on that side.
#[derive(Clone, Copy, Debug, Default)]
pub struct SideSlot {
    /// The joint's force on i.
    pub f: V3,
    /// The torque on this side's sphere.
    pub t: V3,
}

/// The routing of the joint shares, derived from the joint table (rebuilt whenever it
/// changes). Its tables are crate-private: the kernels write and read through them
/// without further checks, so only [`JointSums::with_mode`] makes them.
#[derive(Clone, Debug, Default)]
pub struct JointSums {
    /// The mode.
    pub mode: Mode,
    /// Joints the routing was built for.
    pub(crate) n_joints: usize,
    /// One slot per joint, four joints to a block ([`Mode::PerJoint`] only).
    pub(crate) per_joint: Vec<SlotBlock>,
    /// Per particle: `rows[row_start[p]..row_start[p + 1]]` are its joints' rows in joint
    /// order ([`Mode::PerJoint`] only).
    pub(crate) row_start: Vec<u32>,
    /// The joint adjacency ([`crate::model::joints::adjacency_of`]) as byte offsets into
    /// `per_joint`: joint b's force row at 96·b, plus its side (0 for i, 1 for j) in bit 0,
    /// so that the gather finds both rows without computing an index.
    pub(crate) rows: Vec<u32>,
    /// Joints per segment.
    pub(crate) seg: usize,
    /// Particles the routing was built for.
    pub(crate) n_particles: usize,
    /// Per joint: bit 0 set when i is shared (its share goes to a side slot), bit 1 for j.
    pub(crate) side: Vec<u8>,
    /// Per segment (and one past the last): index of its first side slot.
    pub(crate) first: Vec<u32>,
    /// The side slots, in joint order (side i before side j).
    pub(crate) slots: Vec<SideSlot>,
    /// Per particle: `entries[start[p]..start[p + 1]]` are its side slots in joint order.
    pub(crate) start: Vec<u32>,
    /// `(slot << 1) | side` (side 0: the sphere is i; side 1: it is j).
    pub(crate) entries: Vec<u32>,
}

/// Joints per segment for a table of `n_joints`: about 64 segments, between one and 128
/// chunks long (a function of the table alone, so the routing never depends on threads).
pub fn segment_len(n_joints: usize) -> usize {
    (n_joints / 64).next_multiple_of(CHUNK).clamp(CHUNK, 128 * CHUNK)
}

impl JointSums {
    /// The sums of the joints `pairs` among `n` particles: routed from
    /// [`ROUTED_FROM_JOINTS`] joints on, one slot per joint below.
    pub fn new(pairs: &[[u32; 2]], n: usize) -> JointSums {
        JointSums::with_mode(pairs, n, Mode::for_joints(pairs.len()))
    }

    /// The sums of the joints `pairs` among `n` particles, in the given mode.
    pub fn with_mode(pairs: &[[u32; 2]], n: usize, mode: Mode) -> JointSums {
        if mode == Mode::PerJoint {
            let (row_start, adjacency) = crate::model::joints::adjacency_of(pairs, n);
            let row = std::mem::size_of::<SlotRows>();
            assert!(
                pairs.len() <= (u32::MAX as usize) / row,
                "{} joints: too many for one slot per joint (route them)",
                pairs.len()
            );
            let rows = adjacency.iter().map(|&e| ((e >> 1) * row as u32) | (e & 1)).collect();
            return JointSums {
                mode,
                n_joints: pairs.len(),
                per_joint: vec![SlotBlock::default(); pairs.len().div_ceil(BLOCK)],
                row_start,
                rows,
                seg: CHUNK,
                n_particles: n,
                ..Default::default()
            };
        }
        JointSums::with_segments(pairs, n, segment_len(pairs.len()))
    }

    /// Routed sums of the joints `pairs` among `n` particles with segments of `seg` joints (a
    /// multiple of [`CHUNK`]) instead of [`segment_len`]'s; the bits are the same for any
    /// length, which the lanes' tests check.
    pub(crate) fn with_segments(pairs: &[[u32; 2]], n: usize, seg: usize) -> JointSums {
        assert!(seg > 0 && seg.is_multiple_of(CHUNK), "segments of {seg} joints");
        let mut owner = vec![u32::MAX; n];
        let mut shared = vec![false; n];
        for (b, pr) in pairs.iter().enumerate() {
            let s = (b / seg) as u32;
            for &q in pr {
                let o = &mut owner[q as usize];
                if *o == u32::MAX {
                    *o = s;
                } else if *o != s {
                    shared[q as usize] = true;
                }
            }
        }
        let n_seg = pairs.len().div_ceil(seg);
        let mut side = Vec::with_capacity(pairs.len());
        let mut first = Vec::with_capacity(n_seg + 1);
        let mut count = vec![0u32; n + 1];
        let mut n_slots = 0u32;
        for (b, &[i, j]) in pairs.iter().enumerate() {
            if b % seg == 0 {
                first.push(n_slots);
            }
            let (si, sj) = (shared[i as usize], shared[j as usize]);
            side.push(si as u8 | (sj as u8) << 1);
            for (q, s) in [(i, si), (j, sj)] {
                if s {
                    count[q as usize + 1] += 1;
                    n_slots += 1;
                }
            }
        }
        first.push(n_slots);
        for p in 0..n {
            count[p + 1] += count[p];
        }
        let mut fill = count.clone();
        let mut entries = vec![0u32; n_slots as usize];
        let mut slot = 0u32;
        for (b, &[i, j]) in pairs.iter().enumerate() {
            for (s, q) in [i, j].into_iter().enumerate() {
                if side[b] >> s & 1 != 0 {
                    entries[fill[q as usize] as usize] = (slot << 1) | s as u32;
                    fill[q as usize] += 1;
                    slot += 1;
                }
            }
        }
        JointSums {
            mode: Mode::Routed,
            n_joints: pairs.len(),
            per_joint: Vec::new(),
            row_start: Vec::new(),
            rows: Vec::new(),
            seg,
            n_particles: n,
            side,
            first,
            slots: vec![SideSlot::default(); n_slots as usize],
            start: count,
            entries,
        }
    }

    /// Number of segments ([`Mode::Routed`]).
    pub fn n_segments(&self) -> usize {
        self.first.len().saturating_sub(1)
    }

    /// The fraction of joint shares that go through side slots (0 with one slot per joint).
    pub fn shared_fraction(&self) -> f64 {
        if self.side.is_empty() {
            return 0.0;
        }
        self.slots.len() as f64 / (2 * self.side.len()) as f64
    }

    /// Sphere `p`'s joint sums: from its joints' slots in joint order (its rows, see
    /// `JointSums::rows`), or, routed, from what the kernel left in its sums (`f`, `t`)
    /// and its side slots. The additions are the same.
    #[inline(always)]
    pub fn finish(&self, p: usize, f: &mut V3, t: &mut V3) {
        match self.mode {
            Mode::PerJoint => (*f, *t) = self.add_rows(self.rows_of(p)),
            Mode::Routed => self.add_sides(p, f, t),
        }
    }

    /// [`JointSums::finish`] with a row taking one addition (AVX2), the same bits; best
    /// called from a function compiled for AVX2, into which it inlines.
    ///
    /// # Safety
    /// The processor has AVX2 ([`crate::lanes_available`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    pub unsafe fn finish_avx2(&self, p: usize, f: &mut V3, t: &mut V3) {
        match self.mode {
            // SAFETY: the caller's guarantee
            Mode::PerJoint => (*f, *t) = unsafe { self.add_rows_avx2(self.rows_of(p)) },
            Mode::Routed => self.add_sides(p, f, t),
        }
    }

    /// Sphere `p`'s row entries.
    ///
    /// # Panics
    /// When `p` is not below the particle count the sums were made for.
    #[inline(always)]
    fn rows_of(&self, p: usize) -> &[u32] {
        assert!(p < self.n_particles, "sphere {p} of {}", self.n_particles);
        // SAFETY: with_mode made row_start from the adjacency of n_particles spheres: n + 1
        // offsets, ascending, the last rows.len(); p + 1 ≤ n
        unsafe {
            let (a, b) = (*self.row_start.get_unchecked(p), *self.row_start.get_unchecked(p + 1));
            self.rows.get_unchecked(a as usize..b as usize)
        }
    }

    /// The force row and the torque row of a row entry ([`JointSums::rows`]), and the sign
    /// flip of the force (1 << 63 on side j).
    #[inline(always)]
    fn entry(&self, e: u32) -> (&[f64; 4], &[f64; 4], u64) {
        let base = self.per_joint.as_ptr() as *const u8;
        let side = (e & 1) as usize;
        // SAFETY: JointSums::with_mode made every offset that of a row inside `per_joint`
        // (whose blocks are rows end to end), 32-byte aligned
        unsafe {
            let f = base.add((e & !1) as usize) as *const [f64; 4];
            (&*f, &*f.add(1 + side), (side as u64) << 63)
        }
    }

    /// The sums of the per-joint rows that `entries` name, in their order, from zero: the
    /// force row added on side i, subtracted on side j (its sign flipped, see
    /// [`add_share`]), and the side's torque row; two lanes at a time (SSE2, part of every
    /// x86_64 processor) or one by one elsewhere, the same additions.
    #[inline(always)]
    fn add_rows(&self, entries: &[u32]) -> (V3, V3) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::*;
            // SAFETY: SSE2 is part of every x86_64 processor; the loads read within rows
            unsafe {
                let (mut f01, mut f2, mut t01, mut t2) = (_mm_setzero_pd(), _mm_setzero_pd(), _mm_setzero_pd(), _mm_setzero_pd());
                for &e in entries {
                    let (fr, tr, flip) = self.entry(e);
                    let flip = _mm_castsi128_pd(_mm_set1_epi64x(flip as i64));
                    f01 = _mm_add_pd(f01, _mm_xor_pd(_mm_load_pd(fr.as_ptr()), flip));
                    f2 = _mm_add_pd(f2, _mm_xor_pd(_mm_load_pd(fr.as_ptr().add(2)), flip));
                    t01 = _mm_add_pd(t01, _mm_load_pd(tr.as_ptr()));
                    t2 = _mm_add_pd(t2, _mm_load_pd(tr.as_ptr().add(2)));
                }
                let (mut f, mut t) = ([0.0f64; 4], [0.0f64; 4]);
                _mm_storeu_pd(f.as_mut_ptr(), f01);
                _mm_storeu_pd(f.as_mut_ptr().add(2), f2);
                _mm_storeu_pd(t.as_mut_ptr(), t01);
                _mm_storeu_pd(t.as_mut_ptr().add(2), t2);
                ([f[0], f[1], f[2]], [t[0], t[1], t[2]])
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let (mut f, mut t) = ([0.0; 3], [0.0; 3]);
            for &e in entries {
                let (fr, tr, flip) = self.entry(e);
                add_share(&mut f, &mut t, &[fr[0], fr[1], fr[2]], &[tr[0], tr[1], tr[2]], flip != 0);
            }
            (f, t)
        }
    }

    /// [`JointSums::add_rows`] four lanes at a time (AVX2), the same additions.
    ///
    /// # Safety
    /// The processor has AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn add_rows_avx2(&self, entries: &[u32]) -> (V3, V3) {
        use std::arch::x86_64::*;
        let (mut f, mut t) = (_mm256_setzero_pd(), _mm256_setzero_pd());
        for &e in entries {
            let (fr, tr, flip) = self.entry(e);
            let flip = _mm256_castsi256_pd(_mm256_set1_epi64x(flip as i64));
            // SAFETY: rows are 32-byte aligned (SlotRows)
            unsafe {
                f = _mm256_add_pd(f, _mm256_xor_pd(_mm256_load_pd(fr.as_ptr()), flip));
                t = _mm256_add_pd(t, _mm256_load_pd(tr.as_ptr()));
            }
        }
        let (f, t) = (crate::simd::lanes(f), crate::simd::lanes(t));
        ([f[0], f[1], f[2]], [t[0], t[1], t[2]])
    }

    /// Adds the side slots of sphere `p` to its sums, in joint order (as a per-joint buffer
    /// would be added).
    #[inline(always)]
    pub fn add_sides(&self, p: usize, f: &mut V3, t: &mut V3) {
        for &e in &self.entries[self.start[p] as usize..self.start[p + 1] as usize] {
            let s = &self.slots[(e >> 1) as usize];
            add_share(f, t, &s.f, &s.t, e & 1 != 0);
        }
    }
}

/// Adds one joint share to a sphere's sums: the joint's force on i (subtracted on side j)
/// and the torque on this side.
///
/// Branch-free: on side j the force enters with its sign bit flipped. IEEE 754 defines
/// a − b as a + (−b), and −b is exact, so the sums are the bits of a subtraction, while the
/// side of each share (unpredictable from one joint to the next) costs no mispredicted
/// branch.
#[inline(always)]
fn add_share(f: &mut V3, t: &mut V3, joint_f: &V3, torque: &V3, side_j: bool) {
    let flip = (side_j as u64) << 63;
    for d in 0..3 {
        f[d] += flip_sign(joint_f[d], flip);
        t[d] += torque[d];
    }
}

/// `x` with its sign bit xor-ed with `flip` (0, or 1 << 63 for −x).
#[inline(always)]
pub(super) fn flip_sign(x: f64, flip: u64) -> f64 {
    f64::from_bits(x.to_bits() ^ flip)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn owned_spheres_have_all_their_joints_in_one_segment() {
        // a chain 0-1-2-…: with segments of 512 joints, the spheres at each cut are shared
        let n = 3000;
        let pairs: Vec<[u32; 2]> = (0..n as u32 - 1).map(|i| [i, i + 1]).collect();
        let s = JointSums::with_mode(&pairs, n, Mode::Routed);
        assert_eq!(s.seg, CHUNK);
        assert_eq!(s.n_segments(), pairs.len().div_ceil(CHUNK));
        let shared: Vec<usize> = (0..n).filter(|&p| s.start[p + 1] > s.start[p]).collect();
        let cuts: Vec<usize> = (1..s.n_segments()).map(|k| k * CHUNK).collect();
        assert_eq!(shared, cuts, "exactly the spheres at the cuts");
        for &p in &shared {
            assert_eq!(s.start[p + 1] - s.start[p], 2, "both joints of a shared sphere");
        }
        // each segment's slots follow the previous one's, side i before side j
        assert_eq!(s.slots.len(), 2 * cuts.len());
        for (k, &c) in cuts.iter().enumerate() {
            let (b_left, b_right) = (c - 1, c);
            assert_eq!(s.side[b_left], 2, "joint {b_left}: j shared");
            assert_eq!(s.side[b_right], 1, "joint {b_right}: i shared");
            let e = &s.entries[s.start[c] as usize..s.start[c + 1] as usize];
            assert_eq!(e, &[((2 * k as u32) << 1) | 1, (2 * k as u32 + 1) << 1]);
        }
        for g in 0..s.n_segments() {
            assert!(s.first[g] <= s.first[g + 1]);
        }
        assert!((s.shared_fraction() - cuts.len() as f64 / pairs.len() as f64).abs() < 1e-12);
    }

    #[test]
    fn segments_depend_on_the_table_size_only() {
        assert_eq!(segment_len(0), CHUNK);
        assert_eq!(segment_len(10_000), CHUNK);
        assert_eq!(segment_len(64 * 1000), 1024);
        assert_eq!(segment_len(10_000_000), 128 * CHUNK);
    }
}
