//! A uniform cell grid over the periodic box: counting sort of particle indices into cells
//! (stable, so each cell lists its particles in index order) and, per cell, the distinct
//! neighbouring cells (periodic in x and y, open in z).

use crate::math::V3;

/// Up to 27 neighbouring cells, held inline (no allocation per cell or per particle).
#[derive(Clone, Copy, Debug, Default)]
pub struct Neighbours {
    cell: [usize; 27],
    len: usize,
}

impl Neighbours {
    /// The cells, ascending and distinct.
    pub fn cells(&self) -> &[usize] {
        &self.cell[..self.len]
    }
}

/// Particles binned into cells.
pub struct CellGrid {
    /// Cells along x, y, z.
    pub n: [usize; 3],
    /// Lower z of the grid.
    pub z0: f64,
    /// Cell edge lengths.
    pub size: [f64; 3],
    /// CSR start of each cell in `items` (length cells + 1).
    pub start: Vec<u32>,
    /// Particle indices, grouped by cell, ascending within a cell.
    pub items: Vec<u32>,
}

impl CellGrid {
    /// Bins the `active` particles with cells of edge at least `min_size`.
    pub fn build(pos: &[V3], active: &[u32], lx: f64, ly: f64, min_size: f64) -> CellGrid {
        let (mut zlo, mut zhi) = (f64::INFINITY, f64::NEG_INFINITY);
        for &i in active {
            zlo = zlo.min(pos[i as usize][2]);
            zhi = zhi.max(pos[i as usize][2]);
        }
        if active.is_empty() {
            zlo = 0.0;
            zhi = 0.0;
        }
        let nx = ((lx / min_size).floor() as usize).max(1);
        let ny = ((ly / min_size).floor() as usize).max(1);
        // at most about two cells per particle: a sphere flung far away by an instability (caught
        // by the health check within a few steps) must not make the grid huge
        let nz_max = ((2 * active.len() + 8) / (nx * ny)).max(1);
        let nz = (((zhi - zlo) / min_size).floor() as usize).clamp(1, nz_max);
        let size = [lx / nx as f64, ly / ny as f64, ((zhi - zlo) / nz as f64).max(min_size)];
        let mut grid = CellGrid {
            n: [nx, ny, nz],
            z0: zlo,
            size,
            start: Vec::new(),
            items: Vec::new(),
        };
        let ncell = nx * ny * nz;
        let mut count = vec![0u32; ncell + 1];
        let cell_of: Vec<u32> = active.iter().map(|&i| grid.cell_of(&pos[i as usize]) as u32).collect();
        for &c in &cell_of {
            count[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; active.len()];
        for (k, &i) in active.iter().enumerate() {
            let c = cell_of[k] as usize;
            items[fill[c] as usize] = i;
            fill[c] += 1;
        }
        grid.start = count;
        grid.items = items;
        grid
    }

    /// Flat index of the cell holding position `x`.
    #[inline]
    pub fn cell_of(&self, x: &V3) -> usize {
        let cx = ((x[0] / self.size[0]) as usize).min(self.n[0] - 1);
        let cy = ((x[1] / self.size[1]) as usize).min(self.n[1] - 1);
        let cz = (((x[2] - self.z0) / self.size[2]).max(0.0) as usize).min(self.n[2] - 1);
        (cz * self.n[1] + cy) * self.n[0] + cx
    }

    /// The distinct cells within one cell of cell `c` (itself included), ascending.
    pub fn neighbours(&self, c: usize) -> Neighbours {
        let [nx, ny, nz] = self.n;
        let cx = c % nx;
        let cy = (c / nx) % ny;
        let cz = c / (nx * ny);
        let mut out = Neighbours::default();
        for dz in -1i64..=1 {
            let z = cz as i64 + dz;
            if z < 0 || z >= nz as i64 {
                continue;
            }
            for dy in -1i64..=1 {
                let y = (cy as i64 + dy).rem_euclid(ny as i64) as usize;
                for dx in -1i64..=1 {
                    let x = (cx as i64 + dx).rem_euclid(nx as i64) as usize;
                    out.cell[out.len] = (z as usize * ny + y) * nx + x;
                    out.len += 1;
                }
            }
        }
        let list = &mut out.cell[..out.len];
        list.sort_unstable();
        let mut k = 0;
        for r in 0..list.len() {
            if k == 0 || list[k - 1] != list[r] {
                list[k] = list[r];
                k += 1;
            }
        }
        out.len = k;
        out
    }

    /// The particles of cell `c`.
    #[inline]
    pub fn members(&self, c: usize) -> &[u32] {
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }
}
