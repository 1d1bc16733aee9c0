//! Small geometric helpers shared by the laws and the integrator (nalgebra types).

pub use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// A 3-vector as stored in the particle arrays.
pub type V3 = [f64; 3];

/// Array → nalgebra vector.
#[inline(always)]
pub fn v(a: &V3) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// nalgebra vector → array.
#[inline(always)]
pub fn a(v: &Vector3<f64>) -> V3 {
    [v.x, v.y, v.z]
}

/// Stored orientation (w, x, y, z; body to world) → unit quaternion.
#[inline(always)]
pub fn q(w: &[f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::new_unchecked(Quaternion::new(w[0], w[1], w[2], w[3]))
}

/// Unit quaternion → stored orientation (w, x, y, z).
#[inline(always)]
pub fn q_store(u: &UnitQuaternion<f64>) -> [f64; 4] {
    let c = u.quaternion().coords; // (i, j, k, w)
    [c.w, c.x, c.y, c.z]
}

/// Minimum-image wrap of a separation component along a periodic axis of length `l`, for
/// |d| < l (both coordinates wrapped into the box). Exactly antisymmetric:
/// `min_image(-d, l) == -min_image(d, l)` bit for bit.
#[inline(always)]
pub fn min_image(d: f64, l: f64) -> f64 {
    let h = 0.5 * l;
    if d > h {
        d - l
    } else if d < -h {
        d + l
    } else {
        d
    }
}

/// Wraps a coordinate into `[0, l)`; returns the number of box lengths crossed.
#[inline(always)]
pub fn wrap(x: &mut f64, l: f64) -> i32 {
    if *x >= 0.0 && *x < l {
        return 0;
    }
    let k = (*x / l).floor();
    *x -= k * l;
    if *x >= l {
        // rounding at the upper edge
        *x -= l;
    }
    if *x < 0.0 {
        *x = 0.0;
    }
    k as i32
}

/// The periodic separation `x_j − x_i` (minimum image in x and y, open in z).
#[inline(always)]
pub fn separation(xi: &V3, xj: &V3, lx: f64, ly: f64) -> Vector3<f64> {
    Vector3::new(min_image(xj[0] - xi[0], lx), min_image(xj[1] - xi[1], ly), xj[2] - xi[2])
}

/// `exp(½·dt·ω) ⊗ q`: the drift of an orientation under a constant angular velocity
/// (MODEL.md, integration), renormalised.
#[inline(always)]
pub fn rotate_by(qo: &[f64; 4], w: &V3, dt: f64) -> [f64; 4] {
    let wv = v(w);
    let angle = wv.norm() * dt;
    if angle == 0.0 {
        return *qo;
    }
    let dq = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_unchecked(wv / wv.norm()), angle);
    let out = dq * q(qo);
    q_store(&UnitQuaternion::new_normalize(out.into_inner()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_image_is_antisymmetric() {
        for &d in &[0.3, 7.9, -12.4, 15.999, 16.0, -16.0, 31.7] {
            assert_eq!(min_image(-d, 32.0).to_bits(), (-min_image(d, 32.0)).to_bits());
        }
    }

    #[test]
    fn wrap_into_box() {
        let mut x = -0.5;
        assert_eq!(wrap(&mut x, 10.0), -1);
        assert!((x - 9.5).abs() < 1e-15);
        let mut y = 10.0;
        wrap(&mut y, 10.0);
        assert_eq!(y, 0.0);
    }

    #[test]
    fn rotation_about_z() {
        let q0 = [1.0, 0.0, 0.0, 0.0];
        let q1 = rotate_by(&q0, &[0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        let r = q(&q1) * Vector3::x();
        assert!((r - Vector3::y()).norm() < 1e-14);
    }
}
