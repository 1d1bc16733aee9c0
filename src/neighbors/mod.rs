//! Neighbour search: a cell grid (periodic in x and y, open in z) feeds a Verlet list of
//! candidate contact pairs within R_i + R_j + skin, rebuilt when any sphere has moved more
//! than half the skin. Never O(N²) (the brute-force search exists for tests only).
//!
//! The list is canonical: pairs (i, j) with i < j, sorted by i then j, so that the per-particle
//! force sums (in partner order) do not depend on the skin, the rebuild moments or the
//! thread count.

pub mod brute;
pub mod cells;
pub mod verlet;

pub use verlet::{Exclusions, VerletList};
