//! The Verlet list: candidate contact pairs within R_i + R_j + skin, with the positions at the
//! last build; rebuilt when the largest displacement since exceeds skin/2 (then no pair can
//! have come into contact unseen).

use super::cells::{CellGrid, Neighbours};
use crate::math::{min_image, separation, V3};
use rayon::prelude::*;

/// Pairs that never enter the contact list: two spheres of one rigid part, and bonded pairs
/// (whose contact the joint kernel evaluates). The joint adjacency kept here is also the
/// one detachment walks ([`crate::analysis::detach::attached`]).
#[derive(Clone, Debug, Default)]
pub struct Exclusions {
    /// Rigid part of each particle: 0 none, otherwise pairs with equal ids are skipped.
    pub rigid: Vec<u8>,
    /// CSR start into `entries` (length N + 1).
    pub start: Vec<u32>,
    /// The joints of each particle, `(joint << 1) | side`, in joint-table order (see
    /// [`crate::model::Joints::adjacency`]).
    pub entries: Vec<u32>,
}

impl Exclusions {
    /// Exclusions from rigid-part ids and the joint pairs.
    pub fn new(rigid: Vec<u8>, pairs: &[[u32; 2]]) -> Exclusions {
        let (start, entries) = crate::model::joints::adjacency_of(pairs, rigid.len());
        Exclusions { rigid, start, entries }
    }

    /// Whether pair (i, j) is excluded from contacts; `pairs` are the joints the
    /// exclusions were made from.
    #[inline]
    pub fn excluded(&self, pairs: &[[u32; 2]], i: usize, j: usize) -> bool {
        let (ri, rj) = (self.rigid[i], self.rigid[j]);
        if ri != 0 && ri == rj {
            return true;
        }
        self.entries[self.start[i] as usize..self.start[i + 1] as usize]
            .iter()
            .any(|&e| pairs[(e >> 1) as usize][1 - (e & 1) as usize] as usize == j)
    }
}

/// Whether position `x` lies more than √`lim2` (minimum image in x and y) from `r`.
#[inline(always)]
pub fn moved_beyond(x: &V3, r: &V3, lx: f64, ly: f64, lim2: f64) -> bool {
    let dx = min_image(x[0] - r[0], lx);
    let dy = min_image(x[1] - r[1], ly);
    let dz = x[2] - r[2];
    dx * dx + dy * dy + dz * dz > lim2
}

/// The positions at the last build and (skin/2)²: with them, the pass that moves the spheres
/// tells whether a rebuild is due as it goes ([`moved_beyond`] on each sphere it leaves in
/// the step), the same test as [`VerletList::needs_rebuild`] without a pass of its own.
#[derive(Clone, Copy, Debug)]
pub struct Watch<'a> {
    /// Positions at the last build.
    pub ref_pos: &'a [V3],
    /// (skin/2)².
    pub lim2: f64,
}

/// The list and the CSR adjacency used to gather pair forces per particle.
#[derive(Clone, Debug, Default)]
pub struct VerletList {
    /// Candidate pairs (i < j), sorted.
    pub pairs: Vec<[u32; 2]>,
    /// Per particle, CSR start into `entries` (length N + 1).
    pub start: Vec<u32>,
    /// `(pair << 1) | side`, side 0 when the particle is i; partners ascending.
    pub entries: Vec<u32>,
    /// Positions at the last build.
    pub ref_pos: Vec<V3>,
    /// Skin.
    pub skin: f64,
    /// Number of builds so far.
    pub builds: u64,
}

impl VerletList {
    /// An empty list with the given skin (built on first use).
    pub fn new(skin: f64) -> VerletList {
        VerletList {
            skin,
            ..Default::default()
        }
    }

    /// Whether a rebuild is due: never built, size changed, or some active particle moved
    /// more than skin/2 (minimum image) since the last build.
    pub fn needs_rebuild(&self, pos: &[V3], active: &[bool], lx: f64, ly: f64) -> bool {
        if self.ref_pos.len() != pos.len() {
            return true;
        }
        let lim2 = self.reach2();
        pos.par_iter()
            .zip(self.ref_pos.par_iter())
            .zip(active.par_iter())
            .any(|((x, r), &a)| a && moved_beyond(x, r, lx, ly, lim2))
    }

    /// (skin/2)²: the squared displacement from the last build beyond which a rebuild is due.
    pub fn reach2(&self) -> f64 {
        0.25 * self.skin * self.skin
    }

    /// What a pass that moves the spheres needs to tell whether a rebuild is due (see
    /// [`Watch`]); `None` when one is due anyway (never built, or `n` spheres now).
    pub fn watch(&self, n: usize) -> Option<Watch<'_>> {
        (self.ref_pos.len() == n).then(|| Watch {
            ref_pos: &self.ref_pos,
            lim2: self.reach2(),
        })
    }

    /// Rebuilds the list from the cell grid; `pairs` are the joints of `excl`.
    #[allow(clippy::too_many_arguments)]
    pub fn build(&mut self, pos: &[V3], radius: &[f64], active: &[bool], excl: &Exclusions, pairs: &[[u32; 2]], lx: f64, ly: f64) {
        assert_eq!(excl.entries.len(), 2 * pairs.len(), "exclusions made from these joints");
        let n = pos.len();
        let act: Vec<u32> = (0..n as u32).filter(|&i| active[i as usize]).collect();
        let rmax = act.iter().map(|&i| radius[i as usize]).fold(0.0, f64::max);
        let grid = CellGrid::build(pos, &act, lx, ly, 2.0 * rmax + self.skin);
        let skin = self.skin;
        let chunks: Vec<Vec<[u32; 2]>> = act
            .par_chunks(512)
            .map(|chunk| {
                let mut out = Vec::new();
                let mut mine: Vec<u32> = Vec::new();
                let mut near = Neighbours::default();
                let mut last = usize::MAX;
                for &i in chunk {
                    let iu = i as usize;
                    let c = grid.cell_of(&pos[iu]);
                    if c != last {
                        near = grid.neighbours(c);
                        last = c;
                    }
                    mine.clear();
                    for &nc in near.cells() {
                        for &j in grid.members(nc) {
                            if j <= i {
                                continue;
                            }
                            let ju = j as usize;
                            let cut = radius[iu] + radius[ju] + skin;
                            if separation(&pos[iu], &pos[ju], lx, ly).norm_squared() < cut * cut && !excl.excluded(pairs, iu, ju) {
                                mine.push(j);
                            }
                        }
                    }
                    mine.sort_unstable();
                    out.extend(mine.iter().map(|&j| [i, j]));
                }
                out
            })
            .collect();
        self.pairs.clear();
        for c in chunks {
            self.pairs.extend_from_slice(&c);
        }
        // CSR adjacency; iterating pairs in (i, j) order leaves each particle's partners
        // ascending: first those below it (as j), then those above it (as i).
        self.start.clear();
        self.start.resize(n + 1, 0);
        for p in &self.pairs {
            self.start[p[0] as usize + 1] += 1;
            self.start[p[1] as usize + 1] += 1;
        }
        for k in 0..n {
            self.start[k + 1] += self.start[k];
        }
        let mut fill: Vec<u32> = self.start[..n].to_vec();
        self.entries.clear();
        self.entries.resize(2 * self.pairs.len(), 0);
        for (k, p) in self.pairs.iter().enumerate() {
            for side in 0..2 {
                let q = p[side] as usize;
                self.entries[fill[q] as usize] = ((k as u32) << 1) | side as u32;
                fill[q] += 1;
            }
        }
        self.ref_pos.clear();
        self.ref_pos.extend_from_slice(pos);
        self.builds += 1;
    }
}
