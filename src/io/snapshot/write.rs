//! Writing a snapshot ([`write`]): the H5MD particle group, then `/ssdem`, into a temporary
//! file renamed into place once complete.

use super::milestones::write_milestones;
use super::{Snapshot, FORMAT_VERSION};
use crate::error::{anyhow, Result};
use crate::io::atomic::write_atomically;
use crate::io::h5util::{attr, attr_str, ds1, ds2, vstr};
use std::path::Path;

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
    attr(&st, "compact_calm", i64::from(sys.compact_calm.unwrap_or(0)))?;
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
        if !pr.resume_binary.is_empty() {
            attr_str(&pv, "resume_binary", &pr.resume_binary)?;
        }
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
