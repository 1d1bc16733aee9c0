//! The upper wall of §2.2: one vertical degree of freedom of mass M_w, pushed down by P̄·A,
//! carrying the rigid top layer of the first body; against analytic results for a constant
//! force, a static balance on a contact, a viscous drag's terminal speed and the speed cap.

mod common;

use common::{laws, system};
use ssdem::engine::{Drive, Engine, Scheme};
use ssdem::model::{Species, Status, System};

const MASS: f64 = 2.0;

/// A 10 × 10 box whose upper wall carries `layer` spheres of radius 1 at height 20, with a
/// tool sphere below them when `tool`; returns the system and the layer's indices.
fn walled(layer: usize, tool: bool) -> (System, Vec<usize>) {
    let mut sys = system(10.0);
    if tool {
        sys.particles.push([5.0, 5.0, 1.0], 1.0, Species::Tool, -1);
    }
    let ids: Vec<usize> = (0..layer)
        .map(|k| {
            let at = [5.0 + 2.5 * k as f64, 5.0, if tool { 3.5 } else { 20.0 }];
            let i = sys.particles.push(at, 1.0, Species::Silica, -1);
            sys.particles.status[i] = Status::Layer as u8;
            i
        })
        .collect();
    sys.walls.upper_mass = MASS;
    sys.walls.upper_z = sys.particles.pos[ids[0]][2] + 1.0;
    (sys, ids)
}

fn engine(sys: System, drive: Drive, dt: f64, scheme: Scheme) -> Engine {
    let mut e = Engine::new(sys, laws(0.3), dt, 0.3, drive, 1 << 40);
    e.scheme = scheme;
    e.prime();
    e
}

#[test]
fn a_free_wall_falls_under_pressure_as_a_constant_force_predicts() {
    let force = 0.1;
    let (dt, n) = (0.05, 1000);
    for scheme in [Scheme::Verlet, Scheme::Euler] {
        let (sys, ids) = walled(3, false);
        let drive = Drive {
            pressure: force / (sys.lx * sys.ly),
            ..Default::default()
        };
        let start: Vec<[f64; 3]> = ids.iter().map(|&i| sys.particles.pos[i]).collect();
        let z0 = sys.walls.upper_z;
        let mut e = engine(sys, drive, dt, scheme);
        for _ in 0..n {
            e.step();
        }
        let accel = force / MASS;
        let t = n as f64 * dt;
        // velocity Verlet is exact for a constant force; symplectic Euler drifts with the
        // kicked velocity, so its fall is a·dt²·n(n+1)/2
        let fall = match scheme {
            Scheme::Verlet => 0.5 * accel * t * t,
            Scheme::Euler => 0.5 * accel * dt * dt * (n * (n + 1)) as f64,
        };
        let w = &e.sys.walls;
        assert!((w.upper_vz + accel * t).abs() < 1e-12, "{scheme:?}: v {}", w.upper_vz);
        assert!(
            (z0 - w.upper_z - fall).abs() < 1e-9 * fall,
            "{scheme:?}: fell {} for {fall}",
            z0 - w.upper_z
        );
        // the layer moves with the wall, rigidly, straight down, without spin
        let p = &e.sys.particles;
        for (k, &i) in ids.iter().enumerate() {
            assert_eq!(&p.pos[i][..2], &start[k][..2]);
            assert!((start[k][2] - p.pos[i][2] - fall).abs() < 1e-9 * fall, "{scheme:?}: sphere {i}");
            assert_eq!(p.vel[i], [0.0, 0.0, w.upper_vz]);
            assert_eq!(p.omega[i], [0.0; 3]);
        }
    }
}

#[test]
fn the_wall_comes_to_rest_where_its_layer_balances_the_pressure() {
    // a layer sphere over a tool sphere, 0.5 apart: the wall falls, hits, rings down and
    // rests at the overlap δ = P̄·A / K of eq. 1
    for force in [1e-3, 1e-2] {
        let (sys, ids) = walled(1, true);
        let drive = Drive {
            pressure: force / (sys.lx * sys.ly),
            ..Default::default()
        };
        let mut e = engine(sys, drive, 0.05, Scheme::Verlet);
        let mut touched = false;
        for _ in 0..40_000 {
            e.step();
            touched |= e.layer_force_z > 0.0;
        }
        assert!(touched);
        let p = &e.sys.particles;
        let overlap = 2.0 - (p.pos[ids[0]][2] - p.pos[0][2]);
        let k = laws(0.3).k;
        assert!((overlap - force / k).abs() < 1e-9 * force, "overlap {overlap} for {}", force / k);
        assert!(
            (e.layer_force_z - force).abs() < 1e-9 * force,
            "{} against {force}",
            e.layer_force_z
        );
        assert!(e.sys.walls.upper_vz.abs() < 1e-12, "{}", e.sys.walls.upper_vz);
        // the wall keeps its offset to its layer
        assert!((e.sys.walls.upper_z - p.pos[ids[0]][2] - 1.0).abs() < 1e-12);
    }
}

#[test]
fn a_dragged_wall_reaches_the_terminal_speed_and_a_capped_one_never_passes_its_cap() {
    let force = 0.1;
    // compaction's drag c: M_w·dv/dt = −F − c·M_w·v, terminal speed F / (c·M_w)
    let (sys, _) = walled(2, false);
    let area = sys.lx * sys.ly;
    let c = 0.02;
    let drive = Drive {
        pressure: force / area,
        wall_drag: c,
        ..Default::default()
    };
    let mut e = engine(sys, drive, 0.05, Scheme::Verlet);
    let terminal = force / (c * MASS);
    let mut last = 0.0;
    for _ in 0..40_000 {
        e.step();
        let v = e.sys.walls.upper_vz;
        assert!(
            v <= last && -v <= terminal * (1.0 + 1e-12),
            "the speed grows monotonically to the terminal one: {v}"
        );
        last = v;
    }
    assert!((last + terminal).abs() < 1e-9 * terminal, "{last} against {}", -terminal);
    // compaction's approach cap: the speed rises at F / M_w until the cap, then stays there
    let (sys, _) = walled(2, false);
    let cap = 0.01;
    let drive = Drive {
        pressure: force / area,
        max_wall_speed: cap,
        ..Default::default()
    };
    let dt = 0.05;
    let mut e = engine(sys, drive, dt, Scheme::Verlet);
    for n in 1..=1000 {
        e.step();
        let v = -e.sys.walls.upper_vz;
        let free = force / MASS * n as f64 * dt;
        assert!(v <= cap, "step {n}: {v}");
        assert!((v - free.min(cap)).abs() < 1e-12, "step {n}: {v} against {}", free.min(cap));
    }
}
