//! File I/O: HDF5 snapshots (H5MD 1.1 where it fits; FORMAT.md), written atomically.

pub mod atomic;
pub mod bench_scene;
pub mod h5util;
pub mod lammps;
pub mod mcap;
pub mod snapshot;
pub mod xdmf;

pub use snapshot::{read, write, Provenance, Snapshot};

/// The first eight bytes of every HDF5 file, to name a snapshot given where a JSON document
/// is expected.
pub const HDF5_SIGNATURE: &[u8] = b"\x89HDF\r\n\x1a\n";
