//! The force evaluation, designed for bit-identical results with any thread count: each
//! particle's force and torque are sums in a fixed order (its joints in joint-table order,
//! then its contacts in ascending partner order), so no sum depends on how the work was
//! split, on the skin, or on when the list was rebuilt.
//!
//! 1. The joints are evaluated by segments of the joint table, in parallel
//!    ([`super::sums`]): into one slot per joint, or, for large tables, routed (each segment
//!    adds the shares of the spheres it owns straight into their sums, in joint order, and
//!    writes those of spheres shared between segments to side slots).
//! 2. Every candidate contact pair is evaluated independently into its own slot.
//! 3. Each particle then adds its joint slots (or side slots) and its contact slots, in that
//!    fixed order.
//!
//! A contact pair out of reach contributes nothing (an exact +0), so a longer list changes
//! no bit.
//!
//! One file per pass: `forces/joint_pass.rs` (1), `contact_pass.rs` (2) and `gather_pass.rs` (3).

#[cfg(target_arch = "x86_64")]
use super::lanes;
#[cfg(target_arch = "x86_64")]
use super::sums::BLOCK;
use crate::math::V3;
use crate::model::{Particles, Status};

mod contact_pass;
mod gather_pass;
mod joint_pass;

pub use contact_pass::{contacts_kernel, Candidates, TorqueSlot};
pub use gather_pass::{gather, External};
#[cfg(test)]
pub(in crate::engine) use joint_pass::joint_one;
pub use joint_pass::{joints_kernel, PairConstants, Table};

/// Chunk length of the parallel loops (fixed, so chunking never depends on threads).
pub const CHUNK: usize = 512;

// a block of lanes fills one slot block, and segments start on a block
#[cfg(target_arch = "x86_64")]
const _: () = assert!(lanes::W == BLOCK && CHUNK.is_multiple_of(BLOCK));

/// What one joint adds: its force on i (−f on j) and its torques.
#[derive(Clone, Copy, Debug, Default)]
pub struct JointSlot {
    /// Force on i (contact part included when the pair overlaps).
    pub f: V3,
    /// Torque on i.
    pub ti: V3,
    /// Torque on j.
    pub tj: V3,
}

/// Plane walls of the sintering stage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Planes {
    /// Height of the floor.
    pub lo: f64,
    /// Height of the ceiling.
    pub hi: f64,
    /// Velocity of the ceiling.
    pub v_hi: f64,
}

/// Whether the pair (i, j) takes part in nothing: a removed sphere, or two of one rigid part.
#[inline(always)]
fn inert(p: &Particles, i: usize, j: usize) -> bool {
    let (si, sj) = (p.status[i], p.status[j]);
    si == Status::Removed as u8 || sj == Status::Removed as u8 || (si == Status::Layer as u8 && sj == Status::Layer as u8)
}

/// How many joints ahead of the one being evaluated the far sphere is prefetched.
const AHEAD: usize = 32;

/// The sphere count from which the far spheres are prefetched. The joints run in order of
/// their first sphere, which the hardware prefetcher follows; the second sphere's columns
/// and sums are scattered. Once the step's data (about 700 B per sphere) outgrows the last
/// cache level, their loads wait on memory: prefetching them 32 joints ahead gained 10–15 %
/// at 32,000 and 968,000 spheres (docs/performance.md). Below, the data stays cached and
/// the extra instructions cost about 5 %.
pub const PREFETCH_FROM: usize = 16_384;
