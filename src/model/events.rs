//! Records that grow during a run: the broken-joint events and the time series.

/// Broken-joint events (`/ssdem/events/joint_breaks`), one entry per break, in break order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BreakEvents {
    /// Step of the break.
    pub step: Vec<i64>,
    /// Time of the break.
    pub time: Vec<f64>,
    /// Joint index.
    pub joint: Vec<u64>,
    /// First particle.
    pub i: Vec<u64>,
    /// Second particle.
    pub j: Vec<u64>,
    /// Midpoint of the two centres (x).
    pub x: Vec<f64>,
    /// Midpoint (y).
    pub y: Vec<f64>,
    /// Midpoint (z).
    pub z: Vec<f64>,
    /// Traction force F_nt at the break.
    pub normal_force: Vec<f64>,
    /// Shear force |F_s| at the break.
    pub shear_force: Vec<f64>,
}

impl BreakEvents {
    /// Number of events.
    pub fn len(&self) -> usize {
        self.step.len()
    }

    /// True when no joint broke.
    pub fn is_empty(&self) -> bool {
        self.step.is_empty()
    }
}

/// One row of the time series.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SeriesRow {
    /// Step.
    pub step: i64,
    /// Time.
    pub time: f64,
    /// Detached silica particles N_d (removed ones included).
    pub detached: i64,
    /// Broken joints N_bj.
    pub broken: i64,
    /// Upper wall height.
    pub upper_z: f64,
    /// Total x force on the tool (the friction force).
    pub force_x: f64,
    /// Total z force on the tool.
    pub force_z: f64,
    /// Kinetic energy of the free spheres (translation and rotation).
    pub kinetic: f64,
}

/// The time series (`/ssdem/series`).
pub type Series = Vec<SeriesRow>;
