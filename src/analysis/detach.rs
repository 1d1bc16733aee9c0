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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Joints;

    /// A chain layer – 1 – 2 – 3 with a ring 3 – 4 – 5 – 3, and sphere 6 held to 1 by an
    /// abrasive joint only: the search follows intact silica joints alone, around rings, and
    /// never through a removed sphere.
    #[test]
    fn attachment_follows_intact_silica_joints_from_the_layer() {
        let mut p = Particles::default();
        for k in 0..7 {
            p.push([k as f64, 0.0, 0.0], 0.5, Species::Silica, -1);
        }
        p.status[0] = Status::Layer as u8;
        let mut j = Joints::default();
        for (a, b) in [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 3)] {
            j.push(a, b, joints::SILICA, [0.0; 3], [0.0; 3], 1.0);
        }
        j.push(1, 6, joints::ABRASIVE, [0.0; 3], [0.0; 3], 1.0);
        let search = |p: &Particles, j: &Joints| {
            let (start, entries) = j.adjacency(p.len());
            let mut out = Vec::new();
            attached(p, &j.pairs, &j.kind, &j.broken, &start, &entries, &mut out);
            out
        };
        let all = search(&p, &j);
        assert_eq!(all, [true, true, true, true, true, true, false]);
        assert_eq!(count_detached(&p, &all), 1);
        // breaking 2 – 3 cuts off the ring; breaking one joint of the ring instead does not
        let mut cut = j.clone();
        cut.broken[2] = 1;
        assert_eq!(search(&p, &cut), [true, true, true, false, false, false, false]);
        assert_eq!(count_detached(&p, &search(&p, &cut)), 4);
        let mut ring = j.clone();
        ring.broken[4] = 1;
        assert_eq!(search(&p, &ring), all);
        // a removed sphere links nothing, and counts as detached
        let mut q = p.clone();
        q.status[2] = Status::Removed as u8;
        assert_eq!(search(&q, &j), [true, true, false, false, false, false, false]);
        // no layer yet (before the compaction): nothing is detached
        let mut r = p.clone();
        r.status[0] = Status::Free as u8;
        assert!(search(&r, &j).iter().all(|&a| a));
    }
}
