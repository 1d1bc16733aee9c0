//! The snapshot file (FORMAT.md): a self-describing HDF5 file holding the complete state, the
//! joints with their anchors, the break events, the series, the resolved scene and the
//! provenance. Every float is stored in full f64 precision, so that a continuation reads the
//! state back and recomputes nothing.

use super::atomic::sha256_file;
use crate::error::Result;
use crate::model::System;
use crate::scene::Scene;
use std::path::Path;

mod milestones;
mod read;
mod write;

pub use read::read;
pub use write::write;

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
    /// Checkpoints only: the SHA-256 of the ssdem executable that wrote it ("" before the
    /// attribute), so that a resume by another build says that it splices two builds.
    pub resume_binary: String,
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

/// The unit of a milestone's `value` for each `kind` (index): N_d is a count, the abrasion
/// time is in T, N_d − N_d0 is a count. Written as the `unit_by_kind` attribute of `value`.
pub const MILESTONE_UNITS: [&str; 3] = ["1", "T", "1"];

/// SHA-256 of a snapshot file (for provenance).
pub fn sha256(path: &Path) -> Result<String> {
    sha256_file(path)
}
