//! The snapshot file (FORMAT.md): a self-describing HDF5 file holding the complete state, the
//! joints with their anchors, the break events, the series, the resolved scene and the
//! provenance. Every float is stored in full f64 precision, so that a continuation reads the
//! state back and recomputes nothing.

use super::atomic::{sha256_file, write_atomically};
use super::h5util::{attr, attr_str, ds1, ds2, vstr, Reader};
use crate::error::{anyhow, bail, Result};
use crate::model::{joints, BreakEvents, Frames, Joints, Mark, Milestone, Milestones, Particles, SeriesRow, Species, System, Walls};
use crate::scene::Scene;
use hdf5::Group;
use std::path::Path;

/// Version of this layout, stored as `/ssdem` attribute `format_version`.
pub const FORMAT_VERSION: i64 = 1;

/// Where a snapshot came from (`/ssdem/provenance`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Provenance {
    /// Stage that wrote the file.
    pub stage: String,
    /// Path of the input snapshot ("" for none).
    pub parent: String,
    /// SHA-256 of the input snapshot ("" for none).
    pub parent_sha256: String,
    /// The command line.
    pub command: String,
    /// ssdem version.
    pub version: String,
    /// Key of the pipeline step that made the file (for `run`'s up-to-date check).
    pub pipeline_key: String,
    /// Whether the stage changed the scene of its parent (a branch).
    pub branched: bool,
    /// The stage whose state the file holds: `stage` itself, but for `analyze`, which adds
    /// its results to its input's state unchanged (the stage that made that state). Empty
    /// in a file written before the attribute: then the same as `stage`.
    pub state_stage: String,
    /// Checkpoints only: the identity of the command that wrote it.
    pub resume_key: String,
    /// Checkpoints only: the step at which that command started.
    pub resume_start_step: i64,
    /// Checkpoints only: the stage's own loop state (JSON).
    pub resume_state: String,
}

/// The stages that make a state (every stage but `analyze`, which keeps its input's).
pub const STATE_STAGES: [&str; 4] = ["generate", "sinter", "compact", "abrade"];

impl Provenance {
    /// The stage whose state the file holds (see [`Provenance::state_stage`]).
    pub fn state_of(&self) -> &str {
        if self.state_stage.is_empty() {
            &self.stage
        } else {
            &self.state_stage
        }
    }
}

/// Analysis results stored by `analyze` (`/ssdem/analysis`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AnalysisData {
    /// Bin centres (height above the lowest attached silica centre).
    pub h: Vec<f64>,
    /// Attached silica particles per unit volume.
    pub particle_density: Vec<f64>,
    /// Broken joints per unit volume.
    pub broken_density: Vec<f64>,
    /// Cracks (broken joints with both spheres attached) per unit volume.
    pub crack_density: Vec<f64>,
    /// The summary JSON.
    pub summary: String,
}

/// The contents of a snapshot.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// The state.
    pub sys: System,
    /// The resolved scene document.
    pub scene: Scene,
    /// Provenance.
    pub provenance: Provenance,
    /// Analysis results, for `analyze` outputs.
    pub analysis: Option<AnalysisData>,
}

/// Writes a snapshot atomically to `path`.
pub fn write(path: &Path, snap: &Snapshot) -> Result<()> {
    write_atomically(path, |tmp| {
        write_h5(tmp, snap).map_err(|e| anyhow!("{}: cannot write snapshot: {e}", path.display()))
    })
}

fn write_h5(path: &Path, snap: &Snapshot) -> hdf5::Result<()> {
    let f = hdf5::File::create(path)?;
    let sys = &snap.sys;
    let p = &sys.particles;
    let n = p.len();

    // H5MD metadata
    let h5md = f.create_group("h5md")?;
    h5md.new_attr_builder().with_data(&ndarray::arr1(&[1i32, 1])).create("version")?;
    let creator = h5md.create_group("creator")?;
    attr_str(&creator, "name", "ssdem")?;
    attr_str(&creator, "version", crate::VERSION)?;
    let author = h5md.create_group("author")?;
    attr_str(&author, "name", "ssdem")?;

    // /particles/all: H5MD particle group; the recorded frames, then the final state
    let all = f.create_group("particles")?.create_group("all")?;
    let bx = all.create_group("box")?;
    attr(&bx, "dimension", 3i32)?;
    let bnd = ndarray::arr1(&[vstr("periodic"), vstr("periodic"), vstr("none")]);
    bx.new_attr_builder().with_data(&bnd).create("boundary")?;
    let fr = &sys.frames;
    let recorded = if fr.n == n { fr.len() } else { 0 };
    let append = recorded == 0 || fr.step[recorded - 1] != sys.step;
    let t = recorded + append as usize;
    let mut steps = fr.step[..recorded].to_vec();
    let mut times = fr.time[..recorded].to_vec();
    let mut edges = fr.edges[..recorded].to_vec();
    let mut pos: Vec<f64> = Vec::with_capacity(t * n * 3);
    pos.extend(fr.position[..recorded * n].iter().flatten());
    let mut status: Vec<u8> = fr.status[..recorded * n].to_vec();
    if append {
        steps.push(sys.step);
        times.push(sys.time);
        edges.push(sys.box_edges());
        pos.extend(p.pos.iter().flatten());
        status.extend_from_slice(&p.status);
    }
    let eg = bx.create_group("edges")?;
    ds1(&eg, "step", &steps, None)?;
    ds1(&eg, "time", &times, Some("T"))?;
    ds2(&eg, "value", &edges, Some("R"))?;
    let pg = all.create_group("position")?;
    attr(&pg, "recorded_frames", recorded as i64)?;
    attr(&pg, "frame_every", fr.base_every as i64)?;
    attr(&pg, "frame_interval", fr.interval as i64)?;
    ds1(&pg, "step", &steps, None)?;
    ds1(&pg, "time", &times, Some("T"))?;
    let arr = ndarray::Array3::from_shape_vec((t, n, 3), pos).expect("shape");
    let ds = pg.new_dataset_builder().with_data(&arr).create("value")?;
    attr_str(&ds, "unit", "R")?;
    let sg = all.create_group("status")?;
    ds1(&sg, "step", &steps, None)?;
    ds1(&sg, "time", &times, Some("T"))?;
    let arr = ndarray::Array2::from_shape_vec((t, n), status).expect("shape");
    sg.new_dataset_builder().with_data(&arr).create("value")?;
    let species: Vec<i32> = p.species.iter().map(|&s| s as i32).collect();
    ds1(&all, "species", &species, None)?;
    ds1(&all, "radius", &p.radius, Some("R"))?;
    ds1(&all, "mass", &p.mass, Some("M"))?;

    // /ssdem
    let root = f.create_group("ssdem")?;
    attr(&root, "format_version", FORMAT_VERSION)?;
    attr_str(&root, "stage", &snap.provenance.stage)?;
    let st = root.create_group("state")?;
    attr(&st, "step", sys.step)?;
    attr(&st, "time", sys.time)?;
    attr(&st, "abrade_start_step", sys.abrade_start.0)?;
    attr(&st, "abrade_start_time", sys.abrade_start.1)?;
    attr(&st, "abrade_start_detached", sys.abrade_start_detached)?;
    attr(&st, "compact_calm", sys.compact_calm as i64)?;
    ds2(&st, "position", &p.pos, Some("R"))?;
    ds2(&st, "velocity", &p.vel, Some("R/T"))?;
    ds2(&st, "orientation", &p.quat, None)?;
    ds2(&st, "angular_velocity", &p.omega, Some("1/T"))?;
    ds2(&st, "force", &p.force, Some("M*R/T^2"))?;
    ds2(&st, "torque", &p.torque, Some("M*R^2/T^2"))?;
    ds1(&st, "status", &p.status, None)?;
    ds1(&st, "grain", &p.grain, None)?;

    let jg = root.create_group("joints")?;
    let j = &sys.joints;
    let pairs: Vec<[u64; 2]> = j.pairs.iter().map(|p| [p[0] as u64, p[1] as u64]).collect();
    ds2(&jg, "pairs", &pairs, None)?;
    ds1(&jg, "kind", &j.kind, None)?;
    ds1(&jg, "broken", &j.broken, None)?;
    ds1(&jg, "broken_step", &j.broken_step, None)?;
    ds2(&jg, "anchor_i", &j.anchor_i, Some("R"))?;
    ds2(&jg, "anchor_j", &j.anchor_j, Some("R"))?;
    ds1(&jg, "rest_length", &j.rest_length, Some("R"))?;

    let w = root.create_group("walls")?;
    attr(&w, "upper_z", sys.walls.upper_z)?;
    attr(&w, "upper_vz", sys.walls.upper_vz)?;
    attr(&w, "upper_mass", sys.walls.upper_mass)?;
    attr(&w, "tool_x", sys.walls.tool_x)?;
    attr(&w, "tool_vx", sys.walls.tool_vx)?;

    let ev = root.create_group("events")?.create_group("joint_breaks")?;
    let e = &sys.events;
    ds1(&ev, "step", &e.step, None)?;
    ds1(&ev, "time", &e.time, Some("T"))?;
    ds1(&ev, "joint", &e.joint, None)?;
    ds1(&ev, "i", &e.i, None)?;
    ds1(&ev, "j", &e.j, None)?;
    ds1(&ev, "x", &e.x, Some("R"))?;
    ds1(&ev, "y", &e.y, Some("R"))?;
    ds1(&ev, "z", &e.z, Some("R"))?;
    ds1(&ev, "normal_force", &e.normal_force, Some("M*R/T^2"))?;
    ds1(&ev, "shear_force", &e.shear_force, Some("M*R/T^2"))?;

    let sg = root.create_group("series")?;
    let s = &sys.series;
    ds1(&sg, "step", &s.iter().map(|r| r.step).collect::<Vec<_>>(), None)?;
    ds1(&sg, "time", &s.iter().map(|r| r.time).collect::<Vec<_>>(), Some("T"))?;
    ds1(&sg, "detached", &s.iter().map(|r| r.detached).collect::<Vec<_>>(), None)?;
    ds1(&sg, "broken", &s.iter().map(|r| r.broken).collect::<Vec<_>>(), None)?;
    ds1(&sg, "upper_z", &s.iter().map(|r| r.upper_z).collect::<Vec<_>>(), Some("R"))?;
    ds1(&sg, "force_x", &s.iter().map(|r| r.force_x).collect::<Vec<_>>(), Some("M*R/T^2"))?;
    ds1(&sg, "force_z", &s.iter().map(|r| r.force_z).collect::<Vec<_>>(), Some("M*R/T^2"))?;
    ds1(&sg, "kinetic", &s.iter().map(|r| r.kinetic).collect::<Vec<_>>(), Some("M*R^2/T^2"))?;

    let cfg = serde_json::to_string_pretty(&snap.scene).expect("scene serialises");
    root.new_dataset_builder().with_data(&ndarray::arr0(vstr(&cfg))).create("config")?;

    let pv = root.create_group("provenance")?;
    let pr = &snap.provenance;
    attr_str(&pv, "stage", &pr.stage)?;
    attr_str(&pv, "parent", &pr.parent)?;
    attr_str(&pv, "parent_sha256", &pr.parent_sha256)?;
    attr_str(&pv, "command", &pr.command)?;
    attr_str(&pv, "version", &pr.version)?;
    attr_str(&pv, "pipeline_key", &pr.pipeline_key)?;
    attr(&pv, "branched", pr.branched as u8)?;
    attr_str(&pv, "state_stage", pr.state_of())?;
    if !pr.resume_key.is_empty() {
        attr_str(&pv, "resume_key", &pr.resume_key)?;
        attr(&pv, "resume_start_step", pr.resume_start_step)?;
        attr_str(&pv, "resume_state", &pr.resume_state)?;
    }

    write_milestones(&root, &sys.milestones, n)?;

    if let Some(a) = &snap.analysis {
        let ag = root.create_group("analysis")?;
        ds1(&ag, "h", &a.h, Some("R"))?;
        ds1(&ag, "particle_density", &a.particle_density, Some("1/R^3"))?;
        ds1(&ag, "broken_density", &a.broken_density, Some("1/R^3"))?;
        ds1(&ag, "crack_density", &a.crack_density, Some("1/R^3"))?;
        ag.new_dataset_builder()
            .with_data(&ndarray::arr0(vstr(&a.summary)))
            .create("summary")?;
    }
    f.flush()?;
    Ok(())
}

/// The unit of a milestone's `value` for each `kind` (index): N_d is a count, the abrasion
/// time is in T, N_d − N_d0 is a count. Written as the `unit_by_kind` attribute of `value`.
pub const MILESTONE_UNITS: [&str; 3] = ["1", "T", "1"];

/// `/ssdem/milestones`: one row per milestone, in the order reached: `kind` (0 detached count
/// N_d, 1 abrasion time, 2 count detached by the abrasion N_d − N_d0), `value` (its
/// `unit_by_kind` attribute gives each kind's unit), `step`,
/// `time`, `n_detached`, `n_broken`, `upper_z`, `tool_x`, `position [K][N][3]`,
/// `status [K][N]`. Absent when there is none.
fn write_milestones(root: &Group, ms: &Milestones, n: usize) -> hdf5::Result<()> {
    let list: Vec<&Milestone> = ms.list.iter().filter(|m| m.position.len() == n).collect();
    if list.is_empty() {
        return Ok(());
    }
    let g = root.create_group("milestones")?;
    let (kind, value): (Vec<u8>, Vec<f64>) = list
        .iter()
        .map(|m| match m.mark {
            Mark::Detached(d) => (0, d as f64),
            Mark::Time(t) => (1, t),
            Mark::Abraded(d) => (2, d as f64),
        })
        .unzip();
    ds1(&g, "kind", &kind, None)?;
    ds1(&g, "value", &value, None)?;
    // `value` holds a count or a time by its row's kind, so one `unit` cannot name it: its
    // `unit_by_kind` gives the unit of each kind, indexed by kind ("1" for a count)
    let units = ndarray::arr1(&MILESTONE_UNITS.map(vstr));
    g.dataset("value")?.new_attr_builder().with_data(&units).create("unit_by_kind")?;
    ds1(&g, "step", &list.iter().map(|m| m.step).collect::<Vec<_>>(), None)?;
    ds1(&g, "time", &list.iter().map(|m| m.time).collect::<Vec<_>>(), Some("T"))?;
    ds1(
        &g,
        "n_detached",
        &list.iter().map(|m| m.n_detached as i64).collect::<Vec<_>>(),
        None,
    )?;
    ds1(&g, "n_broken", &list.iter().map(|m| m.n_broken as i64).collect::<Vec<_>>(), None)?;
    ds1(&g, "upper_z", &list.iter().map(|m| m.upper_z).collect::<Vec<_>>(), Some("R"))?;
    ds1(&g, "tool_x", &list.iter().map(|m| m.tool_x).collect::<Vec<_>>(), Some("R"))?;
    let pos: Vec<f64> = list.iter().flat_map(|m| m.position.iter().flatten().copied()).collect();
    let arr = ndarray::Array3::from_shape_vec((list.len(), n, 3), pos).expect("shape");
    let ds = g.new_dataset_builder().with_data(&arr).create("position")?;
    attr_str(&ds, "unit", "R")?;
    let st: Vec<u8> = list.iter().flat_map(|m| m.status.iter().copied()).collect();
    let arr = ndarray::Array2::from_shape_vec((list.len(), n), st).expect("shape");
    g.new_dataset_builder().with_data(&arr).create("status")?;
    Ok(())
}

/// Reads `/ssdem/milestones` (none when absent).
fn read_milestones(r: &Reader, n: usize) -> Result<Milestones> {
    let g = "/ssdem/milestones";
    if !r.has(g) {
        return Ok(Milestones::default());
    }
    let fp = &r.path;
    let kind: Vec<u8> = r.vec(&format!("{g}/kind"), None)?;
    let k = Some(kind.len());
    let value: Vec<f64> = r.vec(&format!("{g}/value"), k)?;
    let step: Vec<i64> = r.vec(&format!("{g}/step"), k)?;
    let time: Vec<f64> = r.vec(&format!("{g}/time"), k)?;
    let nd: Vec<i64> = r.vec(&format!("{g}/n_detached"), k)?;
    let nb: Vec<i64> = r.vec(&format!("{g}/n_broken"), k)?;
    let uz: Vec<f64> = r.vec(&format!("{g}/upper_z"), k)?;
    let tx: Vec<f64> = r.vec(&format!("{g}/tool_x"), k)?;
    let (pos, _) = r.array::<f64>(&format!("{g}/position"), &[k, Some(n), Some(3)])?;
    let (st, _) = r.array::<u8>(&format!("{g}/status"), &[k, Some(n)])?;
    let mut list = Vec::with_capacity(kind.len());
    for m in 0..kind.len() {
        let mark = match kind[m] {
            0 if value[m] >= 1.0 && value[m].fract() == 0.0 => Mark::Detached(value[m] as usize),
            1 if value[m].is_finite() && value[m] > 0.0 => Mark::Time(value[m]),
            2 if value[m] >= 1.0 && value[m].fract() == 0.0 => Mark::Abraded(value[m] as usize),
            _ => bail!(
                "{fp}: {g}: row {m}: expected kind 0 or 2 with a whole count ≥ 1 or kind 1 with a time > 0, found kind {} value {}",
                kind[m],
                value[m]
            ),
        };
        if nd[m] < 0 || nb[m] < 0 || pos[m * n * 3..(m + 1) * n * 3].iter().any(|x| !x.is_finite()) {
            bail!("{fp}: {g}: row {m}: expected counts ≥ 0 and finite positions");
        }
        list.push(Milestone {
            mark,
            step: step[m],
            time: time[m],
            n_detached: nd[m] as usize,
            n_broken: nb[m] as usize,
            upper_z: uz[m],
            tool_x: tx[m],
            position: pos[m * n * 3..(m + 1) * n * 3]
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
            status: st[m * n..(m + 1) * n].to_vec(),
        });
    }
    Ok(Milestones { list })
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

/// Reads and checks a snapshot; errors name the file and the dataset.
pub fn read(path: &Path) -> Result<Snapshot> {
    let r = Reader::open(path)?;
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
    if let Some(k) = particles.status.iter().position(|&s| s > 2) {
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
    let sstep: Vec<i64> = r.vec("/ssdem/series/step", None)?;
    let ns = Some(sstep.len());
    let stime: Vec<f64> = r.vec("/ssdem/series/time", ns)?;
    let sdet: Vec<i64> = r.vec("/ssdem/series/detached", ns)?;
    let sbro: Vec<i64> = r.vec("/ssdem/series/broken", ns)?;
    let sz: Vec<f64> = r.vec("/ssdem/series/upper_z", ns)?;
    let sfx: Vec<f64> = r.vec("/ssdem/series/force_x", ns)?;
    let sfz: Vec<f64> = r.vec("/ssdem/series/force_z", ns)?;
    let ske: Vec<f64> = r.vec("/ssdem/series/kinetic", ns)?;
    let series: crate::model::Series = (0..sstep.len())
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
    let frames = read_frames(&r, particles.len())?;
    let milestones = read_milestones(&r, particles.len())?;
    let last = frames.1;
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
    };
    let analysis = if r.has("/ssdem/analysis") {
        Some(AnalysisData {
            h: r.vec("/ssdem/analysis/h", None)?,
            particle_density: r.vec("/ssdem/analysis/particle_density", None)?,
            broken_density: r.vec("/ssdem/analysis/broken_density", None)?,
            crack_density: r.vec("/ssdem/analysis/crack_density", None)?,
            summary: r.string("/ssdem/analysis/summary")?,
        })
    } else {
        None
    };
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
    // snapshots written before the attribute: no quiet check in a row
    let compact_calm = if r.has_attr("/ssdem/state", "compact_calm") {
        let n = r.attr::<i64>("/ssdem/state", "compact_calm")?;
        if !(0..=3).contains(&n) {
            bail!("{fp}: /ssdem/state: attribute compact_calm: expected a count of quiet rest checks in 0 to 3, found {n}");
        }
        n as u32
    } else {
        0
    };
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
        frames: frames.0,
        milestones,
    };
    Ok(Snapshot {
        sys,
        scene,
        provenance,
        analysis,
    })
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

/// SHA-256 of a snapshot file (for provenance).
pub fn sha256(path: &Path) -> Result<String> {
    sha256_file(path)
}
