//! The particle set: one array per attribute (structure of arrays), indexed by particle id.

use crate::math::V3;

/// What a sphere belongs to (`/particles/all/species`).
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Species {
    /// The first body (silica).
    Silica = 0,
    /// An abrasive grain sphere.
    Abrasive = 1,
    /// A sphere of the tool (lower rigid wall).
    Tool = 2,
}

/// How a sphere moves (`/ssdem/state/status`).
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Integrated freely (the tool's spheres carry 0 too: their motion is set by species).
    Free = 0,
    /// Rigid with the upper wall (the top layer of the first body).
    Layer = 1,
    /// Removed from the domain (detached debris that left through an x boundary).
    Removed = 2,
}

impl Status {
    /// The index of the first code in `codes` that is no status (above [`Status::Removed`]),
    /// for the readers' checks.
    pub fn first_invalid(codes: &[u8]) -> Option<usize> {
        codes.iter().position(|&x| x > Status::Removed as u8)
    }
}

/// All spheres, as structure of arrays.
#[derive(Clone, Debug, Default)]
pub struct Particles {
    /// Centre positions; x, y wrapped into the box.
    pub pos: Vec<V3>,
    /// Velocities.
    pub vel: Vec<V3>,
    /// Orientations as unit quaternions (w, x, y, z), body to world.
    pub quat: Vec<[f64; 4]>,
    /// Angular velocities (world frame).
    pub omega: Vec<V3>,
    /// Forces of the last evaluation.
    pub force: Vec<V3>,
    /// Torques of the last evaluation.
    pub torque: Vec<V3>,
    /// Radii R_i.
    pub radius: Vec<f64>,
    /// Masses M_i = R_i³ (eq. 10) unless given otherwise.
    pub mass: Vec<f64>,
    /// [`Species`] codes.
    pub species: Vec<u8>,
    /// [`Status`] codes.
    pub status: Vec<u8>,
    /// Abrasive grain id, −1 for other spheres.
    pub grain: Vec<i64>,
}

impl Particles {
    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when there are no spheres.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Appends a sphere at rest with the identity orientation and mass R³.
    pub fn push(&mut self, pos: V3, radius: f64, species: Species, grain: i64) -> usize {
        self.pos.push(pos);
        self.vel.push([0.0; 3]);
        self.quat.push([1.0, 0.0, 0.0, 0.0]);
        self.omega.push([0.0; 3]);
        self.force.push([0.0; 3]);
        self.torque.push([0.0; 3]);
        self.radius.push(radius);
        self.mass.push(radius * radius * radius);
        self.species.push(species as u8);
        self.status.push(Status::Free as u8);
        self.grain.push(grain);
        self.pos.len() - 1
    }

    /// Moment of inertia of sphere `i`: 0.4·M_i·R_i².
    #[inline]
    pub fn inertia(&self, i: usize) -> f64 {
        0.4 * self.mass[i] * self.radius[i] * self.radius[i]
    }

    /// Whether sphere `i` is integrated as a free body.
    #[inline]
    pub fn is_free(&self, i: usize) -> bool {
        self.status[i] == Status::Free as u8 && self.species[i] != Species::Tool as u8
    }

    /// Mass of the lightest free sphere (infinite when there is none).
    pub fn lightest_free(&self) -> f64 {
        (0..self.len())
            .filter(|&i| self.is_free(i))
            .map(|i| self.mass[i])
            .fold(f64::INFINITY, f64::min)
    }

    /// Keeps only the spheres for which `keep` is true; returns the old → new index map
    /// (`usize::MAX` for dropped ones).
    pub fn retain(&mut self, keep: &[bool]) -> Vec<usize> {
        let mut map = vec![usize::MAX; self.len()];
        let mut n = 0;
        for (i, &k) in keep.iter().enumerate() {
            if k {
                map[i] = n;
                n += 1;
            }
        }
        fn filt<T: Clone>(v: &mut Vec<T>, keep: &[bool]) {
            let mut it = keep.iter();
            v.retain(|_| *it.next().unwrap());
        }
        filt(&mut self.pos, keep);
        filt(&mut self.vel, keep);
        filt(&mut self.quat, keep);
        filt(&mut self.omega, keep);
        filt(&mut self.force, keep);
        filt(&mut self.torque, keep);
        filt(&mut self.radius, keep);
        filt(&mut self.mass, keep);
        filt(&mut self.species, keep);
        filt(&mut self.status, keep);
        filt(&mut self.grain, keep);
        map
    }
}
