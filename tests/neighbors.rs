//! Neighbour search against brute force: random periodic configurations, exclusions, and the
//! Verlet list kept exact through moves beyond the skin.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use ssdem::math::{wrap, V3};
use ssdem::neighbors::{brute, Exclusions, VerletList};
use std::collections::HashSet;

fn config(rng: &mut ChaCha8Rng, n: usize, l: f64, h: f64) -> (Vec<V3>, Vec<f64>) {
    let pos = (0..n)
        .map(|_| [rng.gen::<f64>() * l, rng.gen::<f64>() * l, rng.gen::<f64>() * h])
        .collect();
    let rad = (0..n).map(|_| 0.7 + 0.6 * rng.gen::<f64>()).collect();
    (pos, rad)
}

#[test]
fn verlet_list_equals_brute_force_on_random_periodic_configurations() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for trial in 0..120 {
        let n = rng.gen_range(2..400);
        let l = [3.0, 7.5, 12.0, 20.0][trial % 4];
        let (pos, rad) = config(&mut rng, n, l, 15.0);
        let skin = [0.05, 0.3, 1.0][trial % 3];
        let active: Vec<bool> = (0..n).map(|_| rng.gen::<f64>() > 0.05).collect();
        // rigid parts 1 to 3 (grains): a pair of one part is excluded, of two parts not
        let rigid: Vec<u8> = (0..n)
            .map(|_| if rng.gen::<f64>() < 0.3 { rng.gen_range(1..=3) } else { 0 })
            .collect();
        let bonds: Vec<[u32; 2]> = (0..n / 4)
            .map(|_| {
                let a = rng.gen_range(0..n as u32);
                let b = rng.gen_range(0..n as u32);
                [a.min(b), a.max(b)]
            })
            .filter(|p| p[0] != p[1])
            .collect();
        let excl = Exclusions::new(rigid.clone(), &bonds);
        let mut nl = VerletList::new(skin);
        nl.build(&pos, &rad, &active, &excl, &bonds, l, l);
        // the reference excludes on its own: every pair within reach, less the bonded pairs
        // and the pairs of one rigid part, told from the bond list and the ids directly
        let bonded: HashSet<[u32; 2]> = bonds.iter().copied().collect();
        let none = Exclusions::new(vec![0; n], &[]);
        let want: Vec<[u32; 2]> = brute::pairs(&pos, &rad, &active, &none, &[], l, l, skin)
            .into_iter()
            .filter(|p| !bonded.contains(p))
            .filter(|p| rigid[p[0] as usize] == 0 || rigid[p[0] as usize] != rigid[p[1] as usize])
            .collect();
        assert_eq!(nl.pairs, want, "trial {trial}: n {n}, box {l}, skin {skin}");
        // and the exclusions agree with that reading for every pair
        for i in 0..n {
            for j in i + 1..n {
                let want = bonded.contains(&[i as u32, j as u32]) || (rigid[i] != 0 && rigid[i] == rigid[j]);
                assert_eq!(excl.excluded(&bonds, i, j), want, "trial {trial}: pair ({i}, {j})");
                assert_eq!(excl.excluded(&bonds, j, i), want, "trial {trial}: pair ({j}, {i})");
            }
        }
        // CSR adjacency lists every pair twice, partners ascending
        for p in 0..n {
            let parts: Vec<u32> = nl.entries[nl.start[p] as usize..nl.start[p + 1] as usize]
                .iter()
                .map(|&e| nl.pairs[(e >> 1) as usize][1 - (e & 1) as usize])
                .collect();
            assert!(
                parts.windows(2).all(|w| w[0] < w[1]),
                "trial {trial}: partners of {p} not ascending"
            );
        }
    }
}

#[test]
fn rebuild_policy_keeps_every_contact_through_moves_beyond_the_skin() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for trial in 0..100 {
        let l = 10.0;
        let n = 150;
        let (mut pos, rad) = config(&mut rng, n, l, 8.0);
        let active = vec![true; n];
        let excl = Exclusions::new(vec![0; n], &[]);
        let skin = 0.3;
        let mut nl = VerletList::new(skin);
        nl.build(&pos, &rad, &active, &excl, &[], l, l);
        for _ in 0..30 {
            // random moves, some larger than the skin in one go
            let big = rng.gen::<f64>() < 0.3;
            for x in pos.iter_mut() {
                let s = if big { 0.5 } else { 0.04 };
                for xc in x.iter_mut() {
                    *xc += s * (rng.gen::<f64>() - 0.5);
                }
                wrap(&mut x[0], l);
                wrap(&mut x[1], l);
            }
            if nl.needs_rebuild(&pos, &active, l, l) {
                nl.build(&pos, &rad, &active, &excl, &[], l, l);
            }
            // every pair in contact now is in the list
            let touching = brute::pairs(&pos, &rad, &active, &excl, &[], l, l, 0.0);
            for p in &touching {
                assert!(nl.pairs.binary_search(p).is_ok(), "trial {trial}: contact {p:?} missed");
            }
        }
    }
}
