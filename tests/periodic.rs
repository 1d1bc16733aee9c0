//! Periodic images (§2.2): a pair across each periodic boundary feels the same forces as the
//! same pair inside the box, for contacts and for joints.

mod common;
use common::*;
use ssdem::math::{q_store, UnitQuaternion, Vector3};
use ssdem::model::joints;

/// Forces and torques on a pair placed with its first sphere at `x0` (the second at
/// x0 + sep, wrapped), bonded or not.
fn pair_forces(x0: [f64; 3], sep: [f64; 3], bonded: bool) -> Vec<[f64; 3]> {
    let l = 20.0;
    let mut sys = system(l);
    let mut x1 = [x0[0] + sep[0], x0[1] + sep[1], x0[2] + sep[2]];
    ssdem::math::wrap(&mut x1[0], l);
    ssdem::math::wrap(&mut x1[1], l);
    let a = sphere(&mut sys, x0, 1.0);
    let b = sphere(&mut sys, x1, 0.9);
    if bonded {
        bond(&mut sys, a, b, joints::SILICA);
        // turn both spheres a little so that shear and torques are non-zero
        let qa = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 2e-3);
        let qb = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -1e-3);
        sys.particles.quat[a] = q_store(&(qa * ssdem::math::q(&sys.particles.quat[a])));
        sys.particles.quat[b] = q_store(&(qb * ssdem::math::q(&sys.particles.quat[b])));
    }
    sys.particles.vel[a] = [1e-3, -2e-3, 5e-4];
    let e = engine(sys, laws(0.3), 0.1);
    let p = &e.sys.particles;
    vec![p.force[a], p.force[b], p.torque[a], p.torque[b]]
}

#[test]
fn pairs_across_boundaries_match_the_pair_inside() {
    let seps = [[1.85, 0.3, -0.2], [-0.4, 1.8, 0.3], [1.3, -1.3, 0.1], [1.86, 0.0, 0.0]];
    for (k, &sep) in seps.iter().enumerate() {
        for &bonded in &[false, true] {
            let inside = pair_forces([10.0, 10.0, 5.0], sep, bonded);
            let near = |v: f64| if sep_pos(v) { 19.5 } else { 0.5 };
            let across_x = pair_forces([near(sep[0]), 10.0, 5.0], sep, bonded);
            let across_y = pair_forces([10.0, near(sep[1]), 5.0], sep, bonded);
            let corner = pair_forces([near(sep[0]), near(sep[1]), 5.0], sep, bonded);
            for other in [&across_x, &across_y, &corner] {
                for (u, w) in inside.iter().zip(other.iter()) {
                    for c in 0..3 {
                        assert!((u[c] - w[c]).abs() < 1e-14, "sep {k} bonded {bonded}: {u:?} vs {w:?}");
                    }
                }
            }
            assert!(inside[0].iter().any(|&f| f != 0.0), "the pair must interact");
        }
    }
}

fn sep_pos(v: f64) -> bool {
    v >= 0.0
}
