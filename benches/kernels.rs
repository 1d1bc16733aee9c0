//! Criterion benches of the step loop's kernels, on a generated bonded FCC block of about
//! 10,000 spheres (`stages::bench::fcc_block`, made as the shared 8k scene was: about 5.1
//! joints per sphere, most joined pairs overlapping a little) on one thread: the joint law
//! (eq. 6) and the contact law (eq. 1-5) per call, on inputs the optimiser cannot see; the
//! joint and contact kernels over the whole block (contacts over its neighbour pairs as if
//! unbonded, most of them overlapping); the Verlet-list build, the integrator's passes (the
//! drift with the neighbour list's rebuild watch, as the engine runs it), and a whole step.
//! Run with `cargo bench --bench kernels`; `ssdem bench` gives the particle-steps/s figures.

use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use nalgebra::Vector3;
use ssdem::engine::forces::{self, TorqueSlot};
use ssdem::engine::sums::JointSums;
use ssdem::engine::Engine;
use ssdem::integrate;
use ssdem::neighbors::verlet::{Exclusions, VerletList};
use ssdem::physics::{contact, joint, Laws};
use ssdem::scene::Scene;
use ssdem::stages::bench;

fn laws() -> Laws {
    Laws {
        fy: f64::INFINITY,
        ..Laws::from_scene(&Scene::default())
    }
}

/// Runs `f` in a one-thread pool, built once (building a pool per iteration would be timed).
fn one_thread<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    static POOL: std::sync::OnceLock<rayon::ThreadPool> = std::sync::OnceLock::new();
    POOL.get_or_init(|| rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool"))
        .install(f)
}

fn laws_per_call(c: &mut Criterion) {
    // every input passes through black_box, so that nothing of the law is folded at compile
    // time; the orientations are turned (not the identity), so the anchors' rotations are
    // real work
    let unit = |q: [f64; 4]| {
        let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        q.map(|x| x / n)
    };
    let (qi, qj) = (unit([0.9, 0.1, -0.3, 0.2]), unit([0.7, -0.2, 0.4, 0.5]));
    let (ai, aj) = ([0.98, 0.05, -0.02], [-1.0, 0.01, 0.03]);
    let l0 = laws();
    let mut g = c.benchmark_group("law");
    g.throughput(Throughput::Elements(1));
    g.bench_function("joint (traction, shear, torques)", |b| {
        b.iter(|| {
            let l = black_box(l0);
            let geo = joint::JointGeometry {
                d: black_box(Vector3::new(1.99, 0.01, -0.02)),
                qi: black_box(&qi),
                qj: black_box(&qj),
                anchor_i: black_box(&ai),
                anchor_j: black_box(&aj),
                rest: black_box(1.98),
            };
            black_box(joint::evaluate(&l, &geo, true))
        })
    });
    g.bench_function("contact (repulsion, damping)", |b| {
        b.iter(|| {
            let l = black_box(l0);
            black_box(contact::force_on_i(
                &l,
                black_box(&Vector3::new(1.9, 0.1, 0.0)),
                black_box(1.0),
                black_box(1.0),
                black_box(&Vector3::new(-1e-3, 0.0, 0.0)),
                black_box(4.19),
                black_box(4.19),
            ))
        })
    });
    g.finish();
}

fn kernels(c: &mut Criterion) {
    let block = bench::fcc_block(10_000, 1);
    let (sys, drive) = bench::build(&block);
    let n = sys.particles.len();
    let l = laws();
    let mut g = c.benchmark_group("kernel (FCC block, 1 thread)");
    g.sample_size(20);
    // joints
    let mut joints = sys.joints.clone();
    let mut sums = JointSums::new(&joints.pairs, n);
    let mut newly = vec![0u8; joints.len()];
    let mut parts = sys.particles.clone();
    let pre = forces::PairConstants::new(&l, &parts, &joints.pairs);
    let n_joints = joints.len();
    g.throughput(Throughput::Elements(n_joints as u64));
    // the same pass with Coulomb friction (the lanes add the frictional contact of the
    // overlapping joined pairs); its own pair constants, made for its laws
    let lf = Laws { mu: 0.3, ..l };
    let pre_f = forces::PairConstants::new(&lf, &parts, &joints.pairs);
    let mut joints_pass = |b: &mut criterion::Bencher, lanes: bool, friction: bool| {
        let (l, pre) = if friction { (&lf, &pre_f) } else { (&l, &pre) };
        let pre = lanes.then_some(pre);
        b.iter(|| {
            one_thread(|| {
                // SAFETY: `sums` was built from these joints' pairs, which the pass leaves as
                // they are
                unsafe {
                    forces::joints_kernel(
                        l,
                        &mut parts,
                        &mut joints,
                        0,
                        sys.lx,
                        sys.ly,
                        &mut sums,
                        &mut newly,
                        lanes,
                        false,
                        pre,
                    )
                }
            })
        })
    };
    g.bench_function(format!("joints ({n_joints} joints)"), |b| joints_pass(b, true, false));
    g.bench_function(format!("joints, scalar path only ({n_joints} joints)"), |b| {
        joints_pass(b, false, false)
    });
    g.bench_function(format!("joints, friction on, μ 0.3 ({n_joints} joints)"), |b| {
        joints_pass(b, true, true)
    });

    // neighbour list
    let p = &sys.particles;
    let active = vec![true; n];
    let excl = Exclusions::new(p.status.clone(), &sys.joints.pairs);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function(format!("Verlet list build ({n} spheres, skin 0.3)"), |b| {
        // the list is returned, so that its deallocation falls outside the timing
        b.iter_batched(
            || VerletList::new(0.3),
            |mut nl| {
                one_thread(|| nl.build(&p.pos, &p.radius, &active, &excl, &sys.joints.pairs, sys.lx, sys.ly));
                nl
            },
            BatchSize::LargeInput,
        )
    });
    // contacts: the block's joints would exclude most close pairs, so the list is built as if
    // unbonded (all neighbour pairs within the skin are candidates); most of them overlap, so
    // the law, not only the reach test, is timed
    let unbonded = Exclusions::new(p.status.clone(), &[]);
    let mut nl = VerletList::new(0.3);
    nl.build(&p.pos, &p.radius, &active, &unbonded, &[], sys.lx, sys.ly);
    assert!(nl.pairs.len() > n, "the contact bench needs candidate pairs");
    let touching = nl
        .pairs
        .iter()
        .filter(|&&[i, j]| {
            let (i, j) = (i as usize, j as usize);
            ssdem::math::separation(&p.pos[i], &p.pos[j], sys.lx, sys.ly).norm() < p.radius[i] + p.radius[j]
        })
        .count();
    assert!(
        2 * touching > nl.pairs.len(),
        "most candidates must overlap: {touching} of {}",
        nl.pairs.len()
    );
    let mut cs = vec![[0.0; 3]; nl.pairs.len()];
    let mut ts: Vec<TorqueSlot> = vec![[0.0; 4]; nl.pairs.len()];
    g.throughput(Throughput::Elements(nl.pairs.len().max(1) as u64));
    g.bench_function(
        format!("contacts ({} candidate pairs, {touching} overlapping)", nl.pairs.len()),
        |b| {
            b.iter(|| {
                one_thread(|| {
                    forces::contacts_kernel(
                        forces::Candidates {
                            laws: &l,
                            p,
                            pairs: &nl.pairs,
                            lx: sys.lx,
                            ly: sys.ly,
                            prefetch: false,
                        },
                        &mut cs,
                        &mut ts,
                    )
                })
            })
        },
    );
    // the integrator, on spinning spheres (the drift turns every orientation)
    let mut moving = sys.particles.clone();
    for (k, w) in moving.omega.iter_mut().enumerate() {
        *w = [1e-3 * ((k % 7) as f64 - 3.0), 2e-3, -1e-3];
    }
    let mut walls = sys.walls.clone();
    let removable = vec![false; n];
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function(format!("half kick ({n} spheres)"), |b| {
        b.iter(|| one_thread(|| integrate::half_kick(&mut moving, &walls, 0.1, true)))
    });
    // with the neighbour list's rebuild watch, as the engine drifts
    let mut watched = VerletList::new(0.3);
    watched.build(&moving.pos, &moving.radius, &active, &excl, &sys.joints.pairs, sys.lx, sys.ly);
    g.bench_function(format!("half kick and drift ({n} spheres, turning, watched)"), |b| {
        b.iter(|| {
            one_thread(|| {
                let watch = watched.watch(n);
                assert!(watch.is_some(), "the list watches");
                integrate::kick_drift(&mut moving, &mut walls, 0.1, sys.lx, sys.ly, &removable, true, watch)
            })
        })
    });
    // a whole step
    let mut e = Engine::new(sys.clone(), l, 0.1, 0.3, drive, u64::MAX);
    e.prime();
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function(format!("step ({n} spheres)"), |b| b.iter(|| one_thread(|| e.step())));
    g.finish();
}

criterion_group!(benches, laws_per_call, kernels);
criterion_main!(benches);
