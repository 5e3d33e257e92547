//! Quench of a configuration to the nearest energy minimum: overlap-free
//! (`E = 0`) below jamming, force-balanced above it. Uses [`Fire`]; a quench
//! that ends on anything but a converged [`crate::minimize::Stop`] is an error.

use crate::error::{Error, Result};
use crate::minimize::{Fire, Outcome};
use crate::neighbors::{Method, NeighborList};
use crate::potential::Harmonic;
use crate::system::System;

/// Default skin of the Verlet lists used by jamflow's own loops.
pub const DEFAULT_SKIN: f64 = 0.3;

/// Quenches `sys` in place with `fire`; errors unless it converged.
pub fn quench(sys: &mut System, fire: &Fire) -> Result<Outcome> {
    let mut list = NeighborList::new(sys, Method::Auto { skin: DEFAULT_SKIN })?;
    let out = fire.minimize(sys, &mut list, Harmonic::default())?;
    if !out.stop.converged() {
        return Err(Error::Blowup(format!(
            "quench did not converge: {:?} after {} iterations (E = {:e}, max |F| = {:e})",
            out.stop, out.iterations, out.energy, out.max_force
        )));
    }
    Ok(out)
}
