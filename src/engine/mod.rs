//! The step loop: one kick–drift–kick step of [`crate::integrate`] around the force
//! evaluation of [`forces`], plus the bookkeeping a step implies (neighbour rebuilds, joint
//! breaks and their events, detachment, removal, the time series).
//!
//! The engine holds only derived data besides the [`System`]: neighbour lists, buffers and the
//! attached flags are all recomputed from the system, so a continuation from a snapshot is
//! exact.

mod contact_lanes;
pub mod forces;
mod lanes;
pub mod sums;

use crate::analysis::detach;
use crate::integrate;
use crate::math::{separation, wrap};
use crate::model::{joints, Species, Status, System};
use crate::neighbors::{Exclusions, VerletList};
use crate::physics::{joint, Laws};
pub use forces::{External, Planes};

/// How a stage drives the system.
#[derive(Clone, Copy, Debug)]
pub struct Drive {
    /// Pressure P̄ on the upper wall (when attached).
    pub pressure: f64,
    /// Tool velocity along x.
    pub tool_velocity: f64,
    /// Remove detached silica crossing an x boundary (§3.1.5).
    pub recirculate: bool,
    /// Sintering's plane walls and drag.
    pub external: External,
    /// Cap on the upper wall's speed (compaction's approach; 0: none).
    pub max_wall_speed: f64,
    /// Viscous drag rate on the upper wall (compaction only; 0: none).
    pub wall_drag: f64,
}

impl Default for Drive {
    fn default() -> Self {
        Drive {
            pressure: 0.0,
            tool_velocity: 0.0,
            recirculate: false,
            external: External { planes: None, drag: 0.0 },
            max_wall_speed: 0.0,
            wall_drag: 0.0,
        }
    }
}

/// The time integration scheme (`integration.scheme`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scheme {
    /// Kick–drift–kick velocity Verlet (MODEL.md; second order, symplectic).
    Verlet,
    /// Symplectic (semi-implicit) Euler: v += dt·F(x)/m, then x += dt·v (first order).
    Euler,
}

impl Scheme {
    /// The scheme of a scene name ("verlet" or "euler").
    pub fn from_name(name: &str) -> Option<Scheme> {
        match name {
            "verlet" => Some(Scheme::Verlet),
            "euler" => Some(Scheme::Euler),
            _ => None,
        }
    }
}

/// The simulation engine over a [`System`].
pub struct Engine {
    /// The state being stepped. A change to its spheres or joints (the joint pairs above
    /// all: the routed joint sums write each sphere from the one thread that owns it, by
    /// the table they were built from) must be followed by [`Engine::topology_changed`]
    /// before the next step.
    pub sys: System,
    /// Force laws.
    pub laws: Laws,
    /// Time step.
    pub dt: f64,
    /// What drives the system.
    pub drive: Drive,
    /// Series cadence.
    pub series_every: u64,
    /// Time integration scheme (velocity Verlet by default).
    pub scheme: Scheme,
    /// Whether rotations are integrated (`integration.rotation`; on by default).
    pub rotation: bool,
    /// Trajectory-frame cadence (see [`crate::model::frames`]); none by default.
    pub frames: crate::model::Cadence,
    /// Whether the kernels prefetch the scattered second spheres of joints and candidate
    /// contacts (`None`: from [`forces::PREFETCH_FROM`] spheres on). Either way the bits are
    /// the same; only the speed differs.
    pub prefetch: Option<bool>,
    /// Verlet list of candidate contacts.
    pub nl: VerletList,
    excl: Exclusions,
    jsums: sums::JointSums,
    jsums_mode: Option<sums::Mode>,
    /// The joints' pair constants, kept with per-joint slots ([`forces::PairConstants`]).
    pairc: Option<forces::PairConstants>,
    jnew: Vec<u8>,
    cslots: Vec<[f64; 3]>,
    tslots: Vec<forces::TorqueSlot>,
    active: Vec<bool>,
    removable: Vec<bool>,
    layer: Vec<u32>,
    tool: Vec<u32>,
    /// Attached flags (see [`detach`]).
    pub attached: Vec<bool>,
    /// Detached silica particles N_d.
    pub n_detached: usize,
    /// Spheres that take part in the step (not removed).
    pub n_active: usize,
    /// Broken joints N_bj.
    pub n_broken: usize,
    /// Σ F_z on the upper-wall layer at the last evaluation.
    pub layer_force_z: f64,
    /// Σ F on the tool at the last evaluation.
    pub tool_force: [f64; 3],
    /// Σ F_z on the sintering ceiling (its reaction, positive when pushed up).
    pub ceiling_force: f64,
}

impl Engine {
    /// Prepares an engine over `sys`; nothing is evaluated until [`Engine::prime`] or
    /// [`Engine::step`].
    pub fn new(sys: System, laws: Laws, dt: f64, skin: f64, drive: Drive, series_every: u64) -> Engine {
        let n = sys.particles.len();
        let mut e = Engine {
            laws,
            dt,
            drive,
            series_every,
            frames: Default::default(),
            scheme: Scheme::Verlet,
            rotation: true,
            prefetch: None,
            nl: VerletList::new(skin),
            excl: Exclusions::default(),
            jsums: Default::default(),
            jsums_mode: None,
            pairc: None,
            jnew: vec![0; sys.joints.len()],
            cslots: Vec::new(),
            tslots: Vec::new(),
            active: vec![true; n],
            removable: vec![false; n],
            layer: Vec::new(),
            tool: Vec::new(),
            attached: Vec::new(),
            n_detached: 0,
            n_active: 0,
            n_broken: sys.joints.n_broken(),
            layer_force_z: 0.0,
            tool_force: [0.0; 3],
            ceiling_force: 0.0,
            sys,
        };
        e.topology_changed();
        e.sums();
        e
    }

    /// How the joint shares reach their spheres' sums (see [`sums`]).
    pub fn joint_routing(&self) -> &sums::JointSums {
        &self.jsums
    }

    /// Sets the mode of the joint sums (`None`: by the joint count, [`sums::JointSums::new`]).
    /// Both modes give the same bits; only speed and memory differ.
    pub fn set_joint_sums(&mut self, mode: Option<sums::Mode>) {
        self.jsums_mode = mode;
        let pairs = &self.sys.joints.pairs;
        let mode = mode.unwrap_or_else(|| sums::Mode::for_joints(pairs.len()));
        self.jsums = sums::JointSums::with_mode(pairs, self.sys.particles.len(), mode);
        self.pairc = (mode == sums::Mode::PerJoint).then(|| forces::PairConstants::new(&self.laws, &self.sys.particles, pairs));
    }

    /// Recomputes everything derived from the particle and joint sets (after a stage adds or
    /// changes spheres or joints, or their masses or radii).
    pub fn topology_changed(&mut self) {
        let p = &self.sys.particles;
        let n = p.len();
        let rigid: Vec<u8> = (0..n)
            .map(|i| {
                if p.species[i] == Species::Tool as u8 {
                    1
                } else if p.status[i] == Status::Layer as u8 {
                    2
                } else {
                    0
                }
            })
            .collect();
        self.excl = Exclusions::new(rigid, &self.sys.joints.pairs);
        self.jnew = vec![0; self.sys.joints.len()];
        self.layer = (0..n as u32).filter(|&i| p.status[i as usize] == Status::Layer as u8).collect();
        self.tool = (0..n as u32).filter(|&i| p.species[i as usize] == Species::Tool as u8).collect();
        self.set_joint_sums(self.jsums_mode);
        self.nl.ref_pos.clear();
        self.n_broken = self.sys.joints.n_broken();
        self.update_attached();
    }

    fn update_attached(&mut self) {
        let j = &self.sys.joints;
        detach::attached(
            &self.sys.particles,
            &j.pairs,
            &j.kind,
            &j.broken,
            &self.excl.start,
            &self.excl.entries,
            &mut self.attached,
        );
        self.n_detached = detach::count_detached(&self.sys.particles, &self.attached);
        let p = &self.sys.particles;
        for i in 0..p.len() {
            self.removable[i] = self.drive.recirculate && p.species[i] == Species::Silica as u8 && !self.attached[i];
            self.active[i] = p.status[i] != Status::Removed as u8;
        }
        self.n_active = self.active.iter().filter(|&&a| a).count();
    }

    /// Sums of the last evaluation's forces over the layer and the tool (fixed order), and
    /// the ceiling's reaction.
    fn sums(&mut self) {
        let p = &self.sys.particles;
        self.layer_force_z = self.layer.iter().map(|&i| p.force[i as usize][2]).sum();
        let mut t = [0.0; 3];
        for &i in &self.tool {
            for d in 0..3 {
                t[d] += p.force[i as usize][d];
            }
        }
        self.tool_force = t;
        self.ceiling_force = 0.0;
        if let Some(pl) = self.drive.external.planes {
            let mut s = 0.0;
            for i in 0..p.len() {
                if p.is_free(i) {
                    s -= crate::physics::walls::plane_force(
                        &self.laws,
                        p.pos[i][2],
                        p.radius[i],
                        p.mass[i],
                        p.vel[i][2],
                        pl.hi,
                        pl.v_hi,
                        false,
                    );
                }
            }
            self.ceiling_force = s;
        }
    }

    /// Evaluates the forces of the current state (joints may break, as in any evaluation).
    pub fn compute_forces(&mut self) {
        self.evaluate(None, None);
    }

    /// [`Engine::compute_forces`]; `rebuild` says whether the neighbour list is due for a
    /// rebuild when the step's drift has already told (`None`: test it here); with `kick`,
    /// the gather gives the spheres (but the layer) the step's closing half kick.
    fn evaluate(&mut self, rebuild: Option<bool>, kick: Option<integrate::EndKick>) {
        let (lx, ly) = (self.sys.lx, self.sys.ly);
        // `active` follows the statuses: set by update_attached, which runs whenever a
        // sphere is removed or the topology changes
        let rebuild = rebuild.unwrap_or_else(|| self.nl.needs_rebuild(&self.sys.particles.pos, &self.active, lx, ly));
        if rebuild {
            let p = &self.sys.particles;
            self.nl
                .build(&p.pos, &p.radius, &self.active, &self.excl, &self.sys.joints.pairs, lx, ly);
            self.cslots.resize(self.nl.pairs.len(), [0.0; 3]);
        }
        if self.laws.mu == 0.0 {
            // no friction torques: none left from laws with μ > 0 (clearing frees nothing)
            self.tslots.clear();
        } else if self.tslots.len() != self.cslots.len() {
            self.tslots.resize(self.cslots.len(), [0.0; 4]);
        }
        let step = self.sys.step;
        let prefetch = self.prefetch.unwrap_or(self.sys.particles.len() >= forces::PREFETCH_FROM);
        let (nj, n) = (self.sys.joints.len(), self.sys.particles.len());
        if self.pairc.as_ref().is_some_and(|c| !c.fits(&self.laws, nj, n)) {
            // the laws changed since the table did
            self.pairc = Some(forces::PairConstants::new(&self.laws, &self.sys.particles, &self.sys.joints.pairs));
        }
        // SAFETY: jsums is rebuilt from the joint table whenever it changes
        // (topology_changed), and the step loop never changes its pairs
        let breaks = unsafe {
            forces::joints_kernel(
                &self.laws,
                &mut self.sys.particles,
                &mut self.sys.joints,
                step,
                lx,
                ly,
                &mut self.jsums,
                &mut self.jnew,
                true,
                prefetch,
                self.pairc.as_ref(),
            )
        };
        let candidates = forces::Candidates {
            laws: &self.laws,
            p: &self.sys.particles,
            pairs: &self.nl.pairs,
            lx,
            ly,
            prefetch,
        };
        forces::contacts_kernel(candidates, &mut self.cslots, &mut self.tslots);
        forces::gather(
            &self.laws,
            &mut self.sys.particles,
            &self.jsums,
            &self.nl.start,
            &self.nl.entries,
            &self.cslots,
            &self.tslots,
            &self.drive.external,
            kick.as_ref(),
        );
        if breaks > 0 {
            self.record_breaks();
        }
        self.sums();
    }

    /// Appends the events of the joints that broke in this evaluation (in joint order) and
    /// updates detachment.
    fn record_breaks(&mut self) {
        let (lx, ly) = (self.sys.lx, self.sys.ly);
        let sys = &mut self.sys;
        for b in 0..self.jnew.len() {
            if self.jnew[b] == 0 {
                continue;
            }
            self.jnew[b] = 0;
            let [i, m] = sys.joints.pairs[b];
            let (i, m) = (i as usize, m as usize);
            let p = &sys.particles;
            let d = separation(&p.pos[i], &p.pos[m], lx, ly);
            let g = joint::JointGeometry {
                d,
                qi: &p.quat[i],
                qj: &p.quat[m],
                anchor_i: &sys.joints.anchor_i[b],
                anchor_j: &sys.joints.anchor_j[b],
                rest: sys.joints.rest_length[b],
            };
            let r = joint::evaluate(&self.laws, &g, true);
            let mut mid = [p.pos[i][0] + 0.5 * d.x, p.pos[i][1] + 0.5 * d.y, p.pos[i][2] + 0.5 * d.z];
            wrap(&mut mid[0], lx);
            wrap(&mut mid[1], ly);
            let ev = &mut sys.events;
            ev.step.push(sys.step);
            ev.time.push(sys.time);
            ev.joint.push(b as u64);
            ev.i.push(i as u64);
            ev.j.push(m as u64);
            ev.x.push(mid[0]);
            ev.y.push(mid[1]);
            ev.z.push(mid[2]);
            ev.normal_force.push(r.normal);
            ev.shear_force.push(r.shear);
            self.n_broken += 1;
        }
        self.update_attached();
    }

    /// Evaluates forces without moving anything (for a system that a stage built or changed
    /// before making the engine; [`Engine::new`] has already derived its topology).
    pub fn prime(&mut self) {
        self.compute_forces();
    }

    /// One step of the scheme: velocity Verlet (half kick, drift, forces, half kick) or
    /// symplectic Euler (full kick with the current forces, drift, forces).
    pub fn step(&mut self) {
        let dt = self.dt;
        let area = self.sys.lx * self.sys.ly;
        let pressure = self.drive.pressure;
        self.sys.walls.tool_vx = self.drive.tool_velocity;
        // symplectic Euler kicks twice (a whole dt) before its drift; velocity Verlet once,
        // in the same pass as the drift
        if self.scheme == Scheme::Euler {
            self.wall_kick(pressure, area);
            self.cap_wall_speed();
            integrate::half_kick(&mut self.sys.particles, &self.sys.walls, dt, self.rotation);
        }
        self.wall_kick(pressure, area);
        self.cap_wall_speed();
        // the drift also tells whether the neighbour list is due (VerletList::needs_rebuild)
        let watch = self.nl.watch(self.sys.particles.len());
        let watched = watch.is_some();
        let drifted = integrate::kick_drift(
            &mut self.sys.particles,
            &mut self.sys.walls,
            dt,
            self.sys.lx,
            self.sys.ly,
            &self.removable,
            self.rotation,
            watch,
        );
        let removed = drifted.removed;
        let rebuild = !watched || drifted.beyond_reach;
        if let Some(pl) = self.drive.external.planes.as_mut() {
            pl.hi += dt * pl.v_hi;
        }
        if removed > 0 {
            self.update_attached();
        }
        self.sys.step += 1;
        self.sys.time += dt;
        // velocity Verlet's closing half kick runs in the gather, chunk by chunk while the
        // forces are in cache, but for the layer, which follows the wall once it is kicked;
        // not with sintering's planes, whose reaction (Engine::sums) reads the velocities
        // of before the kick
        let verlet = self.scheme == Scheme::Verlet;
        let fused = verlet && self.drive.external.planes.is_none();
        let kick = fused.then(|| integrate::EndKick::new(&self.sys.walls, dt, self.rotation));
        self.evaluate(Some(rebuild), kick);
        if verlet {
            self.wall_kick(pressure, area);
            self.cap_wall_speed();
            if fused {
                integrate::EndKick::layer(&mut self.sys.particles, &self.layer, &self.sys.walls);
            } else {
                integrate::half_kick(&mut self.sys.particles, &self.sys.walls, dt, self.rotation);
            }
        }
        if (self.sys.step as u64).is_multiple_of(self.series_every) {
            self.record_series();
        }
        if self.sys.frames.due(self.sys.step, &self.frames) {
            self.record_frame();
        }
    }

    /// Appends a trajectory frame of the current state.
    pub fn record_frame(&mut self) {
        let edges = self.sys.box_edges();
        let s = &mut self.sys;
        s.frames
            .record(s.step, s.time, edges, &s.particles.pos, &s.particles.status, &self.frames);
    }

    /// Half kick of the upper wall under its layer's force, −P̄·A and (compaction) drag.
    fn wall_kick(&mut self, pressure: f64, area: f64) {
        let w = &self.sys.walls;
        let f = self.layer_force_z - self.drive.wall_drag * w.upper_mass * w.upper_vz;
        integrate::wall_half_kick(&mut self.sys.walls, self.dt, f, pressure, area);
    }

    fn cap_wall_speed(&mut self) {
        let m = self.drive.max_wall_speed;
        if m > 0.0 {
            self.sys.walls.upper_vz = self.sys.walls.upper_vz.clamp(-m, m);
        }
    }

    /// Kinetic energy of the free spheres.
    pub fn kinetic(&self) -> f64 {
        integrate::kinetic_energy(&self.sys.particles)
    }

    /// Appends a series row for the current state (once per step).
    pub fn record_series(&mut self) {
        if self.sys.series.last().map(|r| r.step) == Some(self.sys.step) {
            return;
        }
        let row = crate::model::SeriesRow {
            step: self.sys.step,
            time: self.sys.time,
            detached: self.n_detached as i64,
            broken: self.n_broken as i64,
            upper_z: self.sys.walls.upper_z,
            force_x: self.tool_force[0],
            force_z: self.tool_force[2],
            kinetic: self.kinetic(),
        };
        self.sys.series.push(row);
    }

    /// The critical time step of the lightest free sphere with `z` neighbours
    /// (see [`Laws::critical_dt`]).
    pub fn critical_dt(&self, z: f64) -> f64 {
        self.laws.critical_dt(self.sys.particles.lightest_free(), z)
    }

    /// Checks the state for a numerical blow-up: a non-finite value, an overlap beyond half
    /// the smaller radius, or a kinetic energy per free sphere above 0.5 (mean speeds of
    /// order R/T, far beyond any motion the paper's regime V̄ ≪ 1 allows). Returns the
    /// cause, or `None` when healthy.
    pub fn blow_up(&self) -> Option<String> {
        let p = &self.sys.particles;
        let free = (0..p.len()).filter(|&i| p.is_free(i)).count().max(1);
        let ke = self.kinetic() / free as f64;
        if ke > 0.5 {
            return Some(format!("kinetic energy per sphere jumped to {ke:.3e} at step {}", self.sys.step));
        }
        for i in 0..p.len() {
            if p.status[i] == Status::Removed as u8 {
                continue;
            }
            let finite = p.pos[i]
                .iter()
                .chain(&p.vel[i])
                .chain(&p.omega[i])
                .chain(&p.force[i])
                .all(|x| x.is_finite());
            if !finite {
                return Some(format!("non-finite state of particle {i} at step {}", self.sys.step));
            }
        }
        let (lx, ly) = (self.sys.lx, self.sys.ly);
        let check = |i: usize, j: usize| -> Option<String> {
            if p.status[i] == Status::Removed as u8 || p.status[j] == Status::Removed as u8 {
                return None;
            }
            let d = separation(&p.pos[i], &p.pos[j], lx, ly).norm();
            let overlap = p.radius[i] + p.radius[j] - d;
            let lim = 0.5 * p.radius[i].min(p.radius[j]);
            (overlap > lim).then(|| {
                format!(
                    "overlap {overlap:.3} between particles {i} and {j} (over half a radius) at step {}",
                    self.sys.step
                )
            })
        };
        for pr in &self.nl.pairs {
            if let Some(m) = check(pr[0] as usize, pr[1] as usize) {
                return Some(m);
            }
        }
        for pr in &self.sys.joints.pairs {
            if let Some(m) = check(pr[0] as usize, pr[1] as usize) {
                return Some(m);
            }
        }
        None
    }

    /// Silica joints intact.
    pub fn intact_silica_joints(&self) -> usize {
        let j = &self.sys.joints;
        (0..j.len()).filter(|&b| j.kind[b] == joints::SILICA && j.broken[b] == 0).count()
    }
}
