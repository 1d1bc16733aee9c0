//! The joint kernel four joints at a time, in AVX2 registers, bit for bit the same as the
//! scalar path of [`super::forces`] (the joint law [`crate::physics::joint::evaluate_at`]
//! followed by the contact law [`crate::physics::contact::overlapping_on_i`], or with
//! Coulomb friction, μ > 0, by [`crate::physics::contact::frictional_on_i`]).
//!
//! Every lane performs exactly the scalar sequence of IEEE-754 operations: additions,
//! products, quotients and square roots, each correctly rounded, in the same order with the
//! same operands; sign flips as sign flips; branches become selects between values both
//! computed. Rust never fuses a product and a sum, so the width of the registers is the only
//! difference, and a joint's result does not depend on which path evaluated it. The test
//! below checks the equality on random joints (broken, breaking, inert, abrasive, across the
//! periodic boundary), and the bench's state digest checks it on the shared 8k scene.
//!
//! Blocks whose four joints are of one kind take this path on a processor with AVX2; mixed
//! blocks, the tail of a chunk, and other processors take the scalar path.

#![cfg(target_arch = "x86_64")]

use super::forces::Table;
use super::sums::SlotBlock;
use crate::model::{Particles, Status};
use crate::physics::Laws;
use crate::simd::*;
use std::arch::x86_64::*;

pub use crate::simd::W;

/// nalgebra's `UnitQuaternion × Vector3`: t = 2·(q_v × r), then (t·w + q_v × t) + r.
#[target_feature(enable = "avx2")]
#[inline]
fn rotate(qw: F, qv: V, r: V) -> V {
    let t = qv.cross(r).scale(splat(2.0));
    let c = qv.cross(t);
    t.scale(qw).add(c).add(r)
}

/// The block of joints `b0 .. b0 + W`, all silica (`silica`) or all abrasive, whose broken
/// flags are `broken`. Returns the lanes that broke in this evaluation and what each joint
/// adds, or `None` when a pair index is out of range, for the scalar path to report.
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "avx2")]
#[inline]
pub fn block(
    laws: &Laws,
    p: &Particles,
    j: Table,
    b0: usize,
    broken: &[u8],
    lx: f64,
    ly: f64,
    silica: bool,
    out: &mut SlotBlock,
) -> Option<[bool; W]> {
    let pr: &[[u32; 2]; W] = j.pairs[b0..b0 + W].try_into().unwrap();
    let n_p = p.len();
    let short = [
        p.quat.len(),
        p.vel.len(),
        p.omega.len(),
        p.radius.len(),
        p.mass.len(),
        p.status.len(),
    ]
    .iter()
    .any(|&l| l < n_p);
    if short || !in_range(pr, n_p) {
        return None;
    }
    let ii: [usize; W] = [pr[0][0] as usize, pr[1][0] as usize, pr[2][0] as usize, pr[3][0] as usize];
    let mm: [usize; W] = [pr[0][1] as usize, pr[1][1] as usize, pr[2][1] as usize, pr[3][1] as usize];
    // the per-lane flags as four bits, lane l in bit l
    let inert = |l: usize| {
        // SAFETY: both indices were checked against the particle count, which status holds
        let (si, sj) = unsafe { (*p.status.get_unchecked(ii[l]), *p.status.get_unchecked(mm[l])) };
        let layer = Status::Layer as u8;
        (si == Status::Removed as u8 || sj == Status::Removed as u8 || (si == layer && sj == layer)) as u32
    };
    let inert = inert(0) | inert(1) << 1 | inert(2) << 2 | inert(3) << 3;
    let intact = (broken[0] == 0) as u32 | ((broken[1] == 0) as u32) << 1 | ((broken[2] == 0) as u32) << 2 | ((broken[3] == 0) as u32) << 3;
    // The damping coefficient 2α·√(K·m_ij) of the contact law depends on the masses only.
    // Its quotient and root take about 35 cycles in sequence: started first, they run
    // while the geometry is computed.
    // (kept per joint when the table keeps its pairs' constants: then loaded)
    let damping = (laws.alpha != 0.0).then(|| match j.pre {
        // SAFETY: `pre` fits the table (joints_kernel checks it): b0 + W joints lie in it
        Some(c) => unsafe { _mm256_loadu_pd(c.damping[b0..b0 + W].as_ptr()) },
        None => {
            let ms = p.mass.as_ptr();
            // SAFETY: as below (every index was checked against the particle count)
            let (mi, mj) = unsafe { (gather(ms, &ii, 0), gather(ms, &mm, 0)) };
            let mij = div(mul(mi, mj), add(mi, mj));
            mul(mul(splat(2.0), splat(laws.alpha)), _mm256_sqrt_pd(mul(splat(laws.k), mij)))
        }
    });
    // SAFETY: every index was checked against the particle count above, and the joint
    // indices b0 .. b0 + W against the table by the slice `pr`
    let (xi, xj) = unsafe { (load3(&p.pos, &ii), load3(&p.pos, &mm)) };
    let d = V {
        x: min_image(sub(xj.x, xi.x), lx),
        y: min_image(sub(xj.y, xi.y), ly),
        z: sub(xj.z, xi.z),
    };
    // one length and direction for both laws, as the scalar path
    let zero = _mm256_setzero_pd();
    let d2 = add(zero, d.dot(d)); // nalgebra's norm_squared starts from 0
    let dist = _mm256_sqrt_pd(d2);
    let n = V {
        x: div(d.x, dist),
        y: div(d.y, dist),
        z: div(d.z, dist),
    };
    // the joint law (physics::joint::evaluate_at)
    // SAFETY: the slice holds the W lengths
    let rest = unsafe { _mm256_loadu_pd(j.rest_length[b0..b0 + W].as_ptr()) };
    let delta_nt = sub(dist, rest);
    let normal = select(_mm256_cmp_pd::<_CMP_GT_OQ>(delta_nt, zero), mul(splat(laws.kn), delta_nt), zero);
    let mut f_i = n.scale(normal);
    let mut t_i = V::zero();
    let mut t_j = V::zero();
    if laws.shear && laws.ks != 0.0 {
        // SAFETY: as above (quat has one [f64; 4] per particle)
        let ([qiw, qix, qiy, qiz], [qjw, qjx, qjy, qjz]) = unsafe { (load4(&p.quat, &ii), load4(&p.quat, &mm)) };
        let (qiv, qjv) = (V { x: qix, y: qiy, z: qiz }, V { x: qjx, y: qjy, z: qjz });
        let (ai, aj) = (
            load3_rows(j.anchor_i[b0..b0 + W].try_into().unwrap()),
            load3_rows(j.anchor_j[b0..b0 + W].try_into().unwrap()),
        );
        let ri = rotate(qiw, qiv, ai);
        let rj = d.add(rotate(qjw, qjv, aj));
        let s = rj.sub(ri);
        let ks = splat(laws.ks);
        if silica || laws.abrasive_midpoint {
            let ds = s.sub(n.scale(s.dot(n)));
            let fs = ds.scale(ks);
            let c = ri.add(rj).scale(splat(0.5));
            t_i = c.cross(fs);
            t_j = c.sub(d).cross(fs.neg());
            f_i = f_i.add(fs);
        } else {
            let fs = s.scale(ks);
            t_i = ri.cross(fs);
            t_j = rj.sub(d).cross(fs.neg());
            f_i = f_i.add(fs);
        }
    }
    let yielded = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(normal, splat(laws.fy))) as u32;
    let broke = if silica { !inert & intact & yielded } else { 0 };
    // what the joint adds: nothing once broken (before or now), and nothing for an inert
    // pair (+0, as the scalar path's default slot); the torques take both at once
    let keep = intact & !broke;
    let live = !inert & 0b1111;
    let mut f = V::select(bit_mask(keep), f_i, V::zero());
    let both = bit_mask(keep & live);
    t_i = V::select(both, t_i, V::zero());
    t_j = V::select(both, t_j, V::zero());
    // the contact law where the pair overlaps (d2 < (R_i + R_j)² and d ≠ 0)
    let rad = p.radius.as_ptr();
    // SAFETY: as above
    let sum = unsafe {
        match j.pre {
            Some(c) => _mm256_loadu_pd(c.reach[b0..b0 + W].as_ptr()),
            None => add(gather(rad, &ii, 0), gather(rad, &mm, 0)),
        }
    };
    let touching = _mm256_and_pd(
        _mm256_cmp_pd::<_CMP_LT_OQ>(d2, mul(sum, sum)),
        _mm256_cmp_pd::<_CMP_NEQ_OQ>(dist, zero),
    );
    let frictional = laws.mu > 0.0;
    if _mm256_movemask_pd(touching) != 0 {
        let delta = sub(sum, dist);
        let mut fc = add(mul(neg(splat(laws.k)), delta), splat(laws.gamma));
        // SAFETY: as above
        let vrel = (laws.alpha != 0.0 || frictional).then(|| unsafe { load3(&p.vel, &mm).sub(load3(&p.vel, &ii)) });
        if let (true, Some(vrel)) = (laws.alpha != 0.0, vrel) {
            let vn = vrel.dot(n);
            fc = add(fc, mul(damping.unwrap_or(zero), vn));
        }
        let normal = n.scale(fc);
        match vrel {
            Some(vrel) if frictional => {
                // Coulomb friction (physics::contact::frictional_on_i), term for term: the
                // contact point lies a = R − δ/2 from each centre; the load is K·δ
                // SAFETY: as above
                let (ri, rj) = unsafe { (gather(rad, &ii, 0), gather(rad, &mm, 0)) };
                // SAFETY: as above (omega has one [f64; 3] per particle)
                let (wi, wj) = unsafe { (load3(&p.omega, &ii), load3(&p.omega, &mm)) };
                let half = mul(splat(0.5), delta);
                let (ai, aj) = (sub(ri, half), sub(rj, half));
                let vc = vrel.add(wj.cross(n.neg().scale(aj))).sub(wi.cross(n.scale(ai)));
                let vt = vc.sub(n.scale(vc.dot(n)));
                let load = mul(mul(splat(laws.k), splat(2.0)), half);
                let speed = _mm256_sqrt_pd(add(zero, vt.dot(vt)));
                let ft = vt.scale(div(mul(splat(laws.mu), load), _mm256_max_pd(speed, splat(laws.v_reg))));
                let n_cross_ft = n.cross(ft);
                f = V::select(touching, f.add(normal.add(ft)), f);
                // the scalar path adds the arms' torques to the joint's (zero when the joint
                // gave none), for a live pair only
                let on = _mm256_and_pd(touching, bit_mask(live));
                t_i = V::select(on, t_i.add(n_cross_ft.scale(ai)), t_i);
                t_j = V::select(on, t_j.add(n_cross_ft.scale(aj)), t_j);
            }
            _ => f = V::select(touching, f.add(normal), f),
        }
    }
    let f = V::select(bit_mask(live), f, V::zero());
    // each joint's three rows [x, y, z, 0], stored whole (the block is 32-byte aligned)
    let rows = [rows_of(f), rows_of(t_i), rows_of(t_j)];
    for (l, slot) in out.j.iter_mut().enumerate() {
        for (c, r) in rows.iter().enumerate() {
            // SAFETY: a row is four f64, aligned to 32 bytes with its block
            unsafe { _mm256_store_pd(slot.r[c].as_mut_ptr(), r[l]) };
        }
    }
    Some(std::array::from_fn(|l| broke >> l & 1 != 0))
}

/// The lane mask (all ones or all zeros per lane) of four bits, lane l in bit l.
#[target_feature(enable = "avx2")]
#[inline]
fn bit_mask(bits: u32) -> F {
    let lane = _mm256_set_epi64x(8, 4, 2, 1);
    let set = _mm256_and_si256(_mm256_set1_epi64x(bits as i64), lane);
    _mm256_castsi256_pd(_mm256_cmpeq_epi64(set, lane))
}

#[cfg(test)]
mod tests {
    use crate::engine::forces::{self, JointSlot, CHUNK};
    use crate::engine::sums::{JointSums, Mode};
    use crate::math::{q_store, wrap};
    use crate::model::{joints, Particles, Species, Status};
    use crate::physics::{joint, Laws};
    use nalgebra::{UnitQuaternion, Vector3};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Random bonded pairs near contact (overlapping or stretched), random orientations,
    /// velocities and masses; some broken, some inert (removed, or two layer spheres), some
    /// abrasive (in whole blocks and alone), some across the periodic boundary.
    fn scene(seed: u64, n: usize) -> (Particles, joints::Joints) {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        let mut p = Particles::default();
        let mut j = joints::Joints::default();
        for k in 0..n {
            let x = [r.gen_range(0.0..10.0), r.gen_range(0.0..10.0), r.gen_range(0.0..5.0)];
            let ra = r.gen_range(0.7..1.3);
            let i0 = p.push(x, ra, Species::Silica, -1);
            let dir = Vector3::new(r.gen_range(-1.0..1.0), r.gen_range(-1.0..1.0), r.gen_range(-1.0..1.0)).normalize();
            let rb = r.gen_range(0.7..1.3);
            let gap = r.gen_range(-0.05..0.002);
            let mut y = [0.0; 3];
            for c in 0..3 {
                y[c] = x[c] + dir[c] * (ra + rb + gap);
            }
            wrap(&mut y[0], 10.0);
            wrap(&mut y[1], 10.0);
            let i1 = p.push(y, rb, Species::Silica, -1);
            for i in [i0, i1] {
                let (a, b, c) = (r.gen_range(-3.0..3.0), r.gen_range(-1.5..1.5), r.gen_range(-3.0..3.0));
                p.quat[i] = q_store(&UnitQuaternion::from_euler_angles(a, b, c));
                p.vel[i] = [r.gen_range(-0.01..0.01), r.gen_range(-0.01..0.01), r.gen_range(-0.01..0.01)];
                p.omega[i] = [r.gen_range(-0.01..0.01), r.gen_range(-0.01..0.01), r.gen_range(-0.01..0.01)];
                p.mass[i] *= r.gen_range(0.5..2.0);
            }
            if k % 13 == 5 {
                p.status[i0] = Status::Removed as u8;
            }
            if k % 17 == 3 {
                p.status[i0] = Status::Layer as u8;
                p.status[i1] = Status::Layer as u8;
            }
            let kind = if (k / 8) % 5 == 4 || k % 23 == 0 {
                joints::ABRASIVE
            } else {
                joints::SILICA
            };
            // anchors made in a slightly different geometry: shear and torques from the start
            let n0 = dir + Vector3::new(r.gen_range(-0.1..0.1), r.gen_range(-0.1..0.1), 0.0);
            let (ai, aj) = joint::anchors(&n0.normalize(), ra, rb, &p.quat[i0], &p.quat[i1]);
            j.push(i0, i1, kind, ai, aj, ra + rb + r.gen_range(-0.01..0.0));
            if k % 11 == 7 {
                let b = j.len() - 1;
                j.broken[b] = 1;
                j.broken_step[b] = 3;
            }
            if k % 7 == 2 && k > 600 {
                // a joint to a sphere far back in the table: both spheres become shared
                // between segments, and their shares go through side slots
                let o = r.gen_range(0..i0 - 400);
                let (ai, aj) = joint::anchors(&dir, ra, p.radius[o], &p.quat[i0], &p.quat[o]);
                j.push(o, i0, kind, ai, aj, ra + p.radius[o]);
            }
        }
        (p, j)
    }

    fn laws(alpha: f64, gamma: f64, shear: bool) -> Laws {
        Laws {
            k: 1.0,
            alpha,
            gamma,
            kn: 1.0,
            ks: 0.7,
            fy: 2e-3,
            shear,
            mu: 0.0,
            v_reg: 1e-4,
            abrasive_midpoint: false,
        }
    }

    fn bits<'a>(v: impl IntoIterator<Item = &'a [f64; 3]>) -> Vec<u64> {
        v.into_iter().flat_map(|x| x.map(f64::to_bits)).collect()
    }

    /// What a kernel run leaves: its breaks, the spheres, the sums and slots, and the joint
    /// table's flags after it (newly broken, broken, broken_step).
    type Run = (usize, Particles, JointSums, Vec<u8>, Vec<u8>, Vec<i64>);

    /// The kernel's sums and slots, its breaks and the joint table's flags after it; routed
    /// sums with segments of `seg` joints; the lanes with their pairs' constants.
    fn run(l: &Laws, p: &Particles, j0: &joints::Joints, lanes: bool, mode: Mode, seg: usize) -> Run {
        run_with(l, p, j0, lanes, mode, seg, lanes)
    }

    /// [`run`], with the pairs' constants (`pre`) or without them (the lanes then gather
    /// the radii and masses themselves, as for a table too large to keep them).
    fn run_with(l: &Laws, p: &Particles, j0: &joints::Joints, lanes: bool, mode: Mode, seg: usize, pre: bool) -> Run {
        let (mut p, mut j) = (p.clone(), j0.clone());
        let mut sums = match mode {
            Mode::PerJoint => JointSums::with_mode(&j.pairs, p.len(), mode),
            Mode::Routed => JointSums::with_segments(&j.pairs, p.len(), seg),
        };
        // what an earlier step left: every mode must start each sum from zero
        p.force.fill([7.0, -3.0, 1e300]);
        p.torque.fill([-2.0, 5.0, 1e-300]);
        let mut newly = vec![0u8; j.len()];
        // the lanes with their pairs' constants per joint (unless told not to), the scalar
        // path without
        let pre = pre.then(|| forces::PairConstants::new(l, &p, &j.pairs));
        // SAFETY: the sums were built from j's pairs just above
        let breaks = unsafe { forces::joints_kernel(l, &mut p, &mut j, 9, 10.0, 10.0, &mut sums, &mut newly, lanes, false, pre.as_ref()) };
        (breaks, p, sums, newly, j.broken, j.broken_step)
    }

    /// Each sphere's joint sums after a kernel run, in either mode.
    fn finished(out: &Run, lanes: bool) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let (p, sums) = (&out.1, &out.2);
        let (mut f, mut t) = (p.force.clone(), p.torque.clone());
        for q in 0..p.len() {
            if lanes {
                // SAFETY: the tests that ask for the lanes checked AVX2
                unsafe { sums.finish_avx2(q, &mut f[q], &mut t[q]) };
            } else {
                sums.finish(q, &mut f[q], &mut t[q]);
            }
        }
        (f, t)
    }

    #[test]
    fn lanes_equal_the_scalar_path_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            crate::say!("no AVX2 here: the lanes are never used");
            return;
        }
        let midpoint = Laws {
            abrasive_midpoint: true,
            ..laws(0.3, 0.0, true)
        };
        // Coulomb friction: the lanes' joint law, then each overlapping pair's frictional
        // contact in the same registers (v_reg small enough that most pairs slide, large
        // enough that some stick)
        let friction = |alpha, gamma| Laws {
            mu: 0.3,
            v_reg: 3e-3,
            // K ≠ 1, so that a product by K reassociated would show
            k: 1.3,
            ..laws(alpha, gamma, true)
        };
        for (seed, l) in [
            (1, laws(0.3, 0.0, true)),
            (2, laws(0.0, 1e-4, true)),
            (3, laws(0.3, 0.0, false)),
            (4, midpoint),
            (5, friction(0.3, 0.0)),
            (6, friction(0.0, 1e-4)),
        ] {
            let (p, j0) = scene(seed, 2_001);
            let n = p.len();
            for (mode, seg) in [(Mode::PerJoint, CHUNK), (Mode::Routed, CHUNK), (Mode::Routed, 3 * CHUNK)] {
                let (a, b) = (run(&l, &p, &j0, false, mode, seg), run(&l, &p, &j0, true, mode, seg));
                let ((fa, ta), (fb, tb)) = (finished(&a, false), finished(&b, true));
                assert!(a.0 > 10, "some joints break ({})", a.0);
                let torqued = ta.iter().filter(|t| **t != [0.0; 3]).count();
                assert!(if l.shear { torqued > n / 2 } else { torqued == 0 }, "{torqued} torques");
                assert!(fa.iter().filter(|f| **f != [0.0; 3]).count() > n / 2);
                if mode == Mode::Routed {
                    assert!(a.2.slots.len() > 100, "{} side slots", a.2.slots.len());
                }
                assert_eq!(a.0, b.0);
                assert_eq!(bits(&fa), bits(&fb), "seed {seed}, {mode:?}");
                assert_eq!(bits(&ta), bits(&tb), "seed {seed}, {mode:?}");
                assert_eq!((&a.3, &a.4, &a.5), (&b.3, &b.4, &b.5));
                // the lanes without the pairs' constants gather reach and damping themselves
                let c = run_with(&l, &p, &j0, true, mode, seg, false);
                let (fc, tc) = finished(&c, true);
                assert_eq!(bits(&fa), bits(&fc), "seed {seed}, {mode:?}, without the pairs' constants");
                assert_eq!(bits(&ta), bits(&tc), "seed {seed}, {mode:?}, without the pairs' constants");
            }
        }
    }

    #[test]
    fn a_block_with_a_sphere_out_of_range_goes_to_the_scalar_path() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let ok = [[0, 1], [2, 9], [9, 3], [4, 5]];
        // SAFETY: AVX2 checked above
        let check = |pr: &[[u32; 2]; 4], n: usize| unsafe { crate::simd::in_range(pr, n) };
        assert!(check(&ok, 10));
        assert!(!check(&ok, 9), "9 is out of range for 9 spheres");
        assert!(!check(&ok, 0));
        for lane in 0..4 {
            for side in 0..2 {
                for bad in [10, 11, 1 << 31, u32::MAX] {
                    let mut pr = ok;
                    pr[lane][side] = bad;
                    assert!(!check(&pr, 10), "{pr:?}");
                }
            }
        }
        assert!(check(&[[u32::MAX; 2]; 4], 1 << 33), "every u32 is below 2^33");
    }

    /// The joint sums, per joint or routed (owned spheres' sums plus their side slots), equal
    /// each sphere's sum of a per-joint buffer in joint-table order, bit for bit.
    #[test]
    fn both_modes_of_the_joint_sums_equal_a_per_joint_buffer() {
        let l = laws(0.3, 0.0, true);
        let (p, j0) = scene(4, 3_001);
        let n = p.len();
        // the reference: every joint into its own slot, each sphere adding its slots in order
        let t = forces::Table {
            pairs: &j0.pairs,
            anchor_i: &j0.anchor_i,
            anchor_j: &j0.anchor_j,
            rest_length: &j0.rest_length,
            pre: None,
        };
        let per_joint: Vec<JointSlot> = (0..j0.len())
            .map(|b| forces::joint_one(&l, &p, t, b, j0.kind[b], 10.0, 10.0, j0.broken[b] == 0).1)
            .collect();
        let (start, entries) = j0.adjacency(n);
        let mut f_ref = vec![[0.0f64; 3]; n];
        let mut t_ref = vec![[0.0f64; 3]; n];
        for q in 0..n {
            for &e in &entries[start[q] as usize..start[q + 1] as usize] {
                let s = &per_joint[(e >> 1) as usize];
                for d in 0..3 {
                    if e & 1 == 0 {
                        f_ref[q][d] += s.f[d];
                        t_ref[q][d] += s.ti[d];
                    } else {
                        f_ref[q][d] -= s.f[d];
                        t_ref[q][d] += s.tj[d];
                    }
                }
            }
        }
        for lanes in [false, true] {
            for (mode, seg) in [(Mode::PerJoint, CHUNK), (Mode::Routed, CHUNK), (Mode::Routed, 2 * CHUNK)] {
                let out = run(&l, &p, &j0, lanes, mode, seg);
                if mode == Mode::Routed {
                    let sums = &out.2;
                    assert!(sums.n_segments() > 2 && sums.shared_fraction() > 0.02 && sums.shared_fraction() < 0.5);
                }
                let (f, t) = finished(&out, lanes && crate::lanes_available());
                assert_eq!(bits(&f), bits(&f_ref), "lanes {lanes}, {mode:?}, segments of {seg}");
                assert_eq!(bits(&t), bits(&t_ref), "lanes {lanes}, {mode:?}, segments of {seg}");
            }
        }
    }
}
