//! The integrator's divisions and square roots four spheres at a time, in AVX2 registers,
//! with the scalar code's bits (see [`crate::simd`]).
//!
//! A half kick divides twice per sphere (½·dt/m, ½·dt/I) and an orientation drift
//! ([`crate::math::rotate_by`]) ten times, with two square roots. Scalar, these queue on the
//! divider; four lanes share one instruction. Each lane performs the scalar expression's
//! operations in its order, so the results are the same bits. Lanes of spheres that do not
//! move freely are computed and ignored by the caller.

#![cfg(target_arch = "x86_64")]

use crate::math::V3;
use crate::simd::*;
use std::arch::x86_64::*;

/// ½·dt/m and ½·dt/(0.4·m·r·r) of four spheres: the factors of their half kicks
/// ([`super::half_kick`]), in its order of operations.
#[target_feature(enable = "avx2")]
#[inline]
pub fn kick_factors(h: f64, m: &[f64; W], r: &[f64; W]) -> ([f64; W], [f64; W]) {
    // SAFETY: both arrays hold W values
    let (m, r) = unsafe { (_mm256_loadu_pd(m.as_ptr()), _mm256_loadu_pd(r.as_ptr())) };
    let h = splat(h);
    let inertia = mul(mul(mul(splat(0.4), m), r), r);
    (lanes(div(h, m)), lanes(div(h, inertia)))
}

/// [`crate::math::rotate_by`] of four orientations, lane by lane. Returns the new
/// orientations and, per lane, whether its result is the scalar function's: true where the
/// half-angle is below 0.02 rad (its Taylor branch) or ω = 0; the caller evaluates the
/// other lanes one by one.
#[target_feature(enable = "avx2")]
#[inline]
pub fn rotate_by(q: &[[f64; 4]; W], w: &[V3; W], dt: f64) -> ([[f64; 4]; W], [bool; W]) {
    let V { x: wx, y: wy, z: wz } = load3_rows(w);
    let w2 = add(add(mul(wx, wx), mul(wy, wy)), mul(wz, wz));
    // ω = 0 keeps the orientation, as the scalar code returns it unchanged
    let still = _mm256_cmp_pd::<_CMP_EQ_OQ>(w2, _mm256_setzero_pd());
    if _mm256_movemask_pd(still) == 0b1111 {
        // four spheres that do not spin (all of them while the sintering's central forces
        // act): nothing to turn
        return (*q, [true; W]);
    }
    // SAFETY: q holds W orientations
    let [qw, qx, qy, qz] = unsafe { load4(q, &[0, 1, 2, 3]) };
    let one = splat(1.0);
    // 1 − a/b·rest: one term of the nested Taylor series
    let term = |a: F, b: f64, rest: F| sub(one, mul(div(a, splat(b)), rest));
    let norm = _mm256_sqrt_pd(w2);
    let half = mul(mul(splat(0.5), norm), splat(dt));
    let h2 = mul(half, half);
    let s = mul(half, term(h2, 6.0, term(h2, 20.0, term(h2, 42.0, sub(one, div(h2, splat(72.0)))))));
    let c = term(h2, 2.0, term(h2, 12.0, term(h2, 30.0, sub(one, div(h2, splat(56.0))))));
    let k = div(s, norm);
    let (dw, dx, dy, dz) = (c, mul(k, wx), mul(k, wy), mul(k, wz));
    // the Hamilton product dq ⊗ q, term by term as in the scalar code
    let rw = sub(sub(sub(mul(dw, qw), mul(dx, qx)), mul(dy, qy)), mul(dz, qz));
    let rx = sub(add(add(mul(dw, qx), mul(dx, qw)), mul(dy, qz)), mul(dz, qy));
    let ry = add(add(sub(mul(dw, qy), mul(dx, qz)), mul(dy, qw)), mul(dz, qx));
    let rz = add(sub(add(mul(dw, qz), mul(dx, qy)), mul(dy, qx)), mul(dz, qw));
    let n2 = add(add(add(mul(rw, rw), mul(rx, rx)), mul(ry, ry)), mul(rz, rz));
    let inv = div(one, _mm256_sqrt_pd(n2));
    // back to one orientation per sphere
    let out = transpose([
        select(still, qw, mul(rw, inv)),
        select(still, qx, mul(rx, inv)),
        select(still, qy, mul(ry, inv)),
        select(still, qz, mul(rz, inv)),
    ]);
    let taylor = _mm256_movemask_pd(_mm256_or_pd(still, _mm256_cmp_pd::<_CMP_LT_OQ>(half, splat(0.02))));
    let mut q = [[0.0; 4]; W];
    for (l, row) in q.iter_mut().enumerate() {
        // SAFETY: a row holds four f64
        unsafe { _mm256_storeu_pd(row.as_mut_ptr(), out[l]) };
    }
    (q, std::array::from_fn(|l| taylor >> l & 1 != 0))
}

/// Four consecutive 3-vectors (12 values in a row) as three registers:
/// `[x0 y0 z0 x1]`, `[y1 z1 x2 y2]`, `[z2 x3 y3 z3]`.
#[target_feature(enable = "avx2")]
#[inline]
fn rows(a: &[V3; W]) -> [F; 3] {
    let p = a.as_ptr() as *const f64;
    // SAFETY: four 3-vectors are 12 consecutive f64
    unsafe { [_mm256_loadu_pd(p), _mm256_loadu_pd(p.add(4)), _mm256_loadu_pd(p.add(8))] }
}

/// Stores three registers of [`rows`] back.
#[target_feature(enable = "avx2")]
#[inline]
fn store_rows(a: &mut [V3; W], r: [F; 3]) {
    let p = a.as_mut_ptr() as *mut f64;
    // SAFETY: as in `rows`
    unsafe {
        _mm256_storeu_pd(p, r[0]);
        _mm256_storeu_pd(p.add(4), r[1]);
        _mm256_storeu_pd(p.add(8), r[2]);
    }
}

/// Each sphere's value of `a` on its three components, in the pattern of [`rows`]:
/// `[a0 a0 a0 a1]`, `[a1 a1 a2 a2]`, `[a2 a3 a3 a3]`.
#[target_feature(enable = "avx2")]
#[inline]
fn spread(a: &[f64; W]) -> [F; 3] {
    // SAFETY: the array holds W values
    let a = unsafe { _mm256_loadu_pd(a.as_ptr()) };
    [
        _mm256_permute4x64_pd::<0b01_00_00_00>(a),
        _mm256_permute4x64_pd::<0b10_10_01_01>(a),
        _mm256_permute4x64_pd::<0b11_11_11_10>(a),
    ]
}

/// `v[k][c] += a[k] · f[k][c]` for four spheres, a whole row of components per
/// instruction: the half kick of a free sphere ([`super::half_kick`]), in its order of
/// operations (the product rounded, then the sum).
#[target_feature(enable = "avx2")]
#[inline]
pub fn kick_rows(v: &mut [V3; W], f: &[V3; W], a: &[f64; W]) {
    let (vr, fr, ar) = (rows(v), rows(f), spread(a));
    store_rows(v, std::array::from_fn(|r| add(vr[r], mul(ar[r], fr[r]))));
}

/// `x[k][c] += dt · v[k][c]` for four spheres (the drift of a free sphere, in its order of
/// operations). Returns true when every x and y after it lies in [0, l) of its axis, where
/// [`crate::math::wrap`] changes nothing: then no sphere of the four crossed a boundary.
#[target_feature(enable = "avx2")]
#[inline]
pub fn drift_rows(x: &mut [V3; W], v: &[V3; W], dt: f64, lx: f64, ly: f64) -> bool {
    let (xr, vr, h) = (rows(x), rows(v), splat(dt));
    let moved: [F; 3] = std::array::from_fn(|r| add(xr[r], mul(h, vr[r])));
    store_rows(x, moved);
    // z components are left unbounded (and a NaN anywhere fails the test: the caller's
    // scalar wrap then handles it as the scalar drift would)
    let (inf, z) = (f64::INFINITY, 0.0);
    let lo = [[z, z, -inf, z], [z, -inf, z, z], [-inf, z, z, -inf]];
    let hi = [[lx, ly, inf, lx], [ly, inf, lx, ly], [inf, lx, ly, inf]];
    let mut inside = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    for r in 0..3 {
        // SAFETY: each bound array holds W values
        let (l, u) = unsafe { (_mm256_loadu_pd(lo[r].as_ptr()), _mm256_loadu_pd(hi[r].as_ptr())) };
        let ok = _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(moved[r], l), _mm256_cmp_pd::<_CMP_LT_OQ>(moved[r], u));
        inside = _mm256_and_pd(inside, ok);
    }
    _mm256_movemask_pd(inside) == 0b1111
}

/// Whether each component of x − r lies strictly within ±`near` for all four spheres
/// (false for a NaN). With `near` from [`super::near_enough`], none of them then moved
/// beyond the reach that [`crate::neighbors::verlet::moved_beyond`] tests.
#[target_feature(enable = "avx2")]
#[inline]
pub fn all_near(x: &[V3; W], r: &[V3; W], near: f64) -> bool {
    let (xr, rr, lim) = (rows(x), rows(r), splat(near));
    let mut ok = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
    for k in 0..3 {
        // |x − r| by clearing the sign bit
        let d = _mm256_andnot_pd(splat(-0.0), sub(xr[k], rr[k]));
        ok = _mm256_and_pd(ok, _mm256_cmp_pd::<_CMP_LT_OQ>(d, lim));
    }
    _mm256_movemask_pd(ok) == 0b1111
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn lanes_equal_the_scalar_integrator_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut r = ChaCha8Rng::seed_from_u64(7);
        let (mut taylor, mut other, mut still) = (0, 0, 0);
        for round in 0..2000 {
            let m: [f64; W] = std::array::from_fn(|_| r.gen_range(0.3..3.0));
            let rad: [f64; W] = std::array::from_fn(|_| r.gen_range(0.5..1.5));
            let h = 0.5 * r.gen_range(0.01..0.3);
            // SAFETY: AVX2 checked above
            let (a, b) = unsafe { kick_factors(h, &m, &rad) };
            for l in 0..W {
                assert_eq!(a[l].to_bits(), (h / m[l]).to_bits());
                assert_eq!(b[l].to_bits(), (h / (0.4 * m[l] * rad[l] * rad[l])).to_bits());
            }
            let q: [[f64; 4]; W] = std::array::from_fn(|_| {
                let u = nalgebra::UnitQuaternion::from_euler_angles(r.gen_range(-3.0..3.0), r.gen_range(-1.5..1.5), r.gen_range(-3.0..3.0));
                math::q_store(&u)
            });
            // spins from still to fast (beyond the Taylor branch), some exactly zero, and
            // every tenth block not spinning at all (signed zeros among its components)
            let w: [V3; W] = std::array::from_fn(|l| {
                let s = [0.0, 1e-6, 1e-3, 0.1, 0.5, 3.0][r.gen_range(0..6)];
                if round % 10 == 0 {
                    std::array::from_fn(|_| if r.gen_bool(0.5) { -0.0 } else { 0.0 })
                } else if l == 3 && r.gen_bool(0.2) {
                    [0.0; 3]
                } else {
                    [r.gen_range(-s..=s), r.gen_range(-s..=s), r.gen_range(-s..=s)]
                }
            });
            still += w.iter().all(|x| x.iter().all(|&c| c == 0.0)) as usize;
            let dt = r.gen_range(0.01..0.3);
            // SAFETY: AVX2 checked above
            let (out, exact) = unsafe { rotate_by(&q, &w, dt) };
            for l in 0..W {
                if exact[l] {
                    taylor += 1;
                    let want = math::rotate_by(&q[l], &w[l], dt);
                    assert_eq!(
                        out[l].map(f64::to_bits),
                        want.map(f64::to_bits),
                        "lane {l}: q {:?} w {:?} dt {dt}",
                        q[l],
                        w[l]
                    );
                } else {
                    other += 1;
                }
            }
        }
        // both branches were exercised
        assert!(
            taylor > 1000 && other > 100 && still >= 200,
            "{taylor} Taylor lanes, {other} others, {still} still blocks"
        );
    }
}
