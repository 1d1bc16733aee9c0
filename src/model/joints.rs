//! The joint set (§2.3.2): one record per solid joint, structure of arrays. Broken joints
//! stay in the table (their pair still interacts by contact) so that the crack record is
//! complete.

use crate::math::V3;

/// Joint kinds (`/ssdem/joints/kind`).
pub const SILICA: u8 = 0;
/// Abrasive joints never break (§2.3.3).
pub const ABRASIVE: u8 = 1;

/// All joints.
#[derive(Clone, Debug, Default)]
pub struct Joints {
    /// Particle indices (i, j), i < j.
    pub pairs: Vec<[u32; 2]>,
    /// [`SILICA`] or [`ABRASIVE`].
    pub kind: Vec<u8>,
    /// 1 once broken.
    pub broken: Vec<u8>,
    /// Step of the break, −1 while intact.
    pub broken_step: Vec<i64>,
    /// Action point on i, in i's body frame.
    pub anchor_i: Vec<V3>,
    /// Action point on j, in j's body frame.
    pub anchor_j: Vec<V3>,
    /// Length at which the traction spring is stress-free (R_i + R_j by MODEL.md).
    pub rest_length: Vec<f64>,
}

impl Joints {
    /// Number of joints.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// True when there are none.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Adds an intact joint.
    pub fn push(&mut self, i: usize, j: usize, kind: u8, anchor_i: V3, anchor_j: V3, rest: f64) {
        let (i, j, ai, aj) = if i < j {
            (i, j, anchor_i, anchor_j)
        } else {
            (j, i, anchor_j, anchor_i)
        };
        self.pairs.push([i as u32, j as u32]);
        self.kind.push(kind);
        self.broken.push(0);
        self.broken_step.push(-1);
        self.anchor_i.push(ai);
        self.anchor_j.push(aj);
        self.rest_length.push(rest);
    }

    /// Number of broken joints.
    pub fn n_broken(&self) -> usize {
        self.broken.iter().filter(|&&b| b != 0).count()
    }

    /// Per-particle adjacency in CSR form (see [`adjacency_of`]).
    pub fn adjacency(&self, n: usize) -> (Vec<u32>, Vec<u32>) {
        adjacency_of(&self.pairs, n)
    }

    /// Keeps the joints whose particles survive an index remap (see
    /// [`crate::model::Particles::retain`]), renumbering them.
    pub fn remap(&mut self, map: &[usize]) {
        let keep: Vec<bool> = self
            .pairs
            .iter()
            .map(|p| map[p[0] as usize] != usize::MAX && map[p[1] as usize] != usize::MAX)
            .collect();
        let mut out = Joints::default();
        for b in 0..self.len() {
            if keep[b] {
                let [i, j] = self.pairs[b];
                out.pairs.push([map[i as usize] as u32, map[j as usize] as u32]);
                out.kind.push(self.kind[b]);
                out.broken.push(self.broken[b]);
                out.broken_step.push(self.broken_step[b]);
                out.anchor_i.push(self.anchor_i[b]);
                out.anchor_j.push(self.anchor_j[b]);
                out.rest_length.push(self.rest_length[b]);
            }
        }
        *self = out;
    }
}

/// Per-particle adjacency of the joints `pairs` among `n` particles, in CSR form: for
/// particle p, `entries[start[p]..start[p+1]]` lists `(joint << 1) | side` (side 0: p is i;
/// side 1: p is j), in joint-table order.
pub fn adjacency_of(pairs: &[[u32; 2]], n: usize) -> (Vec<u32>, Vec<u32>) {
    let mut count = vec![0u32; n + 1];
    for p in pairs {
        count[p[0] as usize + 1] += 1;
        count[p[1] as usize + 1] += 1;
    }
    for k in 0..n {
        count[k + 1] += count[k];
    }
    let mut fill = count.clone();
    let mut entries = vec![0u32; 2 * pairs.len()];
    for (b, p) in pairs.iter().enumerate() {
        for side in 0..2 {
            let q = p[side] as usize;
            entries[fill[q] as usize] = ((b as u32) << 1) | side as u32;
            fill[q] += 1;
        }
    }
    (count, entries)
}
