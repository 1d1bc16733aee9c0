//! `ssdem stability -o MAP.csv`: the measured stability map of the time integration.
//!
//! For each scheme (velocity Verlet, symplectic Euler), contact damping α and sphere radius
//! r, a free bonded FCC cluster (3 × 3 × 3 cells, 108 touching spheres of radius r on a lattice
//! of spacing 2r: every nearest-neighbour pair is a stress-free joint and, when compressed, a
//! contact too;
//! mass r³; K = K_n = K_s = 1; unbreakable joints; rotation on) starts with random velocities
//! of 1e-3 and is stepped 2,000 steps at a trial dt. A dt is stable when the kinetic energy
//! stays finite and below 10 × its start; the largest stable dt is found by bisection (2 %
//! bracket) between 0.2 and 5 times the estimate. Each row gives it against the analytic estimate of
//! [`crate::physics::Laws::stability_limit`] (12 neighbours, contact plus joint stiffness,
//! rotation, damping).

use super::Common;
use crate::engine::{Drive, Engine, Scheme};
use crate::error::{anyhow, Result};
use crate::math::separation;
use crate::model::{joints, Species, System};
use crate::physics::{joint, Laws};
use rand::{Rng, SeedableRng};
use std::fmt::Write as _;
use std::path::Path;

/// The cluster of the map for radius `r`, with seeded random velocities.
pub fn cluster(r: f64, seed: u64) -> System {
    let a = 2.0 * r * 2f64.sqrt(); // FCC cube edge for a nearest-neighbour spacing 2r
    let basis = [[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]];
    let l = 20.0 * r; // the cluster spans 8.5 r: no periodic image reaches it
    let mut sys = System {
        lx: l,
        ly: l,
        ..Default::default()
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    for ix in 0..3 {
        for iy in 0..3 {
            for iz in 0..3 {
                for b in basis {
                    let x = [
                        0.5 * l + a * (ix as f64 + b[0]),
                        0.5 * l + a * (iy as f64 + b[1]),
                        0.5 * l + a * (iz as f64 + b[2]),
                    ];
                    let k = sys.particles.push(x, r, Species::Silica, -1);
                    sys.particles.vel[k] = [0, 1, 2].map(|_| 1e-3 * (rng.gen::<f64>() - 0.5));
                }
            }
        }
    }
    let n = sys.particles.len();
    for i in 0..n {
        for j in i + 1..n {
            let p = &sys.particles;
            let d = separation(&p.pos[i], &p.pos[j], l, l);
            let dist = d.norm();
            if dist < 2.0 * r * 1.001 {
                let (ai, aj) = joint::anchors(&(d / dist), p.radius[i], p.radius[j], &p.quat[i], &p.quat[j]);
                sys.joints.push(i, j, joints::SILICA, ai, aj, dist);
            }
        }
    }
    sys
}

/// Whether `dt` is stable for the cluster of radius `r` under damping `alpha` and `scheme`.
pub fn stable(r: f64, alpha: f64, scheme: Scheme, dt: f64) -> bool {
    let laws = Laws::unbreakable(alpha);
    let mut e = Engine::new(cluster(r, 7), laws, dt, 0.3 * r, Drive::default(), u64::MAX);
    e.scheme = scheme;
    e.prime();
    let k0 = e.kinetic();
    for _ in 0..2000 {
        e.step();
        // every step: a diverging run must stop before its spheres fly far (the cell grid
        // would follow them)
        let k = e.kinetic();
        if !(k.is_finite() && k < 10.0 * k0) {
            return false;
        }
    }
    true
}

/// The largest stable dt, by bisection to a 2 % bracket within [0.2, 5] × `guess` (the lower
/// end is returned; 0 when even that is unstable).
pub fn largest_stable(r: f64, alpha: f64, scheme: Scheme, guess: f64) -> f64 {
    let (mut lo, mut hi) = (0.2 * guess, 5.0 * guess);
    if !stable(r, alpha, scheme, lo) {
        return 0.0;
    }
    if stable(r, alpha, scheme, hi) {
        return hi;
    }
    while hi / lo > 1.02 {
        let mid = (lo * hi).sqrt();
        if stable(r, alpha, scheme, mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// `ssdem stability -o MAP.csv`.
pub fn run(out: &Path, c: &Common) -> Result<()> {
    // an existing table is kept without --force, before the minutes of measuring
    let _lock = super::check_output(out, None, c)?;
    let alphas = [0.0, 0.1, 0.3, 0.6, 0.9];
    let radii = [0.5, 0.7, 1.0, 1.4];
    let mut csv = String::from("scheme,alpha,radius,mass,measured_dt,estimate_dt,measured_over_estimate\n");
    c.in_pool(|| {
        for (name, scheme) in [("verlet", Scheme::Verlet), ("euler", Scheme::Euler)] {
            for &alpha in &alphas {
                for &r in &radii {
                    let m = r * r * r;
                    let laws = Laws::unbreakable(alpha);
                    let est = laws.stability_limit(m, 12.0);
                    let dt = largest_stable(r, alpha, scheme, est);
                    let _ = writeln!(csv, "{name},{alpha},{r},{m},{dt:.5},{est:.5},{:.4}", dt / est);
                    c.say(format!(
                        "stability: {name:<6} α {alpha:<4} r {r:<4} M {m:.3}: largest stable dt {dt:.4} (estimate {est:.4}, ratio {:.2})",
                        dt / est
                    ));
                }
            }
        }
        Ok(())
    })?;
    crate::io::atomic::write_atomically(out, |tmp| {
        std::fs::write(tmp, &csv).map_err(|e| anyhow!("{}: cannot write: {e}", out.display()))
    })
}
