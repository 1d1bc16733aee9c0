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
/// (MODEL.md, integration), renormalised. The half-angle's sine and cosine come from their
/// Taylor series while it is below 0.02 rad (exact to double precision there: the first
/// omitted terms are below 1e-19), from `sin_cos` above; no call into libm on the hot path.
#[inline(always)]
pub fn rotate_by(qo: &[f64; 4], w: &V3, dt: f64) -> [f64; 4] {
    let w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
    if w2 == 0.0 {
        return *qo;
    }
    let norm = w2.sqrt();
    let half = 0.5 * norm * dt;
    let (s, c) = if half < 0.02 {
        let h2 = half * half;
        let s = half * (1.0 - h2 / 6.0 * (1.0 - h2 / 20.0 * (1.0 - h2 / 42.0 * (1.0 - h2 / 72.0))));
        let c = 1.0 - h2 / 2.0 * (1.0 - h2 / 12.0 * (1.0 - h2 / 30.0 * (1.0 - h2 / 56.0)));
        (s, c)
    } else {
        half.sin_cos()
    };
    let k = s / norm;
    let (dw, dx, dy, dz) = (c, k * w[0], k * w[1], k * w[2]);
    let [qw, qx, qy, qz] = *qo;
    // Hamilton product dq ⊗ q
    let rw = dw * qw - dx * qx - dy * qy - dz * qz;
    let rx = dw * qx + dx * qw + dy * qz - dz * qy;
    let ry = dw * qy - dx * qz + dy * qw + dz * qx;
    let rz = dw * qz + dx * qy - dy * qx + dz * qw;
    let inv = 1.0 / (rw * rw + rx * rx + ry * ry + rz * rz).sqrt();
    [rw * inv, rx * inv, ry * inv, rz * inv]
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
    fn rotation_matches_the_exact_exponential() {
        let q0 = q_store(&UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1));
        for &(w, dt) in &[([1e-3, -2e-3, 5e-4], 0.1), ([0.2, 0.1, -0.3], 0.1), ([3.0, 0.0, 1.0], 0.1)] {
            let got = q(&rotate_by(&q0, &w, dt));
            let wv = v(&w);
            let exact = UnitQuaternion::from_scaled_axis(wv * dt) * q(&q0);
            assert!(got.angle_to(&exact) < 1e-14, "{w:?}");
        }
    }

    #[test]
    fn rotation_about_z() {
        let q0 = [1.0, 0.0, 0.0, 0.0];
        let q1 = rotate_by(&q0, &[0.0, 0.0, 1.0], std::f64::consts::FRAC_PI_2);
        let r = q(&q1) * Vector3::x();
        assert!((r - Vector3::y()).norm() < 1e-14);
    }
}
