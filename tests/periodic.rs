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

/// Re-circulating flow (§3.1.5, MODEL.md "Boundaries"): a detached silica particle that
/// leaves through an x boundary is removed from the simulation and no longer interacts;
/// through a y boundary it only wraps. Attached silica and abrasive spheres wrap in x and
/// stay. With `abrade.recirculate` off, nothing is removed.
#[test]
fn detached_silica_leaving_through_x_is_removed_the_rest_wraps() {
    use ssdem::engine::{Drive, Engine};
    use ssdem::model::{Species, Status};
    for recirculate in [true, false] {
        let l = 20.0;
        let mut sys = system(l);
        // the wall layer at the top, and a silica sphere bonded to it across x = 0: attached
        let layer = sphere(&mut sys, [18.05, 10.0, 15.0], 1.0);
        sys.particles.status[layer] = Status::Layer as u8;
        sys.walls.upper_mass = 1.0;
        sys.walls.upper_z = 16.0;
        let held = sphere(&mut sys, [0.05, 10.0, 15.0], 1.0);
        bond(&mut sys, layer, held, joints::SILICA);
        // loose silica leaving through +x, through −x and through +y; a grain through +x
        let out_x = sphere(&mut sys, [19.95, 5.0, 5.0], 1.0);
        let out_minus_x = sphere(&mut sys, [0.05, 15.0, 5.0], 1.0);
        let out_y = sphere(&mut sys, [5.0, 19.95, 5.0], 1.0);
        let grain = sys.particles.push([19.95, 2.0, 9.0], 1.0, Species::Abrasive, 0);
        // a sphere in the removed one's path just inside the box: it must never feel it
        let bystander = sphere(&mut sys, [2.2, 5.0, 5.0], 1.0);
        let v = 1.0; // 0.1 per step: each crosses its boundary in the first step
        sys.particles.vel[held] = [-v, 0.0, 0.0];
        sys.particles.vel[out_x] = [v, 0.0, 0.0];
        sys.particles.vel[out_minus_x] = [-v, 0.0, 0.0];
        sys.particles.vel[out_y] = [0.0, v, 0.0];
        sys.particles.vel[grain] = [v, 0.0, 0.0];
        let mut laws = laws(0.0);
        laws.fy = 1e9; // the held sphere's joint stretches as it moves, and must hold
        let drive = Drive {
            recirculate,
            ..Default::default()
        };
        let mut e = Engine::new(sys, laws, 0.1, 0.3, drive, 1 << 40);
        e.prime();
        e.step();
        let p = &e.sys.particles;
        let status = |i: usize| p.status[i];
        let x = |i: usize| p.pos[i];
        let removed = Status::Removed as u8;
        assert_eq!(e.sys.joints.broken[0], 0, "the held sphere's joint holds");
        // attached silica and the grain wrap in x; loose silica through y wraps
        assert!(status(held) != removed && (x(held)[0] - 19.95).abs() < 1e-9, "held: {:?}", x(held));
        assert!(
            status(grain) != removed && (x(grain)[0] - 0.05).abs() < 1e-9,
            "grain: {:?}",
            x(grain)
        );
        assert!(
            status(out_y) != removed && (x(out_y)[1] - 0.05).abs() < 1e-9,
            "through y: {:?}",
            x(out_y)
        );
        if recirculate {
            assert_eq!((status(out_x), status(out_minus_x)), (removed, removed), "loose silica through x");
            assert_eq!(e.n_detached, 4, "removed spheres count as detached, as the other loose ones");
        } else {
            assert!(status(out_x) != removed && (x(out_x)[0] - 0.05).abs() < 1e-9, "{:?}", x(out_x));
            assert!(status(out_minus_x) != removed && (x(out_minus_x)[0] - 19.95).abs() < 1e-9);
        }
        // the removed sphere, wherever it was left, no longer touches the bystander, which it
        // would reach within a step or two after its wrap (centres 2.15 apart, closing at 0.1
        // a step)
        for _ in 0..20 {
            e.step();
        }
        let bystander_v = e.sys.particles.vel[bystander];
        if recirculate {
            assert_eq!(bystander_v, [0.0; 3], "the removed sphere pushed the bystander");
        } else {
            assert!(bystander_v[0] > 0.0, "the wrapped sphere hits the bystander: {bystander_v:?}");
        }
    }
}
