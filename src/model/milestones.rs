//! Milestones (`/ssdem/milestones` in the snapshot): the exact state of the first step at
//! which an abrasion reached a detached count N_d, a count N_d − N_d0 detached by the
//! abrasion itself, or an abrasion time, so that the paper's comparisons (Fig. 10 at
//! N_d = 150, Fig. 9 at t = 3e4) can be analysed after the run went on
//! (`analyze --at-detached N`, `--at-abraded N`, `--at-time T`).
//!
//! N_d counts every detached silica sphere, including the N_d0 that were already loose when
//! the tool started (spheres that never bonded in sintering: about 0.5 % of a body, so more
//! in a thicker one). Comparing bodies of different thickness at one N_d therefore compares
//! different amounts of abrasion; `abraded_N` compares them at equal abrasion.
//!
//! A milestone keeps what the analysis needs and the final state does not: positions and
//! statuses of that step and the walls. Which joints were broken then is not copied: it is
//! `0 ≤ broken_step ≤ step` of the joint table, and the break events and series rows up to
//! that step are prefixes of the final ones. A milestone is recorded once per lineage, after
//! the step at which its condition first holds, so a continued or resumed run records the
//! same milestones to the bit.

use super::System;
use crate::math::V3;

/// What a milestone marks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mark {
    /// N_d first reached this count.
    Detached(usize),
    /// N_d − N_d0, the count detached by the abrasion, first reached this value.
    Abraded(usize),
    /// The abrasion time first reached this value (within half a step, as `--until-time`).
    Time(f64),
}

impl Mark {
    /// The name of its group under `/ssdem/milestones` (`detached_150`, `abraded_168`,
    /// `time_30000`).
    pub fn label(&self) -> String {
        match self {
            Mark::Detached(n) => format!("detached_{n}"),
            Mark::Abraded(n) => format!("abraded_{n}"),
            Mark::Time(t) => format!("time_{t}"),
        }
    }

    /// Parses a label written by [`Mark::label`].
    pub fn parse(label: &str) -> Option<Mark> {
        if let Some(n) = label.strip_prefix("detached_") {
            n.parse().ok().map(Mark::Detached)
        } else if let Some(n) = label.strip_prefix("abraded_") {
            n.parse().ok().map(Mark::Abraded)
        } else if let Some(t) = label.strip_prefix("time_") {
            t.parse().ok().filter(|t: &f64| t.is_finite()).map(Mark::Time)
        } else {
            None
        }
    }
}

/// The state kept at one milestone.
#[derive(Clone, Debug, PartialEq)]
pub struct Milestone {
    /// What it marks.
    pub mark: Mark,
    /// Step at which the condition first held.
    pub step: i64,
    /// Simulation time of that step.
    pub time: f64,
    /// Detached particles then.
    pub n_detached: usize,
    /// Broken joints then.
    pub n_broken: usize,
    /// Height of the upper wall then.
    pub upper_z: f64,
    /// Tool displacement then.
    pub tool_x: f64,
    /// Positions then.
    pub position: Vec<V3>,
    /// Statuses then.
    pub status: Vec<u8>,
}

/// The milestones a scene asks for (`output.milestones_*`).
#[derive(Clone, Copy, Debug)]
pub struct Wanted<'a> {
    /// Detached counts N_d.
    pub detached: &'a [usize],
    /// Counts detached by the abrasion, N_d − N_d0.
    pub abraded: &'a [usize],
    /// Abrasion times.
    pub times: &'a [f64],
}

/// Where an abrasion stands after a step, for [`Milestones::due`].
#[derive(Clone, Copy, Debug)]
pub struct Now {
    /// N_d.
    pub detached: usize,
    /// N_d − N_d0.
    pub abraded: usize,
    /// Abrasion time.
    pub abrasion_time: f64,
    /// Half the time step: an abrasion time within it of a wanted one reaches it.
    pub half_dt: f64,
}

/// The milestones of a lineage, in the order reached.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Milestones {
    /// Recorded milestones.
    pub list: Vec<Milestone>,
}

impl Milestones {
    /// The milestone of `mark`, if recorded.
    pub fn get(&self, mark: Mark) -> Option<&Milestone> {
        self.list.iter().find(|m| m.mark == mark)
    }

    /// The marks `wanted` whose condition holds `now` and that are not yet recorded (an
    /// abrasion time plus half a step reaching `t` counts as reaching it). The result is
    /// empty, and allocates nothing, on almost every step.
    pub fn due(&self, wanted: Wanted, now: Now) -> Vec<Mark> {
        let d = wanted.detached.iter().filter(|&&n| now.detached >= n).map(|&n| Mark::Detached(n));
        let a = wanted.abraded.iter().filter(|&&n| now.abraded >= n).map(|&n| Mark::Abraded(n));
        let t = wanted
            .times
            .iter()
            .filter(|&&t| now.abrasion_time + now.half_dt >= t)
            .map(|&t| Mark::Time(t));
        d.chain(a).chain(t).filter(|m| self.get(*m).is_none()).collect()
    }
}

impl System {
    /// Records the milestone `mark` of the current state (`n_detached`, `n_broken`: the
    /// engine's counts).
    pub fn record_milestone(&mut self, mark: Mark, n_detached: usize, n_broken: usize) {
        let m = Milestone {
            mark,
            step: self.step,
            time: self.time,
            n_detached,
            n_broken,
            upper_z: self.walls.upper_z,
            tool_x: self.walls.tool_x,
            position: self.particles.pos.clone(),
            status: self.particles.status.clone(),
        };
        self.milestones.list.push(m);
    }

    /// The system as it was at milestone `m`, for analysis: its positions, statuses and walls,
    /// the joints broken by then, and the events, series rows and frames up to its step.
    /// Velocities, orientations and forces are those of the final state (the analysis does not
    /// use them), so the result is not a restartable state.
    pub fn at_milestone(&self, m: &Milestone) -> System {
        let mut s = self.clone();
        s.step = m.step;
        s.time = m.time;
        s.particles.pos.clone_from(&m.position);
        s.particles.status.clone_from(&m.status);
        s.walls.upper_z = m.upper_z;
        s.walls.tool_x = m.tool_x;
        let j = &mut s.joints;
        for b in 0..j.len() {
            if j.broken_step[b] > m.step {
                j.broken[b] = 0;
                j.broken_step[b] = -1;
            }
        }
        let e = &mut s.events;
        let k = e.step.partition_point(|&st| st <= m.step);
        e.step.truncate(k);
        e.time.truncate(k);
        e.joint.truncate(k);
        e.i.truncate(k);
        e.j.truncate(k);
        e.x.truncate(k);
        e.y.truncate(k);
        e.z.truncate(k);
        e.normal_force.truncate(k);
        e.shear_force.truncate(k);
        s.series.retain(|r| r.step <= m.step);
        s.milestones.list.retain(|x| x.step <= m.step);
        let f = &mut s.frames;
        let k = f.step.partition_point(|&st| st <= m.step);
        f.step.truncate(k);
        f.time.truncate(k);
        f.edges.truncate(k);
        f.position.truncate(k * f.n);
        f.status.truncate(k * f.n);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_round_trip() {
        for m in [Mark::Detached(150), Mark::Abraded(168), Mark::Time(30000.0), Mark::Time(2.5)] {
            assert_eq!(Mark::parse(&m.label()), Some(m));
        }
        assert_eq!(Mark::Time(3e4).label(), "time_30000");
        assert_eq!(Mark::parse("detached_x"), None);
        assert_eq!(Mark::parse("other"), None);
    }

    #[test]
    fn due_once() {
        let mut ms = Milestones::default();
        let wanted = Wanted {
            detached: &[150],
            abraded: &[100],
            times: &[3e4],
        };
        let now = |detached, abraded, abrasion_time| Now {
            detached,
            abraded,
            abrasion_time,
            half_dt: 0.05,
        };
        assert!(ms.due(wanted, now(149, 99, 100.0)).is_empty());
        let due = ms.due(wanted, now(150, 100, 29999.96));
        assert_eq!(due, vec![Mark::Detached(150), Mark::Abraded(100), Mark::Time(3e4)]);
        ms.list.push(Milestone {
            mark: Mark::Detached(150),
            step: 1,
            time: 0.0,
            n_detached: 150,
            n_broken: 0,
            upper_z: 0.0,
            tool_x: 0.0,
            position: vec![],
            status: vec![],
        });
        assert_eq!(ms.due(wanted, now(151, 0, 0.0)), Vec::<Mark>::new());
        assert_eq!(ms.due(wanted, now(151, 101, 0.0)), vec![Mark::Abraded(100)]);
    }
}
