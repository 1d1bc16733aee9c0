//! The contact pass's reach test four candidate pairs at a time, in AVX2 registers.
//!
//! Most candidates of a bonded solid are out of reach (d² ≥ (R_i + R_m)²), where the
//! contact law adds nothing and the pair's slot holds +0. The lanes compute d² exactly as
//! the scalar path does (the minimum image of x_m − x_i, then the squared norm, each
//! operation correctly rounded in the same order) and tell which candidates are out of
//! reach; the others (in reach, inert, or with a NaN) take the scalar path, so every slot
//! has the scalar path's bits.

#![cfg(target_arch = "x86_64")]

use crate::model::Particles;
use crate::simd::*;
use std::arch::x86_64::*;

/// The candidates `pairs` (four) out of reach, as four bits (lane l in bit l), or `None`
/// when a sphere index is out of range (the scalar path then reports it).
#[target_feature(enable = "avx2")]
#[inline]
pub fn out_of_reach(p: &Particles, pairs: &[[u32; 2]; W], lx: f64, ly: f64) -> Option<u32> {
    let n = p.len();
    if p.radius.len() < n || !in_range(pairs, n) {
        return None;
    }
    let ii: [usize; W] = pairs.map(|[i, _]| i as usize);
    let mm: [usize; W] = pairs.map(|[_, m]| m as usize);
    // SAFETY: every index was checked against the particle count, which pos and radius hold
    let (xi, xm, ri, rm) = unsafe {
        let r = p.radius.as_ptr();
        (load3(&p.pos, &ii), load3(&p.pos, &mm), gather(r, &ii, 0), gather(r, &mm, 0))
    };
    // math::separation, then nalgebra's norm_squared (from 0), as contact::force_on_i
    let d = V {
        x: min_image(sub(xm.x, xi.x), lx),
        y: min_image(sub(xm.y, xi.y), ly),
        z: sub(xm.z, xi.z),
    };
    let d2 = add(_mm256_setzero_pd(), d.dot(d));
    let sum = add(ri, rm);
    // d² ≥ (R_i + R_m)², false for a NaN: such a lane takes the scalar path
    Some(_mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(d2, mul(sum, sum))) as u32)
}

#[cfg(test)]
mod tests {
    use crate::engine::forces::{contacts_kernel, Candidates};
    use crate::math::V3;
    use crate::model::{Particles, Species, Status};
    use crate::physics::Laws;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The contact pass over `pairs` in the test's 12 × 12 box, prefetching.
    fn candidates<'a>(laws: &'a Laws, p: &'a Particles, pairs: &'a [[u32; 2]]) -> Candidates<'a> {
        Candidates {
            laws,
            p,
            pairs,
            lx: 12.0,
            ly: 12.0,
            prefetch: true,
        }
    }

    #[test]
    fn the_pass_by_lanes_gives_each_candidate_the_scalar_slot() {
        let mut r = ChaCha8Rng::seed_from_u64(9);
        let (lx, ly) = (12.0, 12.0);
        let mut p = Particles::default();
        for k in 0..3000 {
            let x = [r.gen_range(0.0..lx), r.gen_range(0.0..ly), r.gen_range(0.0..6.0)];
            let i = p.push(x, r.gen_range(0.7..1.3), Species::Silica, -1);
            p.vel[i] = std::array::from_fn(|_| r.gen_range(-0.01..0.01));
            if k % 31 == 4 {
                p.status[i] = Status::Removed as u8;
            }
        }
        // candidates near contact (in reach or just out of it, across the box edges too),
        // far apart, and the same pair twice
        let n = p.len() as u32;
        let mut pairs: Vec<[u32; 2]> = Vec::new();
        for k in 0..5001u32 {
            let i = r.gen_range(0..n);
            let m = if k % 3 == 0 {
                let j = r.gen_range(0..n);
                let dir: V3 = std::array::from_fn(|_| r.gen_range(-1.0..1.0));
                let len = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
                let reach = p.radius[i as usize] + p.radius[j as usize] + r.gen_range(-0.05..0.05);
                for c in 0..3 {
                    p.pos[j as usize][c] = p.pos[i as usize][c] + dir[c] / len * reach;
                }
                p.pos[j as usize][0] = p.pos[j as usize][0].rem_euclid(lx);
                p.pos[j as usize][1] = p.pos[j as usize][1].rem_euclid(ly);
                j
            } else {
                r.gen_range(0..n)
            };
            if i != m {
                pairs.push([i.min(m), i.max(m)]);
            }
        }
        let laws = Laws {
            k: 1.0,
            alpha: 0.3,
            gamma: 1e-4,
            kn: 1.0,
            ks: 0.7,
            fy: 2e-3,
            shear: true,
            mu: 0.0,
            v_reg: 1e-4,
            abrasive_midpoint: false,
        };
        let c = candidates(&laws, &p, &pairs);
        let mut slots = vec![[f64::NAN; 3]; pairs.len()];
        contacts_kernel(c, &mut slots, &mut []);
        let mut touching = 0;
        for (k, got) in slots.iter().enumerate() {
            let mut want = [f64::NAN; 3];
            c.one(k, &mut want);
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "candidate {k}: {:?}", pairs[k]);
            touching += (want != [0.0; 3]) as usize;
        }
        assert!(touching > 300 && touching < pairs.len() / 2, "{touching} in reach");
        // with Coulomb friction, the force and the torque slots alike (spinning spheres)
        for w in p.omega.iter_mut() {
            *w = std::array::from_fn(|_| r.gen_range(-0.02..0.02));
        }
        let laws = Laws { mu: 0.3, ..laws };
        let c = candidates(&laws, &p, &pairs);
        let mut slots = vec![[f64::NAN; 3]; pairs.len()];
        let mut tslots = vec![[f64::NAN; 4]; pairs.len()];
        contacts_kernel(c, &mut slots, &mut tslots);
        let mut rubbing = 0;
        for k in 0..pairs.len() {
            let (mut want, mut twant) = ([f64::NAN; 3], [f64::NAN; 4]);
            c.one_frictional(k, &mut want, &mut twant);
            assert_eq!(slots[k].map(f64::to_bits), want.map(f64::to_bits), "candidate {k}: {:?}", pairs[k]);
            assert_eq!(
                tslots[k].map(f64::to_bits),
                twant.map(f64::to_bits),
                "candidate {k}: {:?}",
                pairs[k]
            );
            rubbing += (twant[..3] != [0.0; 3]) as usize;
        }
        assert!(rubbing > 300, "{rubbing} with a friction torque");
    }
}
