//! The compaction's set-up (§2.5, Fig. 4c): the tool lattice, the abrasive grains dropped
//! without overlap and in their shape, the first body lowered onto them, its top layer
//! given to the upper wall, and the wall's mass.

mod common;

use common::{sphere, system};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use ssdem::math::separation;
use ssdem::model::{grains, joints, Species, Status, System};
use ssdem::scene::Scene;
use ssdem::stages::compact::insert;

/// A loose first body: three layers of spheres of radius 0.8–1.2 on a jittered square
/// lattice, its lowest sphere well above the origin.
fn first_body(l: f64, seed: u64) -> System {
    let mut sys = system(l);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = (l / 2.5) as usize;
    let step = l / n as f64;
    for k in 0..3 {
        for j in 0..n {
            for i in 0..n {
                let jitter = |rng: &mut ChaCha8Rng| 0.1 * (rng.gen::<f64>() - 0.5);
                let x = [
                    (i as f64 + 0.5) * step + jitter(&mut rng),
                    (j as f64 + 0.5) * step + jitter(&mut rng),
                    40.0 + 2.5 * k as f64 + jitter(&mut rng),
                ];
                sphere(&mut sys, x, 0.8 + 0.4 * rng.gen::<f64>());
            }
        }
    }
    sys
}

fn scene(l: f64, orientation: &str, seed: u64) -> Scene {
    let mut s = Scene {
        seed,
        ..Default::default()
    };
    s.domain.lx = l;
    s.domain.ly = l;
    s.abrasive.grains = 8;
    s.abrasive.orientation = orientation.into();
    s
}

/// The smallest gap, r_i + r_j subtracted from the periodic centre distance, over the pairs
/// (i in `a`, j in `b`, i ≠ j) that `skip` does not name.
fn smallest_gap(sys: &System, a: &[usize], b: &[usize], skip: impl Fn(usize, usize) -> bool) -> f64 {
    let p = &sys.particles;
    let mut gap = f64::INFINITY;
    for &i in a {
        for &j in b {
            if i != j && !skip(i, j) {
                let d = separation(&p.pos[i], &p.pos[j], sys.lx, sys.ly).norm();
                gap = gap.min(d - p.radius[i] - p.radius[j]);
            }
        }
    }
    gap
}

fn of(sys: &System, species: Species) -> Vec<usize> {
    (0..sys.particles.len())
        .filter(|&i| sys.particles.species[i] == species as u8)
        .collect()
}

#[test]
fn the_tool_is_a_lattice_of_adjacent_spheres_on_the_floor() {
    let l = 16.0;
    let s = scene(l, "flat", 3);
    let mut sys = first_body(l, 3);
    insert(&mut sys, &s).unwrap();
    let tool = of(&sys, Species::Tool);
    let d = s.tool.sphere_diameter;
    let per_side = (l / d).round() as usize;
    assert_eq!(tool.len(), per_side * per_side);
    let p = &sys.particles;
    for &i in &tool {
        assert_eq!(p.radius[i], 0.5 * d);
        assert_eq!(p.pos[i][2], 0.5 * d, "centres at z = the tool's radius");
    }
    // each sphere touches its four lattice neighbours and overlaps none
    for &i in &tool {
        let touching = tool
            .iter()
            .filter(|&&j| j != i && (separation(&p.pos[i], &p.pos[j], l, l).norm() - d).abs() < 1e-12)
            .count();
        assert_eq!(touching, 4, "sphere {i}");
    }
    assert!(smallest_gap(&sys, &tool, &tool, |_, _| false) > -1e-12);
}

#[test]
fn grains_keep_their_shape_and_joints_and_overlap_nothing() {
    let l = 16.0;
    for orientation in ["flat", "random"] {
        let s = scene(l, orientation, 11);
        let mut sys = first_body(l, 11);
        insert(&mut sys, &s).unwrap();
        let (n, d) = (s.abrasive.spheres_per_grain, s.abrasive.sphere_diameter);
        let grain_spheres = of(&sys, Species::Abrasive);
        assert_eq!(grain_spheres.len(), s.abrasive.grains * n, "{orientation}");
        let p = &sys.particles;
        let shape = grains::shape(n, d);
        for g in 0..s.abrasive.grains as i64 {
            let ids: Vec<usize> = grain_spheres.iter().copied().filter(|&i| p.grain[i] == g).collect();
            assert_eq!(ids.len(), n, "{orientation}: grain {g}");
            // the shape is rigid: every centre distance is the shape's
            for a in 0..n {
                assert_eq!(p.radius[ids[a]], 0.5 * d);
                for b in a + 1..n {
                    let got = separation(&p.pos[ids[a]], &p.pos[ids[b]], l, l).norm();
                    let want = (shape[a] - shape[b]).norm();
                    assert!(
                        (got - want).abs() < 1e-9,
                        "{orientation}: grain {g}, spheres {a}-{b}: {got} vs {want}"
                    );
                }
            }
            if orientation == "flat" {
                let z: Vec<f64> = ids.iter().map(|&i| p.pos[i][2]).collect();
                assert!(
                    z.iter().all(|&zi| (zi - z[0]).abs() < 1e-9),
                    "{orientation}: grain {g} not flat: {z:?}"
                );
            }
            // its joints: the shape's edges, abrasive, stress-free at the diameter
            let edges: Vec<usize> = (0..sys.joints.len())
                .filter(|&b| ids.contains(&(sys.joints.pairs[b][0] as usize)))
                .collect();
            assert_eq!(edges.len(), grains::bonds(n, d).len(), "{orientation}: grain {g}");
            for &b in &edges {
                assert_eq!(sys.joints.kind[b], joints::ABRASIVE);
                assert_eq!(sys.joints.rest_length[b], d);
                let [i, j] = sys.joints.pairs[b].map(|k| k as usize);
                assert!(ids.contains(&j));
                assert!((separation(&p.pos[i], &p.pos[j], l, l).norm() - d).abs() < 1e-9);
            }
        }
        // no two spheres touch or overlap, but the touching spheres of one grain and the
        // adjacent spheres of the tool
        let all: Vec<usize> = (0..p.len()).collect();
        let same_grain = |i: usize, j: usize| p.grain[i] >= 0 && p.grain[i] == p.grain[j];
        let tool = Species::Tool as u8;
        let gap = smallest_gap(&sys, &all, &all, |i, j| {
            same_grain(i, j) || (p.species[i] == tool && p.species[j] == tool)
        });
        assert!(gap > 0.0, "{orientation}: an overlap of {}", -gap);
        // each grain was dropped to within the margin of what holds it: the tool or a grain
        let below: Vec<usize> = (0..p.len()).filter(|&i| p.species[i] != Species::Silica as u8).collect();
        for g in 0..s.abrasive.grains as i64 {
            let ids: Vec<usize> = grain_spheres.iter().copied().filter(|&i| p.grain[i] == g).collect();
            let rest = smallest_gap(&sys, &ids, &below, same_grain);
            assert!(
                rest > 0.0 && rest <= s.compact.gap_margin + 1e-12,
                "{orientation}: grain {g} hangs {rest} above what holds it"
            );
        }
    }
}

#[test]
fn the_first_body_is_lowered_onto_the_grains_and_its_top_layer_given_to_the_wall() {
    let l = 16.0;
    let mut s = scene(l, "flat", 5);
    let body = first_body(l, 5);
    let n_silica = body.particles.len();
    let mut sys = body.clone();
    insert(&mut sys, &s).unwrap();
    let p = &sys.particles;
    let silica: Vec<usize> = (0..n_silica).collect();
    let rest: Vec<usize> = (n_silica..p.len()).collect();
    // the body moved as one, straight down, to within the margin of the grains
    let shift = p.pos[0][2] - body.particles.pos[0][2];
    for &i in &silica {
        assert!((p.pos[i][2] - body.particles.pos[i][2] - shift).abs() < 1e-9);
        assert_eq!(&p.pos[i][..2], &body.particles.pos[i][..2]);
        assert_eq!(p.vel[i], [0.0; 3]);
        assert_eq!(p.omega[i], [0.0; 3]);
    }
    let gap = smallest_gap(&sys, &silica, &rest, |_, _| false);
    assert!(
        gap > 0.0 && gap <= s.compact.gap_margin + 1e-12,
        "the first body hangs {gap} above the grains"
    );
    // the wall stands at the body's top surface; the layer is the spheres whose centres lie
    // within silica.top_layer of it, and only those
    let top = silica.iter().map(|&i| p.pos[i][2] + p.radius[i]).fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(sys.walls.upper_z, top);
    let mut layer = 0;
    for &i in &silica {
        let within = p.pos[i][2] > top - s.silica.top_layer;
        let status = if within { Status::Layer } else { Status::Free };
        assert_eq!(p.status[i], status as u8, "sphere {i} at z {} (top {top})", p.pos[i][2]);
        layer += within as usize;
    }
    // the jittered top row, and none of the two rows beneath it (2.5 lower)
    assert!(layer > 0 && layer <= n_silica / 3, "{layer} of {n_silica}");
    for &i in &rest {
        assert_eq!(p.status[i], Status::Free as u8);
    }
    // the wall's mass: the first body's by default, the scene's when given
    let mass: f64 = silica.iter().map(|&i| p.mass[i]).sum();
    assert_eq!(sys.walls.upper_mass, mass);
    assert_eq!((sys.walls.upper_vz, sys.walls.tool_x, sys.walls.tool_vx), (0.0, 0.0, 0.0));
    s.upper.mass = Some(123.5);
    let mut heavy = body.clone();
    insert(&mut heavy, &s).unwrap();
    assert_eq!(heavy.walls.upper_mass, 123.5);
    // the scene's seed places the grains: the same seed the same bits, another seed elsewhere
    let mut again = body.clone();
    s.upper.mass = None;
    insert(&mut again, &s).unwrap();
    assert_eq!(again.particles.pos, sys.particles.pos);
    s.seed = 6;
    let mut other = body;
    insert(&mut other, &s).unwrap();
    assert_ne!(other.particles.pos[n_silica..], sys.particles.pos[n_silica..]);
}

/// A heavy upper wall (M_w = 1e4 on the tiny 12 × 12 body: the drag's rate falls from 0.05
/// to P̄·A/(M_w·v_cap) = 1.44e-3 per T) comes to rest on the grains within the default step
/// cap: the lowered drag still damps its bounce. (Before `approach_drag` such a wall would
/// creep at most at P̄·A/(0.05·M_w) ≈ 2.9e-6 R/T.)
#[test]
fn a_heavy_wall_comes_to_rest_on_the_grains() {
    use common::cli::{at, ssdem};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let tiny = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/tiny.json");
    ssdem(&["generate", "--config", tiny, "-o", &at(d, "g.h5")]);
    ssdem(&["sinter", &at(d, "g.h5"), "-o", &at(d, "s.h5"), "--quiet"]);
    let heavy = ["--set", "upper.mass=10000", "--quiet"];
    let m = ssdem(&[&["compact", &at(d, "s.h5"), "-o", &at(d, "c.h5")], &heavy[..]].concat());
    assert!(m.contains(", at rest: ") && m.contains("its drag 1.44e-3 per T"), "{m}");
    let c = ssdem::io::read(&d.join("c.h5")).unwrap();
    assert_eq!(c.sys.compact_calm, Some(3));
    assert!(c.sys.walls.upper_vz.abs() < c.scene.compact.rest_speed);
}
