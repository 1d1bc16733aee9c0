//! Four-lane f64 arithmetic in AVX2 registers for the kernels that must give the scalar
//! code's bits: [`engine::lanes`](crate::engine) (the joint law) and the integrator's lanes.
//!
//! Every function is one correctly rounded IEEE-754 operation per lane (or a select, or a
//! sign flip), so a lane computes exactly what the same scalar expression computes, as long
//! as the caller keeps the scalar order of operations. Rust never fuses a product and a
//! sum, so nothing here contracts either. [`prefetch`] is a cache hint, which changes no
//! value.

#![cfg(target_arch = "x86_64")]

use crate::math::V3;
use std::arch::x86_64::*;

/// Lanes per register.
pub const W: usize = 4;

/// Four f64 lanes.
pub type F = __m256d;

/// Four 3-vectors, component by component.
#[derive(Clone, Copy)]
pub struct V {
    /// x components.
    pub x: F,
    /// y components.
    pub y: F,
    /// z components.
    pub z: F,
}

/// x in every lane.
#[target_feature(enable = "avx2")]
#[inline]
pub fn splat(x: f64) -> F {
    _mm256_set1_pd(x)
}

macro_rules! binary {
    ($name:ident, $intrinsic:ident, $doc:literal) => {
        #[doc = $doc]
        #[target_feature(enable = "avx2")]
        #[inline]
        pub fn $name(a: F, b: F) -> F {
            $intrinsic(a, b)
        }
    };
}
binary!(add, _mm256_add_pd, "a + b, lane by lane.");
binary!(sub, _mm256_sub_pd, "a − b, lane by lane.");
binary!(mul, _mm256_mul_pd, "a · b, lane by lane.");
binary!(div, _mm256_div_pd, "a / b, lane by lane.");

/// −a: flips the sign bit, as scalar negation does.
#[target_feature(enable = "avx2")]
#[inline]
pub fn neg(a: F) -> F {
    _mm256_xor_pd(a, splat(-0.0))
}

/// `if m { a } else { b }` lane by lane (m from a comparison: all ones or all zeros).
#[target_feature(enable = "avx2")]
#[inline]
pub fn select(m: F, a: F, b: F) -> F {
    _mm256_blendv_pd(b, a, m)
}

impl V {
    /// (0, 0, 0) in every lane.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn zero() -> V {
        let z = _mm256_setzero_pd();
        V { x: z, y: z, z }
    }
    /// a + b.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn add(self, o: V) -> V {
        V {
            x: add(self.x, o.x),
            y: add(self.y, o.y),
            z: add(self.z, o.z),
        }
    }
    /// a − b.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn sub(self, o: V) -> V {
        V {
            x: sub(self.x, o.x),
            y: sub(self.y, o.y),
            z: sub(self.z, o.z),
        }
    }
    /// −a (sign flips).
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn neg(self) -> V {
        V {
            x: neg(self.x),
            y: neg(self.y),
            z: neg(self.z),
        }
    }
    /// a · s.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn scale(self, s: F) -> V {
        V {
            x: mul(self.x, s),
            y: mul(self.y, s),
            z: mul(self.z, s),
        }
    }
    /// nalgebra's order: (x·x' + y·y') + z·z'.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn dot(self, o: V) -> F {
        add(add(mul(self.x, o.x), mul(self.y, o.y)), mul(self.z, o.z))
    }
    /// nalgebra's cross product, term for term.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn cross(self, b: V) -> V {
        V {
            x: sub(mul(self.y, b.z), mul(self.z, b.y)),
            y: sub(mul(self.z, b.x), mul(self.x, b.z)),
            z: sub(mul(self.x, b.y), mul(self.y, b.x)),
        }
    }
    /// `if m { a } else { b }`, lane by lane.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub fn select(m: F, a: V, b: V) -> V {
        V {
            x: select(m, a.x, b.x),
            y: select(m, a.y, b.y),
            z: select(m, a.z, b.z),
        }
    }
}

/// Four values `base[k[l] + c]`, loaded one by one (on the processors measured, faster than
/// the AVX2 gather instruction).
///
/// # Safety
/// Every `k[l] + c` lies inside the allocation that `base` starts.
#[target_feature(enable = "avx2")]
#[inline]
pub unsafe fn gather(base: *const f64, k: &[usize; W], c: usize) -> F {
    // SAFETY: the caller guarantees the offsets are in bounds
    let at = |l: usize| unsafe { *base.add(k[l] + c) };
    _mm256_set_pd(at(3), at(2), at(1), at(0))
}

/// The 3-vectors `a[k[l]]` of four particles, component by component: each sphere's x
/// and y in one two-lane load, put together by two inserts and two unpacks, and its z
/// on its own (the loads read within each 3-vector).
///
/// # Safety
/// Every index is below `a.len()`.
#[target_feature(enable = "avx2")]
#[inline]
pub unsafe fn load3(a: &[V3], k: &[usize; W]) -> V {
    let b = a.as_ptr() as *const f64;
    // SAFETY: the caller guarantees the indices; a 3-vector is three consecutive f64
    unsafe {
        let xy = |l: usize| _mm_loadu_pd(b.add(3 * k[l]));
        let z = |l: usize| *b.add(3 * k[l] + 2);
        let xy02 = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(xy(0)), xy(2)); // x0 y0 x2 y2
        let xy13 = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(xy(1)), xy(3)); // x1 y1 x3 y3
        V {
            x: _mm256_unpacklo_pd(xy02, xy13),
            y: _mm256_unpackhi_pd(xy02, xy13),
            z: _mm256_set_pd(z(3), z(2), z(1), z(0)),
        }
    }
}

/// Four 3-vectors held component by component, as four rows `[x, y, z, 0]`, one per lane:
/// a 4 × 4 transpose with a zero column (eight shuffles, which move values and change none).
#[target_feature(enable = "avx2")]
#[inline]
pub fn rows_of(v: V) -> [F; W] {
    transpose([v.x, v.y, v.z, _mm256_setzero_pd()])
}

/// A 4 × 4 transpose: row l of the result holds lane l of each input (eight shuffles).
#[target_feature(enable = "avx2")]
#[inline]
pub fn transpose(r: [F; W]) -> [F; W] {
    let t0 = _mm256_unpacklo_pd(r[0], r[1]); // a0 b0 a2 b2
    let t1 = _mm256_unpackhi_pd(r[0], r[1]); // a1 b1 a3 b3
    let t2 = _mm256_unpacklo_pd(r[2], r[3]); // c0 d0 c2 d2
    let t3 = _mm256_unpackhi_pd(r[2], r[3]); // c1 d1 c3 d3
    [
        _mm256_permute2f128_pd::<0x20>(t0, t2),
        _mm256_permute2f128_pd::<0x20>(t1, t3),
        _mm256_permute2f128_pd::<0x31>(t0, t2),
        _mm256_permute2f128_pd::<0x31>(t1, t3),
    ]
}

/// The four 4-vectors `a[k[l]]` (quaternions), component by component: four loads and a
/// [`transpose`] instead of sixteen scalar loads.
///
/// # Safety
/// Every index is below `a.len()`.
#[target_feature(enable = "avx2")]
#[inline]
pub unsafe fn load4(a: &[[f64; 4]], k: &[usize; W]) -> [F; W] {
    // SAFETY: the caller guarantees the indices
    transpose(k.map(|i| unsafe { _mm256_loadu_pd(a.as_ptr().add(i) as *const f64) }))
}

/// Four consecutive 3-vectors (12 values in a row), component by component: three loads,
/// six blends and three permutations instead of twelve scalar loads.
#[target_feature(enable = "avx2")]
#[inline]
pub fn load3_rows(a: &[V3; W]) -> V {
    let p = a.as_ptr() as *const f64;
    // SAFETY: four 3-vectors are 12 consecutive f64
    let (a, b, c) = unsafe { (_mm256_loadu_pd(p), _mm256_loadu_pd(p.add(4)), _mm256_loadu_pd(p.add(8))) };
    // a = x0 y0 z0 x1, b = y1 z1 x2 y2, c = z2 x3 y3 z3
    let x = _mm256_blend_pd::<0b0010>(_mm256_blend_pd::<0b0100>(a, b), c); // x0 x3 x2 x1
    let y = _mm256_blend_pd::<0b0100>(_mm256_blend_pd::<0b1001>(a, b), c); // y1 y0 y3 y2
    let z = _mm256_blend_pd::<0b1001>(_mm256_blend_pd::<0b0010>(a, b), c); // z2 z1 z0 z3
    V {
        x: _mm256_permute4x64_pd::<0b01_10_11_00>(x),
        y: _mm256_permute4x64_pd::<0b10_11_00_01>(y),
        z: _mm256_permute4x64_pd::<0b11_00_01_10>(z),
    }
}

/// [`crate::math::min_image`] lane by lane (its two branches as selects).
#[target_feature(enable = "avx2")]
#[inline]
pub fn min_image(d: F, l: f64) -> F {
    let h = 0.5 * l;
    let (hv, lv) = (splat(h), splat(l));
    let above = _mm256_cmp_pd::<_CMP_GT_OQ>(d, hv);
    let below = _mm256_cmp_pd::<_CMP_LT_OQ>(d, splat(-h));
    select(above, sub(d, lv), select(below, add(d, lv), d))
}

/// Whether both spheres of the four pairs are below `n` (eight unsigned comparisons at
/// once).
#[target_feature(enable = "avx2")]
#[inline]
pub fn in_range(pr: &[[u32; 2]; W], n: usize) -> bool {
    if n == 0 {
        return false;
    }
    let Ok(last) = u32::try_from(n - 1) else { return true };
    // SAFETY: the four pairs are eight u32, 32 bytes
    let idx = unsafe { _mm256_loadu_si256(pr.as_ptr() as *const __m256i) };
    let last = _mm256_set1_epi32(last as i32);
    // every index ≤ n − 1 (unsigned) when the larger of it and n − 1 is n − 1
    let ok = _mm256_cmpeq_epi32(_mm256_max_epu32(idx, last), last);
    _mm256_movemask_epi8(ok) == -1
}

/// The four lanes of a register.
#[target_feature(enable = "avx2")]
#[inline]
pub fn lanes(a: F) -> [f64; W] {
    let mut out = [0.0; W];
    // SAFETY: `out` holds four f64
    unsafe { _mm256_storeu_pd(out.as_mut_ptr(), a) };
    out
}

/// Hints the processor to bring `a[i]` into the first-level cache (`prefetcht0`); out of
/// range, nothing happens. A prefetch never faults and changes no value.
#[inline(always)]
pub fn prefetch<T>(a: &[T], i: usize) {
    if i < a.len() {
        // SAFETY: i is within the slice
        prefetch_ptr(unsafe { a.as_ptr().add(i) });
    }
}

/// [`prefetch`] of a pointer (SSE, part of every x86_64 processor).
#[inline(always)]
pub fn prefetch_ptr<T>(p: *const T) {
    // SAFETY: a prefetch is a hint that reads nothing and never faults
    unsafe { _mm_prefetch::<_MM_HINT_T0>(p as *const i8) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_loads_by_rows_put_each_value_in_its_lane() {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 checked
            unsafe { check_rows() }
        }
    }

    #[target_feature(enable = "avx2")]
    fn check_rows() {
        let v3: [V3; W] = std::array::from_fn(|l| std::array::from_fn(|c| (10 * l + c) as f64));
        let q: Vec<[f64; 4]> = (0..9).map(|s| std::array::from_fn(|c| (10 * s + c) as f64 + 0.5)).collect();
        let k = [7, 0, 3, 3];
        // SAFETY: every index of k is below q.len()
        let (v, c, t) = unsafe {
            let rows = [0, 1, 2, 3].map(|r| _mm256_loadu_pd(q[r].as_ptr()));
            (load3_rows(&v3), load4(&q, &k), transpose(rows))
        };
        let g = [3, 0, 2, 2];
        // SAFETY: every index of g is below v3.len()
        let vg = unsafe { load3(&v3, &g) };
        for l in 0..W {
            assert_eq!([lanes(vg.x)[l], lanes(vg.y)[l], lanes(vg.z)[l]], v3[g[l]], "load3, lane {l}");
        }
        for l in 0..W {
            assert_eq!([lanes(v.x)[l], lanes(v.y)[l], lanes(v.z)[l]], v3[l], "lane {l}");
            for comp in 0..4 {
                assert_eq!(lanes(c[comp])[l], q[k[l]][comp], "lane {l}, component {comp}");
                assert_eq!(lanes(t[comp])[l], q[l][comp], "transpose: row {comp}, lane {l}");
            }
        }
        let rows = rows_of(V {
            x: splat(1.0),
            y: splat(2.0),
            z: _mm256_setr_pd(3.0, 4.0, 5.0, 6.0),
        });
        for l in 0..W {
            assert_eq!(lanes(rows[l]), [1.0, 2.0, 3.0 + l as f64, 0.0]);
        }
    }
}
