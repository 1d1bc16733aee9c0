//! Reading a snapshot ([`read`]): one function per group of the layout, each checking what it
//! reads, so that a damaged or foreign file is refused with the file, the dataset and what
//! was expected named, before any stage uses it.

use super::milestones::read_milestones;
use super::{AnalysisData, Provenance, Snapshot, FORMAT_VERSION, STATE_STAGES};
use crate::error::{anyhow, bail, Result};
use crate::io::h5util::Reader;
use crate::model::{joints, BreakEvents, Frames, Joints, Particles, SeriesRow, Species, Status, System, Walls};
use crate::scene::Scene;
use std::path::Path;

/// Reads and checks a snapshot; errors name the file and the dataset.
pub fn read(path: &Path) -> Result<Snapshot> {
    let r = Reader::open(path)?;
    let (bare, step, time) = read_header(&r)?;
    let particles = read_particles(&r)?;
    let joints = read_joints(&r, &particles, bare, step)?;
    let walls = read_walls(&r)?;
    let events = read_events(&r, &joints, &particles, step)?;
    let series = read_series(&r)?;
    let (frames, last) = read_frames(&r, particles.len())?;
    let milestones = read_milestones(&r, particles.len())?;
    check_history(&r.path, step, &series, &frames, &milestones)?;
    let scene = read_scene(&r, &particles, last)?;
    let provenance = read_provenance(&r)?;
    let analysis = read_analysis(&r)?;
    check_state_stage(&r.path, &provenance)?;
    let (abrade_start, abrade_start_detached) = read_abrade_start(&r, bare, &provenance, (step, time), &series)?;
    let compact_calm = read_compact_calm(&r)?;
    let sys = System {
        step,
        time,
        abrade_start,
        abrade_start_detached,
        compact_calm,
        lx: last[0],
        ly: last[1],
        particles,
        joints,
        walls,
        events,
        series,
        frames,
        milestones,
    };
    Ok(Snapshot {
        sys,
        scene,
        provenance,
        analysis,
    })
}

/// The file's format, checked to be format [`FORMAT_VERSION`]: `bare` for a file written to
/// FORMAT.md's layout alone, without the names ssdem adds (read with defaults for what it
/// lacks); and the state's step and time.
fn read_header(r: &Reader) -> Result<(bool, i64, f64)> {
    let fp = &r.path;
    if !r.has("/ssdem") {
        bail!("{fp}: not an ssdem snapshot (no /ssdem group)");
    }
    // a file written to FORMAT.md's layout alone (a collaborator's converter, say) has no
    // format_version, nor the other names ssdem adds; it reads as format 1, with defaults for
    // what it lacks: rest lengths R_i + R_j (MODEL.md's joint law), abrasion not started
    // (for a state before abrasion only). A file with format_version is ssdem's own, and
    // must hold every name ssdem writes.
    let bare = !r.has_attr("/ssdem", "format_version");
    let version: i64 = if !bare {
        r.attr("/ssdem", "format_version")?
    } else if r.has("/ssdem/state") {
        FORMAT_VERSION
    } else {
        bail!("{fp}: not an ssdem snapshot of a known format (no /ssdem@format_version and no /ssdem/state)");
    };
    if version != FORMAT_VERSION {
        bail!("{fp}: /ssdem format_version {version} is not supported (this ssdem reads {FORMAT_VERSION})");
    }
    let step: i64 = r.attr("/ssdem/state", "step")?;
    let time: f64 = r.attr("/ssdem/state", "time")?;
    if step < 0 {
        bail!("{fp}: /ssdem/state: attribute step: expected a step ≥ 0, found {step}");
    }
    if !(time.is_finite() && time >= 0.0) {
        bail!("{fp}: /ssdem/state: attribute time: expected a finite time ≥ 0, found {time}");
    }
    Ok((bare, step, time))
}

/// `/ssdem/state` and `/particles/all`'s constant columns: the particle set, checked (finite
/// rows, unit quaternions, known codes, grains on abrasive spheres only, radii and masses > 0).
fn read_particles(r: &Reader) -> Result<Particles> {
    let fp = &r.path;
    let pos = r.rows::<f64, 3>("/ssdem/state/position", None)?;
    let n = Some(pos.len());
    let species: Vec<i32> = r.vec("/particles/all/species", n)?;
    if let Some(k) = species.iter().position(|s| !(0..=2).contains(s)) {
        bail!(
            "{fp}: dataset /particles/all/species: particle {k}: expected a code 0, 1 or 2, found {}",
            species[k]
        );
    }
    let particles = Particles {
        vel: r.rows("/ssdem/state/velocity", n)?,
        quat: r.rows("/ssdem/state/orientation", n)?,
        omega: r.rows("/ssdem/state/angular_velocity", n)?,
        force: r.rows("/ssdem/state/force", n)?,
        torque: r.rows("/ssdem/state/torque", n)?,
        radius: r.vec("/particles/all/radius", n)?,
        mass: r.vec("/particles/all/mass", n)?,
        species: species.into_iter().map(|s| s as u8).collect(),
        status: r.vec("/ssdem/state/status", n)?,
        grain: r.vec("/ssdem/state/grain", n)?,
        pos,
    };
    for (name, rows) in [
        ("position", &particles.pos),
        ("velocity", &particles.vel),
        ("angular_velocity", &particles.omega),
        ("force", &particles.force),
        ("torque", &particles.torque),
    ] {
        if let Some(k) = rows.iter().position(|r| r.iter().any(|x| !x.is_finite())) {
            bail!("{fp}: dataset /ssdem/state/{name}: non-finite value at particle {k}");
        }
    }
    // orientations are unit quaternions, normalised at every turn: a norm off by more than
    // rounding is a damaged file
    if let Some(k) = particles.quat.iter().position(|q| {
        let n2: f64 = q.iter().map(|x| x * x).sum();
        !n2.is_finite() || (n2 - 1.0).abs() >= 1e-9
    }) {
        bail!(
            "{fp}: dataset /ssdem/state/orientation: particle {k}: expected a finite unit quaternion, found {:?}",
            particles.quat[k]
        );
    }
    if let Some(k) = Status::first_invalid(&particles.status) {
        bail!(
            "{fp}: dataset /ssdem/state/status: particle {k}: expected a code 0, 1 or 2, found {}",
            particles.status[k]
        );
    }
    // an abrasive sphere belongs to a grain; a silica or tool sphere to none
    if let Some(k) = (0..particles.len())
        .find(|&k| (particles.species[k] == Species::Abrasive as u8) != (particles.grain[k] >= 0) || particles.grain[k] < -1)
    {
        let (what, expected) = match particles.species[k] == Species::Abrasive as u8 {
            true => ("an abrasive sphere (species 1)", "a grain id ≥ 0"),
            false => ("a sphere of species 0 or 2", "−1 (no grain)"),
        };
        bail!(
            "{fp}: dataset /ssdem/state/grain: particle {k}, {what}: expected {expected}, found {}",
            particles.grain[k]
        );
    }
    if particles.radius.iter().any(|&x| !(x > 0.0 && x.is_finite())) || particles.mass.iter().any(|&x| !(x > 0.0 && x.is_finite())) {
        bail!("{fp}: /particles/all/radius and mass: expected finite values > 0");
    }
    Ok(particles)
}

/// `/ssdem/joints`, checked: pairs i < j of known particles, one joint per pair, and
/// [`check_joints`]. A bare file without rest lengths gets R_i + R_j (MODEL.md's joint law).
fn read_joints(r: &Reader, particles: &Particles, bare: bool, step: i64) -> Result<Joints> {
    let fp = &r.path;
    let pairs = r.rows::<u64, 2>("/ssdem/joints/pairs", None)?;
    let nb = Some(pairs.len());
    let np = particles.len() as u64;
    if let Some(k) = pairs.iter().position(|p| p[0] >= np || p[1] >= np || p[0] >= p[1]) {
        bail!("{fp}: dataset /ssdem/joints/pairs: row {k} is not a pair i < j of particle indices below {np}");
    }
    // one joint per pair: a second would bond the two spheres twice
    let mut sorted: Vec<(u64, u64, usize)> = pairs.iter().enumerate().map(|(k, p)| (p[0], p[1], k)).collect();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| (w[0].0, w[0].1) == (w[1].0, w[1].1)) {
        let (a, b) = (w[0].2.min(w[1].2), w[0].2.max(w[1].2));
        bail!(
            "{fp}: dataset /ssdem/joints/pairs: rows {a} and {b} both join particles {} and {}; expected one joint per pair",
            w[0].0,
            w[0].1
        );
    }
    drop(sorted);
    let joints = Joints {
        pairs: pairs.iter().map(|p| [p[0] as u32, p[1] as u32]).collect(),
        kind: r.vec("/ssdem/joints/kind", nb)?,
        broken: r.vec("/ssdem/joints/broken", nb)?,
        broken_step: r.vec("/ssdem/joints/broken_step", nb)?,
        anchor_i: r.rows("/ssdem/joints/anchor_i", nb)?,
        anchor_j: r.rows("/ssdem/joints/anchor_j", nb)?,
        rest_length: if !bare || r.has("/ssdem/joints/rest_length") {
            r.vec("/ssdem/joints/rest_length", nb)?
        } else {
            pairs
                .iter()
                .map(|p| particles.radius[p[0] as usize] + particles.radius[p[1] as usize])
                .collect()
        },
    };
    check_joints(fp, &joints, step)?;
    Ok(joints)
}

/// `/ssdem/walls`, checked: finite positions and velocities, a mass ≥ 0.
fn read_walls(r: &Reader) -> Result<Walls> {
    let fp = &r.path;
    let walls = Walls {
        upper_z: r.attr("/ssdem/walls", "upper_z")?,
        upper_vz: r.attr("/ssdem/walls", "upper_vz")?,
        upper_mass: r.attr("/ssdem/walls", "upper_mass")?,
        tool_x: r.attr("/ssdem/walls", "tool_x")?,
        tool_vx: r.attr("/ssdem/walls", "tool_vx")?,
    };
    for (name, x) in [
        ("upper_z", walls.upper_z),
        ("upper_vz", walls.upper_vz),
        ("tool_x", walls.tool_x),
        ("tool_vx", walls.tool_vx),
    ] {
        if !x.is_finite() {
            bail!("{fp}: group /ssdem/walls: attribute {name}: expected a finite value, found {x}");
        }
    }
    // 0 until the compaction gives the wall its mass
    if !(walls.upper_mass >= 0.0 && walls.upper_mass.is_finite()) {
        bail!(
            "{fp}: group /ssdem/walls: attribute upper_mass: expected a finite mass ≥ 0, found {}",
            walls.upper_mass
        );
    }
    Ok(walls)
}

/// `/ssdem/events/joint_breaks`, checked against the joint table, the particle set and the
/// state's `step`.
fn read_events(r: &Reader, joints: &Joints, particles: &Particles, step: i64) -> Result<BreakEvents> {
    let fp = &r.path;
    let eg = "/ssdem/events/joint_breaks";
    let estep: Vec<i64> = r.vec(&format!("{eg}/step"), None)?;
    let ne = Some(estep.len());
    let events = BreakEvents {
        time: r.vec(&format!("{eg}/time"), ne)?,
        joint: r.vec(&format!("{eg}/joint"), ne)?,
        i: r.vec(&format!("{eg}/i"), ne)?,
        j: r.vec(&format!("{eg}/j"), ne)?,
        x: r.vec(&format!("{eg}/x"), ne)?,
        y: r.vec(&format!("{eg}/y"), ne)?,
        z: r.vec(&format!("{eg}/z"), ne)?,
        normal_force: r.vec(&format!("{eg}/normal_force"), ne)?,
        shear_force: r.vec(&format!("{eg}/shear_force"), ne)?,
        step: estep,
    };
    let (nj, np_) = (joints.len() as u64, particles.len() as u64);
    if let Some(k) = (0..events.len()).find(|&k| {
        events.joint[k] >= nj
            || events.i[k] >= np_
            || events.j[k] >= np_
            || events.step[k] < 0
            || events.step[k] > step
            || !events.time[k].is_finite()
    }) {
        bail!(
            "{fp}: group {eg}: row {k}: expected a joint below {nj}, particles below {np_} and a step in [0, {step}] at a finite time, found joint {}, particles {} and {}, step {}, time {}",
            events.joint[k],
            events.i[k],
            events.j[k],
            events.step[k],
            events.time[k]
        );
    }
    Ok(events)
}

/// `/ssdem/series`: one row per recorded step.
fn read_series(r: &Reader) -> Result<crate::model::Series> {
    let sstep: Vec<i64> = r.vec("/ssdem/series/step", None)?;
    let ns = Some(sstep.len());
    let stime: Vec<f64> = r.vec("/ssdem/series/time", ns)?;
    let sdet: Vec<i64> = r.vec("/ssdem/series/detached", ns)?;
    let sbro: Vec<i64> = r.vec("/ssdem/series/broken", ns)?;
    let sz: Vec<f64> = r.vec("/ssdem/series/upper_z", ns)?;
    let sfx: Vec<f64> = r.vec("/ssdem/series/force_x", ns)?;
    let sfz: Vec<f64> = r.vec("/ssdem/series/force_z", ns)?;
    let ske: Vec<f64> = r.vec("/ssdem/series/kinetic", ns)?;
    let series = (0..sstep.len())
        .map(|k| SeriesRow {
            step: sstep[k],
            time: stime[k],
            detached: sdet[k],
            broken: sbro[k],
            upper_z: sz[k],
            force_x: sfx[k],
            force_z: sfz[k],
            kinetic: ske[k],
        })
        .collect();
    Ok(series)
}

/// The history is of the state's past: the series rows, frames and milestones lie at or
/// before the state's step, and the series does not go back (analyze looks for the first
/// row that reached a mark, and measures how far its state lags).
fn check_history(fp: &str, step: i64, series: &crate::model::Series, frames: &Frames, milestones: &crate::model::Milestones) -> Result<()> {
    if let Some(w) = series.windows(2).position(|w| w[1].step < w[0].step) {
        bail!(
            "{fp}: dataset /ssdem/series/step: expected steps that do not go back, found {} then {} (rows {w} and {})",
            series[w].step,
            series[w + 1].step,
            w + 1
        );
    }
    let later = [
        ("/ssdem/series/step", series.iter().map(|r| r.step).max()),
        ("/particles/all/position/step", frames.step.iter().copied().max()),
        ("/ssdem/milestones/step", milestones.list.iter().map(|m| m.step).max()),
    ];
    for (name, last) in later {
        if let Some(last) = last.filter(|&l| l > step) {
            bail!("{fp}: dataset {name}: expected steps at or before the state's (step {step}), found {last}");
        }
    }
    Ok(())
}

/// `/ssdem/config`, the resolved scene, checked against the last frame's box (`last`) and the
/// positions (wrapped into it).
fn read_scene(r: &Reader, particles: &Particles, last: [f64; 3]) -> Result<Scene> {
    let fp = &r.path;
    let cfg = r.string("/ssdem/config")?;
    let doc: serde_json::Value = serde_json::from_str(&cfg).map_err(|e| anyhow!("{fp}: dataset /ssdem/config: malformed JSON: {e}"))?;
    let scene = crate::scene::merge::from_value(doc, &format!("{fp}: /ssdem/config"))?;
    // the periodic box: every wrap and minimum image divides by it
    if !(last[0].is_finite() && last[0] > 0.0 && last[1].is_finite() && last[1] > 0.0)
        || last[0] != scene.domain.lx
        || last[1] != scene.domain.ly
    {
        bail!(
            "{fp}: dataset /particles/all/box/edges/value: expected the last frame's box to be /ssdem/config's domain.lx × domain.ly = {} × {}, found {} × {}",
            scene.domain.lx,
            scene.domain.ly,
            last[0],
            last[1]
        );
    }
    // x and y lie in the periodic box (FORMAT.md): the cell lists bin by them
    if let Some(k) = particles
        .pos
        .iter()
        .position(|p| !(p[0] >= 0.0 && p[0] <= last[0] && p[1] >= 0.0 && p[1] <= last[1]))
    {
        bail!(
            "{fp}: dataset /ssdem/state/position: particle {k}: expected x in [0, {}] and y in [0, {}] (wrapped into the box), found {:?}",
            last[0],
            last[1],
            particles.pos[k]
        );
    }
    Ok(scene)
}

/// `/ssdem/provenance` (its `state_stage` checked by [`check_state_stage`]).
fn read_provenance(r: &Reader) -> Result<Provenance> {
    let pv = "/ssdem/provenance";
    let provenance = Provenance {
        stage: r.attr_str(pv, "stage")?,
        parent: r.attr_str(pv, "parent")?,
        parent_sha256: r.attr_str(pv, "parent_sha256")?,
        command: r.attr_str(pv, "command")?,
        version: r.attr_str(pv, "version")?,
        pipeline_key: r.attr_str(pv, "pipeline_key").unwrap_or_default(),
        branched: r.attr::<u8>(pv, "branched").unwrap_or(0) != 0,
        state_stage: if r.has_attr(pv, "state_stage") {
            r.attr_str(pv, "state_stage")?
        } else {
            String::new()
        },
        resume_key: r.attr_str(pv, "resume_key").unwrap_or_default(),
        resume_start_step: r.attr::<i64>(pv, "resume_start_step").unwrap_or(-1),
        resume_state: r.attr_str(pv, "resume_state").unwrap_or_default(),
        resume_binary: r.attr_str(pv, "resume_binary").unwrap_or_default(),
    };
    Ok(provenance)
}

/// Checks `/ssdem/provenance`'s `state_stage` against the file's stage: its own, or for an
/// `analyze` output the stage of the state it analysed.
fn check_state_stage(fp: &str, provenance: &Provenance) -> Result<()> {
    let pv = "/ssdem/provenance";
    // the stage whose state this is: the writer's own, or for analyze the state it analysed
    let state_ok = match provenance.stage.as_str() {
        "analyze" => provenance.state_stage.is_empty() || STATE_STAGES.contains(&provenance.state_stage.as_str()),
        own => provenance.state_stage.is_empty() || provenance.state_stage == own,
    };
    if !state_ok {
        bail!(
            "{fp}: {pv}: attribute state_stage: expected {} for a file of stage {:?}, found {:?}",
            if provenance.stage == "analyze" {
                format!("one of {}", STATE_STAGES.join(", "))
            } else {
                format!("{:?} (its own stage)", provenance.stage)
            },
            provenance.stage,
            provenance.state_stage
        );
    }
    Ok(())
}

/// `/ssdem/analysis`, in `analyze` outputs.
fn read_analysis(r: &Reader) -> Result<Option<AnalysisData>> {
    let analysis = if r.has("/ssdem/analysis") {
        // one value per bin in every profile
        let h: Vec<f64> = r.vec("/ssdem/analysis/h", None)?;
        let bins = Some(h.len());
        Some(AnalysisData {
            particle_density: r.vec("/ssdem/analysis/particle_density", bins)?,
            broken_density: r.vec("/ssdem/analysis/broken_density", bins)?,
            crack_density: r.vec("/ssdem/analysis/crack_density", bins)?,
            h,
            summary: r.string("/ssdem/analysis/summary")?,
        })
    } else {
        None
    };
    Ok(analysis)
}

/// `/ssdem/state`'s abrasion start: its step and time ((−1, 0) before abrasion) and N_d0
/// (−1 before abrasion; in files written before the attribute, the series row of the start).
fn read_abrade_start(
    r: &Reader,
    bare: bool,
    provenance: &Provenance,
    (step, time): (i64, f64),
    series: &crate::model::Series,
) -> Result<((i64, f64), i64)> {
    let fp = &r.path;
    let started = r.has_attr("/ssdem/state", "abrade_start_step") || r.has_attr("/ssdem/state", "abrade_start_time");
    let abrade_start = if started || !bare {
        (
            r.attr::<i64>("/ssdem/state", "abrade_start_step")?,
            r.attr::<f64>("/ssdem/state", "abrade_start_time")?,
        )
    } else if ["generate", "sinter", "compact"].contains(&provenance.state_of()) {
        (-1, 0.0)
    } else {
        bail!(
            "{fp}: /ssdem/state: attributes abrade_start_step and abrade_start_time: missing; a state of stage {:?} needs them (the step and time at which its abrasion began; −1 and 0 before abrasion)",
            provenance.state_of()
        );
    };
    if abrade_start.0 >= 0 && !(abrade_start.1.is_finite() && abrade_start.1 >= 0.0 && abrade_start.1 <= time) {
        bail!(
            "{fp}: /ssdem/state: attribute abrade_start_time: expected a time in [0, {time}] (the state's), found {}",
            abrade_start.1
        );
    }
    if abrade_start.0 < -1 || abrade_start.0 > step {
        bail!(
            "{fp}: /ssdem/state: attribute abrade_start_step: expected −1 (not abraded) or a step in [0, {step}], found {}",
            abrade_start.0
        );
    }
    // snapshots written before the attribute: N_d0 is the series row of the abrade start
    let abrade_start_detached = if r.has_attr("/ssdem/state", "abrade_start_detached") {
        let n = r.attr::<i64>("/ssdem/state", "abrade_start_detached")?;
        if n < -1 || (n >= 0) != (abrade_start.0 >= 0) {
            bail!(
                "{}: /ssdem/state: attribute abrade_start_detached: expected a count ≥ 0 after abrasion started and −1 before, found {n} (abrade_start_step {})",
                r.path,
                abrade_start.0
            );
        }
        n
    } else if abrade_start.0 < 0 {
        -1
    } else {
        series.iter().find(|row| row.step == abrade_start.0).map_or(-1, |row| row.detached)
    };
    Ok((abrade_start, abrade_start_detached))
}

/// `/ssdem/state`'s count of quiet rest checks in a row (`None` in files without it).
fn read_compact_calm(r: &Reader) -> Result<Option<u32>> {
    let fp = &r.path;
    // snapshots written before the attribute: no quiet check in a row
    let compact_calm = if r.has_attr("/ssdem/state", "compact_calm") {
        let n = r.attr::<i64>("/ssdem/state", "compact_calm")?;
        if !(0..=3).contains(&n) {
            bail!("{fp}: /ssdem/state: attribute compact_calm: expected a count of quiet rest checks in 0 to 3, found {n}");
        }
        Some(n as u32)
    } else {
        None
    };
    Ok(compact_calm)
}

/// Checks a joint table read from `fp` at the state's `step`: kinds and broken flags are known
/// codes, an intact joint has broken_step −1 and a broken one a step in [0, step] (as the
/// checker script), anchors finite, rest lengths finite and > 0; the error names the dataset
/// and the row.
fn check_joints(fp: &str, j: &Joints, step: i64) -> Result<()> {
    let g = "/ssdem/joints";
    if let Some(k) = j.kind.iter().position(|&x| x != joints::SILICA && x != joints::ABRASIVE) {
        bail!(
            "{fp}: dataset {g}/kind: row {k}: expected {} (silica) or {} (abrasive), found {}",
            joints::SILICA,
            joints::ABRASIVE,
            j.kind[k]
        );
    }
    if let Some(k) = j.broken.iter().position(|&x| x > 1) {
        bail!("{fp}: dataset {g}/broken: row {k}: expected 0 or 1, found {}", j.broken[k]);
    }
    let when_broken = |k: usize| {
        if j.broken[k] == 0 {
            j.broken_step[k] == -1
        } else {
            (0..=step).contains(&j.broken_step[k])
        }
    };
    if let Some(k) = (0..j.broken.len()).find(|&k| !when_broken(k)) {
        bail!(
            "{fp}: dataset {g}/broken_step: row {k}: expected −1 for an intact joint and a step in [0, {step}] for a broken one, found {} (broken {})",
            j.broken_step[k],
            j.broken[k]
        );
    }
    for (name, rows) in [("anchor_i", &j.anchor_i), ("anchor_j", &j.anchor_j)] {
        if let Some(k) = rows.iter().position(|r| r.iter().any(|x| !x.is_finite())) {
            bail!("{fp}: dataset {g}/{name}: row {k}: expected finite values, found {:?}", rows[k]);
        }
    }
    if let Some(k) = j.rest_length.iter().position(|&x| !(x > 0.0 && x.is_finite())) {
        bail!(
            "{fp}: dataset {g}/rest_length: row {k}: expected a finite length > 0, found {}",
            j.rest_length[k]
        );
    }
    Ok(())
}

/// Reads `/particles/all`: the recorded frames (the trailing final-state frame is the state
/// itself and is not kept) and the box edges of the last frame.
fn read_frames(r: &Reader, n: usize) -> Result<(Frames, [f64; 3])> {
    let fp = &r.path;
    let edges = r.rows::<f64, 3>("/particles/all/box/edges/value", None)?;
    let t = edges.len();
    let last = *edges
        .last()
        .ok_or_else(|| anyhow!("{fp}: dataset /particles/all/box/edges/value: expected at least one frame"))?;
    if let Some(k) = edges.iter().position(|e| !e.iter().all(|x| x.is_finite() && *x > 0.0)) {
        bail!(
            "{fp}: dataset /particles/all/box/edges/value: expected lx, ly and the z extent finite and > 0 in every frame, found {:?} in frame {k}",
            edges[k]
        );
    }
    let pg = "/particles/all/position";
    let step: Vec<i64> = r.vec(&format!("{pg}/step"), Some(t))?;
    let time: Vec<f64> = r.vec(&format!("{pg}/time"), Some(t))?;
    let (value, _) = r.array::<f64>(&format!("{pg}/value"), &[Some(t), Some(n), Some(3)])?;
    if value.iter().any(|x| !x.is_finite()) || time.iter().any(|x| !x.is_finite()) {
        bail!("{fp}: dataset {pg}/value: expected finite positions");
    }
    let status: Vec<u8> = if r.has("/particles/all/status/value") {
        r.array::<u8>("/particles/all/status/value", &[Some(t), Some(n)])?.0
    } else {
        vec![0; t * n]
    };
    let recorded = r.attr::<i64>(pg, "recorded_frames").unwrap_or(0);
    if recorded < 0 || recorded as usize > t {
        bail!("{fp}: {pg}: attribute recorded_frames: expected 0 to {t}, found {recorded}");
    }
    let k = recorded as usize;
    let every = r.attr::<i64>(pg, "frame_every").unwrap_or(0).max(0) as u64;
    let interval = r.attr::<i64>(pg, "frame_interval").unwrap_or(0).max(0) as u64;
    if k > 0
        && (every == 0
            || interval == 0
            || !interval.is_multiple_of(every)
            || step[..k].iter().any(|&s| s < 0 || !(s as u64).is_multiple_of(interval)))
    {
        bail!("{fp}: {pg}: expected recorded frames on multiples of frame_interval, a multiple of frame_every > 0");
    }
    // analyze finds a frame by its step (a binary search), and the trailing frame is the state
    if let Some(w) = step.windows(2).position(|w| w[1] <= w[0]) {
        bail!(
            "{fp}: dataset {pg}/step: expected steps that rise from frame to frame, found {} then {} (frames {w} and {})",
            step[w],
            step[w + 1],
            w + 1
        );
    }
    if let Some(w) = Status::first_invalid(&status[..k * n]) {
        bail!(
            "{fp}: dataset /particles/all/status/value: frame {}: particle {}: expected a status 0, 1 or 2, found {}",
            w / n,
            w % n,
            status[w]
        );
    }
    let frames = Frames {
        base_every: every,
        interval,
        n: if k > 0 { n } else { 0 },
        step: step[..k].to_vec(),
        time: time[..k].to_vec(),
        edges: edges[..k].to_vec(),
        position: value[..k * n * 3].chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        status: status[..k * n].to_vec(),
    };
    Ok((frames, last))
}
