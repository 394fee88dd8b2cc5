//! Recordings a lab already has, read into the program's own samples: APDM Opal HDF5 files
//! ([`apdm`], in builds with the `apdm` feature). `contingency import` (src/cli/import.rs)
//! runs the movement detector over them.

#[cfg(feature = "apdm")]
pub mod apdm;
