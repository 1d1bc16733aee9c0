//! Milestones (`/ssdem/milestones` in the snapshot): the exact state of the first step at
//! which an abrasion reached a detached count N_d or an abrasion time, so that the paper's
//! comparisons (Fig. 10 at N_d = 150, Fig. 9 at t = 3e4) can be analysed after the run went
//! on (`analyze --at-detached N`, `--at-time T`).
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
    /// The abrasion time first reached this value (within half a step, as `--until-time`).
    Time(f64),
}

impl Mark {
    /// The name of its group under `/ssdem/milestones` (`detached_150`, `time_30000`).
    pub fn label(&self) -> String {
        match self {
            Mark::Detached(n) => format!("detached_{n}"),
            Mark::Time(t) => format!("time_{t}"),
        }
    }

    /// Parses a label written by [`Mark::label`].
    pub fn parse(label: &str) -> Option<Mark> {
        if let Some(n) = label.strip_prefix("detached_") {
            n.parse().ok().map(Mark::Detached)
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

    /// The marks of `detached` and `times` whose condition holds now and that are not yet
    /// recorded (`abrasion_time` plus half a step reaching `t` counts as reaching it). The
    /// result is empty, and allocates nothing, on almost every step.
    pub fn due(&self, detached: &[usize], times: &[f64], n_detached: usize, abrasion_time: f64, half_dt: f64) -> Vec<Mark> {
        let d = detached.iter().filter(|&&n| n_detached >= n).map(|&n| Mark::Detached(n));
        let t = times.iter().filter(|&&t| abrasion_time + half_dt >= t).map(|&t| Mark::Time(t));
        d.chain(t).filter(|m| self.get(*m).is_none()).collect()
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
        for m in [Mark::Detached(150), Mark::Time(30000.0), Mark::Time(2.5)] {
            assert_eq!(Mark::parse(&m.label()), Some(m));
        }
        assert_eq!(Mark::Time(3e4).label(), "time_30000");
        assert_eq!(Mark::parse("detached_x"), None);
        assert_eq!(Mark::parse("other"), None);
    }

    #[test]
    fn due_once() {
        let mut ms = Milestones::default();
        assert!(ms.due(&[150], &[3e4], 149, 100.0, 0.05).is_empty());
        let due = ms.due(&[150], &[3e4], 150, 29999.96, 0.05);
        assert_eq!(due, vec![Mark::Detached(150), Mark::Time(3e4)]);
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
        assert_eq!(ms.due(&[150], &[3e4], 151, 0.0, 0.05), Vec::<Mark>::new());
    }
}
