//! Explicit velocity Verlet for translation and rotation (§2.4; MODEL.md "Integration"), in
//! the order of LAMMPS's nve/sphere:
//!
//! ```text
//! v += ½·dt·F/m ;  ω += ½·dt·τ/I            (half kick)
//! x += dt·v     ;  q ← exp(½·dt·ω) ⊗ q      (drift; wrap x, y into the box)
//! F, τ = forces(x, v, q)                   (with the half-step velocities)
//! v += ½·dt·F/m ;  ω += ½·dt·τ/I            (half kick)
//! ```
//!
//! Free spheres follow it; the top layer (status 1) moves with the upper wall (vertical only,
//! no rotation); the tool's spheres move at (V̄_p, 0, 0), no rotation; removed spheres are
//! frozen. The upper wall's single degree of freedom follows the same kick–drift–kick under
//! the sum of the forces on its layer and −P̄·A.

use crate::math::{rotate_by, wrap, V3};
use crate::model::{Particles, Species, Status, Walls};
use rayon::prelude::*;

const CHUNK: usize = 1024;

/// Half kick of every sphere. Free spheres take ½·dt·F/m and ½·dt·τ/I (the latter only with
/// `rotation`); the layer and the tool take the velocities of their walls (kick the walls
/// first).
pub fn half_kick(p: &mut Particles, walls: &Walls, dt: f64, rotation: bool) {
    let h = 0.5 * dt;
    let (vw, vt) = (walls.upper_vz, walls.tool_vx);
    p.vel
        .par_chunks_mut(CHUNK)
        .zip(p.omega.par_chunks_mut(CHUNK))
        .zip(p.force.par_chunks(CHUNK))
        .zip(p.torque.par_chunks(CHUNK))
        .zip(p.mass.par_chunks(CHUNK))
        .zip(p.radius.par_chunks(CHUNK))
        .zip(p.status.par_chunks(CHUNK))
        .zip(p.species.par_chunks(CHUNK))
        .for_each(|(((((((vel, om), f), t), m), r), st), sp)| {
            for k in 0..vel.len() {
                if sp[k] == Species::Tool as u8 {
                    vel[k] = [vt, 0.0, 0.0];
                    om[k] = [0.0; 3];
                } else if st[k] == Status::Layer as u8 {
                    vel[k] = [0.0, 0.0, vw];
                    om[k] = [0.0; 3];
                } else if st[k] == Status::Free as u8 {
                    let a = h / m[k];
                    for c in 0..3 {
                        vel[k][c] += a * f[k][c];
                    }
                    if rotation {
                        let b = h / (0.4 * m[k] * r[k] * r[k]);
                        for c in 0..3 {
                            om[k][c] += b * t[k][c];
                        }
                    }
                }
            }
        });
}

/// Half kick of the upper wall: v_w += ½·dt·(F_layer − P̄·A)/M_w.
pub fn wall_half_kick(walls: &mut Walls, dt: f64, layer_force_z: f64, pressure: f64, area: f64) {
    if walls.has_upper() {
        walls.upper_vz += 0.5 * dt * (layer_force_z - pressure * area) / walls.upper_mass;
    }
}

/// Drift of every sphere and of the walls (orientations only with `rotation`). A free silica
/// sphere with `removable[i]` set that crosses an x boundary is removed (re-circulating flow,
/// §3.1.5); returns how many were.
pub fn drift(p: &mut Particles, walls: &mut Walls, dt: f64, lx: f64, ly: f64, removable: &[bool], rotation: bool) -> usize {
    let (vw, vt) = (walls.upper_vz, walls.tool_vx);
    let removed: usize = p
        .pos
        .par_chunks_mut(CHUNK)
        .zip(p.vel.par_chunks_mut(CHUNK))
        .zip(p.quat.par_chunks_mut(CHUNK))
        .zip(p.omega.par_chunks_mut(CHUNK))
        .zip(p.status.par_chunks_mut(CHUNK))
        .zip(p.species.par_chunks(CHUNK))
        .zip(removable.par_chunks(CHUNK))
        .map(|((((((pos, vel), quat), om), st), sp), rm)| {
            let mut n = 0;
            for k in 0..pos.len() {
                if sp[k] == Species::Tool as u8 {
                    pos[k][0] += dt * vt;
                    wrap(&mut pos[k][0], lx);
                } else if st[k] == Status::Layer as u8 {
                    pos[k][2] += dt * vw;
                } else if st[k] == Status::Free as u8 {
                    let v: V3 = vel[k];
                    for c in 0..3 {
                        pos[k][c] += dt * v[c];
                    }
                    if rotation {
                        quat[k] = rotate_by(&quat[k], &om[k], dt);
                    }
                    let crossed = wrap(&mut pos[k][0], lx);
                    wrap(&mut pos[k][1], ly);
                    if crossed != 0 && rm[k] {
                        st[k] = Status::Removed as u8;
                        vel[k] = [0.0; 3];
                        om[k] = [0.0; 3];
                        n += 1;
                    }
                }
            }
            n
        })
        .sum();
    if walls.has_upper() {
        walls.upper_z += dt * vw;
    }
    walls.tool_x += dt * vt;
    removed
}

/// Kinetic energy of the free spheres (translation and rotation), summed in fixed chunks so
/// that it does not depend on the thread count.
pub fn kinetic_energy(p: &Particles) -> f64 {
    let parts: Vec<f64> = p
        .vel
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(c, vs)| {
            let mut e = 0.0;
            for (k, v) in vs.iter().enumerate() {
                let i = c * CHUNK + k;
                if p.is_free(i) {
                    let w = p.omega[i];
                    e += 0.5 * p.mass[i] * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
                    e += 0.5 * p.inertia(i) * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
                }
            }
            e
        })
        .collect();
    parts.iter().sum()
}
