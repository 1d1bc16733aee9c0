//! `generate` (§2.5, Fig. 4a): random non-overlapping spheres, loose, in the periodic box.
//!
//! Radii are drawn from N(1, radius_std) clipped to ±radius_clip·std until their volume fills
//! `packing · lx · ly · thickness` (so that sintering to the packing gives the thickness);
//! they are then placed by random sequential addition in a slab of the same box at
//! `loose_packing`.

use super::{check_output, Common};
use crate::error::{bail, Result};
use crate::io::{self, Provenance, Snapshot};
use crate::math::{separation, V3};
use crate::model::{Species, System};
use crate::scene::Scene;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::path::Path;

/// Draws the radii of the first body.
pub fn radii(s: &Scene, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let target = s.silica.packing * s.domain.lx * s.domain.ly * s.silica.thickness;
    let sd = s.silica.radius_std;
    let normal = Normal::new(1.0, sd.max(1e-300)).expect("valid normal");
    let (lo, hi) = (1.0 - s.silica.radius_clip * sd, 1.0 + s.silica.radius_clip * sd);
    let mut out = Vec::new();
    let mut vol = 0.0;
    while vol < target {
        let r = if sd == 0.0 { 1.0 } else { normal.sample(rng).clamp(lo, hi) };
        vol += 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        out.push(r);
    }
    out
}

/// Places spheres of the given radii without overlap, in z ∈ [0, height].
pub fn place(radii: &[f64], lx: f64, ly: f64, height: f64, rng: &mut ChaCha8Rng) -> Result<Vec<V3>> {
    let rmax = radii.iter().cloned().fold(0.0, f64::max);
    let cell = 2.0 * rmax;
    let (nx, ny) = (((lx / cell) as usize).max(1), ((ly / cell) as usize).max(1));
    let nz = ((height / cell) as usize).max(1);
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); nx * ny * nz];
    let (cx, cy, cz) = (lx / nx as f64, ly / ny as f64, height / nz as f64);
    let cell_of = |x: &V3| -> (usize, usize, usize) {
        (
            ((x[0] / cx) as usize).min(nx - 1),
            ((x[1] / cy) as usize).min(ny - 1),
            ((x[2] / cz).max(0.0) as usize).min(nz - 1),
        )
    };
    let mut pos: Vec<V3> = Vec::with_capacity(radii.len());
    for (k, &r) in radii.iter().enumerate() {
        let mut placed = false;
        for _ in 0..200_000 {
            let x = [
                rng.gen::<f64>() * lx,
                rng.gen::<f64>() * ly,
                r + rng.gen::<f64>() * (height - 2.0 * r).max(0.0),
            ];
            let (ix, iy, iz) = cell_of(&x);
            let mut ok = true;
            'search: for dz in -1i64..=1 {
                let z = iz as i64 + dz;
                if z < 0 || z >= nz as i64 {
                    continue;
                }
                for dy in -1i64..=1 {
                    let y = (iy as i64 + dy).rem_euclid(ny as i64) as usize;
                    for dx in -1i64..=1 {
                        let xx = (ix as i64 + dx).rem_euclid(nx as i64) as usize;
                        for &o in &grid[(z as usize * ny + y) * nx + xx] {
                            let o = o as usize;
                            let lim = r + radii[o];
                            if separation(&x, &pos[o], lx, ly).norm_squared() < lim * lim {
                                ok = false;
                                break 'search;
                            }
                        }
                    }
                }
            }
            if ok {
                grid[(iz * ny + iy) * nx + ix].push(k as u32);
                pos.push(x);
                placed = true;
                break;
            }
        }
        if !placed {
            bail!(
                "generate: could not place sphere {k} of {} without overlap; lower silica.loose_packing",
                radii.len()
            );
        }
    }
    Ok(pos)
}

/// Builds the loose sample of a scene.
pub fn build(s: &Scene) -> Result<System> {
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
    let radii = radii(s, &mut rng);
    let vol: f64 = radii.iter().map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r).sum();
    let height = vol / (s.silica.loose_packing * s.domain.lx * s.domain.ly);
    let pos = place(&radii, s.domain.lx, s.domain.ly, height, &mut rng)?;
    let mut sys = System {
        lx: s.domain.lx,
        ly: s.domain.ly,
        ..Default::default()
    };
    for (x, r) in pos.iter().zip(&radii) {
        sys.particles.push(*x, *r, Species::Silica, -1);
    }
    Ok(sys)
}

/// `ssdem generate --config SCENE.json -o OUT.h5`.
pub fn run(out: &Path, c: &Common) -> Result<()> {
    let _lock = check_output(out, None, c)?;
    let configs: Vec<&Path> = c.config.iter().map(|p| p.as_path()).collect();
    let scene = crate::scene::resolve(None, &configs, &c.set)?;
    let sys = build(&scene)?;
    let n = sys.particles.len();
    let (_, zhi) = sys.z_extent();
    let provenance = Provenance {
        stage: "generate".into(),
        command: c.command.clone(),
        version: crate::VERSION.into(),
        pipeline_key: c.pipeline_key.clone(),
        ..Default::default()
    };
    io::write(
        out,
        &Snapshot {
            sys,
            scene: scene.clone(),
            provenance,
            analysis: None,
        },
    )?;
    eprintln!(
        "generate: {n} silica spheres in {} × {} × {:.1} (loose packing {}), seed {} -> {}",
        scene.domain.lx,
        scene.domain.ly,
        zhi,
        scene.silica.loose_packing,
        scene.seed,
        out.display()
    );
    Ok(())
}
