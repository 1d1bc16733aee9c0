//! The solid joint of §2.3.2–2.3.3 (MODEL.md, "Solid joint").
//!
//! - **Traction** (eq. 6): `F_nt = K_n·δ_nt` with δ_nt = d − L₀ > 0 (L₀ = R_i + R_j by
//!   default), pulling i towards j along n. Compression is left to the contact law.
//! - **Shear**: the action points a_i = x_i + q_i·anchor_i and a_j = x_j + q_j·anchor_j (j's
//!   periodic image) were set on the line of centres when the joint was made; s = a_j − a_i,
//!   δ_s = s − (s·n)n. `+K_s·δ_s` acts on i and `−K_s·δ_s` on j, both at the midpoint
//!   c = (a_i + a_j)/2, so the torques are (c − x_i) × K_s·δ_s and (c − x_j) × (−K_s·δ_s) and
//!   the joint conserves linear and angular momentum exactly.
//! - **Abrasive joints** take the full vector spring K_s·s between the action points instead
//!   (each force at its own point): conservative and momentum-conserving. With MODEL.md's
//!   midpoint law, a plate of four (an even ring of joints, free to counter-rotate like gears)
//!   gains energy without bound once its action points separate along n; silica's network is
//!   too well connected for that, and its joints break.
//! - **Brittle break** (§2.3.3): a silica joint whose traction force reaches F̄_y at an
//!   evaluation breaks at once, for ever, and adds no force in that evaluation. Abrasive
//!   joints never break.

use super::Laws;
use crate::math::{q, v, UnitQuaternion, Vector3, V3};

/// The result of evaluating one joint.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointForce {
    /// Force on i (the force on j is its negative).
    pub f_i: Vector3<f64>,
    /// Torque on i.
    pub t_i: Vector3<f64>,
    /// Torque on j.
    pub t_j: Vector3<f64>,
    /// Traction force K_n·δ_nt (0 in compression).
    pub normal: f64,
    /// Magnitude of the shear force.
    pub shear: f64,
    /// The joint broke in this evaluation.
    pub broke: bool,
}

/// The geometry of one joint: separation and orientations.
pub struct JointGeometry<'a> {
    /// x_j − x_i, minimum image.
    pub d: Vector3<f64>,
    /// Orientation of i.
    pub qi: &'a [f64; 4],
    /// Orientation of j.
    pub qj: &'a [f64; 4],
    /// Action point of i in i's body frame.
    pub anchor_i: &'a V3,
    /// Action point of j in j's body frame.
    pub anchor_j: &'a V3,
    /// Stress-free length L₀.
    pub rest: f64,
}

/// Evaluates an intact joint; `breakable` is false for abrasive joints.
#[inline(always)]
pub fn evaluate(laws: &Laws, g: &JointGeometry, breakable: bool) -> JointForce {
    let dist = g.d.norm();
    evaluate_at(laws, g, breakable, dist, &(g.d / dist))
}

/// [`evaluate`] given the length `dist = |d|` and the direction `n = d / dist` already
/// computed (the kernel shares them with the contact law of the same pair; the values, and
/// so the result, are the same bits).
#[inline(always)]
pub fn evaluate_at(laws: &Laws, g: &JointGeometry, breakable: bool, dist: f64, n: &Vector3<f64>) -> JointForce {
    let n = *n;
    let delta_nt = dist - g.rest;
    let normal = if delta_nt > 0.0 { laws.kn * delta_nt } else { 0.0 };
    let mut out = JointForce {
        f_i: n * normal,
        normal,
        ..Default::default()
    };
    if laws.shear && laws.ks != 0.0 {
        // action points relative to x_i
        let ri = q(g.qi) * v(g.anchor_i);
        let rj = g.d + q(g.qj) * v(g.anchor_j);
        let s = rj - ri;
        if breakable || laws.abrasive_midpoint {
            // silica (MODEL.md): the part of s normal to the line of centres, at the midpoint
            // (and abrasive joints with `joint.abrasive_law = "midpoint"`)
            let ds = s - n * s.dot(&n);
            let fs = ds * laws.ks;
            let c = (ri + rj) * 0.5;
            out.shear = fs.norm();
            out.t_i = c.cross(&fs);
            out.t_j = (c - g.d).cross(&(-fs));
            out.f_i += fs;
        } else {
            // abrasive grains (unbreakable): a spring along the whole of s between the two
            // action points, each force at its own point. It is conservative as well as
            // momentum-conserving, so a grain's floppy "gear" modes cannot pump energy
            // (the midpoint law above does once the action points separate along n).
            // Along the line of centres it adds K_s to the traction term above and to the
            // contact law in compression: a grain's joints are K_n + K_s (2K at the paper's
            // stiffnesses) stiff there, twice a silica joint. Grains are meant to be near
            // rigid, so this choice (not the paper's, which gives grains no law) only
            // stiffens them; the critical time step allows for it (`Laws::critical_dt`).
            let fs = s * laws.ks;
            out.shear = fs.norm();
            out.t_i = ri.cross(&fs);
            out.t_j = (rj - g.d).cross(&(-fs));
            out.f_i += fs;
        }
    }
    if breakable && normal >= laws.fy {
        // brittle: breaks at once and adds no force in this evaluation
        out.f_i = Vector3::zeros();
        out.t_i = Vector3::zeros();
        out.t_j = Vector3::zeros();
        out.broke = true;
    }
    out
}

/// Action points for a joint made now between i and j: where the line of centres meets each
/// periphery, expressed in each sphere's body frame: anchor_i = R_i·(q_i⁻¹ n0),
/// anchor_j = R_j·(q_j⁻¹ (−n0)).
pub fn anchors(n0: &Vector3<f64>, ri: f64, rj: f64, qi: &[f64; 4], qj: &[f64; 4]) -> (V3, V3) {
    let inv = |w: &[f64; 4]| -> UnitQuaternion<f64> { q(w).inverse() };
    let ai = inv(qi) * (n0 * ri);
    let aj = inv(qj) * (-n0 * rj);
    ([ai.x, ai.y, ai.z], [aj.x, aj.y, aj.z])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn laws() -> Laws {
        Laws {
            k: 1.0,
            alpha: 0.0,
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
    fn traction_pulls_together() {
        let id = [1.0, 0.0, 0.0, 0.0];
        let (ai, aj) = anchors(&Vector3::x(), 1.0, 1.0, &id, &id);
        let g = JointGeometry {
            d: Vector3::new(2.0005, 0.0, 0.0),
            qi: &id,
            qj: &id,
            anchor_i: &ai,
            anchor_j: &aj,
            rest: 2.0,
        };
        let f = evaluate(&laws(), &g, true);
        assert!(!f.broke);
        assert!((f.f_i.x - 5e-4).abs() < 1e-15);
        // the action points separate by 5e-4 along n only: no shear
        assert!(f.shear < 1e-15);
    }

    #[test]
    fn breaks_at_yield_with_no_force() {
        let id = [1.0, 0.0, 0.0, 0.0];
        let (ai, aj) = anchors(&Vector3::x(), 1.0, 1.0, &id, &id);
        let g = JointGeometry {
            d: Vector3::new(2.0011, 0.0, 0.0),
            qi: &id,
            qj: &id,
            anchor_i: &ai,
            anchor_j: &aj,
            rest: 2.0,
        };
        let f = evaluate(&laws(), &g, true);
        assert!(f.broke && f.f_i == Vector3::zeros() && f.t_i == Vector3::zeros());
        assert!(!evaluate(&laws(), &g, false).broke);
    }
}
