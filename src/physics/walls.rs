//! Plane walls, used by sintering to compress the loose sample (§2.5, Fig. 4b): the contact
//! law of §2.3.1 against a rigid, infinitely massive plane (M_ij = M_i), repulsion and
//! damping only. A plane is a mould, not silica, so it takes no adhesion γ (MODEL.md's γ is
//! between spheres; its default, 0, makes the two laws the same).

use super::Laws;

/// Normal force (along +z) on a sphere of radius `r`, mass `m`, height `z` and vertical
/// velocity `vz` from a plane at height `plane` that pushes upwards (`up = true`, a floor)
/// or downwards (a ceiling) and moves at `vplane`.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn plane_force(laws: &Laws, z: f64, r: f64, m: f64, vz: f64, plane: f64, vplane: f64, up: bool) -> f64 {
    let (gap, vn) = if up { (z - plane, vz - vplane) } else { (plane - z, vplane - vz) };
    let delta = r - gap;
    if delta <= 0.0 {
        return 0.0;
    }
    // algebraic force along the outward normal of the plane; vn < 0 while approaching
    let f = laws.k * delta - 2.0 * laws.alpha * (laws.k * m).sqrt() * vn;
    if up {
        f
    } else {
        -f
    }
}

/// The solid volume of a sphere of radius `r` centred at `z` that lies between heights
/// `lo` and `hi` (exact spherical segments); used to measure the bulk packing.
pub fn sphere_volume_between(z: f64, r: f64, lo: f64, hi: f64) -> f64 {
    // volume of the part of the sphere below height h (a cap)
    let below = |h: f64| -> f64 {
        let t = (h - (z - r)).clamp(0.0, 2.0 * r);
        std::f64::consts::PI * t * t * (3.0 * r - t) / 3.0
    };
    (below(hi) - below(lo)).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_volumes() {
        let full = 4.0 / 3.0 * std::f64::consts::PI;
        assert!((sphere_volume_between(0.0, 1.0, -5.0, 5.0) - full).abs() < 1e-12);
        assert!((sphere_volume_between(0.0, 1.0, 0.0, 5.0) - full / 2.0).abs() < 1e-12);
        assert_eq!(sphere_volume_between(0.0, 1.0, 2.0, 5.0), 0.0);
    }
}
