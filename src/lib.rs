//! jamflow: a verification-first reference implementation of sheared soft disks
//! close to jamming (Andreotti, Barrat, Heussinger, PRL 2012).
//!
//! Layers, each one idea: [`geometry`] (the Lees–Edwards box: images, tilt, flip),
//! [`system`] (particles, generator), [`potential`] (exact harmonic pair sum),
//! [`neighbors`] (cell and Verlet lists), [`minimize`] (FIRE 2.0, CG),
//! [`quench`], [`io`] (LAMMPS data/dump, extended XYZ, atomic writes).

pub mod analyze;
pub mod checkpoint;
pub mod cli;
pub mod dynamics;
pub mod error;
pub mod export;
pub mod fit;
pub mod fuzzing;
pub mod geometry;
pub mod interrupt;
pub mod io;
pub mod minimize;
pub mod neighbors;
pub mod observe;
pub mod plot;
pub mod potential;
pub mod qs;
pub mod quench;
pub mod reproduce;
#[cfg(target_arch = "x86_64")]
pub(crate) mod simd;
pub mod system;

pub use error::{Error, Result};
pub use geometry::{ShearBox, Vec2};
pub use system::System;
