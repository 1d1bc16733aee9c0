//! The two integration schemes (`integration.scheme`): measured stability limits against the
//! analytic estimate, and their order of accuracy on an undamped bonded pair.

mod common;
use common::*;
use ssdem::engine::Scheme;
use ssdem::stages::stability;

#[test]
fn measured_stability_limits_sit_above_the_estimate_and_scale_with_the_mass() {
    for scheme in [Scheme::Verlet, Scheme::Euler] {
        let mut l = laws(0.0);
        l.fy = f64::INFINITY;
        let est = l.stability_limit(1.0, 12.0);
        let dt = stability::largest_stable(1.0, 0.0, scheme, est);
        assert!(dt > 1.1 * est && dt < 1.4 * est, "{scheme:?}: measured {dt}, estimate {est}");
        // half the radius: an eighth of the mass, dt_c ∝ √M
        let small = stability::largest_stable(0.5, 0.0, scheme, est / 8f64.sqrt());
        assert!((small / dt * 8f64.sqrt() - 1.0).abs() < 0.05, "{scheme:?}: {small} against {dt}");
    }
}

/// Largest energy error over 20 T of a bonded pair oscillating undamped, at time step dt.
fn energy_error(scheme: Scheme, dt: f64) -> f64 {
    let mut sys = system(40.0);
    let i = sphere(&mut sys, [20.0, 20.0, 20.0], 1.0);
    let j = sphere(&mut sys, [22.0, 20.0, 20.0], 1.0);
    bond(&mut sys, i, j, ssdem::model::joints::SILICA);
    sys.particles.vel[i] = [-1e-3, 0.0, 0.0];
    sys.particles.vel[j] = [1e-3, 0.0, 0.0];
    let mut l = laws(0.0);
    l.fy = f64::INFINITY;
    let mut e = engine(sys, l, dt);
    e.scheme = scheme;
    let e0 = energy(&e);
    let mut worst = 0.0f64;
    for _ in 0..(20.0 / dt).round() as usize {
        e.step();
        worst = worst.max((energy(&e) - e0).abs() / e0);
    }
    worst
}

#[test]
fn verlet_is_second_order_and_euler_first_order() {
    let (v1, v2) = (energy_error(Scheme::Verlet, 0.1), energy_error(Scheme::Verlet, 0.05));
    let (e1, e2) = (energy_error(Scheme::Euler, 0.1), energy_error(Scheme::Euler, 0.05));
    assert!((v1 / v2 - 4.0).abs() < 0.6, "Verlet: {v1:e} then {v2:e}");
    assert!((e1 / e2 - 2.0).abs() < 0.4, "Euler: {e1:e} then {e2:e}");
    assert!(v1 < e1, "Verlet is the more accurate at the same step");
}

#[test]
fn restitution_error_grows_with_dt_and_is_about_4_percent_at_the_papers_step() {
    use ssdem::stages::accuracy::impact_error;
    let fine = impact_error(0.02).unwrap();
    let paper = impact_error(0.1).unwrap();
    assert!(fine < 0.01, "{fine}");
    assert!(paper > 0.02 && paper < 0.06, "{paper}");
}
