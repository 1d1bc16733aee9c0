//! Trajectory frames (`/particles/all` in the snapshot): positions, statuses and box edges
//! recorded every `output.frame_every` steps, at absolute step numbers, so that a continued or
//! resumed run records exactly the frames of an uninterrupted one.
//!
//! Memory stays bounded by `output.max_frames`: when a new frame would exceed it, every other
//! frame is dropped (those off the doubled interval) and the interval doubles. The trajectory
//! then still covers the whole lineage, at a coarser cadence. A paper-sized sample (≈ 6,000
//! spheres, 25 bytes per sphere and frame) stays under 0.3 GB at the defaults.

use crate::math::V3;

/// How often frames are recorded and how many are kept (`output.frame_every`,
/// `output.max_frames`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cadence {
    /// A frame every this many steps (0: none).
    pub every: u64,
    /// The most frames kept (at least 2).
    pub max_frames: usize,
}

impl Default for Cadence {
    fn default() -> Self {
        Cadence { every: 0, max_frames: 2 }
    }
}

/// Recorded trajectory frames of one particle set (N fixed; a change of N restarts them).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frames {
    /// The cadence asked for (`output.frame_every`) when these frames were recorded.
    pub base_every: u64,
    /// The current interval: `base_every` × 2^k after k thinnings.
    pub interval: u64,
    /// Spheres per frame.
    pub n: usize,
    /// Step of each frame.
    pub step: Vec<i64>,
    /// Time of each frame.
    pub time: Vec<f64>,
    /// Box edges of each frame (lx, ly, top of the spheres).
    pub edges: Vec<V3>,
    /// Positions, frame after frame (`n` per frame).
    pub position: Vec<V3>,
    /// Status codes, frame after frame (`n` per frame).
    pub status: Vec<u8>,
}

impl Frames {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.step.len()
    }

    /// True when no frame is recorded.
    pub fn is_empty(&self) -> bool {
        self.step.is_empty()
    }

    /// Whether a frame is due at `step` for the cadence `c` (never when `c.every` is 0).
    pub fn due(&self, step: i64, c: &Cadence) -> bool {
        let every = c.every;
        if every == 0 || step < 0 {
            return false;
        }
        let interval = if self.base_every == every && self.interval > 0 {
            self.interval
        } else {
            every
        };
        (step as u64).is_multiple_of(interval)
    }

    /// Records a frame (the caller checks [`Frames::due`]). Frames of another particle count or
    /// cadence are dropped first; beyond `max_frames` the trajectory is thinned.
    pub fn record(&mut self, step: i64, time: f64, edges: V3, position: &[V3], status: &[u8], c: &Cadence) {
        let every = c.every;
        if self.n != position.len() || self.base_every != every {
            *self = Frames {
                base_every: every,
                interval: every,
                n: position.len(),
                ..Default::default()
            };
        }
        if self.step.last() == Some(&step) {
            return;
        }
        self.step.push(step);
        self.time.push(time);
        self.edges.push(edges);
        self.position.extend_from_slice(position);
        self.status.extend_from_slice(status);
        while self.len() > c.max_frames.max(2) {
            self.thin();
        }
    }

    /// Overwrites the positions of the last frame with `position` if that frame is of `step`
    /// (a stage that moves spheres after the step, as sintering's squeeze does, keeps each
    /// frame the state at the end of its step).
    pub fn refresh_last(&mut self, step: i64, position: &[V3]) {
        if self.step.last() == Some(&step) && position.len() == self.n {
            let k = self.step.len() - 1;
            self.position[k * self.n..(k + 1) * self.n].copy_from_slice(position);
        }
    }

    /// Keeps the frames on the doubled interval and doubles it.
    fn thin(&mut self) {
        let every = 2 * self.interval;
        let n = self.n;
        let keep: Vec<usize> = (0..self.len()).filter(|&f| (self.step[f] as u64).is_multiple_of(every)).collect();
        for (to, &from) in keep.iter().enumerate() {
            self.step[to] = self.step[from];
            self.time[to] = self.time[from];
            self.edges[to] = self.edges[from];
            self.position.copy_within(from * n..(from + 1) * n, to * n);
            self.status.copy_within(from * n..(from + 1) * n, to * n);
        }
        let k = keep.len();
        self.step.truncate(k);
        self.time.truncate(k);
        self.edges.truncate(k);
        self.position.truncate(k * n);
        self.status.truncate(k * n);
        self.interval = every;
    }

    /// Positions of frame `f`.
    pub fn positions(&self, f: usize) -> &[V3] {
        &self.position[f * self.n..(f + 1) * self.n]
    }

    /// Statuses of frame `f`.
    pub fn statuses(&self, f: usize) -> &[u8] {
        &self.status[f * self.n..(f + 1) * self.n]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(frames: &mut Frames, steps: std::ops::Range<i64>, every: u64, max: usize) {
        let c = Cadence { every, max_frames: max };
        for s in steps {
            if frames.due(s, &c) {
                let p = [[s as f64, 0.0, 0.0]; 2];
                frames.record(s, s as f64 * 0.1, [1.0, 1.0, 1.0], &p, &[0, 1], &c);
            }
        }
    }

    #[test]
    fn frames_fall_on_absolute_steps_and_continuations_match() {
        let mut one = Frames::default();
        run(&mut one, 0..1000, 10, 1000);
        assert_eq!(one.len(), 100);
        assert_eq!(one.positions(7)[1][0], 70.0);
        let mut two = Frames::default();
        run(&mut two, 0..437, 10, 1000);
        run(&mut two, 437..1000, 10, 1000);
        assert_eq!(one, two);
    }

    #[test]
    fn thinning_bounds_the_count_and_keeps_the_whole_run() {
        let mut f = Frames::default();
        run(&mut f, 0..10_001, 10, 64);
        assert!(f.len() <= 64, "{}", f.len());
        assert_eq!(f.step[0], 0);
        assert!(*f.step.last().unwrap() > 9000);
        assert!(f.step.windows(2).all(|w| (w[1] - w[0]) as u64 == f.interval));
        assert!(f.interval.is_multiple_of(10) && (f.interval / 10).is_power_of_two());
        for k in 0..f.len() {
            assert_eq!(f.positions(k)[0][0], f.step[k] as f64);
            assert_eq!(f.statuses(k), &[0, 1]);
        }
        // the same thinning happens in pieces
        let mut g = Frames::default();
        run(&mut g, 0..3333, 10, 64);
        run(&mut g, 3333..10_001, 10, 64);
        assert_eq!(f, g);
    }

    #[test]
    fn a_new_particle_count_or_cadence_restarts_the_frames() {
        let mut f = Frames::default();
        run(&mut f, 0..100, 10, 100);
        let c = Cadence {
            every: 10,
            max_frames: 100,
        };
        f.record(100, 10.0, [1.0; 3], &[[0.0; 3]; 3], &[0; 3], &c);
        assert_eq!((f.len(), f.n), (1, 3));
        run(&mut f, 101..200, 20, 100);
        assert_eq!((f.len(), f.base_every), (4, 20));
    }
}
