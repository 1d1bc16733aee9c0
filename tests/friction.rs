//! Coulomb contact friction (`contact.friction`, off by default): the law's magnitude and
//! direction, exact angular-momentum conservation of a sliding, spinning pair, energy
//! dissipation, the analytic deceleration of a sliding contact, and that μ = 0 is the
//! frictionless law.

mod common;
use common::*;
use ssdem::math::Vector3;
use ssdem::physics::contact;

fn frictional(mu: f64) -> ssdem::physics::Laws {
    let mut l = laws(0.0);
    l.mu = mu;
    l
}

#[test]
fn the_law_is_mu_n_against_sliding_and_viscous_below_the_regularisation_speed() {
    let l = frictional(0.5);
    let d = Vector3::new(1.9, 0.0, 0.0); // overlap 0.1: N = 0.1
    let zero = Vector3::zeros();
    // j slides along +y relative to i: friction on i along +y, μN
    let fast = Vector3::new(0.0, 1e-2, 0.0);
    let c = contact::frictional_on_i(&l, &d, 1.0, 1.0, &fast, &zero, &zero, 1.0, 1.0).unwrap();
    assert!((c.f.y - 0.5 * 0.1).abs() < 1e-15 && (c.f.x + 0.1).abs() < 1e-15, "{:?}", c.f);
    // below v_reg it is viscous: proportional to the speed
    let slow = Vector3::new(0.0, 0.5e-4, 0.0);
    let c = contact::frictional_on_i(&l, &d, 1.0, 1.0, &slow, &zero, &zero, 1.0, 1.0).unwrap();
    assert!((c.f.y - 0.5 * 0.1 * 0.5).abs() < 1e-15, "{:?}", c.f);
    // a spin of i about z at ω moves its contact point (arm 0.95 along +x) by ω·0.95 along +y:
    // the relative sliding is −0.95ω along y, so the friction on i is along −y
    let spin = Vector3::new(0.0, 0.0, 1.0);
    let c = contact::frictional_on_i(&l, &d, 1.0, 1.0, &zero, &spin, &zero, 1.0, 1.0).unwrap();
    assert!((c.f.y + 0.05).abs() < 1e-15 && (c.half_overlap - 0.05).abs() < 1e-15);
    assert!(c.n_cross_ft.z < 0.0, "the torque opposes the spin");
    // no overlap, no force
    assert!(contact::frictional_on_i(&l, &Vector3::new(2.1, 0.0, 0.0), 1.0, 1.0, &fast, &zero, &zero, 1.0, 1.0).is_none());
}

/// Two spheres pressed together by adhesion-free overlap, sliding and spinning.
fn sliding_pair(mu: f64) -> ssdem::engine::Engine {
    let mut sys = system(40.0);
    let i = sphere(&mut sys, [20.0, 20.0, 20.0], 1.0);
    let j = sphere(&mut sys, [21.78, 20.0, 20.0], 0.8); // at the equilibrium overlap γ/K
    let p = &mut sys.particles;
    p.vel[i] = [0.0, -0.01, 0.003];
    p.vel[j] = [-0.002, 0.012, 0.0];
    p.omega[i] = [0.0, 0.0, 0.02];
    p.omega[j] = [0.01, 0.0, -0.03];
    let mut l = frictional(mu);
    l.gamma = 0.02; // adhesion keeps them in contact for the whole run
    engine(sys, l, 0.01)
}

/// Kinetic energy plus the contact's potential ½Kδ² − γδ (pair 0–1).
fn pair_energy(e: &ssdem::engine::Engine) -> f64 {
    let p = &e.sys.particles;
    let d = Vector3::from(p.pos[1]) - Vector3::from(p.pos[0]);
    let delta = (p.radius[0] + p.radius[1] - d.norm()).max(0.0);
    ssdem::integrate::kinetic_energy(p) + 0.5 * e.laws.k * delta * delta - e.laws.gamma * delta
}

#[test]
fn a_sliding_spinning_pair_conserves_momentum_and_angular_momentum_and_dissipates() {
    let mut e = sliding_pair(0.4);
    let mut free = sliding_pair(0.0);
    let (p0, l0, e0) = (momentum(&e), angular_momentum(&e), pair_energy(&e));
    let mut max_rise = 0.0f64;
    let mut last = e0;
    for _ in 0..20_000 {
        e.step();
        free.step();
        let u = pair_energy(&e);
        max_rise = max_rise.max(u - last);
        last = u;
    }
    assert!((momentum(&e) - p0).norm() < 1e-14, "momentum {:?}", momentum(&e) - p0);
    assert!(
        (angular_momentum(&e) - l0).norm() < 1e-12,
        "angular momentum {:e}",
        (angular_momentum(&e) - l0).norm()
    );
    // without friction the (undamped) pair keeps its energy; with it, energy only goes
    let drift = (pair_energy(&free) - e0).abs() / e0.abs();
    assert!(drift < 1e-2, "frictionless energy drift {drift:e}");
    assert!(e0 - last > 0.03 * e0.abs(), "friction dissipates: {e0:e} -> {last:e}");
    // ... until the contact no longer slides (rolling and normal vibration remain)
    let p = &e.sys.particles;
    let d = Vector3::from(p.pos[1]) - Vector3::from(p.pos[0]);
    let n = d / d.norm();
    let half = 0.5 * (p.radius[0] + p.radius[1] - d.norm());
    let vc = Vector3::from(p.vel[1]) - Vector3::from(p.vel[0]) + Vector3::from(p.omega[1]).cross(&(-n * (p.radius[1] - half)))
        - Vector3::from(p.omega[0]).cross(&(n * (p.radius[0] - half)));
    let slide = (vc - n * vc.dot(&n)).norm();
    assert!(slide < 1e-3, "sliding speed left {slide:e} (it starts near 3e-2; v_reg = 1e-4)");
    assert!(max_rise < 1e-3 * e0.abs(), "energy rose by {max_rise:e} in a step");
}

#[test]
fn a_sliding_contact_decelerates_at_mu_n_over_m() {
    // two equal spheres held in overlap by adhesion γ = K·δ, sliding tangentially at ±u
    let mut sys = system(40.0);
    let i = sphere(&mut sys, [20.0, 20.0, 20.0], 1.0);
    let j = sphere(&mut sys, [21.9, 20.0, 20.0], 1.0);
    sys.particles.vel[i] = [0.0, -0.005, 0.0];
    sys.particles.vel[j] = [0.0, 0.005, 0.0];
    let mut l = frictional(0.01);
    l.gamma = 0.1; // equilibrium overlap 0.1: N = K·δ = 0.1 throughout
    let dt = 0.005;
    let mut e = engine(sys, l, dt);
    let n = 200; // t = 1
    for _ in 0..n {
        e.step();
    }
    // while sliding (the contact speed, 0.01 at first, falls at μN·(2/M + 2a²/I) = 6.5e-3
    // per T, spins included), each sphere decelerates at μN/M along y
    let t = n as f64 * dt;
    let want = 0.005 - 0.01 * 0.1 * t;
    let got = e.sys.particles.vel[j][1];
    assert!((got - want).abs() < 1e-6, "v_y(j) = {got}, μN/M deceleration gives {want}");
}

/// At μ = 0 the frictional law is the paper's: the same force as `force_on_i` (only the
/// sign of a zero component may differ) and no torque, for random overlapping pairs in any
/// direction, at any sliding and spin.
#[test]
fn zero_friction_is_the_frictionless_law() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut l = frictional(0.0);
    l.gamma = 0.02;
    let mut v = |s: f64| Vector3::new(rng.gen_range(-s..s), rng.gen_range(-s..s), rng.gen_range(-s..s));
    let mut overlapping = 0;
    for _ in 0..2000 {
        let d = v(1.1);
        let (vrel, wi, wj) = (v(0.1), v(0.1), v(0.1));
        let (ri, rj) = (0.7, 0.9);
        let plain = contact::force_on_i(&l, &d, ri, rj, &vrel, 1.0, 2.0);
        let with = contact::frictional_on_i(&l, &d, ri, rj, &vrel, &wi, &wj, 1.0, 2.0);
        assert_eq!(plain.is_some(), with.is_some(), "d = {d:?}");
        if let (Some(f), Some(c)) = (plain, with) {
            overlapping += 1;
            assert_eq!(f, c.f, "d = {d:?}, v = {vrel:?}");
            assert_eq!(c.n_cross_ft, Vector3::zeros());
        }
    }
    assert!(overlapping > 200, "{overlapping} overlapping pairs drawn");
    // and in the engine, frictionless contacts leave the spins untouched
    let mut a = sliding_pair(0.0);
    for _ in 0..2000 {
        a.step();
    }
    assert_eq!(a.sys.particles.omega[0], [0.0, 0.0, 0.02]);
}

#[test]
fn friction_keeps_results_independent_of_threads() {
    use common::cli::*;
    let (dir, c) = tiny_chain();
    let d = dir.path();
    let c = c.display().to_string();
    for (t, mu) in [("1", "0.3"), ("3", "0.3"), ("1", "0")] {
        let out = at(d, &format!("f{t}-{mu}.h5"));
        ssdem(&[
            "abrade",
            &c,
            "-o",
            &out,
            "--steps",
            "400",
            "--threads",
            t,
            "--set",
            &format!("contact.friction={mu}"),
            "--quiet",
        ]);
    }
    assert_same_state(&d.join("f1-0.3.h5"), &d.join("f3-0.3.h5"));
    let f = ssdem::io::read(&d.join("f1-0.3.h5")).unwrap();
    assert_eq!(f.scene.contact.friction, 0.3);
    // and the friction acted: the spins differ from those of the same run without it
    let plain = ssdem::io::read(&d.join("f1-0.h5")).unwrap();
    let turned = (0..f.sys.particles.len())
        .filter(|&i| f.sys.particles.omega[i] != plain.sys.particles.omega[i])
        .count();
    assert!(turned > 10, "friction changed the spins of {turned} spheres");
}

/// A crack face slides with friction: a pair whose joint is broken gets the same frictional
/// contact, to the bit, as the same pair without a joint (the joint path and the contact
/// path evaluate one law), so friction does not vanish where the body has cracked.
#[test]
fn a_broken_joint_pair_has_the_same_friction_as_a_plain_contact() {
    let plain = sliding_pair(0.4);
    let mut sys = plain.sys.clone();
    bond(&mut sys, 0, 1, ssdem::model::joints::SILICA);
    sys.joints.broken[0] = 1;
    let mut cracked = engine(sys, plain.laws, 0.01);
    let mut plain = plain;
    for _ in 0..2000 {
        plain.step();
        cracked.step();
    }
    let bits = |e: &ssdem::engine::Engine| {
        let p = &e.sys.particles;
        p.pos
            .iter()
            .chain(&p.vel)
            .chain(&p.omega)
            .flatten()
            .map(|x| x.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&cracked), bits(&plain));
    // and the friction acted: the spins changed
    assert_ne!(plain.sys.particles.omega[0], [0.0, 0.0, 0.02]);
}
