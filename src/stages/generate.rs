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
    let order: Vec<usize> = if s.silica.order == "morton" {
        morton_order(&pos, 2.0)
    } else {
        (0..pos.len()).collect()
    };
    for k in order {
        sys.particles.push(pos[k], radii[k], Species::Silica, -1);
    }
    Ok(sys)
}

/// The permutation that lists the points along a Morton (Z-order) curve of cubic cells of
/// side `cell` (ties in placement order). Spheres close in space then sit close in the
/// particle arrays, which the force kernels read at random otherwise: on a bonded block of
/// 1e5 spheres, stepping runs 2.7 times faster in this order than in a random one.
pub fn morton_order(pos: &[V3], cell: f64) -> Vec<usize> {
    let lo = pos
        .iter()
        .fold([f64::INFINITY; 3], |m, x| [m[0].min(x[0]), m[1].min(x[1]), m[2].min(x[2])]);
    // 21 bits per axis: cells up to 2^21 wide along each axis
    let spread = |v: u64| -> u64 {
        let mut x = v & 0x1f_ffff;
        x = (x | x << 32) & 0x1f00000000ffff;
        x = (x | x << 16) & 0x1f0000ff0000ff;
        x = (x | x << 8) & 0x100f00f00f00f00f;
        x = (x | x << 4) & 0x10c30c30c30c30c3;
        (x | x << 2) & 0x1249249249249249
    };
    let key = |x: &V3| -> u64 {
        let c = |d: usize| (((x[d] - lo[d]) / cell).floor().max(0.0) as u64).min(0x1f_ffff);
        spread(c(0)) | spread(c(1)) << 1 | spread(c(2)) << 2
    };
    let mut order: Vec<usize> = (0..pos.len()).collect();
    order.sort_by_key(|&k| (key(&pos[k]), k));
    order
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
    crate::say!(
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn morton_order_follows_the_z_curve() {
        // the eight cells of a 2 × 2 × 2 block, listed in reverse: x varies fastest on the curve
        let mut pts = Vec::new();
        for z in 0..2 {
            for y in 0..2 {
                for x in 0..2 {
                    pts.push([x as f64 * 2.0 + 0.5, y as f64 * 2.0 + 0.5, z as f64 * 2.0 + 0.5]);
                }
            }
        }
        pts.reverse();
        assert_eq!(morton_order(&pts, 2.0), vec![7, 6, 5, 4, 3, 2, 1, 0]);
        // the curve visits the 2 × 2 × 2 block of cells before the next block along x
        let far = [[4.5, 0.5, 0.5], [2.5, 2.5, 2.5], [0.5, 0.5, 0.5]];
        assert_eq!(morton_order(&far, 2.0), vec![2, 1, 0]);
    }

    #[test]
    fn morton_numbering_renumbers_the_same_sample() {
        let mut s = Scene::default();
        s.domain.lx = 12.0;
        s.domain.ly = 12.0;
        s.silica.thickness = 6.0;
        let m = build(&s).unwrap();
        s.silica.order = "insertion".into();
        let ins = build(&s).unwrap();
        let key = |p: &crate::model::Particles| {
            let mut v: Vec<[u64; 4]> = (0..p.len())
                .map(|i| {
                    [
                        p.pos[i][0].to_bits(),
                        p.pos[i][1].to_bits(),
                        p.pos[i][2].to_bits(),
                        p.radius[i].to_bits(),
                    ]
                })
                .collect();
            v.sort();
            v
        };
        assert!(m.particles.len() > 50);
        assert_eq!(key(&m.particles), key(&ins.particles));
        assert_ne!(m.particles.pos, ins.particles.pos);
        // neighbours sit closer in the arrays: mean index distance of pairs within 2.5
        let spread = |p: &crate::model::Particles| {
            let (mut sum, mut n) = (0usize, 0usize);
            for i in 0..p.len() {
                for j in i + 1..p.len() {
                    if separation(&p.pos[i], &p.pos[j], 12.0, 12.0).norm() < 2.5 {
                        sum += j - i;
                        n += 1;
                    }
                }
            }
            sum as f64 / n as f64
        };
        assert!(spread(&m.particles) < 0.5 * spread(&ins.particles));
    }

    /// The loose sample (§2.5, Fig. 4a): radii N(1, σ) clipped at ±3σ, drawn until their
    /// volume reaches packing · lx · ly · thickness; every sphere inside the box and its
    /// slab, none overlapping another or another's periodic image (checked over all pairs
    /// and images, without the placement's grid).
    #[test]
    fn the_loose_sample_has_its_radii_volume_and_no_overlap() {
        let mut s = Scene::default();
        (s.domain.lx, s.domain.ly, s.silica.thickness) = (14.0, 11.0, 10.0);
        let sys = build(&s).unwrap();
        let p = &sys.particles;
        let n = p.len();
        let (sd, clip) = (s.silica.radius_std, s.silica.radius_clip);
        assert!(p.radius.iter().all(|&r| (r - 1.0).abs() <= clip * sd), "clipped at ±3σ");
        let mean = p.radius.iter().sum::<f64>() / n as f64;
        let std = (p.radius.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        assert!(
            (mean - 1.0).abs() < 0.02 && (std / sd - 1.0).abs() < 0.2,
            "{n} radii: mean {mean}, std {std}"
        );
        let vol = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        let total: f64 = p.radius.iter().map(|&r| vol(r)).sum();
        let target = s.silica.packing * 14.0 * 11.0 * 10.0;
        // drawn until the volume reaches the target: without its last sphere (at most the
        // largest; the spheres are renumbered along the Morton curve) it fell short
        let rmax = p.radius.iter().copied().fold(0.0, f64::max);
        assert!(total >= target && total - vol(rmax) < target, "volume {total} for {target}");
        let height = total / (s.silica.loose_packing * 14.0 * 11.0);
        for i in 0..n {
            let [x, y, z] = p.pos[i];
            let r = p.radius[i];
            assert!((0.0..14.0).contains(&x) && (0.0..11.0).contains(&y), "sphere {i} at {:?}", p.pos[i]);
            assert!(z >= r && z <= height - r, "sphere {i} at z = {z} (slab 0 … {height})");
            for j in i + 1..n {
                for (sx, sy) in (-1..=1).flat_map(|a| (-1..=1).map(move |b| (a as f64, b as f64))) {
                    let d = [p.pos[j][0] + 14.0 * sx - x, p.pos[j][1] + 11.0 * sy - y, p.pos[j][2] - z];
                    let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    assert!(dist >= r + p.radius[j], "spheres {i} and {j} overlap (image {sx}, {sy})");
                }
            }
        }
    }
}
