//! Quench of a configuration to the nearest energy minimum: force-balanced
//! everywhere, and with [`quench_cg`] overlap-free (`E = 0` exactly) below
//! jamming. [`quench`] uses [`Fire`] through the reference pair sum (every
//! configuration jamflow's presets and references were made with); it stops at
//! `‖F‖ < ftol`, which below jamming leaves rounding-level overlaps (N = 256,
//! φ = 0.80, seed 7: `E = 9.6·10⁻²¹`, 426 pairs overlapping by ≈ 5·10⁻¹², which
//! [`crate::potential`] counts as contacts, so `forces` reports Z = 3.33 where
//! the CG quench has Z = 0). [`quench_cg`] uses [`Cg`] through the fast
//! frozen-pair path (`DiskObjective::new`) on the QS protocol's surrogate (radii
//! inflated by [`crate::qs::DEFAULT_MARGIN`] until the true energy is exactly
//! zero), so below jamming it ends at `E = 0` exactly, and it is far faster
//! (N = 16384: 6.3 s against 6 min 50 s at φ = 0.86, 2026-12-17; 2.4 s against
//! 168 s at φ = 0.836, 2026-12-22, on another machine of the kind, where it
//! measured 2.1 s against 126 s on 2026-12-17). A quench that ends on anything
//! but a converged [`crate::minimize::Stop`] is an error; positions end wrapped
//! into the box.

use crate::error::{Error, Result};
use crate::minimize::{Cg, DiskObjective, Fire, Outcome};
use crate::neighbors::{Method, NeighborList};
use crate::potential::Harmonic;
use crate::system::System;

/// Default skin of the Verlet lists used by jamflow's own loops.
pub const DEFAULT_SKIN: f64 = 0.3;

/// Quenches `sys` in place with `fire`; errors unless it converged.
pub fn quench(sys: &mut System, fire: &Fire) -> Result<Outcome> {
    quench_reporting(sys, fire, &mut |_| {})
}

/// [`quench`], reporting the FIRE iterations so far to `progress` now and then
/// ([`Fire::minimize_reporting`]; the result is the same bit for bit).
pub fn quench_reporting(
    sys: &mut System,
    fire: &Fire,
    progress: &mut dyn FnMut(u64),
) -> Result<Outcome> {
    let mut list = NeighborList::new(sys, Method::Auto { skin: DEFAULT_SKIN })?;
    let out = fire.minimize_reporting(sys, &mut list, Harmonic::default(), progress)?;
    converged(out)
}

/// Quenches `sys` in place with `cg` on the fast path (skin [`DEFAULT_SKIN`],
/// surrogate margin [`crate::qs::DEFAULT_MARGIN`]); errors unless it converged.
pub fn quench_cg(sys: &mut System, cg: &Cg) -> Result<Outcome> {
    let mut x = DiskObjective::flatten(sys);
    let out = DiskObjective::run_fast(
        sys,
        Harmonic::default(),
        DEFAULT_SKIN,
        crate::qs::DEFAULT_MARGIN,
        |obj| cg.minimize_objective(obj, &mut x),
    )?;
    DiskObjective::unflatten(&x, sys);
    sys.wrap_all(0.0);
    converged(out)
}

fn converged(out: Outcome) -> Result<Outcome> {
    if !out.stop.converged() {
        return Err(Error::Blowup(format!(
            "quench did not converge: {:?} after {} iterations (E = {:e}, max |F| = {:e})",
            out.stop, out.iterations, out.energy, out.max_force
        )));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::minimize::{ForceNorm, Stop};
    use crate::potential::{evaluate, Pairs};

    /// The progress callback sees the iteration count every
    /// [`crate::minimize::PROGRESS_EVERY`] moves and changes nothing.
    #[test]
    fn reporting_progress_leaves_the_quench_bit_for_bit() {
        let mut a = System::bidisperse(256, 0.84, 5).unwrap();
        let mut b = a.clone();
        let plain = quench(&mut a, &Fire::default()).unwrap();
        let mut seen = Vec::new();
        let reported = quench_reporting(&mut b, &Fire::default(), &mut |k| seen.push(k)).unwrap();
        assert_eq!(plain, reported);
        assert_eq!(a.pos, b.pos);
        let every = crate::minimize::PROGRESS_EVERY;
        assert!(plain.iterations >= 2 * every, "{}", plain.iterations);
        let want: Vec<u64> = (1..=plain.iterations / every).map(|k| k * every).collect();
        assert_eq!(seen, want);
    }

    /// Both quenches end at a minimum by the all-images oracle: `E = 0` below
    /// jamming, `max_i |F_i| < ftol` (within rounding) above, wrapped positions.
    #[test]
    fn fire_and_cg_quenches_reach_a_minimum() {
        for (phi, seed) in [(0.80, 1u64), (0.88, 2)] {
            for cg in [false, true] {
                let mut s = System::bidisperse(128, phi, seed).unwrap();
                let out = if cg {
                    let mut c = Cg::default();
                    c.criteria.force_norm = ForceNorm::Max;
                    quench_cg(&mut s, &c)
                } else {
                    quench(&mut s, &Fire::default())
                }
                .unwrap();
                let ev = evaluate(&s, Pairs::AllImages, Harmonic::default(), false);
                let fmax = ev.forces.iter().map(|f| f.norm()).fold(0.0, f64::max);
                if phi < 0.84 && cg {
                    assert_eq!(out.stop, Stop::ZeroEnergy, "{out:?}");
                    assert_eq!(ev.energy, 0.0);
                } else if phi < 0.84 {
                    // FIRE on the true energy: E = 0 or a force-balanced
                    // rounding-level remnant.
                    assert!(ev.energy < 1e-15, "{out:?}");
                } else {
                    assert!(ev.energy > 1e-3, "cg {cg}: {out:?}");
                    assert!(fmax < 2e-12, "cg {cg}: oracle max |F| {fmax:e}, {out:?}");
                }
                let l = s.cell.side();
                assert!(s.pos.iter().all(|r| (0.0..l).contains(&r.x)), "wrapped");
            }
        }
    }
}
