//! File I/O: HDF5 snapshots (H5MD 1.1 where it fits; FORMAT.md), written atomically.

pub mod atomic;
pub mod bench_scene;
pub mod h5util;
pub mod lammps;
pub mod mcap;
pub mod snapshot;
pub mod xdmf;

pub use snapshot::{read, write, Provenance, Snapshot};
