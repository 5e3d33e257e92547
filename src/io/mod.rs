//! File formats: LAMMPS data files (`atom_style sphere`), LAMMPS text dumps,
//! extended XYZ in ASE's dialect, and atomic writes. Readers report errors with
//! file, line and field; writers never leave a partial file behind.

pub mod atomic;
pub mod data;
pub mod dump;
pub mod xyz;

/// Formats a float with the shortest representation that reads back bit for bit
/// (Rust's `{:?}`: `0.1`, `1.0`, `1e-20`).
pub(crate) fn exact(x: f64) -> String {
    format!("{x:?}")
}
