//! `ssdem accuracy -o DT.csv`: error against time step and cost on the two small analytic
//! scenes of chart 1a (docs/accuracy.md); the abrasion part is `scripts/accuracy_study.py`.
//!
//! - **impact**: two spheres of radius 1 (M = 1) meet head on at ±0.01 under α = 0.3; the
//!   error is the measured restitution against exp(−πα/√(1−α²)), that of the damped linear
//!   oscillator which eq. 1 and 3 make of a head-on contact,, averaged over 8
//!   phases of the contact's start within a step.
//! - **block**: the bonded FCC cluster of [`super::stability`] (108 spheres, r = 1, α = 0.3)
//!   with random velocities, stepped to t = 20; the error is the RMS position difference
//!   against the finest run (dt = 0.005), relative to the RMS displacement.
//!
//! dt runs from 0.02 upward until the run is unstable; each row gives the wall time.

use super::stability::cluster;
use super::Common;
use crate::engine::{Drive, Engine};
use crate::error::{anyhow, Result};
use crate::model::{Species, System};
use crate::physics::{contact, Laws};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// Mean absolute relative restitution error of the impact at `dt` over 8 phases of the
/// contact's start within a step (initial gaps 0.02 + k·0.0025 dt/0.1 … the error of one
/// impact depends on where the contact begins inside a step); None when unstable.
pub fn impact_error(dt: f64) -> Option<f64> {
    let want = contact::restitution(0.3);
    let mut sum = 0.0;
    for k in 0..8 {
        let gap = 0.02 + k as f64 / 8.0 * 0.02 * dt;
        sum += (impact(dt, gap)? - want).abs() / want;
    }
    Some(sum / 8.0)
}

/// Measured restitution of the head-on impact at `dt` from an initial surface gap `gap`
/// (None when unstable).
pub fn impact(dt: f64, gap: f64) -> Option<f64> {
    let mut sys = System {
        lx: 100.0,
        ly: 100.0,
        ..Default::default()
    };
    let a = sys.particles.push([49.0 - 0.5 * gap, 50.0, 50.0], 1.0, Species::Silica, -1);
    let b = sys.particles.push([51.0 + 0.5 * gap, 50.0, 50.0], 1.0, Species::Silica, -1);
    sys.particles.vel[a] = [0.01, 0.0, 0.0];
    sys.particles.vel[b] = [-0.01, 0.0, 0.0];
    let mut e = Engine::new(sys, Laws::unbreakable(0.3), dt, 0.3, Drive::default(), u64::MAX);
    e.prime();
    let steps = (20.0 / dt).ceil() as usize; // contact after about 1 T, lasting about 2.3 T
    for _ in 0..steps {
        e.step();
    }
    let p = &e.sys.particles;
    let rest = (p.vel[b][0] - p.vel[a][0]) / 0.02;
    (rest.is_finite() && rest.abs() < 10.0).then_some(rest)
}

/// Positions of the cluster at t = 20 stepped at `dt` (None when unstable).
pub fn block(dt: f64) -> Option<Vec<[f64; 3]>> {
    let mut e = Engine::new(cluster(1.0, 11), Laws::unbreakable(0.3), dt, 0.3, Drive::default(), u64::MAX);
    e.prime();
    let k0 = e.kinetic();
    for _ in 0..(20.0 / dt).round() as usize {
        e.step();
        let k = e.kinetic();
        if !(k.is_finite() && k < 10.0 * k0) {
            return None;
        }
    }
    Some(e.sys.particles.pos.clone())
}

/// `ssdem accuracy -o DT.csv`.
pub fn run(out: &Path, c: &Common) -> Result<()> {
    // an existing table is kept without --force, before the minutes of measuring
    let _lock = super::check_output(out, None, c)?;
    let dts = [
        0.02, 0.03, 0.05, 0.07, 0.1, 0.13, 0.16, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6,
    ];
    let mut csv = String::from("scene,dt,error,seconds,stable\n");
    c.in_pool(|| {
        for &dt in &dts {
            let t = Instant::now();
            let r = impact_error(dt);
            let s = t.elapsed().as_secs_f64() / 8.0;
            let err = r.unwrap_or(f64::NAN);
            let _ = writeln!(csv, "impact,{dt},{err:.6e},{s:.4e},{}", r.is_some() as u8);
            c.say(format!(
                "accuracy: impact dt {dt}: mean relative restitution error {err:.3e} over 8 phases, {s:.2e} s per impact"
            ));
            if r.is_none() {
                break;
            }
        }
        let start = cluster(1.0, 11).particles.pos;
        let fine = block(0.005).ok_or_else(|| anyhow!("accuracy: the reference block run is unstable"))?;
        let rms = |a: &[[f64; 3]], b: &[[f64; 3]]| {
            (a.iter()
                .zip(b)
                .map(|(x, y)| (0..3).map(|k| (x[k] - y[k]).powi(2)).sum::<f64>())
                .sum::<f64>()
                / a.len() as f64)
                .sqrt()
        };
        let scale = rms(&fine, &start);
        for &dt in dts.iter().filter(|&&d| d <= 0.5) {
            let t = Instant::now();
            let r = block(dt);
            let s = t.elapsed().as_secs_f64();
            let err = r.as_ref().map(|p| rms(p, &fine) / scale).unwrap_or(f64::NAN);
            let _ = writeln!(csv, "block,{dt},{err:.6e},{s:.4e},{}", r.is_some() as u8);
            c.say(format!(
                "accuracy: block dt {dt}: RMS position error / RMS displacement {err:.3e}, {s:.3} s"
            ));
            if r.is_none() {
                break;
            }
        }
        Ok(())
    })?;
    crate::io::atomic::write_atomically(out, |tmp| {
        std::fs::write(tmp, &csv).map_err(|e| anyhow!("{}: cannot write: {e}", out.display()))
    })
}
