//! Shared builders for the physics tests: small systems stepped by the real engine.
#![allow(dead_code)]

use ssdem::engine::{Drive, Engine};
use ssdem::math::{separation, Vector3};
use ssdem::model::{joints, Species, System};
use ssdem::physics::{joint, Laws};

/// The paper's laws with the given damping.
pub fn laws(alpha: f64) -> Laws {
    Laws {
        k: 1.0,
        alpha,
        gamma: 0.0,
        kn: 1.0,
        ks: 1.0,
        fy: 1.38e-3,
        shear: true,
        mu: 0.0,
        v_reg: 1e-4,
        abrasive_midpoint: false,
    }
}

/// An empty system in a large periodic box.
pub fn system(l: f64) -> System {
    System {
        lx: l,
        ly: l,
        ..Default::default()
    }
}

/// Adds a sphere of radius r at x; returns its index.
pub fn sphere(sys: &mut System, x: [f64; 3], r: f64) -> usize {
    sys.particles.push(x, r, Species::Silica, -1)
}

/// Bonds i and j as sintering does (anchors on the current line of centres).
pub fn bond(sys: &mut System, i: usize, j: usize, kind: u8) {
    let p = &sys.particles;
    let d = separation(&p.pos[i], &p.pos[j], sys.lx, sys.ly);
    let n0 = d / d.norm();
    let (ai, aj) = joint::anchors(&n0, p.radius[i], p.radius[j], &p.quat[i], &p.quat[j]);
    let rest = p.radius[i] + p.radius[j];
    sys.joints.push(i, j, kind, ai, aj, rest);
}

/// A free engine (no walls, no drive) over `sys`, forces evaluated.
pub fn engine(sys: System, laws: Laws, dt: f64) -> Engine {
    let mut e = Engine::new(sys, laws, dt, 0.3, Drive::default(), 1_000_000_000);
    e.prime();
    e
}

/// Total linear momentum of the free spheres.
pub fn momentum(e: &Engine) -> Vector3<f64> {
    let p = &e.sys.particles;
    (0..p.len()).fold(Vector3::zeros(), |acc, i| acc + Vector3::from(p.vel[i]) * p.mass[i])
}

/// Total angular momentum about the origin (orbital + spin), with unwrapped positions
/// supplied by the caller (tests keep clusters away from the box edges).
pub fn angular_momentum(e: &Engine) -> Vector3<f64> {
    let p = &e.sys.particles;
    (0..p.len()).fold(Vector3::zeros(), |acc, i| {
        let x = Vector3::from(p.pos[i]);
        let v = Vector3::from(p.vel[i]);
        acc + x.cross(&v) * p.mass[i] + Vector3::from(p.omega[i]) * p.inertia(i)
    })
}

/// Total mechanical energy: kinetic + contact springs + joint springs (traction and shear).
pub fn energy(e: &Engine) -> f64 {
    let sys = &e.sys;
    let p = &sys.particles;
    let l = &e.laws;
    let mut u = ssdem::integrate::kinetic_energy(p);
    let j = &sys.joints;
    let bonded: std::collections::HashSet<(u32, u32)> = j.pairs.iter().map(|p| (p[0], p[1])).collect();
    for a in 0..p.len() {
        for b in a + 1..p.len() {
            let d = separation(&p.pos[a], &p.pos[b], sys.lx, sys.ly);
            let ov = p.radius[a] + p.radius[b] - d.norm();
            if ov > 0.0 {
                u += 0.5 * l.k * ov * ov;
            }
            let _ = bonded.contains(&(a as u32, b as u32));
        }
    }
    for k in 0..j.len() {
        if j.broken[k] != 0 {
            continue;
        }
        let [a, b] = j.pairs[k];
        let (a, b) = (a as usize, b as usize);
        let d = separation(&p.pos[a], &p.pos[b], sys.lx, sys.ly);
        let dist = d.norm();
        let n = d / dist;
        let dn = dist - j.rest_length[k];
        if dn > 0.0 {
            u += 0.5 * l.kn * dn * dn;
        }
        let ri = ssdem::math::q(&p.quat[a]) * Vector3::from(j.anchor_i[k]);
        let rj = d + ssdem::math::q(&p.quat[b]) * Vector3::from(j.anchor_j[k]);
        let s = rj - ri;
        let ds = s - n * s.dot(&n);
        u += 0.5 * l.ks * ds.norm_squared();
    }
    let _ = joints::SILICA;
    u
}

/// An FCC cluster of `cells`³ cubic cells of spheres of radius 1 (nearest neighbours
/// touching), bonded to its nearest neighbours, centred at `c`.
pub fn fcc_cluster(sys: &mut System, cells: usize, c: [f64; 3]) -> Vec<usize> {
    let a = 2.0 * 2f64.sqrt(); // cube edge for touching nearest neighbours (distance 2)
    let basis = [[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]];
    let mut ids = Vec::new();
    let half = cells as f64 * a / 2.0;
    for i in 0..cells {
        for j in 0..cells {
            for k in 0..cells {
                for b in &basis {
                    let x = [
                        c[0] - half + (i as f64 + b[0]) * a,
                        c[1] - half + (j as f64 + b[1]) * a,
                        c[2] - half + (k as f64 + b[2]) * a,
                    ];
                    ids.push(sphere(sys, x, 1.0));
                }
            }
        }
    }
    for x in 0..ids.len() {
        for y in x + 1..ids.len() {
            let d = separation(&sys.particles.pos[ids[x]], &sys.particles.pos[ids[y]], sys.lx, sys.ly).norm();
            if (d - 2.0).abs() < 1e-9 {
                bond(sys, ids[x], ids[y], joints::SILICA);
            }
        }
    }
    ids
}
pub mod cli;
