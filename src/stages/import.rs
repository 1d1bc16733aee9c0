//! `import lammps DATA -o OUT.h5`: a LAMMPS data file (atom_style sphere or bpm/sphere, with
//! a Bonds section for bpm/sphere; see [`crate::io::lammps`]) as an ssdem snapshot, and
//! `export lammps` for the way back.
//!
//! Atom types follow the shared benchmark's convention, extended by the abrasive:
//! 1 free silica, 2 tool (driven along +x), 3 silica of the rigid layer under the upper wall,
//! 4 abrasive (one grain per molecule-ID, numbered in their order; bpm/sphere only). Radius = diameter / 2, mass = density ·
//! π d³ / 6, velocities and angular velocities as given; x and y are taken from xlo, ylo and
//! wrapped into the box (image flags are not needed for that), z is kept as it is. Bonds become
//! joints (silica–silica: silica joints; abrasive–abrasive: abrasive joints) stress-free at
//! the imported geometry, as LAMMPS's bpm styles make them, with the spheres' orientations
//! at identity.
//!
//! The snapshot is a `sinter` output (a bonded first body, ready to `compact`) when it holds
//! silica alone, and a `compact` output (ready to `abrade` or `bench`) when it has a tool and
//! a layer: the upper wall then sits at the top of the layer, with the mass of the first body
//! (every silica sphere, the layer's included: MODEL.md's choice, as `compact` gives it) unless
//! `upper.mass` is set. The scene is the defaults with `domain.lx` and `domain.ly` taken
//! from the box (and `abrasive.grains` from the grains, if any; without grains, the default's
//! plates per area on this box, at least one), plus `--config`/`--set`, which may not
//! contradict them.

use super::{check_output, Common};
use crate::error::{anyhow, bail, Result};
use crate::io::lammps::{self, AtomStyle, LammpsAtom, LammpsBond, LammpsData};
use crate::io::{self, Provenance, Snapshot};
use crate::math::{separation, wrap};
use crate::model::{joints, Species, Status, System};
use crate::physics::joint;
use std::path::Path;

/// Atom type of a free silica sphere.
pub const TYPE_SILICA: u32 = 1;
/// Atom type of a tool sphere.
pub const TYPE_TOOL: u32 = 2;
/// Atom type of a silica sphere of the rigid layer.
pub const TYPE_LAYER: u32 = 3;
/// Atom type of an abrasive sphere.
pub const TYPE_ABRASIVE: u32 = 4;

/// The system a data file describes, and the stage it stands for ("generate" for a body with no
/// joint, "sinter" or "compact").
pub fn system_from(d: &LammpsData, upper_mass: Option<f64>) -> Result<(System, &'static str)> {
    let lx = d.hi[0] - d.lo[0];
    let ly = d.hi[1] - d.lo[1];
    let mut sys = System {
        lx,
        ly,
        ..Default::default()
    };
    let mut index = std::collections::HashMap::with_capacity(d.atoms.len());
    // grains numbered 0.. in the order of their molecule-IDs
    let molecules: std::collections::BTreeSet<u64> = d.atoms.iter().filter(|a| a.kind == TYPE_ABRASIVE).map(|a| a.molecule).collect();
    let grain_of = |m: u64| molecules.iter().position(|&x| x == m).expect("listed") as i64;
    for a in &d.atoms {
        let (species, status, grain) = match a.kind {
            TYPE_SILICA => (Species::Silica, Status::Free, -1),
            TYPE_TOOL => (Species::Tool, Status::Free, -1),
            TYPE_LAYER => (Species::Silica, Status::Layer, -1),
            TYPE_ABRASIVE if d.style == AtomStyle::BpmSphere => (Species::Abrasive, Status::Free, grain_of(a.molecule)),
            TYPE_ABRASIVE => bail!(
                "atom {}: type 4 (abrasive) needs atom_style bpm/sphere, whose molecule-ID names the grain",
                a.id
            ),
            t => bail!(
                "atom {}: atom type {t}: expected 1 (silica), 2 (tool), 3 (silica layer) or 4 (abrasive)",
                a.id
            ),
        };
        // LAMMPS remaps a periodic coordinate outside the box; one further than a box
        // length is a damaged file (1e300 would wrap to a meaningless place), and z is open
        let shortest = lx.min(ly);
        for (c, name, (lo, hi)) in [
            (0, "x", (d.lo[0] - lx, d.hi[0] + lx)),
            (1, "y", (d.lo[1] - ly, d.hi[1] + ly)),
            (2, "z", (d.lo[2], d.hi[2])),
        ] {
            if !(a.pos[c] >= lo && a.pos[c] <= hi) {
                bail!(
                    "atom {}: {name} = {:?}: expected a coordinate in [{lo}, {hi}] (the box{})",
                    a.id,
                    a.pos[c],
                    if c == 2 { ", z open" } else { " and one length either side" }
                );
            }
        }
        if a.diameter * 3.0 > shortest {
            bail!(
                "atom {}: diameter = {:?}: expected at most a third of the box's shorter side ({shortest}), as a scene's domain.lx and domain.ly need",
                a.id,
                a.diameter
            );
        }
        // image flags only count box crossings: the position itself is the periodic one
        let mut x = [a.pos[0] - d.lo[0], a.pos[1] - d.lo[1], a.pos[2]];
        wrap(&mut x[0], lx);
        wrap(&mut x[1], ly);
        let k = sys.particles.push(x, 0.5 * a.diameter, species, grain);
        let p = &mut sys.particles;
        p.mass[k] = a.mass();
        p.status[k] = status as u8;
        p.vel[k] = a.vel;
        p.omega[k] = a.omega;
        index.insert(a.id, k);
    }
    for b in &d.bonds {
        let (i, j) = (index[&b.i], index[&b.j]);
        let p = &sys.particles;
        let kind = match (p.species[i], p.species[j]) {
            (s, t) if s == Species::Silica as u8 && t == Species::Silica as u8 => joints::SILICA,
            (s, t) if s == Species::Abrasive as u8 && t == Species::Abrasive as u8 => joints::ABRASIVE,
            _ => bail!(
                "bond {}: joins atoms {} and {} of different bodies (expected silica–silica or abrasive–abrasive)",
                b.id,
                b.i,
                b.j
            ),
        };
        let dv = separation(&p.pos[i], &p.pos[j], lx, ly);
        let dist = dv.norm();
        if dist <= 0.0 || dist.is_nan() {
            bail!("bond {}: atoms {} and {} coincide", b.id, b.i, b.j);
        }
        let (ai, aj) = joint::anchors(&(dv / dist), p.radius[i], p.radius[j], &p.quat[i], &p.quat[j]);
        sys.joints.push(i, j, kind, ai, aj, dist);
    }
    let p = &sys.particles;
    let has_tool = p.species.contains(&(Species::Tool as u8));
    let has_layer = p.status.contains(&(Status::Layer as u8));
    let stage = match (has_tool, has_layer) {
        (true, true) => {
            let layer = (0..p.len()).filter(|&i| p.status[i] == Status::Layer as u8);
            sys.walls.upper_z = layer.clone().map(|i| p.pos[i][2] + p.radius[i]).fold(f64::NEG_INFINITY, f64::max);
            // MODEL.md's choice, as compact makes it: the first body's mass, layer included
            let body = (0..p.len()).filter(|&i| p.species[i] == Species::Silica as u8);
            sys.walls.upper_mass = upper_mass.unwrap_or_else(|| body.map(|i| p.mass[i]).sum());
            "compact"
        }
        // a body with no joint is a loose sample, as generate leaves it: sinter it next
        (false, false) if !sys.joints.kind.contains(&joints::SILICA) => "generate",
        (false, false) => "sinter",
        _ => bail!(
            "a tool (type 2) and a layer (type 3) go together: found only the {}",
            if has_tool { "tool" } else { "layer" }
        ),
    };
    Ok((sys, stage))
}

/// The data file of a system: intact joints as bonds (type 1 silica, 2 abrasive), removed
/// spheres left out, atom_style bpm/sphere (molecule-ID = grain + 1 for abrasive spheres).
/// Positions, radii and velocities go through exactly; a mass comes back within an ulp or two,
/// LAMMPS storing density (6 M / π d³) rather than mass.
pub fn data_from(sys: &System, title: &str) -> LammpsData {
    let p = &sys.particles;
    let mut id = vec![0u64; p.len()];
    let mut atoms = Vec::new();
    let (mut zlo, mut zhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..p.len() {
        if p.status[i] == Status::Removed as u8 {
            continue;
        }
        id[i] = atoms.len() as u64 + 1;
        let kind = match (p.species[i], p.status[i]) {
            (s, _) if s == Species::Tool as u8 => TYPE_TOOL,
            (s, _) if s == Species::Abrasive as u8 => TYPE_ABRASIVE,
            (_, st) if st == Status::Layer as u8 => TYPE_LAYER,
            _ => TYPE_SILICA,
        };
        let d = 2.0 * p.radius[i];
        zlo = zlo.min(p.pos[i][2] - p.radius[i]);
        zhi = zhi.max(p.pos[i][2] + p.radius[i]);
        atoms.push(LammpsAtom {
            id: id[i],
            kind,
            molecule: if kind == TYPE_ABRASIVE { p.grain[i] as u64 + 1 } else { 0 },
            diameter: d,
            density: lammps::density_for_mass(d, p.mass[i]),
            pos: p.pos[i],
            image: [0; 3],
            vel: p.vel[i],
            omega: p.omega[i],
        });
    }
    if atoms.is_empty() {
        (zlo, zhi) = (0.0, 1.0);
    }
    let j = &sys.joints;
    let bonds = (0..j.len())
        .filter(|&b| j.broken[b] == 0 && id[j.pairs[b][0] as usize] > 0 && id[j.pairs[b][1] as usize] > 0)
        .enumerate()
        .map(|(k, b)| LammpsBond {
            id: k as u64 + 1,
            kind: if j.kind[b] == joints::ABRASIVE { 2 } else { 1 },
            i: id[j.pairs[b][0] as usize],
            j: id[j.pairs[b][1] as usize],
        })
        .collect();
    LammpsData {
        title: title.to_string(),
        style: AtomStyle::BpmSphere,
        lo: [0.0, 0.0, zlo.min(0.0)],
        hi: [sys.lx, sys.ly, zhi + 1.0],
        atom_types: 4,
        bond_types: 2,
        atoms,
        bonds,
    }
}

/// The document that the configs and sets make of `base`, unchecked; None where one of them
/// fails ([`crate::scene::resolve`] then says why).
fn asked(base: &serde_json::Value, configs: &[&Path], sets: &[String]) -> Option<serde_json::Value> {
    let mut doc = base.clone();
    for p in configs {
        crate::scene::merge::merge_patch(&mut doc, &crate::scene::merge::read_doc(p).ok()?);
    }
    for s in sets {
        crate::scene::merge::apply_set(&mut doc, s).ok()?;
    }
    Some(doc)
}

/// `ssdem import lammps DATA -o OUT.h5 [--config FILE] [--set KEY=VALUE]`.
pub fn lammps(data: &Path, out: &Path, c: &Common) -> Result<()> {
    let _lock = check_output(out, Some(data), c)?;
    let d = lammps::read(data)?;
    let fp = data.display();
    // a body to abrade: without silica every later stage has nothing to work on (and a file
    // that is no LAMMPS data file at all parses as a title line and nothing else)
    if !d.atoms.iter().any(|a| a.kind == TYPE_SILICA || a.kind == TYPE_LAYER) {
        bail!(
            "{fp}: no silica: expected atoms of type {TYPE_SILICA} (silica) or {TYPE_LAYER} (its wall layer), found {} atoms{}",
            d.atoms.len(),
            if d.atoms.is_empty() {
                " (is it a LAMMPS data file? expected a title line, a header with \"N atoms\" and an Atoms section)"
            } else {
                ""
            }
        );
    }
    let configs: Vec<&Path> = c.config.iter().map(|p| p.as_path()).collect();
    // the box and the grains come from the file: the scene starts from them, and a config or
    // --set that says otherwise is refused (the snapshot's box must be its spheres' box)
    let (lx, ly) = (d.hi[0] - d.lo[0], d.hi[1] - d.lo[1]);
    let grains: std::collections::BTreeSet<u64> = d.atoms.iter().filter(|a| a.kind == TYPE_ABRASIVE).map(|a| a.molecule).collect();
    let mut base = crate::scene::Scene::default().to_value();
    base["domain"]["lx"] = serde_json::json!(lx);
    base["domain"]["ly"] = serde_json::json!(ly);
    if !grains.is_empty() {
        base["abrasive"]["grains"] = serde_json::json!(grains.len());
    } else {
        // no grains yet (silica alone, for compact to insert them): the default's plates per
        // area (Table 1's DiscreteBig, 6 per 32 × 32) on this box, so that they fit it
        let def = crate::scene::Scene::default();
        let per_area = def.abrasive.grains as f64 / (def.domain.lx * def.domain.ly);
        base["abrasive"]["grains"] = serde_json::json!(((per_area * lx * ly).round() as u64).max(1));
    }
    let (mut sys, stage) = system_from(&d, None).map_err(|e| anyhow!("{fp}: {e}"))?;
    // checked before the scene is validated, whose complaint would not name the cause
    if let Some(doc) = asked(&base, &configs, &c.set) {
        let mut conflicts = Vec::new();
        for (key, want, from) in [("lx", lx, "xhi − xlo"), ("ly", ly, "yhi − ylo")] {
            let got = &doc["domain"][key];
            if got.as_f64() != Some(want) {
                conflicts.push(format!("domain.{key} = {got}: expected {want:?}, the box of the file ({from})"));
            }
        }
        let got = &doc["abrasive"]["grains"];
        if !grains.is_empty() && got.as_u64() != Some(grains.len() as u64) {
            conflicts.push(format!(
                "abrasive.grains = {got}: expected {}, the grains of the file (molecule-IDs of type-4 atoms)",
                grains.len()
            ));
        }
        if !conflicts.is_empty() {
            bail!(
                "{fp}: --set or --config contradicts the data file: {}; import takes these from the file, leave them out",
                conflicts.join("; ")
            );
        }
    }
    let scene = crate::scene::resolve(Some(base), &configs, &c.set)
        .map_err(|e| anyhow!("{fp}: the scene for this sample ({e}); adjust it with --set or --config"))?;
    if configs.is_empty() {
        // a data file carries spheres and bonds, not the physics: say what the snapshot takes
        let kept = super::beside(data, "scene.json");
        let hint = match kept.exists() {
            true => format!("{} lies beside it (export lammps wrote it): give it with --config", kept.display()),
            false => "export lammps writes the scene it came from beside its output (NAME.scene.json): give that with --config".into(),
        };
        crate::say!(
            "warning: import: {fp} holds no scene, so the physics is ssdem's defaults with the file's box and grains{}: abrade.pressure = {:e}, abrade.velocity = {:e}, joint.yield_force = {:e}, and so on; {hint}",
            if c.set.is_empty() { "" } else { " and --set" },
            scene.abrade.pressure,
            scene.abrade.velocity,
            scene.joint.yield_force
        );
    }
    if let (Some(m), true) = (scene.upper.mass, sys.walls.has_upper()) {
        sys.walls.upper_mass = m;
    }
    let n = sys.particles.len();
    let nj = sys.joints.len();
    io::write(
        out,
        &Snapshot {
            sys,
            scene,
            provenance: Provenance {
                stage: stage.to_string(),
                parent: data.display().to_string(),
                parent_sha256: io::atomic::sha256_file(data)?,
                command: c.command.clone(),
                version: crate::VERSION.to_string(),
                pipeline_key: c.pipeline_key.clone(),
                ..Default::default()
            },
            analysis: None,
        },
    )?;
    crate::say!(
        "import: {n} spheres, {nj} joints from {fp} ({} atom style {}); a {stage} snapshot -> {}",
        d.title,
        d.style.name(),
        out.display()
    );
    Ok(())
}

/// `ssdem export lammps IN.h5 -o OUT.data`, and the snapshot's scene beside it as
/// `OUT.scene.json`, which LAMMPS data cannot hold: `import lammps OUT.data --config
/// OUT.scene.json` gives the snapshot back with its physics.
pub fn export(input: &Path, out: &Path, c: &Common) -> Result<()> {
    let _lock = check_output(out, Some(input), c)?;
    let scene_out = super::beside(out, "scene.json");
    let _scene_lock = check_output(&scene_out, Some(input), c)?;
    let snap = io::read(input)?;
    let title = format!(
        "ssdem {} {} snapshot {} at step {}",
        crate::VERSION,
        snap.provenance.stage,
        input.display(),
        snap.sys.step
    );
    let d = data_from(&snap.sys, &title);
    io::atomic::write_atomically(out, |tmp| {
        std::fs::write(tmp, lammps::write(&d)).map_err(|e| anyhow!("{}: cannot write: {e}", out.display()))
    })?;
    let scene = serde_json::to_string_pretty(&snap.scene.to_value())? + "\n";
    io::atomic::write_atomically(&scene_out, |tmp| {
        std::fs::write(tmp, scene).map_err(|e| anyhow!("{}: cannot write: {e}", scene_out.display()))
    })?;
    c.say(format!(
        "export: {} atoms, {} bonds -> {} (and its scene -> {})",
        d.atoms.len(),
        d.bonds.len(),
        out.display(),
        scene_out.display()
    ));
    Ok(())
}
