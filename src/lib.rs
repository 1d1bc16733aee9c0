//! # ssdem — sub-surface damage by the discrete element method
//!
//! A bonded-sphere DEM model of fused silica under abrasion, after Iordanoff, Battentier,
//! Néauport and Charles, *A discrete element model to investigate sub-surface damage due to
//! surface polishing*, Tribology International 2008 (called "the paper" in these docs; its
//! equations are cited as "eq. N").
//!
//! The crate separates the data, the laws and the pipeline that steps them:
//! - [`scene`]: the one scene document (serde types, defaults, merge, validation, units);
//! - [`model`]: particle and joint sets as structure-of-arrays, walls, grains, events, series;
//! - [`physics`]: the contact law (§2.3.1), the solid joint law (§2.3.2–2.3.3), plane walls;
//! - [`neighbors`]: cell lists and the Verlet list with a skin;
//! - [`integrate`]: the kick–drift–kick velocity Verlet of §2.4;
//! - [`engine`]: the step loop, with a force accumulation that is bit-identical for any thread
//!   count;
//! - [`stages`]: one file per subcommand (generate, sinter, compact, abrade, analyze, run,
//!   inspect);
//! - [`io`]: HDF5 snapshots (H5MD where it fits);
//! - [`analysis`]: detachment, depth profiles, SSD metrics (§3.2).

// Structure-of-arrays code indexes several arrays with one particle index.
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

pub mod analysis;
pub mod engine;
pub mod error;
pub mod integrate;
pub mod io;
pub mod math;
pub mod model;
pub mod neighbors;
pub mod physics;
pub mod progress;
pub mod scene;
#[cfg(target_arch = "x86_64")]
pub(crate) mod simd;

/// Whether the processor can run the four-lane kernels ([`engine`]'s joint lanes and
/// [`integrate`]'s): AVX2. Either path gives the same bits.
pub fn lanes_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    return false;
}
pub mod stages;

/// Version string stored in every file's provenance.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
