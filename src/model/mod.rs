//! The data: particle and joint sets as structure-of-arrays, the walls, the grains, the
//! break events and the time series. No physics here.

pub mod events;
pub mod frames;
pub mod grains;
pub mod joints;
pub mod milestones;
pub mod particles;
pub mod walls;

pub use events::{BreakEvents, Series, SeriesRow};
pub use frames::{Cadence, Frames};
pub use joints::Joints;
pub use milestones::{Mark, Milestone, Milestones};
pub use particles::{Particles, Species, Status};
pub use walls::Walls;

/// Everything a snapshot holds: the complete, restartable state of a simulation.
#[derive(Clone, Debug)]
pub struct System {
    /// Step counter (global across stages).
    pub step: i64,
    /// Simulation time.
    pub time: f64,
    /// Step and time at which abrasion started (step −1 before).
    pub abrade_start: (i64, f64),
    /// N_d0: the detached count when abrasion started (spheres that never bonded in sintering,
    /// or came loose before the tool moved); −1 before. The abrasion has detached N_d − N_d0.
    pub abrade_start_detached: i64,
    /// Rest checks in a row that the compaction found quiet when it stopped (0 before, and
    /// after any other stage's step): a continued compaction goes on from this count, so that
    /// N then M steps stop where N + M in one run would. `None` for a file that does not
    /// record it (one with FORMAT.md's names only, or written before the attribute).
    pub compact_calm: Option<u32>,
    /// Box lengths (x, y periodic).
    pub lx: f64,
    /// Box length along y.
    pub ly: f64,
    /// Spheres.
    pub particles: Particles,
    /// Solid joints.
    pub joints: Joints,
    /// Upper wall and tool.
    pub walls: Walls,
    /// Broken-joint events, in break order.
    pub events: BreakEvents,
    /// Time series rows.
    pub series: Series,
    /// Trajectory frames.
    pub frames: Frames,
    /// States kept where the abrasion first reached a detached count or a time.
    pub milestones: Milestones,
}

impl Default for System {
    fn default() -> Self {
        System {
            step: 0,
            time: 0.0,
            abrade_start: (-1, 0.0),
            abrade_start_detached: -1,
            compact_calm: Some(0),
            lx: 0.0,
            ly: 0.0,
            particles: Default::default(),
            joints: Default::default(),
            walls: Default::default(),
            events: Default::default(),
            series: Default::default(),
            frames: Default::default(),
            milestones: Default::default(),
        }
    }
}

impl System {
    /// Drops the row that closed the run this state continues. A stage ends with a series
    /// row at its last step (`Engine::record_series`); one off the `every`-step grid and at no
    /// milestone is a row that an uninterrupted run never writes, so a continuation that kept
    /// it would not equal that run. Returns whether a row was dropped.
    pub fn drop_closing_row(&mut self, every: u64) -> bool {
        let closing = self.series.last().is_some_and(|r| {
            r.step == self.step
                && every > 0
                && !(r.step as u64).is_multiple_of(every)
                && !self.milestones.list.iter().any(|m| m.step == r.step)
        });
        if closing {
            self.series.pop();
        }
        closing
    }

    /// Time since abrasion started (0 before).
    pub fn abrasion_time(&self) -> f64 {
        if self.abrade_start.0 < 0 {
            0.0
        } else {
            self.time - self.abrade_start.1
        }
    }

    /// The particles the abrasion has detached, N_d − N_d0, given the current N_d (0 before
    /// abrasion).
    pub fn abraded(&self, n_detached: usize) -> usize {
        if self.abrade_start.0 < 0 || self.abrade_start_detached < 0 {
            0
        } else {
            n_detached.saturating_sub(self.abrade_start_detached as usize)
        }
    }

    /// Number of silica particles (species 0).
    pub fn n_silica(&self) -> usize {
        self.particles.species.iter().filter(|&&s| s == Species::Silica as u8).count()
    }

    /// Mean joints per silica particle: 2 × silica joints / silica particles.
    pub fn joints_per_particle(&self) -> f64 {
        let n = self.n_silica();
        if n == 0 {
            return 0.0;
        }
        let nj = self.joints.kind.iter().filter(|&&k| k == 0).count();
        2.0 * nj as f64 / n as f64
    }

    /// The H5MD box edges of the current state: lx, ly and the top of the spheres (at least 1).
    pub fn box_edges(&self) -> [f64; 3] {
        [self.lx, self.ly, self.z_extent().1.max(1.0)]
    }

    /// Height extent of the non-tool spheres (min and max of centre z ± radius).
    pub fn z_extent(&self) -> (f64, f64) {
        let p = &self.particles;
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for i in 0..p.len() {
            if p.status[i] == Status::Removed as u8 {
                continue;
            }
            lo = lo.min(p.pos[i][2] - p.radius[i]);
            hi = hi.max(p.pos[i][2] + p.radius[i]);
        }
        if lo > hi {
            (0.0, 0.0)
        } else {
            (lo, hi)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_closing_row_off_the_grid_and_at_no_milestone_is_dropped() {
        let row = |step| SeriesRow {
            step,
            ..Default::default()
        };
        let mut sys = System {
            step: 137,
            ..Default::default()
        };
        sys.series = vec![row(50), row(100), row(137)];
        assert!(sys.drop_closing_row(50));
        assert_eq!(sys.series.last().map(|r| r.step), Some(100));
        assert!(!sys.drop_closing_row(50), "the row at 100 is on the grid, and not the state's step");
        // a row at a milestone is one an uninterrupted run writes too
        sys.series.push(row(137));
        sys.milestones.list.push(milestones::Milestone {
            mark: milestones::Mark::Detached(5),
            step: 137,
            time: 0.0,
            n_detached: 5,
            n_broken: 0,
            upper_z: 0.0,
            tool_x: 0.0,
            position: Vec::new(),
            status: Vec::new(),
        });
        assert!(!sys.drop_closing_row(50));
        // on the grid
        sys.step = 150;
        sys.series.push(row(150));
        assert!(!sys.drop_closing_row(50));
        assert_eq!(sys.series.len(), 4);
    }
}
