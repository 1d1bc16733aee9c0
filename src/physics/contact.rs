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
    Some(overlapping_on_i(laws, sum - dist, &n, vrel, mi, mj))
}

/// The force on i of a pair known to overlap by `delta` along the unit vector `n` (i to j):
/// the tail of [`force_on_i`], for a caller that has the pair's geometry already.
#[inline(always)]
pub fn overlapping_on_i(laws: &Laws, delta: f64, n: &Vector3<f64>, vrel: &Vector3<f64>, mi: f64, mj: f64) -> Vector3<f64> {
    let mut f = -laws.k * delta + laws.gamma;
    if laws.alpha != 0.0 {
        // damping off (α = 0) costs nothing
        let vn = vrel.dot(n);
        let mij = mi * mj / (mi + mj);
        f += 2.0 * laws.alpha * (laws.k * mij).sqrt() * vn;
    }
    n * f
}

/// A contact with Coulomb friction (an extension of the paper's frictionless law, used when
/// μ > 0): the normal force of [`force_on_i`] plus a tangential force at the contact point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frictional {
    /// Total force on i (normal and tangential); −f on j.
    pub f: Vector3<f64>,
    /// n × F_t: the torque on each sphere is its arm (R − δ/2) times this vector.
    pub n_cross_ft: Vector3<f64>,
    /// Half the overlap, δ/2 (the contact point lies R − δ/2 from each centre).
    pub half_overlap: f64,
}

/// Force on i from a contact with j, with regularised Coulomb friction
/// `F_t = μ·N·v_t / max(|v_t|, v_reg)`, N = K·δ the elastic normal load (eq. 1: adhesion
/// and damping change the net normal force, not the load on the contact) and
/// v_t the tangential velocity of j relative to i at the contact point
/// (v_j − v_i + ω_j × (−a_j n) − ω_i × (a_i n), a = R − δ/2). The arms to the contact point
/// make the pair's torques conserve angular momentum exactly.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn frictional_on_i(
    laws: &Laws,
    d: &Vector3<f64>,
    ri: f64,
    rj: f64,
    vrel: &Vector3<f64>,
    wi: &Vector3<f64>,
    wj: &Vector3<f64>,
    mi: f64,
    mj: f64,
) -> Option<Frictional> {
    let fnormal = force_on_i(laws, d, ri, rj, vrel, mi, mj)?;
    let dist = d.norm();
    let n = d / dist;
    let half = 0.5 * (ri + rj - dist);
    let (ai, aj) = (ri - half, rj - half);
    let vc = vrel + wj.cross(&(-n * aj)) - wi.cross(&(n * ai));
    let vt = vc - n * vc.dot(&n);
    let load = laws.k * 2.0 * half;
    let ft = vt * (laws.mu * load / vt.norm().max(laws.v_reg));
    Some(Frictional {
        f: fnormal + ft,
        n_cross_ft: n.cross(&ft),
        half_overlap: half,
    })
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
            mu: 0.0,
            v_reg: 1e-4,
            abrasive_midpoint: false,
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
