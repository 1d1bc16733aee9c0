//! `/ssdem/milestones`: the states kept where the abrasion reached a milestone, written and
//! read back with their checks.

use super::MILESTONE_UNITS;
use crate::error::{bail, Result};
use crate::io::h5util::{attr_str, ds1, vstr, Reader};
use crate::model::{Mark, Milestone, Milestones, Status};
use hdf5::Group;

/// `/ssdem/milestones`: one row per milestone, in the order reached: `kind` (0 detached count
/// N_d, 1 abrasion time, 2 count detached by the abrasion N_d − N_d0), `value` (its
/// `unit_by_kind` attribute gives each kind's unit), `step`,
/// `time`, `n_detached`, `n_broken`, `upper_z`, `tool_x`, `position [K][N][3]`,
/// `status [K][N]`. Absent when there is none.
pub(super) fn write_milestones(root: &Group, ms: &Milestones, n: usize) -> hdf5::Result<()> {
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
pub(super) fn read_milestones(r: &Reader, n: usize) -> Result<Milestones> {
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
        // the state a milestone restores: a step of the run, and the walls and codes it had
        if step[m] < 0 || !time[m].is_finite() || !uz[m].is_finite() || !tx[m].is_finite() {
            bail!(
                "{fp}: {g}: row {m}: expected a step ≥ 0 and a finite time, upper_z and tool_x, found step {}, time {}, upper_z {}, tool_x {}",
                step[m],
                time[m],
                uz[m],
                tx[m]
            );
        }
        if let Some(i) = Status::first_invalid(&st[m * n..(m + 1) * n]) {
            bail!(
                "{fp}: {g}/status: row {m}: particle {i}: expected a status 0, 1 or 2, found {}",
                st[m * n + i]
            );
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
