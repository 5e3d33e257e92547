//! Sheared molecular dynamics: velocity Verlet in LAMMPS's order, with drag or
//! pairwise (LF) dissipation, a Verlet list of its own, guard rails and an energy
//! ledger.
//!
//! Contract:
//! - One step ([`Md::step`]) is, operation by operation (DESIGN §4, "One MD step in
//!   LAMMPS"; `m = 1`):
//!   1. `v ← v + (dt/2) F(t)`; `x ← x + dt v` (half kick with the force of the
//!      previous step, drift);
//!   2. wrap into `[0, L)²` with the `remap v` rule ([`crate::ShearBox::wrap`]:
//!      crossing `y = L` gives `y −= L, x −= t, v_x −= γ̇L`). Particles live in
//!      the rectangle `[0, L)²`, so a tilt flip moves none;
//!   3. neighbour update: rebuild when the bound on the change of any pair
//!      distance since the build (peculiar motion, the streaming shell and the box
//!      lag; independent of L) reaches the skin, repack when it has grown by
//!      skin/16 since the last partition (see [`verlet`]);
//!   4. conservative pair forces at `x(t+dt)` in the box of the *previous* step
//!      (the tilt is not yet advanced);
//!   5. dissipative forces with `x(t+dt)` and the half-step velocities `v(t+dt/2)`:
//!      drag `F_i = −ζ c_i |c_i|^(ν−1)`, `c_i = v_i − γ̇ y_i x̂` (0 at `c = 0`), or LF
//!      `f^d_ij(on i) = −ζ r̂_ij (r̂_ij · v_ij)` for every pair with surface gap
//!      `r − σ_ij` below the LF gap `a` (`a = 0`: the overlapping pairs) with the
//!      boundary-corrected `v_ij = v_i − v_j − n_y γ̇L x̂`;
//!   6. `v ← v + (dt/2) F(t+dt)`;
//!   7. box strain `γ = γ_origin + γ̇ dt (step − step_origin)` (LAMMPS's
//!      `tilt = tilt₀ + γ̇L(t − t₀)`: no accumulated rounding).
//! - The dissipative forces see `v(t+dt/2)`, so the scheme is the leapfrog
//!   `v_{n+½} = v_{n−½} + dt F(x_n, v_{n−½})`: explicit Euler in the friction, hence
//!   *first* order in `dt` for dissipative trajectories (second order for NVE). The
//!   energy ledger ([`Ledger`]) is nevertheless second order, because it books the
//!   power of the forces actually applied (see [`crate::observe::Sample`]).
//! - Parameters are validated before anything runs ([`MdParams::validate`]):
//!   `dt > 0`, `ζ ≥ 0`, `ν > 0`, skin ≥ 0, everything finite, and a dissipative
//!   update that is stable at all: `ζ dt < 2` for ν = 1 drag, `ζ dt < 1` for LF
//!   ([`DRAG_ZETA_DT_MAX`], [`LF_ZETA_DT_MAX`]), else
//!   [`crate::Error::InvalidParameter`]. [`MdParams::warnings`] lists the
//!   parameters under which the dissipative update is an artefact of dt although
//!   it is stable (the energy ledger cannot see it: it books the power as
//!   applied). The derivation is at [`MdParams::warnings`].
//! - A step that produces a non-physical state stops the run with
//!   [`crate::Error::Blowup`] naming the step and the particle id(s) ([`Guard`]);
//!   [`Md::last_good`] then holds the newest snapshot that passed every check.
//! - Particles are reordered along the cell grid at every list rebuild (cache
//!   locality); [`Md::system`] and every output are in id order.
//! - No allocation per step; the whole state is serialisable ([`MdState`]) so a
//!   restart continues bit for bit.
//! - [`Md::sample_at`] evaluates a given state (forces at its positions and
//!   velocities, in its box) with the same pair kernel and sample code as the
//!   steps and the setup, without stepping: how `jamflow analyze --lf` computes
//!   the LF observables of dump frames.

mod engine;
mod kernel;
mod kick;
pub use kick::power_factors;
pub mod verlet;

pub use engine::{Ledger, Md, MdState};

use crate::error::{readable, Error, Result};
use serde::{Deserialize, Serialize};

/// The dissipation model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Dissipation {
    /// No dissipation (plain NVE when the shear rate is 0).
    None,
    /// Drag against the streaming flow: `F_i = −ζ c_i |c_i|^(ν−1)`, `ν > 0`.
    Drag { zeta: f64, nu: f64 },
    /// Pairwise normal damping `f^d_ij = −ζ r̂ (r̂·v_ij)` of every pair whose
    /// surface gap `r − σ_ij` is below `gap`: `gap = 0` damps the overlapping
    /// pairs only (contact damping, LAMMPS's granular `damping velocity`); a
    /// `gap > 0` damps neighbours across a liquid film as well, the paper's
    /// "lubrication-like force between neighbouring particles" (its Eq. 4).
    Lf {
        zeta: f64,
        /// Largest surface gap of a damped pair (≥ 0; 0 in files written before
        /// it existed).
        #[serde(default)]
        gap: f64,
    },
}

impl Dissipation {
    /// The exponent `ν` of the stress–rate law `σ = η γ̇^ν`: the drag exponent, and
    /// 1 for LF and for no dissipation (the LF force is linear in velocity).
    pub fn nu(&self) -> f64 {
        match *self {
            Dissipation::Drag { nu, .. } => nu,
            _ => 1.0,
        }
    }

    /// The friction coefficient ζ (0 for [`Dissipation::None`]).
    pub fn zeta(&self) -> f64 {
        match *self {
            Dissipation::Drag { zeta, .. } | Dissipation::Lf { zeta, .. } => zeta,
            Dissipation::None => 0.0,
        }
    }

    /// Contact damping: LF on the overlapping pairs only (`gap = 0`).
    pub fn lf(zeta: f64) -> Self {
        Dissipation::Lf { zeta, gap: 0.0 }
    }

    /// The largest surface gap of a pair the dissipation acts on, beyond
    /// contact: the LF `gap`, 0 for every other model.
    pub fn pair_gap(&self) -> f64 {
        match *self {
            Dissipation::Lf { gap, .. } => gap,
            _ => 0.0,
        }
    }
}

/// Limits beyond which a step is a blow-up ([`crate::Error::Blowup`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Guard {
    /// Largest allowed overlap `1 − r/σ_ij` of any pair (default 0.5: half a contact
    /// distance; a healthy sheared run near jamming stays below ≈ 0.1).
    pub max_overlap: f64,
    /// Largest allowed peculiar displacement per step `|c_i| dt` (default 0.5 small
    /// diameters).
    pub max_step_displacement: f64,
    /// Largest allowed `(K_pec + U)/N` (default 10ε: far above any state the
    /// model reaches at sane parameters).
    pub max_energy_per_particle: f64,
    /// A snapshot of the state is kept every this many steps for
    /// [`Md::last_good`] (default 1000; 0 disables snapshots).
    pub snapshot_every: u64,
}

impl Default for Guard {
    fn default() -> Self {
        Self {
            max_overlap: 0.5,
            max_step_displacement: 0.5,
            max_energy_per_particle: 10.0,
            snapshot_every: 1000,
        }
    }
}

/// Parameters of a sheared MD run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MdParams {
    /// Time step.
    pub dt: f64,
    /// Shear rate γ̇ (any sign; 0 for no shear).
    pub rate: f64,
    /// Dissipation model.
    pub dissipation: Dissipation,
    /// Verlet skin (default 0.3).
    pub skin: f64,
    /// Blow-up limits.
    pub guard: Guard,
}

/// Largest drag exponent: the range in which `|c|^ν`, `γ̇^ν` and `|Δ|^(1+ν)` stay
/// inside f64 for every magnitude in `[10⁻²⁰, 10²⁰]` (the paper studies
/// ν = 2/3 … 4/3).
pub const MAX_NU: f64 = 10.0;

/// A drag exponent must be finite and lie in `(0, MAX_NU]` ([`MAX_NU`]).
pub fn check_nu(nu: f64) -> Result<()> {
    if nu.is_finite() && nu > 0.0 && nu <= MAX_NU {
        Ok(())
    } else {
        Err(Error::param(
            "nu",
            nu,
            format!("the drag exponent must lie in (0, {MAX_NU}]"),
        ))
    }
}

/// The friction coefficient ζ of either dissipation model: finite and ≥ 0.
fn check_zeta(zeta: f64) -> Result<()> {
    crate::error::finite("zeta", zeta)?;
    if zeta < 0.0 {
        return Err(Error::param(
            "zeta",
            zeta,
            "the friction coefficient must be ≥ 0",
        ));
    }
    Ok(())
}

/// Largest `ζ dt` (excluded) of ν = 1 drag: the update `c ← (1 − ζ dt) c` is
/// unstable beyond (derivation at [`MdParams::warnings`]; `m = 1`).
pub const DRAG_ZETA_DT_MAX: f64 = 2.0;

/// Largest strain of one step (excluded), `|γ̇|·dt` in MD ([`MdParams::validate`])
/// and `|γ₀|` in QS ([`crate::qs::check_gamma0`]): at `½` one step moves the
/// tilt by half a box and a disk at the top of the box by half a box against
/// one at the bottom, so the step resolves nothing of the shear (MD needs
/// `|γ̇| dt ≪ 1`; the paper's largest is 5·10⁻³, its QS step 5·10⁻⁵), and
/// LAMMPS loses atoms that move a box or more in one step (`rate 1e300`:
/// "Non-numeric atom coords" at step 0).
pub const MAX_STEP_STRAIN: f64 = 0.5;

/// Largest `ζ dt` (excluded) of LF damping: a single contact's normal relative
/// velocity goes as `u ← (1 − 2ζ dt) u`, unstable beyond (derivation at
/// [`MdParams::warnings`]; `m = 1`).
pub const LF_ZETA_DT_MAX: f64 = 1.0;

/// Contacts per disk up to which the LF update must be stable before
/// [`MdParams::warnings`] stays silent: `ζ dt < 2/(2·6) = 1/6`.
pub const LF_WARN_CONTACTS: f64 = 6.0;

/// Largest drag 2-cycle speed in units of the shear rate, `Δ₂ = c₂/|γ̇|`, before
/// [`MdParams::warnings`] flags it (the bins of `P(Δ_y)` are 0.1 wide).
pub const DRAG_CYCLE_DELTA_WARN: f64 = 0.1;

impl Dissipation {
    /// The speed `c₂ = (ζ dt/2)^(1/(1−ν))` at which the explicit drag update maps
    /// `c` to `−c` (a 2-cycle; [`MdParams::warnings`]), for drag with `ν ≠ 1` and
    /// `ζ > 0`; `None` otherwise.
    pub fn drag_cycle_speed(&self, dt: f64) -> Option<f64> {
        match *self {
            Dissipation::Drag { zeta, nu } if nu != 1.0 && zeta > 0.0 => {
                Some((0.5 * zeta * dt).powf(1.0 / (1.0 - nu)))
            }
            _ => None,
        }
    }
}

impl MdParams {
    /// Parameters with the default skin (0.3) and guard.
    pub fn new(dt: f64, rate: f64, dissipation: Dissipation) -> Self {
        Self {
            dt,
            rate,
            dissipation,
            skin: crate::quench::DEFAULT_SKIN,
            guard: Guard::default(),
        }
    }

    /// Checks every parameter: `dt > 0`, `ζ ≥ 0`, `ν > 0`, `skin ≥ 0`, guard limits
    /// positive, all finite; `ζ dt <` [`DRAG_ZETA_DT_MAX`] for ν = 1 drag and
    /// `ζ dt <` [`LF_ZETA_DT_MAX`] for LF (the dissipative update diverges
    /// otherwise; [`MdParams::warnings`]).
    pub fn validate(&self) -> Result<()> {
        let fin = |name: &'static str, x: f64| crate::error::finite(name, x).map(|_| ());
        fin("dt", self.dt)?;
        if self.dt <= 0.0 {
            return Err(Error::param(
                "dt",
                self.dt,
                "the time step must be positive",
            ));
        }
        fin("rate", self.rate)?;
        let step_strain = self.rate.abs() * self.dt;
        if !(step_strain < MAX_STEP_STRAIN) {
            return Err(Error::param(
                "rate",
                self.rate,
                format!(
                    "the strain of one step, |rate|·dt = {} (dt = {}), must be below \
                     {MAX_STEP_STRAIN}: a step would shear the box by half its side or more, \
                     which resolves nothing of the flow (LAMMPS loses atoms that move a box \
                     in one step); use |rate| < {}",
                    readable(step_strain),
                    readable(self.dt),
                    readable(MAX_STEP_STRAIN / self.dt)
                ),
            ));
        }
        fin("skin", self.skin)?;
        if self.skin < 0.0 {
            return Err(Error::param("skin", self.skin, "must be ≥ 0"));
        }
        match self.dissipation {
            Dissipation::None => {}
            Dissipation::Drag { zeta, nu } => {
                check_zeta(zeta)?;
                check_nu(nu)?;
                let b = zeta * self.dt;
                if nu == 1.0 && b >= DRAG_ZETA_DT_MAX {
                    return Err(Error::param(
                        "zeta",
                        zeta,
                        format!(
                            "ζ·dt = {} (dt = {}) is ≥ {DRAG_ZETA_DT_MAX}: the ν = 1 drag update \
                             c ← (1 − ζ dt) c amplifies the peculiar velocities every step; \
                             use dt < {DRAG_ZETA_DT_MAX}/ζ (below 1/ζ = {} for a velocity that is \
                             not reversed every step)",
                            readable(b),
                            readable(self.dt),
                            readable(1.0 / zeta)
                        ),
                    ));
                }
            }
            Dissipation::Lf { zeta, gap } => {
                check_zeta(zeta)?;
                crate::error::finite("lf_gap", gap)?;
                if gap < 0.0 {
                    return Err(Error::param(
                        "lf_gap",
                        gap,
                        "the largest damped surface gap must be ≥ 0 (0: contacts only)",
                    ));
                }
                let b = zeta * self.dt;
                if b >= LF_ZETA_DT_MAX {
                    return Err(Error::param(
                        "zeta",
                        zeta,
                        format!(
                            "ζ·dt = {} (dt = {}) is ≥ {LF_ZETA_DT_MAX}: the LF damping update \
                             u ← (1 − 2ζ dt) u of a contact's normal relative velocity amplifies \
                             it every step; use dt < 2/(ζ (Z_i + Z_j)) for disks with Z_i, Z_j \
                             damped pairs, e.g. dt < {} for {LF_WARN_CONTACTS} each",
                            readable(b),
                            readable(self.dt),
                            readable(1.0 / (LF_WARN_CONTACTS * zeta))
                        ),
                    ));
                }
            }
        }
        let g = &self.guard;
        for (name, x) in [
            ("guard.max_overlap", g.max_overlap),
            ("guard.max_step_displacement", g.max_step_displacement),
            ("guard.max_energy_per_particle", g.max_energy_per_particle),
        ] {
            if x.is_nan() || x <= 0.0 {
                return Err(Error::param(name, x, "must be positive"));
            }
        }
        Ok(())
    }

    /// The parameters under which the explicit dissipative update is stable but
    /// an artefact of dt, one message each (empty for sane parameters; call
    /// after [`MdParams::validate`]).
    ///
    /// Derivation (`m = 1`). The dissipative force of step `n+1` sees
    /// `c̃_{n+1} = v_{n+½} − γ̇ y_{n+1} x̂`, and `v_{n+3/2} = v_{n+½} + dt (F^c +
    /// F^d(c̃_{n+1}))` (module doc: leapfrog in the velocities), so
    /// `c̃_{n+2} = c̃_{n+1} + dt F^d(c̃_{n+1}) + dt F^c − γ̇ dt v_{y,n+3/2} x̂`.
    /// The last term couples `x` to `y` one way only (a triangular matrix), so
    /// the friction's stability is that of the map `g(c) = c + dt F^d(c)`:
    /// - drag, ν = 1: `g(c) = (1 − ζ dt) c`. It decays monotonically for
    ///   `ζ dt < 1`, in one step at `ζ dt = 1`, reverses sign every step while
    ///   decaying for `1 < ζ dt < 2` (warned: the friction overshoots, and the
    ///   trajectory is the integrator's), and does not decay for `ζ dt ≥ 2`
    ///   (refused, [`DRAG_ZETA_DT_MAX`]). With a contact, `F^c = −ω² x`, the pair
    ///   `(x_{n+1}, dt v_{n+½})` evolves by `[[1, 1], [−ω²dt², 1 − ζdt − ω²dt²]]`,
    ///   trace `2 − ζdt − ω²dt²`, determinant `1 − ζdt`; Jury's conditions give
    ///   stability iff `0 < ζ dt < 2` and `2ζ dt + ω²dt² < 4`: contacts tighten
    ///   the bound by `ω²dt²/2`, ≈ 0.005 for a pair of small disks at dt = 0.05
    ///   (`ω² = 2k/m`, `k = 2ε/σ² = 2`).
    /// - drag, ν ≠ 1: `g(c) = c (1 − ζ dt |c|^(ν−1))`, whose factor is below −1
    ///   where `ζ dt |c|^(ν−1) > 2`. `g(±c₂) = ∓c₂` at
    ///   `c₂ = (ζ dt/2)^(1/(1−ν))` ([`Dissipation::drag_cycle_speed`]): a 2-cycle
    ///   with multiplier `g'(c₂)² = (1 − 2ν)²`, attracting for ν < 1 and
    ///   repelling for ν > 1. For ν < 1, speeds below `c₂` grow and speeds above
    ///   shrink: a particle does not come to rest in the flow but rattles at
    ///   `|c| ≈ c₂` (the same update as LAMMPS's `fix addforce`, so LAMMPS does
    ///   the same: a property of the explicit scheme, not of the model). Warned
    ///   when `Δ₂ = c₂/|γ̇|` exceeds [`DRAG_CYCLE_DELTA_WARN`]. For ν > 1, speeds
    ///   above `c₂` diverge; warned when `c₂` lies below the guard's speed limit
    ///   `max_step_displacement/dt`. Nothing is refused for ν ≠ 1: whether it
    ///   matters depends on the speeds the run reaches.
    /// - LF, `f^d_i = −ζ r̂ (r̂·v_ij)`: an isolated contact's normal relative
    ///   velocity `u = r̂·v_ij` goes as `u ← (1 − 2ζ dt) u`. With many contacts,
    ///   `v ← v − ζ dt D v`, `D = Σ_contacts b bᵀ`, `b = (e_i − e_j) ⊗ r̂`
    ///   (positive semi-definite), stable iff `ζ dt λ_max(D) < 2`. `λ_max(D) ≥ 2`
    ///   for any contact (`bᵀDb ≥ |b|⁴`, `|b|² = 2`), so `ζ dt < 1` is necessary
    ///   (refused otherwise, [`LF_ZETA_DT_MAX`]); `λ_max(D) = λ_max(BBᵀ)` (rows
    ///   `bᵀ`) has 2 on the diagonal and `±r̂_a·r̂_b` between contacts that share
    ///   a disk, so Gershgorin gives `λ_max ≤ max_contacts (Z_i + Z_j)`, `Z_i`
    ///   the contacts of disk `i`: `ζ dt (Z_i + Z_j) < 2` for every contact is
    ///   sufficient. Warned when it fails for 6 contacts per disk
    ///   ([`LF_WARN_CONTACTS`]), `ζ dt ≥ 1/6`.
    pub fn warnings(&self) -> Vec<String> {
        let dt = self.dt;
        let mut out = Vec::new();
        match self.dissipation {
            Dissipation::Drag { zeta, nu: 1.0 } => {
                let b = zeta * dt;
                if b > 0.5 * DRAG_ZETA_DT_MAX {
                    out.push(format!(
                        "ζ·dt = {} > 1: the ν = 1 drag update c ← (1 − ζ dt) c over-corrects, \
                         relaxing a peculiar velocity by the factor {:.3} per step, which \
                         reverses its sign every step, instead of exp(−ζ dt) (it is stable up \
                         to ζ dt = 2 and the energy ledger closes, but the relaxation is the \
                         integrator's); use dt < 1/ζ = {}",
                        readable(b),
                        1.0 - b,
                        readable(1.0 / zeta)
                    ));
                }
            }
            Dissipation::Drag { nu, .. } => {
                let Some(c2) = self.dissipation.drag_cycle_speed(dt) else {
                    return out;
                };
                let speed_limit = self.guard.max_step_displacement / dt;
                if nu < 1.0 && self.rate != 0.0 {
                    let delta = c2 / self.rate.abs();
                    if delta > DRAG_CYCLE_DELTA_WARN {
                        out.push(format!(
                            "the ν = {nu} drag update has a 2-cycle at |c| = c₂ = \
                             (ζ dt/2)^(1/(1−ν)) = {c2:.3e}, i.e. Δ = c₂/|γ̇| = {delta:.3} > \
                             {DRAG_CYCLE_DELTA_WARN}: peculiar velocities do not decay below it \
                             (LAMMPS's update does the same), so P(Δ_y) and ⟨Δ²⟩ at that scale \
                             are the integrator's; a smaller dt lowers c₂"
                        ));
                    }
                }
                if nu > 1.0 && c2 < speed_limit {
                    out.push(format!(
                        "the ν = {nu} drag update diverges for |c| > c₂ = (ζ dt/2)^(1/(1−ν)) \
                         = {c2:.3e}, below the blow-up guard's speed limit \
                         max_step_displacement/dt = {speed_limit:.3e}: a particle that fast \
                         makes the run blow up; a smaller dt raises c₂"
                    ));
                }
            }
            Dissipation::Lf { zeta, .. } => {
                let b = zeta * dt;
                let warn = 1.0 / LF_WARN_CONTACTS;
                if b >= warn {
                    out.push(format!(
                        "ζ·dt = {} ≥ 1/{LF_WARN_CONTACTS}: the explicit LF damping update is \
                         guaranteed stable only while ζ dt (Z_i + Z_j) < 2 for every contact \
                         (Z_i: damped pairs of disk i, its neighbours within the LF gap included), i.e. for fewer than 1/(ζ dt) = {:.3} \
                         contacts per disk; use dt < {}",
                        readable(b),
                        1.0 / b,
                        readable(warn / zeta)
                    ));
                }
            }
            Dissipation::None => {}
        }
        out
    }
}

/// Sets lab-frame velocities to the streaming profile plus the given peculiar
/// velocities: `v_i = γ̇ y_i x̂ + c_i` (`c_i = 0` when `peculiar` is `None`). The
/// usual start of a sheared run from a quenched configuration.
pub fn set_streaming_velocities(
    sys: &mut crate::System,
    rate: f64,
    peculiar: Option<&[crate::Vec2]>,
) {
    for (i, (v, r)) in sys.vel.iter_mut().zip(&sys.pos).enumerate() {
        let c = peculiar.map_or(crate::Vec2::zeros(), |p| p[i]);
        *v = crate::ShearBox::streaming(rate, r.y) + c;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_rejects_bad_parameters() {
        let ok = MdParams::new(0.05, 1e-3, Dissipation::Drag { zeta: 0.1, nu: 1.0 });
        ok.validate().unwrap();
        MdParams { rate: 9.99, ..ok }.validate().unwrap();
        let bad = [
            MdParams { dt: 0.0, ..ok },
            MdParams { dt: -0.1, ..ok },
            MdParams { dt: f64::NAN, ..ok },
            MdParams {
                rate: f64::INFINITY,
                ..ok
            },
            // One step would shear the box by half its side (|γ̇| dt = ½).
            MdParams { rate: -10.0, ..ok },
            MdParams { skin: -0.1, ..ok },
            MdParams {
                dissipation: Dissipation::Drag {
                    zeta: -1.0,
                    nu: 1.0,
                },
                ..ok
            },
            MdParams {
                dissipation: Dissipation::Drag { zeta: 0.1, nu: 0.0 },
                ..ok
            },
            MdParams {
                dissipation: Dissipation::Drag {
                    zeta: 0.1,
                    nu: -1.0,
                },
                ..ok
            },
            MdParams {
                dissipation: Dissipation::Drag {
                    zeta: 0.1,
                    nu: f64::NAN,
                },
                ..ok
            },
            MdParams {
                dissipation: Dissipation::lf(-0.1),
                ..ok
            },
            MdParams {
                dissipation: Dissipation::lf(f64::NAN),
                ..ok
            },
            // ζ dt = 2 (ν = 1 drag) and ζ dt = 1 (LF): unstable updates.
            MdParams {
                dissipation: Dissipation::Drag {
                    zeta: 40.0,
                    nu: 1.0,
                },
                ..ok
            },
            MdParams {
                dissipation: Dissipation::lf(20.0),
                ..ok
            },
        ];
        for p in bad {
            assert!(
                matches!(p.validate(), Err(Error::InvalidParameter { .. })),
                "accepted {p:?}"
            );
        }
    }

    #[test]
    fn stiff_dissipation_is_refused_or_warned_at_its_bounds() {
        let p = |dt: f64, rate: f64, dissipation| MdParams::new(dt, rate, dissipation);
        let drag = |zeta, nu| Dissipation::Drag { zeta, nu };
        let warns = |m: MdParams| {
            m.validate().unwrap();
            m.warnings()
        };
        // ν = 1: ζ dt = 1 is silent, just above it warns, 2 is refused.
        assert!(warns(p(0.05, 1e-3, drag(20.0, 1.0))).is_empty());
        let w = warns(p(0.05, 1e-3, drag(30.0, 1.0)));
        assert!(w.len() == 1 && w[0].contains("ζ·dt = 1.5") && w[0].contains("factor -0.500"));
        let e = p(0.05, 1e-3, drag(40.0, 1.0))
            .validate()
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("zeta") && e.contains("ζ·dt = 2") && e.contains("dt < 2/ζ"),
            "{e}"
        );
        // The paper's parameters are silent for every ν, LF included.
        for nu in [2.0 / 3.0, 1.0, 4.0 / 3.0] {
            for zeta in [0.1, 1e-3] {
                assert!(
                    warns(p(0.05, 1e-6, drag(zeta, nu))).is_empty(),
                    "{nu} {zeta}"
                );
            }
        }
        assert!(warns(p(0.05, 1e-6, Dissipation::lf(0.1))).is_empty());
        // ν < 1: c₂ = (ζ dt/2)^(1/(1−ν)); ν = 1/2, ζ = 1: c₂ = 0.025² = 6.25e-4.
        let d = drag(1.0, 0.5);
        let c2 = d.drag_cycle_speed(0.05).unwrap();
        assert!((c2 - 6.25e-4).abs() < 1e-15, "{c2}");
        let g = |c: f64| c * (1.0 - 0.05 * c.abs().powf(-0.5));
        assert!((g(c2) + c2).abs() < 1e-15, "c₂ is a 2-cycle");
        assert!(warns(p(0.05, 1e-2, d)).is_empty(), "Δ₂ = 0.0625");
        let w = warns(p(0.05, 1e-3, d));
        assert!(w.len() == 1 && w[0].contains("Δ = c₂/|γ̇| = 0.625"), "{w:?}");
        assert!(warns(p(0.05, 0.0, d)).is_empty(), "no Δ without shear");
        // ν > 1: c₂ = (2/(ζ dt))^(1/(ν−1)); ν = 2, ζ = 30: 1.333 < 0.5/0.05.
        let w = warns(p(0.05, 1e-3, drag(30.0, 2.0)));
        assert!(w.len() == 1 && w[0].contains("diverges"), "{w:?}");
        assert!(warns(p(0.05, 1e-3, drag(1.0, 2.0))).is_empty(), "c₂ = 40");
        // LF: refused at ζ dt = 1, warned from 1/6.
        assert!(warns(p(0.05, 1e-3, Dissipation::lf(3.0))).is_empty());
        let w = warns(p(0.05, 1e-3, Dissipation::lf(4.0)));
        assert!(
            w.len() == 1 && w[0].contains("fewer than 1/(ζ dt) = 5.000 contacts"),
            "{w:?}"
        );
        let e = p(0.05, 1e-3, Dissipation::lf(20.0))
            .validate()
            .unwrap_err()
            .to_string();
        assert!(e.contains("ζ·dt = 1") && e.contains("LF"), "{e}");
        // The refusal's advice is the warning's bound: 1/(6 ζ) = 1/120 here,
        // and a run at just that dt is silent.
        assert!(e.contains("dt < 2/(ζ (Z_i + Z_j))"), "{e}");
        assert!(e.contains("dt < 0.008333333333333333 for 6 each"), "{e}");
        assert!(warns(p(0.99 / 120.0, 1e-3, Dissipation::lf(20.0))).is_empty());
    }
}
