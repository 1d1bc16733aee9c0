//! The scene document: one JSON object with a section per concern, shared by every stage
//! (FORMAT.md, "One scene document"). Defaults are MODEL.md's values; every choice the paper
//! leaves open is a key here, never a constant buried in code.
//!
//! Values are in the paper's dimensionless units (§2.6): length R (mean radius), mass M (mean
//! particle mass), stiffness K, time T = sqrt(M/K). [`units`] converts SI inputs.

pub mod json;
pub mod merge;
pub mod units;
pub mod validate;

use serde::{Deserialize, Serialize};

pub use merge::{apply_set, merge_patch, resolve};
pub use validate::validate;

/// The whole scene document.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// Seed of the portable random generator (ChaCha8) used by `generate` and `compact`.
    pub seed: u64,
    /// Periodic box.
    pub domain: Domain,
    /// The first body (§2.1).
    pub silica: Silica,
    /// Contact law (§2.3.1, eq. 1–5).
    pub contact: Contact,
    /// Solid joint law (§2.3.2–2.3.3, eq. 6).
    pub joint: Joint,
    /// Time integration (§2.4, §2.7).
    pub integration: Integration,
    /// Abrasive grains (§3.1.4, Table 1).
    pub abrasive: Abrasive,
    /// The tool: the lower rigid wall of adjacent spheres (§2.1).
    pub tool: Tool,
    /// The upper wall (§2.2).
    pub upper: Upper,
    /// Numerical sintering (§2.5).
    pub sinter: Sinter,
    /// Compaction under the nominal pressure (§2.5, Fig. 4d).
    pub compact: Compact,
    /// Abrasion (§3).
    pub abrade: Abrade,
    /// What the stepping stages record.
    pub output: Output,
    /// Analysis definitions (§3.2).
    pub analyze: Analyze,
    /// Optional SI description of the material, for printing and SI input (§3.1.2–3.1.3).
    pub units: units::Units,
}

/// Periodic box in x and y.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Domain {
    /// Box length along x (the sliding direction).
    pub lx: f64,
    /// Box length along y.
    pub ly: f64,
}

/// The silica sample.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Silica {
    /// Target thickness of the sintered first body; sets the number of spheres.
    pub thickness: f64,
    /// Standard deviation of the radius (mean 1), as a fraction of R (choice: 0.1).
    pub radius_std: f64,
    /// Radii are clipped to mean ± `radius_clip`·std (choice: 3).
    pub radius_clip: f64,
    /// Target solid fraction reached by sintering (paper: 0.65).
    pub packing: f64,
    /// Solid fraction of the loose random state made by `generate`.
    pub loose_packing: f64,
    /// Spheres whose centres lie within this distance of the top move with the upper wall
    /// (choice: 2 R). The top is the body's top surface, the highest sphere's top (where the
    /// wall sits), so the layer's centres lie within about 1 R of the highest centre.
    pub top_layer: f64,
    /// How `generate` numbers the spheres: `"morton"` (the default) along a Morton curve of
    /// cells one mean diameter wide, so that neighbours sit close in memory, or
    /// `"insertion"`, in the order random sequential addition placed them (what every
    /// sample before this key was made with, and what a document without the key means).
    /// Numbering changes the order of the force sums, so the two give different bits.
    #[serde(default = "Silica::insertion")]
    pub order: String,
}

impl Silica {
    /// The order that a document without `silica.order` was generated in.
    fn insertion() -> String {
        "insertion".into()
    }
}

/// Contact law parameters (eq. 1–5).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Contact {
    /// Repulsion stiffness K (eq. 1); the unit of stiffness.
    pub stiffness: f64,
    /// Viscous damping coefficient α < 1 (eq. 3; choice: 0.3).
    pub damping: f64,
    /// Constant adhesion γ̄ (eq. 2; choice: 0).
    pub adhesion: f64,
    /// Coulomb friction coefficient μ of sphere contacts, an extension of the paper's
    /// frictionless law (0: off, costs nothing).
    pub friction: f64,
    /// Regularisation speed of the friction (R/T): below it the tangential force grows
    /// linearly with the sliding speed, above it it is μ·N.
    pub friction_velocity: f64,
}

/// Solid joint parameters (eq. 6).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Joint {
    /// Traction stiffness (equal to K in the paper).
    pub normal_stiffness: f64,
    /// Shear stiffness (equal to K in the paper).
    pub shear_stiffness: f64,
    /// Brittle yield force F̄_y = 2σ_y/E (eq. 26; paper: 1.38e-3).
    pub yield_force: f64,
    /// Surface gap below which two spheres count as touching when joints are made
    /// (choice: 1e-3 R).
    pub bond_gap: f64,
    /// Whether the shear part of the joint is evaluated.
    pub shear: bool,
    /// The shear law of the abrasive grains' (unbreakable) joints: "spring" (choice: a spring
    /// along the whole separation of the action points, each force at its own point;
    /// conservative) or "midpoint" (MODEL.md's silica law, at the midpoint, which lets a
    /// plate of four gain energy without bound: README, "Choices and findings").
    pub abrasive_law: String,
}

/// Time integration.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Integration {
    /// Time step dt = T/N (eq. 13–14; paper: N = 10).
    pub dt: f64,
    /// Verlet skin of the neighbour list; results do not depend on it.
    pub skin: f64,
    /// Time integration: "verlet" (kick–drift–kick velocity Verlet, MODEL.md) or "euler"
    /// (symplectic Euler, first order; for the stability comparison).
    pub scheme: String,
    /// Whether rotations are integrated (off: orientations and angular velocities stay as
    /// they are; torques are still evaluated).
    pub rotation: bool,
}

/// Abrasive grains: plates of spheres bonded by unbreakable joints.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Abrasive {
    /// Number of grains.
    pub grains: usize,
    /// Diameter of each abrasive sphere (Table 1: 2 "little", 4 "big").
    pub sphere_diameter: f64,
    /// Spheres per grain: 1 (sphere), 2 (pair), 3 (triangle) or 4 (2×2 plate, the paper's).
    pub spheres_per_grain: usize,
    /// "flat" (lying on the tool, random in-plane angle) or "random" (uniform 3-D rotation).
    pub orientation: String,
}

/// The tool: a square lattice of adjacent rigid spheres.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Tool {
    /// Diameter of the tool spheres (choice: 2).
    pub sphere_diameter: f64,
}

/// The upper wall.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
#[derive(Default)]
pub struct Upper {
    /// Mass of the wall's single vertical degree of freedom; `null` means the first body's
    /// mass (MODEL.md's choice).
    pub mass: Option<f64>,
}

/// Numerical sintering: compression between two plane walls, then bonding.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Sinter {
    /// Speed of the compressing plane wall.
    pub wall_speed: f64,
    /// Background viscous drag rate (per T) applied during sintering only, to reach rest.
    pub drag: f64,
    /// Compression pauses to relax whenever the ceiling's pressure exceeds this, and stops
    /// (jammed) if it does not relax below half of it.
    pub max_pressure: f64,
    /// A jammed sample is unloaded to this ceiling pressure before the joints are made.
    pub bond_pressure: f64,
    /// Steps between the pressure checks that end the unloading (default 1: within a step
    /// of `bond_pressure`). The pressure falls fast once the ceiling lifts off, so with
    /// checks 50 steps apart, as every sample made before this key, it can overshoot to
    /// 1/100 of `bond_pressure` or to zero, and a body's joints per sphere, hence its
    /// strength, depend on where a check fell (`docs/accuracy.md` §6c). A document
    /// without the key means 1; the pipelines of the committed studies pin 50.
    pub unload_check_every: u64,
    /// Mean kinetic energy per sphere under which the compressed sample is at rest.
    pub rest_kinetic: f64,
    /// Upper bound on the sintering steps.
    pub max_steps: u64,
}

/// Compaction under the nominal pressure.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Compact {
    /// Pressure on the upper wall; `null` means `abrade.pressure`.
    pub pressure: Option<f64>,
    /// Mean kinetic energy per mobile sphere under which the system is at rest.
    pub rest_kinetic: f64,
    /// Upper-wall speed under which the system is at rest.
    pub rest_speed: f64,
    /// Relative imbalance |F_wall − P̄·A|/(P̄·A) under which the wall is at rest.
    pub rest_force: f64,
    /// Steps between two rest checks; rest must hold at 3 checks in a row.
    pub check_every: u64,
    /// Upper bound on the compaction steps.
    pub max_steps: u64,
    /// Clearance between the tool, the grains and the silica when grains are inserted.
    pub gap_margin: f64,
    /// Cap on the upper wall's speed while compacting (0: none).
    pub approach_speed: f64,
    /// Viscous drag rate on the upper wall while compacting, so that the heavy wall comes to
    /// rest instead of bouncing on the grains (0: none), lowered for a body so heavy that it
    /// would hold the approach below `approach_speed` (`stages::compact::approach_drag`).
    /// Abrasion has no such term.
    pub wall_drag: f64,
}

/// Abrasion.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Abrade {
    /// Normal pressure P̄ = P/(2E) on the upper wall (eq. 23; paper: 7e-6).
    pub pressure: f64,
    /// Tool velocity V̄ along +x (eq. 24; paper: 1e-2).
    pub velocity: f64,
    /// Re-circulating flow (§3.1.5): detached silica crossing an x boundary is removed.
    pub recirculate: bool,
    /// Default stop: number of steps when no `--steps`, `--until-time`, `--until-detached`
    /// or `--until-abraded` is given; without `--steps`, also the most steps a run on
    /// `--until-*` takes.
    pub steps: u64,
}

/// Output cadence.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// A series row every this many steps (and one at the end of each stage).
    pub series_every: u64,
    /// A trajectory frame (`/particles/all/position`) every this many steps; 0 records none.
    pub frame_every: u64,
    /// At most this many frames are kept: beyond it, every other frame is dropped and the
    /// interval doubles (see `model::frames`).
    pub max_frames: usize,
    /// `abrade` keeps the exact state (positions, statuses, walls) of the first step at which
    /// the detached count N_d reaches each of these values, for `analyze --at-detached N`
    /// (see `model::milestones`).
    pub milestones_detached: Vec<usize>,
    /// `abrade` keeps the exact state of the first step at which the count detached by the
    /// abrasion itself, N_d − N_d0 (N_d0: detached when the tool started), reaches each of
    /// these values, for `analyze --at-abraded N`: bodies of different thickness start with
    /// different N_d0. Left out of the document when empty (older scenes keep their hashes).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub milestones_abraded: Vec<usize>,
    /// `abrade` keeps the exact state of the first step at which the abrasion time reaches
    /// each of these values, for `analyze --at-time T`.
    pub milestones_time: Vec<f64>,
}

/// Analysis definitions (§3.2, Fig. 9–10).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Analyze {
    /// Width of the depth bins.
    pub bin: f64,
    /// The roughness part ends where the attached density first reaches this fraction of
    /// the bulk density (MODEL.md: 0.9).
    pub bulk_fraction: f64,
}

impl Default for Scene {
    fn default() -> Self {
        Scene {
            seed: 1,
            domain: Domain::default(),
            silica: Silica::default(),
            contact: Contact::default(),
            joint: Joint::default(),
            integration: Integration::default(),
            abrasive: Abrasive::default(),
            tool: Tool::default(),
            upper: Upper::default(),
            sinter: Sinter::default(),
            compact: Compact::default(),
            abrade: Abrade::default(),
            output: Output::default(),
            analyze: Analyze::default(),
            units: units::Units::default(),
        }
    }
}

impl Default for Domain {
    /// 64 × 64: the smallest box whose broken joints and cracks per area and whose decay
    /// length (maximum likelihood) all agree with 80 × 80 within 10 %, 90 % intervals
    /// included (docs/accuracy.md §6g, 14 samples per side). 48 × 48 gives the damage per
    /// area within 10 % too, but a decay length 11.7 % short. The paper's 32 × 32 (MODEL.md;
    /// `pipelines/paper.json` keeps it) breaks 9 % fewer joints and leaves 14 % fewer cracks
    /// per area than 48 × 48 (§6b).
    fn default() -> Self {
        Domain { lx: 64.0, ly: 64.0 }
    }
}

impl Default for Silica {
    fn default() -> Self {
        Silica {
            thickness: 30.0,
            radius_std: 0.1,
            radius_clip: 3.0,
            packing: 0.65,
            loose_packing: 0.25,
            top_layer: 2.0,
            order: "morton".into(),
        }
    }
}

impl Default for Contact {
    fn default() -> Self {
        Contact {
            stiffness: 1.0,
            damping: 0.3,
            adhesion: 0.0,
            friction: 0.0,
            friction_velocity: 1e-4,
        }
    }
}

impl Default for Joint {
    fn default() -> Self {
        Joint {
            normal_stiffness: 1.0,
            shear_stiffness: 1.0,
            yield_force: 1.38e-3,
            bond_gap: 1e-3,
            shear: true,
            abrasive_law: "spring".into(),
        }
    }
}

impl Default for Integration {
    fn default() -> Self {
        Integration {
            dt: 0.1,
            skin: 0.3,
            scheme: "verlet".into(),
            rotation: true,
        }
    }
}

impl Default for Abrasive {
    fn default() -> Self {
        // Table 1, DiscreteBig: 6 grains per 32 × 32, here on the default 64 × 64 (24;
        // 1.195e-3 per grain at P̄ = 7e-6, against 1.19e-3 in the paper)
        Abrasive {
            grains: 24,
            sphere_diameter: 4.0,
            spheres_per_grain: 4,
            orientation: "flat".into(),
        }
    }
}

impl Default for Tool {
    fn default() -> Self {
        Tool { sphere_diameter: 2.0 }
    }
}

impl Default for Sinter {
    fn default() -> Self {
        Sinter {
            wall_speed: 0.02,
            drag: 0.1,
            max_pressure: 1e-4,
            bond_pressure: 5e-6,
            unload_check_every: 1,
            rest_kinetic: 1e-9,
            max_steps: 400_000,
        }
    }
}

impl Default for Compact {
    fn default() -> Self {
        Compact {
            pressure: None,
            rest_kinetic: 1e-8,
            rest_speed: 1e-5,
            rest_force: 0.05,
            check_every: 500,
            max_steps: 400_000,
            gap_margin: 0.01,
            approach_speed: 1e-4,
            wall_drag: 0.05,
        }
    }
}

impl Default for Abrade {
    fn default() -> Self {
        Abrade {
            pressure: 7e-6,
            velocity: 1e-2,
            recirculate: true,
            steps: 300_000,
        }
    }
}

impl Default for Output {
    fn default() -> Self {
        Output {
            series_every: 200,
            frame_every: 1000,
            max_frames: 2000,
            // 600: the paper's N_d = 150 per 32 × 32 (Fig. 10) on the default 64 × 64; 338 is
            // the same damage per area on 48 × 48
            milestones_detached: vec![50, 100, 150, 200, 300, 338, 600],
            milestones_abraded: vec![],
            milestones_time: vec![1e4, 2e4, 3e4, 5e4],
        }
    }
}

impl Default for Analyze {
    fn default() -> Self {
        Analyze {
            bin: 1.0,
            bulk_fraction: 0.9,
        }
    }
}

impl Scene {
    /// The pressure used by `compact`.
    pub fn compact_pressure(&self) -> f64 {
        self.compact.pressure.unwrap_or(self.abrade.pressure)
    }

    /// Every key a document may hold, as a document: the defaults plus the optional keys left
    /// out of the stored document while unused (with placeholder values), for `--set`.
    pub fn every_key() -> serde_json::Value {
        let mut s = Scene::default();
        s.output.milestones_abraded = vec![1];
        s.to_value()
    }

    /// The document as a JSON value (the resolved scene stored in every snapshot).
    pub fn to_value(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("scene serialises")
    }
}
