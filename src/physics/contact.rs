//! The contact law of §2.3.1 (eq. 1–5): for two spheres with overlap δ = R_i + R_j − d > 0,
//! along the unit vector n from i to j, the algebraic force on i is
//!
//! `F = −K·δ + γ + 2α·sqrt(K·M_ij)·v_n`,  `1/M_ij = 1/M_i + 1/M_j` (eq. 4),
//!
//! with v_n = (v_j − v_i)·n (negative when approaching). Repulsion (eq. 1), constant adhesion
//! (eq. 2) and viscous damping (eq. 3); normal only, as in the paper. For α < 1 the
//! restitution coefficient is e = exp(−πα/√(1−α²)) and the contact lasts π·√(M_ij/K)/√(1−α²).

use super::Laws;
use crate::math::Vector3;

/// Force on i from a contact with j. `d` is the separation x_j − x_i (minimum image), `vrel`
/// is v_j − v_i. Returns `None` when the spheres do not overlap.
#[inline(always)]
pub fn force_on_i(laws: &Laws, d: &Vector3<f64>, ri: f64, rj: f64, vrel: &Vector3<f64>, mi: f64, mj: f64) -> Option<Vector3<f64>> {
    let sum = ri + rj;
    let d2 = d.norm_squared();
    if d2 >= sum * sum {
        return None;
    }
    let dist = d2.sqrt();
    if dist == 0.0 {
        return None; // coincident centres: no direction (never reached in a sane state)
    }
    let n = d / dist;
    let delta = sum - dist;
    let vn = vrel.dot(&n);
    let mij = mi * mj / (mi + mj);
    let f = -laws.k * delta + laws.gamma + 2.0 * laws.alpha * (laws.k * mij).sqrt() * vn;
    Some(n * f)
}

/// Restitution coefficient of the law for damping α (eq. 3 and the damped oscillator).
pub fn restitution(alpha: f64) -> f64 {
    (-std::f64::consts::PI * alpha / (1.0 - alpha * alpha).sqrt()).exp()
}

/// Duration of a binary contact of reduced mass `mij` under stiffness `k` and damping α.
pub fn duration(k: f64, mij: f64, alpha: f64) -> f64 {
    std::f64::consts::PI * (mij / k).sqrt() / (1.0 - alpha * alpha).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn laws() -> Laws {
        Laws {
            k: 1.0,
            alpha: 0.3,
            gamma: 0.0,
            kn: 1.0,
            ks: 1.0,
            fy: 1e-3,
            shear: true,
        }
    }

    #[test]
    fn repulsion_only_when_overlapping() {
        let l = laws();
        let z = Vector3::zeros();
        assert!(force_on_i(&l, &Vector3::new(2.01, 0.0, 0.0), 1.0, 1.0, &z, 1.0, 1.0).is_none());
        let f = force_on_i(&l, &Vector3::new(1.99, 0.0, 0.0), 1.0, 1.0, &z, 1.0, 1.0).unwrap();
        assert!((f.x + 0.01).abs() < 1e-15 && f.y == 0.0);
    }

    #[test]
    fn damping_resists_approach() {
        let l = laws();
        let f = force_on_i(&l, &Vector3::new(1.99, 0.0, 0.0), 1.0, 1.0, &Vector3::new(-0.1, 0.0, 0.0), 1.0, 1.0).unwrap();
        // reduced mass 0.5: 2·0.3·sqrt(0.5)·(−0.1) extra push on i away from j
        assert!((f.x - (-0.01 - 0.06 * 0.5f64.sqrt())).abs() < 1e-15);
    }
}
