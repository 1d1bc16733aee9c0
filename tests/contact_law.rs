//! The contact law (§2.3.1, eq. 1–5) against the analytic damped oscillator: two spheres
//! head-on rebound with e = exp(−πα/√(1−α²)) after a contact of π·√(M_ij/K)/√(1−α²).

mod common;
use common::*;
use ssdem::physics::contact;

/// Runs a head-on impact; returns (restitution, contact duration).
fn impact(alpha: f64, r1: f64, r2: f64, dt: f64) -> (f64, f64) {
    let mut sys = system(100.0);
    let a = sphere(&mut sys, [50.0 - r1 - 0.01, 50.0, 50.0], r1);
    let b = sphere(&mut sys, [50.0 + r2 + 0.01, 50.0, 50.0], r2);
    let v0 = 0.01;
    sys.particles.vel[a] = [v0, 0.0, 0.0];
    sys.particles.vel[b] = [-v0, 0.0, 0.0];
    let mut e = engine(sys, laws(alpha), dt);
    let mut in_contact = 0u64;
    let mut started = false;
    for _ in 0..1_000_000 {
        e.step();
        let p = &e.sys.particles;
        let overlap = p.radius[a] + p.radius[b] - (p.pos[b][0] - p.pos[a][0]);
        if overlap > 0.0 {
            started = true;
            in_contact += 1;
        } else if started {
            break;
        }
    }
    let p = &e.sys.particles;
    let rest = (p.vel[b][0] - p.vel[a][0]) / (2.0 * v0);
    (rest, in_contact as f64 * dt)
}

#[test]
fn restitution_and_duration_match_the_damped_oscillator() {
    for &alpha in &[0.05, 0.3, 0.6] {
        for &(r1, r2) in &[(1.0, 1.0), (0.8, 1.2)] {
            let (e, t) = impact(alpha, r1, r2, 0.002);
            let (m1, m2) = (r1 * r1 * r1, r2 * r2 * r2);
            let mij = m1 * m2 / (m1 + m2);
            let e_exact = contact::restitution(alpha);
            let t_exact = contact::duration(1.0, mij, alpha);
            assert!((e / e_exact - 1.0).abs() < 0.01, "α = {alpha}: e = {e}, expected {e_exact}");
            assert!((t / t_exact - 1.0).abs() < 0.01, "α = {alpha}: duration {t}, expected {t_exact}");
        }
    }
}

#[test]
fn restitution_at_the_papers_time_step_is_within_six_percent() {
    // dt = 0.1 T resolves a contact with about 22 steps; measured: e = 0.391 against 0.372
    // (+5.2 %), the integrator's error at the paper's step.
    let (e, _) = impact(0.3, 1.0, 1.0, 0.1);
    assert!((e / contact::restitution(0.3) - 1.0).abs() < 0.06, "e = {e}");
}

#[test]
fn adhesion_adds_a_constant_attraction() {
    let mut l = laws(0.0);
    l.gamma = 1e-4;
    let d = ssdem::math::Vector3::new(1.99, 0.0, 0.0);
    let f = contact::force_on_i(&l, &d, 1.0, 1.0, &ssdem::math::Vector3::zeros(), 1.0, 1.0).unwrap();
    assert!((f.x - (-0.01 + 1e-4)).abs() < 1e-15);
}
