//! Detachment (MODEL.md, stage 4): a silica particle is *detached* when no path of intact
//! joints links it to the upper-wall layer (status 1). Before a layer exists, nothing is
//! detached.

use crate::model::{joints, Particles, Species, Status};

/// Marks the particles linked to the layer by intact silica joints (breadth-first search
/// over the joint adjacency `start`/`entries` of [`crate::model::Joints::adjacency`]).
pub fn attached(p: &Particles, pairs: &[[u32; 2]], kind: &[u8], broken: &[u8], start: &[u32], entries: &[u32], out: &mut Vec<bool>) {
    let n = p.len();
    out.clear();
    let has_layer = p.status.contains(&(Status::Layer as u8));
    if !has_layer {
        out.resize(n, true);
        return;
    }
    out.resize(n, false);
    let mut queue: Vec<u32> = Vec::new();
    for i in 0..n {
        if p.status[i] == Status::Layer as u8 {
            out[i] = true;
            queue.push(i as u32);
        }
    }
    let mut head = 0;
    while head < queue.len() {
        let i = queue[head] as usize;
        head += 1;
        for &e in &entries[start[i] as usize..start[i + 1] as usize] {
            let b = (e >> 1) as usize;
            if broken[b] != 0 || kind[b] != joints::SILICA {
                continue;
            }
            let other = pairs[b][1 - (e & 1) as usize] as usize;
            if !out[other] && p.status[other] != Status::Removed as u8 {
                out[other] = true;
                queue.push(other as u32);
            }
        }
    }
}

/// Number of detached silica particles N_d (removed ones included).
pub fn count_detached(p: &Particles, attached: &[bool]) -> usize {
    (0..p.len())
        .filter(|&i| p.species[i] == Species::Silica as u8 && !attached[i])
        .count()
}
