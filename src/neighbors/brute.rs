//! O(N²) reference search, for tests of the cell/Verlet search only.

use super::Exclusions;
use crate::math::{separation, V3};

/// All pairs i < j, not excluded (`bonds`: the joints of `excl`), with centre distance < R_i + R_j + skin, sorted.
#[allow(clippy::too_many_arguments)]
pub fn pairs(
    pos: &[V3],
    radius: &[f64],
    active: &[bool],
    excl: &Exclusions,
    bonds: &[[u32; 2]],
    lx: f64,
    ly: f64,
    skin: f64,
) -> Vec<[u32; 2]> {
    let mut out = Vec::new();
    for i in 0..pos.len() {
        if !active[i] {
            continue;
        }
        for j in i + 1..pos.len() {
            if !active[j] || excl.excluded(bonds, i, j) {
                continue;
            }
            let cut = radius[i] + radius[j] + skin;
            if separation(&pos[i], &pos[j], lx, ly).norm_squared() < cut * cut {
                out.push([i as u32, j as u32]);
            }
        }
    }
    out
}
