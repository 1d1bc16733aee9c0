//! The solid joint (§2.3.2–2.3.3): column stiffness K/n (eq. 19), brittle break at F̄_y, shear
//! force and torques as MODEL.md's formulas, conservation of momentum and energy.
#![allow(clippy::needless_range_loop)]

mod common;
use common::*;
use ssdem::engine::{Drive, Engine};
use ssdem::math::{q_store, separation, UnitQuaternion, Vector3};
use ssdem::model::{joints, Species, Status};

/// A column of n + 1 spheres along z, joined; the bottom one fixed (a tool sphere), the top
/// one rigid with the upper wall pushed by `force` (positive: compression). Returns the
/// change of length at rest.
fn column(n: usize, force: f64) -> f64 {
    let mut sys = system(50.0);
    let mut ids = Vec::new();
    for k in 0..=n {
        let species = if k == 0 { Species::Tool } else { Species::Silica };
        ids.push(sys.particles.push([25.0, 25.0, 1.0 + 2.0 * k as f64], 1.0, species, -1));
    }
    for k in 0..n {
        bond(&mut sys, ids[k], ids[k + 1], joints::SILICA);
    }
    sys.particles.status[ids[n]] = Status::Layer as u8;
    sys.walls.upper_mass = 1.0;
    sys.walls.upper_z = sys.particles.pos[ids[n]][2];
    let area = sys.lx * sys.ly;
    let drive = Drive {
        pressure: force / area,
        wall_drag: 0.3,
        ..Default::default()
    };
    let mut l = laws(0.3);
    l.fy = 1.0;
    let mut e = Engine::new(sys, l, 0.05, 0.3, drive, 1 << 40);
    e.prime();
    let z0 = e.sys.particles.pos[ids[n]][2];
    for _ in 0..200_000 {
        e.step();
    }
    z0 - e.sys.particles.pos[ids[n]][2]
}

#[test]
fn column_stiffness_is_k_over_n() {
    for &n in &[1usize, 3, 6] {
        for &f in &[1e-4, -1e-4] {
            let dl = column(n, f);
            let k = f / dl;
            assert!(
                (k * n as f64 - 1.0).abs() < 0.01,
                "n = {n}, F = {f}: stiffness {k}, expected {}",
                1.0 / n as f64
            );
        }
    }
}

/// Two joined spheres set apart at ±`speed` along x.
fn pull(kind: u8, steps: usize, speed: f64) -> (Engine, Vec<(i64, f64)>) {
    pull_at(kind, steps, speed, 25.0)
}

/// The same, centred at x = `centre` in a box 50 wide (49.5: the pair straddles x = 0).
fn pull_at(kind: u8, steps: usize, speed: f64, centre: f64) -> (Engine, Vec<(i64, f64)>) {
    let mut sys = system(50.0);
    let at = |x: f64| [x.rem_euclid(50.0), 25.0, 25.0];
    let a = sphere(&mut sys, at(centre - 1.0), 1.0);
    let b = sphere(&mut sys, at(centre + 1.0), 1.0);
    bond(&mut sys, a, b, kind);
    sys.particles.vel[a] = [-speed, 0.0, 0.0];
    sys.particles.vel[b] = [speed, 0.0, 0.0];
    let mut e = engine(sys, laws(0.0), 0.1);
    let mut trace = Vec::new();
    for _ in 0..steps {
        e.step();
        let p = &e.sys.particles;
        let d = separation(&p.pos[a], &p.pos[b], 50.0, 50.0).norm();
        trace.push((e.sys.step, d - 2.0));
    }
    (e, trace)
}

#[test]
fn joint_breaks_at_the_first_evaluation_reaching_the_yield_force() {
    let fy = laws(0.0).fy;
    let (e, trace) = pull(joints::SILICA, 3000, 1e-3);
    let j = &e.sys.joints;
    assert_eq!(j.broken[0], 1, "the joint must have broken");
    let step = j.broken_step[0];
    for &(s, stretch) in &trace {
        if s < step {
            assert!(stretch < fy, "intact at step {s} with K·δ = {stretch} ≥ F_y");
        } else if s == step {
            assert!(stretch >= fy, "broke at step {s} with K·δ = {stretch} < F_y");
        }
    }
    let ev = &e.sys.events;
    assert_eq!(ev.len(), 1);
    assert_eq!((ev.step[0], ev.joint[0], ev.i[0], ev.j[0]), (step, 0, 0, 1));
    assert!(ev.normal_force[0] >= fy && ev.normal_force[0] < fy + 2.1e-4);
    assert_eq!(e.n_broken, 1);
    // when and where: the break's time, the pair's midpoint (it stays put: the pull is
    // symmetric), no shear in a pure pull
    assert!((ev.time[0] - step as f64 * 0.1).abs() < 1e-9, "time {} at step {step}", ev.time[0]);
    assert!((ev.x[0] - 25.0).abs() < 1e-12 && (ev.y[0] - 25.0).abs() < 1e-12 && (ev.z[0] - 25.0).abs() < 1e-12);
    assert!(ev.shear_force[0].abs() < 1e-15, "shear {}", ev.shear_force[0]);
    // across the periodic boundary: the same break (to rounding: the coordinates near 50
    // round otherwise), its midpoint wrapped into the box
    let (w, _) = pull_at(joints::SILICA, 3000, 1e-3, 49.9);
    let wv = &w.sys.events;
    assert_eq!((wv.len(), wv.step[0]), (1, step));
    assert!((wv.normal_force[0] / ev.normal_force[0] - 1.0).abs() < 1e-9);
    assert!((wv.x[0] - 49.9).abs() < 1e-9, "midpoint x {}", wv.x[0]);
    let (w, _) = pull_at(joints::SILICA, 3000, 1e-3, 50.3);
    assert!((w.sys.events.x[0] - 0.3).abs() < 1e-9, "midpoint x {}", w.sys.events.x[0]);
}

#[test]
fn abrasive_joints_never_break() {
    // ten times the silica test's speed: a stretch of about 1e-2, seven times the one at
    // which a silica joint breaks
    let (e, trace) = pull(joints::ABRASIVE, 3000, 1e-2);
    assert_eq!(e.sys.joints.broken[0], 0);
    assert!(e.sys.events.is_empty());
    let most = trace.iter().map(|&(_, s)| s).fold(f64::MIN, f64::max);
    assert!(most > 5.0 * laws(0.0).fy, "stretched past the yield force: {most}");
    assert!(most < 0.05, "the abrasive joint holds the pair together: {most}");
    // and it pulls them back: the pair comes together again, not apart for ever
    assert!(trace[trace.len() / 2..].iter().any(|&(_, s)| s < 0.1 * most), "{most}");
}

#[test]
fn shear_force_and_torques_follow_model_formulas() {
    let mut sys = system(50.0);
    let a = sphere(&mut sys, [25.0, 25.0, 25.0], 1.0);
    let b = sphere(&mut sys, [27.0, 25.0, 25.0], 1.0);
    bond(&mut sys, a, b, joints::SILICA);
    let theta = 1e-3;
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
    sys.particles.quat[a] = q_store(&q);
    let e = engine(sys, laws(0.0), 0.1);
    // a_i = x_i + R(cosθ, sinθ, 0), a_j = x_j − (R, 0, 0); n = x̂: δ_s = (0, −sinθ, 0)
    let ds = Vector3::new(0.0, -theta.sin(), 0.0);
    let fi = ds; // K = 1
    let ai = Vector3::new(theta.cos(), theta.sin(), 0.0);
    let aj = Vector3::new(1.0, 0.0, 0.0);
    let c = (ai + aj) * 0.5; // relative to x_i
    let ti = c.cross(&fi);
    let tj = (c - Vector3::new(2.0, 0.0, 0.0)).cross(&(-fi));
    let p = &e.sys.particles;
    // the stretch along n is exactly 0 (centres 2 apart): traction 0, contact 0
    for k in 0..3 {
        assert!((p.force[a][k] - fi[k]).abs() < 1e-15, "force on i");
        assert!((p.force[b][k] + fi[k]).abs() < 1e-15, "force on j");
        assert!((p.torque[a][k] - ti[k]).abs() < 1e-15, "torque on i");
        assert!((p.torque[b][k] - tj[k]).abs() < 1e-15, "torque on j");
    }
    // restoring: i is turned back
    assert!(p.torque[a][2] < 0.0);
    // and the torque turns it as a solid sphere, I = 0.4 M R² (M = R³ = 1): over a step,
    // ω = dt · (T_0 + T_1) / 2I with the torques before and after it (velocity Verlet)
    let mut e = e;
    e.step();
    let (w, t1) = (e.sys.particles.omega[a][2], e.sys.particles.torque[a][2]);
    let expected = 0.1 * 0.5 * (ti[2] + t1) / 0.4;
    assert!((w / expected - 1.0).abs() < 1e-9, "ω = {w} after one step, expected {expected}");
}

fn perturbed_cluster(alpha: f64, dt: f64) -> Engine {
    let mut sys = system(200.0);
    let ids = fcc_cluster(&mut sys, 2, [100.0, 100.0, 100.0]);
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    for &i in &ids {
        sys.particles.vel[i] = [1e-4 * rnd(), 1e-4 * rnd(), 1e-4 * rnd()];
        sys.particles.omega[i] = [1e-4 * rnd(), 1e-4 * rnd(), 1e-4 * rnd()];
    }
    let mut l = laws(alpha);
    l.fy = 1.0; // no breaks: the cluster must stay whole
    engine(sys, l, dt)
}

#[test]
fn free_bonded_cluster_conserves_momentum() {
    let mut e = perturbed_cluster(0.3, 0.1);
    let (p0, l0) = (momentum(&e), angular_momentum(&e));
    let scale_p: f64 = (0..e.sys.particles.len())
        .map(|i| e.sys.particles.mass[i] * Vector3::from(e.sys.particles.vel[i]).norm())
        .sum();
    let scale_l = 100.0 * scale_p * 2.0;
    for _ in 0..10_000 {
        e.step();
    }
    let (p1, l1) = (momentum(&e), angular_momentum(&e));
    assert!((p1 - p0).norm() <= 1e-12 * scale_p, "linear momentum {p0} → {p1}");
    assert!((l1 - l0).norm() <= 1e-12 * scale_l, "angular momentum {l0} → {l1}");
    assert_eq!(e.n_broken, 0);
}

#[test]
fn free_bonded_cluster_has_no_energy_drift() {
    let mut e = perturbed_cluster(0.0, 0.1);
    let mut en = Vec::with_capacity(10_000);
    for _ in 0..10_000 {
        e.step();
        en.push(energy(&e));
    }
    let first = en[..1000].iter().sum::<f64>() / 1000.0;
    let last = en[9000..].iter().sum::<f64>() / 1000.0;
    assert!(((last - first) / first).abs() < 1e-4, "secular drift {first} → {last}");
    // velocity-Verlet fluctuation of order (ω·dt)²; ω_max² ≈ 12 K/M for this cluster
    let (mx, mn) = en.iter().fold((f64::MIN, f64::MAX), |(a, b), &x| (a.max(x), b.min(x)));
    let bound = 12.0 * 0.1 * 0.1;
    assert!(
        (mx - mn) / first < bound,
        "fluctuation {} above (ω·dt)² = {bound}",
        (mx - mn) / first
    );
}

#[test]
fn plate_of_four_grain_keeps_its_energy() {
    let mut e = plate_of_four(laws(0.0));
    let e0 = e.kinetic();
    let dist = |e: &Engine, a: usize, b: usize| separation(&e.sys.particles.pos[a], &e.sys.particles.pos[b], 100.0, 100.0).norm();
    for step in 0..50_000 {
        e.step();
        assert!(e.kinetic() <= 1.05 * e0, "the grain gains energy: {e0} → {}", e.kinetic());
        // and it stays a plate: its sides within 5 % of 2 R = 4 (without its joints the spheres
        // would drift apart at up to 0.04 per unit time), its diagonals near 4√2 (the soft
        // shear springs let it flex into a rhombus, here by up to 13 %)
        if step % 500 == 0 {
            for k in 0..4 {
                let side = dist(&e, k, (k + 1) % 4);
                assert!((side - 4.0).abs() < 0.2, "side {k} at step {step}: {side}");
            }
            for (a, b) in [(0, 2), (1, 3)] {
                let diag = dist(&e, a, b);
                assert!(
                    (diag / (4.0 * 2f64.sqrt()) - 1.0).abs() < 0.2,
                    "diagonal {a}-{b} at step {step}: {diag}"
                );
            }
        }
    }
    // its joints act in equal and opposite pairs: momentum is kept
    let (p0, p1) = (momentum(&plate_of_four(laws(0.0))), momentum(&e));
    assert!((p1 - p0).norm() < 1e-14, "momentum {p0} → {p1}");
}

/// A free plate of four abrasive spheres of radius 2, joined in a ring, moving and spinning.
fn plate_of_four(l: ssdem::physics::Laws) -> ssdem::engine::Engine {
    let mut sys = system(100.0);
    let r = 2.0;
    let ids: Vec<usize> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|(a, b)| sys.particles.push([50.0 + a * r, 50.0 + b * r, 50.0], r, Species::Abrasive, 0))
        .collect();
    for k in 0..4 {
        bond(&mut sys, ids[k], ids[(k + 1) % 4], joints::ABRASIVE);
    }
    let vs = [[0.01, -0.02, 0.015], [-0.01, 0.005, 0.0], [0.0, 0.01, -0.02], [0.02, 0.0, 0.01]];
    for k in 0..4 {
        sys.particles.vel[k] = vs[k];
        sys.particles.omega[k] = [0.01 * k as f64, -0.02, 0.03];
    }
    engine(sys, l, 0.1)
}

/// `joint.abrasive_law = "midpoint"` gives the grains MODEL.md's silica law, unbreakable: the
/// same force and torques as a silica joint below F̄_y, and the same plate then gains energy
/// without bound, which is why "spring" is the default (README, "Choices and findings").
#[test]
fn the_midpoint_law_for_grains_is_the_silica_law_and_pumps_a_plate() {
    let mid = ssdem::physics::Laws {
        abrasive_midpoint: true,
        ..laws(0.0)
    };
    let (qi, qj) = ([0.9f64.sqrt(), 0.3, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]);
    let n = qi.iter().map(|x| x * x).sum::<f64>().sqrt();
    let qi = qi.map(|x| x / n);
    let g = ssdem::physics::joint::JointGeometry {
        d: Vector3::new(2.0004, 0.01, -0.02),
        qi: &qi,
        qj: &qj,
        anchor_i: &[1.0, 0.0, 0.0],
        anchor_j: &[-1.0, 0.0, 0.0],
        rest: 2.0,
    };
    let (silica, grain, spring) = (
        ssdem::physics::joint::evaluate(&laws(0.0), &g, true),
        ssdem::physics::joint::evaluate(&mid, &g, false),
        ssdem::physics::joint::evaluate(&laws(0.0), &g, false),
    );
    assert!(!silica.broke && silica.shear > 0.0);
    assert_eq!((silica.f_i, silica.t_i, silica.t_j), (grain.f_i, grain.t_i, grain.t_j));
    assert_ne!(spring.f_i, grain.f_i, "the default spring is another law");
    let mut e = plate_of_four(mid);
    let e0 = e.kinetic();
    // a hundredfold, or a blow-up to a non-finite energy
    let pumped = |k: f64| k.is_nan() || k >= 100.0 * e0;
    let mut most = e0;
    for _ in 0..50_000 {
        e.step();
        most = if e.kinetic().is_nan() { f64::NAN } else { most.max(e.kinetic()) };
        if pumped(most) {
            break;
        }
    }
    assert!(pumped(most), "the midpoint law kept the plate's energy: {e0} → at most {most}");
}

/// Two spheres of radii 0.8 and 1.2 joined at contact along x, i turned by `theta` about z
/// and j moved by `dx` along x after the joint was made; forces evaluated once with
/// K = 1.5, K_n = 0.5, K_s = 0.4 (each stiffness its own value) and the given F̄_y.
fn unequal_pair(theta: f64, dx: f64, fy: f64) -> Engine {
    let mut sys = system(50.0);
    let a = sphere(&mut sys, [25.0, 25.0, 25.0], 0.8);
    let b = sphere(&mut sys, [27.0, 25.0, 25.0], 1.2);
    bond(&mut sys, a, b, joints::SILICA);
    sys.particles.quat[a] = q_store(&UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta));
    sys.particles.pos[b][0] += dx;
    let mut l = laws(0.0);
    (l.k, l.kn, l.ks, l.fy) = (1.5, 0.5, 0.4, fy);
    engine(sys, l, 0.1)
}

/// MODEL.md's three stiffnesses act where each belongs: traction K_n·δ (eq. 6), compression
/// by the contact law alone, K·δ, and shear K_s·δ_s between action points a radius R_i and
/// R_j from the centres, with the torques about the midpoint. Equal stiffnesses and radii
/// (the other tests) could not tell them apart.
#[test]
fn traction_compression_and_shear_each_take_their_own_stiffness() {
    let d = 1e-3;
    let close = |got: f64, want: f64, what: &str| assert!((got - want).abs() <= 1e-9 * want.abs(), "{what}: {got}, expected {want}");
    // traction: i pulled towards j by K_n·δ, no contact
    let e = unequal_pair(0.0, d, 1.0);
    close(e.sys.particles.force[0][0], 0.5 * d, "traction on i");
    close(e.sys.particles.force[1][0], -0.5 * d, "traction on j");
    // compression: pushed apart by the contact's K·δ, the joint adds nothing
    let e = unequal_pair(0.0, -d, 1.0);
    close(e.sys.particles.force[0][0], -1.5 * d, "compression on i");
    // shear: a_i = x_i + R_i(cosθ, sinθ, 0), a_j = x_j − R_j x̂, so δ_s = (0, −R_i sinθ, 0)
    let theta = 2e-3;
    let e = unequal_pair(theta, 0.0, 1.0);
    let fi = Vector3::new(0.0, -0.4 * 0.8 * theta.sin(), 0.0);
    let c = Vector3::new(0.8 * (theta.cos() + 1.0), 0.8 * theta.sin(), 0.0) * 0.5; // from x_i
    let (ti, tj) = (c.cross(&fi), (c - Vector3::new(2.0, 0.0, 0.0)).cross(&(-fi)));
    let p = &e.sys.particles;
    for k in 0..3 {
        assert!(
            (p.force[0][k] - fi[k]).abs() < 1e-15,
            "shear force on i: {:?} against {fi:?}",
            p.force[0]
        );
        assert!((p.force[1][k] + fi[k]).abs() < 1e-15, "shear force on j");
        assert!(
            (p.torque[0][k] - ti[k]).abs() < 1e-15,
            "torque on i: {:?} against {ti:?}",
            p.torque[0]
        );
        assert!(
            (p.torque[1][k] - tj[k]).abs() < 1e-15,
            "torque on j: {:?} against {tj:?}",
            p.torque[1]
        );
    }
}

/// A silica joint breaks in traction only (§2.3.3): a shear force five times F̄_y, alone or
/// with a traction just under F̄_y, leaves it intact; a traction at F̄_y breaks it, and the
/// event records that traction and the shear K_s·|δ_s| at the break.
#[test]
fn a_joint_breaks_on_traction_only() {
    let fy = 1.38e-3;
    // K_s·R_i·sinθ = 5 F̄_y
    let theta = (5.0 * fy / (0.4 * 0.8f64)).asin();
    let e = unequal_pair(theta, 0.0, fy);
    assert_eq!((e.sys.joints.broken[0], e.n_broken), (0, 0), "shear alone");
    assert!(e.sys.events.is_empty());
    let under = 0.99 * fy / 0.5;
    let e = unequal_pair(theta, under, fy);
    assert_eq!(e.sys.joints.broken[0], 0, "traction under F̄_y with shear");
    assert!((e.sys.particles.force[0][0] - 0.5 * under).abs() < 1e-12, "the traction acts");
    let over = 1.01 * fy / 0.5;
    let e = unequal_pair(theta, over, fy);
    assert_eq!((e.sys.joints.broken[0], e.n_broken), (1, 1), "traction over F̄_y");
    let ev = &e.sys.events;
    assert_eq!(ev.len(), 1);
    assert!(
        (ev.normal_force[0] - 0.5 * over).abs() < 1e-12,
        "traction at the break {}",
        ev.normal_force[0]
    );
    // δ_s with j moved along n: s = a_j − a_i has no n-free part beyond −R_i sinθ ŷ
    assert!(
        (ev.shear_force[0] - 0.4 * 0.8 * theta.sin()).abs() < 1e-12,
        "shear at the break {} against {}",
        ev.shear_force[0],
        0.4 * 0.8 * theta.sin()
    );
    // it adds no force in that evaluation: nothing but the contact, which is apart
    assert_eq!(e.sys.particles.force[0], [0.0; 3]);
}
