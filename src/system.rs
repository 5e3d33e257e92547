//! Particles in a sheared box, and the seeded bidisperse generator.
//!
//! Contract:
//! - A [`System`] holds the box, positions (wrapped into `[0, L)²`), lab-frame
//!   velocities, radii and LAMMPS atom types; particle `i` has LAMMPS id `i + 1`.
//!   Mass is 1 for every particle (the model's unit).
//! - [`System::bidisperse`] draws a configuration from a seed with
//!   `ChaCha8Rng::seed_from_u64`: N/2 disks of diameter 1.0 (type 1, ids 1…N/2) and
//!   N/2 of diameter 1.4 (type 2), uniform positions, `L = √(Σπr²/φ)`. It uses only
//!   IEEE-exact operations (`+ − × ÷ √`), so the same seed gives a bitwise-identical
//!   configuration on every machine.
//! - Construction validates everything: finite values, positive radii,
//!   `0 < N ≤` [`MAX_PARTICLES`], and the box ([`check_box`], the one rule for
//!   every configuration, generated or read from any file): a packing fraction
//!   `φ = Σπr²/L²` at most [`MAX_PACKING_FRACTION`], a side `L` that f64
//!   resolves (below), and `Σπr²`, `L²`, `φ` normal floats (not underflowing:
//!   a box whose area overflows has φ = 0 and zero or NaN stresses). The
//!   generator also requires N even and `0 < φ < 1`; a read configuration may
//!   have any N.
//! - Resolution: f64 holds a coordinate `c` to `|c| ε` (`ε` = [`f64::EPSILON`]).
//!   Construction refuses a position with `|c| ε` above [`RESOLUTION`] of the
//!   smallest diameter (a coordinate that far outside the box wraps to rounding
//!   noise: `y = 8·10¹⁷` in a box of side 2.3 has no digit left below 128), and
//!   where a caller takes an affine strain `δγ` from the user,
//!   [`System::check_affine_strain`] refuses one whose displacements `δγ y`
//!   (`|y| < L`, error up to `|δγ| L ε`) break the same bound (at `δγ = 10³⁰⁰`
//!   every `x` would be noise). The bound: `|c|, |δγ| L ≤` [`System::resolved_extent`]
//!   `≈ 4.5·10⁶` diameters. Positions are wrapped into `[0, L)²`, so the box side
//!   obeys the same bound, `L ≤` [`max_side`] (a box of side 10¹⁶⁰ around disks
//!   of diameter 1 is refused; the generator states it as a smallest φ).

use crate::error::{finite, Error, Result};
use crate::geometry::{ShearBox, Vec2};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Radius of the small disks (diameter 1, the unit of length).
pub const SMALL_RADIUS: f64 = 0.5;
/// Radius of the large disks (diameter 1.4).
pub const LARGE_RADIUS: f64 = 0.7;
/// Largest number of particles: slots are 32-bit indices in the pair lists.
pub const MAX_PARTICLES: usize = u32::MAX as usize;

/// Largest rounding error of a coordinate or an affine displacement accepted at
/// construction and by [`System::check_affine_strain`], in units of the smallest
/// diameter (module doc).
pub const RESOLUTION: f64 = 1e-9;

/// Largest packing fraction `φ = Σπr²/L²` of a system. Above it the disks
/// overlap their own periodic images many times over (`φ ≥ π r_max²/L²`, so a
/// disk's diameter is at most `√(4φ/π) ≈ 2.3 L` here), which no study of this
/// model needs (jamming is at φ ≈ 0.84; the densest test case, a disk touching
/// its own images, has 1.38), while the all-images pair sums grow as `φ` per pair
/// (`φ = 6·10¹⁰`, two disks in a box of side 10⁻⁵, would take hours).
pub const MAX_PACKING_FRACTION: f64 = 4.0;

/// The box rule of every system: refuses a box of side `side` for disks of
/// radii `radius` (non-empty, positive) unless
/// - the packing fraction `φ = Σπr²/L²` is at most [`MAX_PACKING_FRACTION`]
///   (error on `phi`, stating `φ`, `N` and `L`);
/// - f64 resolves every position of the box `[0, L)²` to [`RESOLUTION`] of the
///   smallest diameter: `L ≤` [`max_side`] `≈ 4.5·10⁶` smallest diameters
///   (error on `box side`; beyond it `ulp(L)` is not small against a disk, and
///   `L²` overflows long before `L` does: a box of side 10¹⁶⁰ has area ∞, so
///   φ = 0 and every stress is 0 or NaN);
/// - `Σπr²`, `L²` and `φ` are normal floats (error on `phi`: with radii near
///   the underflow threshold, `r² < 2.2·10⁻³⁰⁸`, the densities and stresses
///   lose their digits).
///
/// The one place of this rule: [`System::new`] applies it, the generator states
/// it as a bound on the requested φ, and the data reader reports it at the
/// file's `xlo xhi` line.
pub fn check_box(radius: &[f64], side: f64) -> Result<()> {
    let area = disk_area(radius);
    let phi = area / (side * side);
    let n = radius.len();
    if !(phi <= MAX_PACKING_FRACTION) {
        return Err(Error::param(
            "phi",
            phi,
            format!(
                "packing fraction Σπr²/L² of {n} disks in a box of side {side:e} exceeds \
                 {MAX_PACKING_FRACTION}: the disks would overlap their own periodic images \
                 many times over (jamming is at φ ≈ 0.84)"
            ),
        ));
    }
    let limit = max_side(radius);
    if !(side <= limit) {
        return Err(Error::param(
            "box side",
            format!("{side:e}"),
            format!(
                "exceeds {limit:.3e}, the largest side at which f64 resolves the positions in \
                 [0, L) to {RESOLUTION:e} of the smallest diameter {:?} (a coordinate near L \
                 is held only to L·ε = {:.1e}; the box area L² = {:.1e})",
                2.0 * min_radius(radius),
                side * f64::EPSILON,
                side * side
            ),
        ));
    }
    if !(area.is_normal() && (side * side).is_normal() && phi.is_normal()) {
        return Err(Error::param(
            "phi",
            phi,
            format!(
                "packing fraction Σπr²/L² = {area:e}/{:e} of {n} disks in a box of side \
                 {side:e}: the disk area, the box area and φ must be normal floats (radii \
                 this small lose their digits to underflow)",
                side * side
            ),
        ));
    }
    Ok(())
}

/// The largest box side [`check_box`] accepts for disks of radii `radius`:
/// `RESOLUTION · d_min / ε`, the bound of [`System::resolved_extent`].
pub fn max_side(radius: &[f64]) -> f64 {
    resolved_extent(2.0 * min_radius(radius))
}

/// Smallest of `radius` (`+∞` when empty).
fn min_radius(radius: &[f64]) -> f64 {
    radius.iter().copied().fold(f64::INFINITY, f64::min)
}

/// The largest `|c|` that f64 resolves to [`RESOLUTION`] of `diameter`.
pub(crate) fn resolved_extent(diameter: f64) -> f64 {
    RESOLUTION * diameter / f64::EPSILON
}

/// A coordinate that breaks the resolution rule (module doc).
pub(crate) struct Unresolved {
    /// Particle (slot) index.
    pub index: usize,
    /// 0 for `x`, 1 for `y`.
    pub axis: usize,
    pub value: f64,
    /// Why, with the bound: "lies … box lengths from the box; …".
    pub reason: String,
}

/// The first coordinate of `pos` that f64 does not resolve to [`RESOLUTION`] of
/// the smallest diameter (`radius` non-empty, `side` the box side): the one rule
/// of [`System::new`], shared with the data reader so that it can name the row.
pub(crate) fn unresolved_coordinate(pos: &[Vec2], radius: &[f64], side: f64) -> Option<Unresolved> {
    let extent = max_side(radius);
    pos.iter().enumerate().find_map(|(index, r)| {
        let axis = [r.x, r.y].iter().position(|c| c.abs() > extent)?;
        let value = [r.x, r.y][axis];
        Some(Unresolved {
            index,
            axis,
            value,
            reason: format!(
                "lies {:e} box lengths from the box; f64 resolves it only to {:e}, more than \
                 {RESOLUTION:e} of the smallest diameter (|coordinate| must be ≤ {extent:e})",
                value.abs() / side,
                value.abs() * f64::EPSILON
            ),
        })
    })
}

/// Refuses `n > MAX_PARTICLES`.
fn check_count(n: usize) -> Result<()> {
    if n > MAX_PARTICLES {
        return Err(Error::param(
            "N",
            n,
            format!(
                "exceeds the largest supported N = {MAX_PARTICLES} (particle indices are 32-bit)"
            ),
        ));
    }
    Ok(())
}

/// Particles in a Lees–Edwards box.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct System {
    /// The sheared periodic box.
    pub cell: ShearBox,
    /// Positions, wrapped into `[0, L)²`.
    pub pos: Vec<Vec2>,
    /// Lab-frame velocities (LAMMPS `remap v` convention).
    pub vel: Vec<Vec2>,
    /// Radii (> 0).
    pub radius: Vec<f64>,
    /// LAMMPS atom types (1 = small, 2 = large for generated systems).
    pub kind: Vec<u32>,
}

impl System {
    /// Builds and validates a system; positions are wrapped into the box.
    pub fn new(
        cell: ShearBox,
        pos: Vec<Vec2>,
        vel: Vec<Vec2>,
        radius: Vec<f64>,
        kind: Vec<u32>,
    ) -> Result<Self> {
        let n = pos.len();
        if n == 0 {
            return Err(Error::param("N", 0, "a system needs at least one particle"));
        }
        check_count(n)?;
        for (name, len) in [
            ("velocities", vel.len()),
            ("radii", radius.len()),
            ("types", kind.len()),
        ] {
            if len != n {
                return Err(Error::param(
                    name,
                    len,
                    format!("length must equal the number of positions ({n})"),
                ));
            }
        }
        for i in 0..n {
            for (name, x) in [
                ("position x", pos[i].x),
                ("position y", pos[i].y),
                ("velocity x", vel[i].x),
                ("velocity y", vel[i].y),
                ("radius", radius[i]),
            ] {
                if !x.is_finite() {
                    return Err(Error::param(
                        name,
                        x,
                        format!("of particle id {} must be finite", i + 1),
                    ));
                }
            }
            if radius[i] <= 0.0 {
                return Err(Error::param(
                    "radius",
                    radius[i],
                    format!("of particle id {} must be positive", i + 1),
                ));
            }
        }
        check_box(&radius, cell.side())?;
        if let Some(u) = unresolved_coordinate(&pos, &radius, cell.side()) {
            let name = ["position x", "position y"][u.axis];
            let reason = format!("of particle id {} {}", u.index + 1, u.reason);
            return Err(Error::param(name, format!("{:?}", u.value), reason));
        }
        let mut sys = Self {
            cell,
            pos,
            vel,
            radius,
            kind,
        };
        sys.wrap_all(0.0);
        Ok(sys)
    }

    /// A random bidisperse system of `n` disks at packing fraction `phi`, zero
    /// velocities, strain 0. Not quenched: see [`crate::quench`].
    pub fn bidisperse(n: usize, phi: f64, seed: u64) -> Result<Self> {
        if n == 0 || !n.is_multiple_of(2) {
            return Err(Error::param(
                "N",
                n,
                "must be even and positive (N/2 small, N/2 large disks)",
            ));
        }
        check_count(n)?;
        finite("phi", phi)?;
        if !(phi > 0.0 && phi < 1.0) {
            return Err(Error::param("phi", phi, "must lie in (0, 1)"));
        }
        let half = n / 2;
        let mut radius = vec![SMALL_RADIUS; half];
        radius.extend(std::iter::repeat_n(LARGE_RADIUS, half));
        let kind: Vec<u32> = (0..n).map(|i| if i < half { 1 } else { 2 }).collect();
        let side = side_for_packing_fraction(&radius, phi);
        // The box rule (module doc), stated as the bound on φ it implies.
        if let Err(e) = check_box(&radius, side) {
            let extent = max_side(&radius);
            let phi_min = disk_area(&radius) / (extent * extent);
            return Err(Error::param(
                "phi",
                phi,
                format!(
                    "is too small for {n} disks: the box side would be {side:e}, which {} \
                     (φ must be ≥ {phi_min:e})",
                    e.into_reason()
                ),
            ));
        }
        let cell = ShearBox::new(side, 0.0)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let pos = (0..n)
            .map(|_| {
                let x: f64 = rng.random();
                let y: f64 = rng.random();
                Vec2::new(x * side, y * side)
            })
            .collect();
        Self::new(cell, pos, vec![Vec2::zeros(); n], radius, kind)
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when there are no particles (never, for a validated system).
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Packing fraction `φ = Σ π r_i² / L²`.
    pub fn packing_fraction(&self) -> f64 {
        disk_area(&self.radius) / self.cell.area()
    }

    /// Largest radius.
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }

    /// Smallest radius (`+∞` for an empty system).
    pub fn min_radius(&self) -> f64 {
        min_radius(&self.radius)
    }

    /// The largest coordinate magnitude resolved to [`RESOLUTION`] of the smallest
    /// diameter, `RESOLUTION · 2 r_min / ε` (module doc).
    pub fn resolved_extent(&self) -> f64 {
        resolved_extent(2.0 * self.min_radius())
    }

    /// Refuses an affine shear by `dgamma` (user parameter `name`) that is not
    /// finite or whose displacements `dgamma·y` f64 cannot resolve to
    /// [`RESOLUTION`] of the smallest diameter: `|δγ| L ≤`
    /// [`System::resolved_extent`], i.e. `|δγ| ≲ 4.5·10⁶ / L` for unit diameters
    /// (module doc).
    pub fn check_affine_strain(&self, name: &'static str, dgamma: f64) -> Result<()> {
        if !dgamma.is_finite() {
            return Err(Error::param(name, format!("{dgamma:?}"), "must be finite"));
        }
        let limit = self.resolved_extent() / self.cell.side();
        if dgamma.abs() > limit {
            return Err(Error::param(
                name,
                format!("{dgamma:?}"),
                format!(
                    "an affine shear this large moves particles by up to |strain|·L = {:e}, \
                     which f64 resolves only to {:e} (more than {RESOLUTION:e} of the \
                     smallest diameter): |strain| must be ≤ {limit:e} in this box",
                    dgamma.abs() * self.cell.side(),
                    dgamma.abs() * self.cell.side() * f64::EPSILON,
                ),
            ));
        }
        Ok(())
    }

    /// The `k × k` periodic replica (`k ≥ 1`): side `kL`, the same strain (tilt
    /// `k t`), particle `i + N (p + k q)` at `r_i + p a + q b`. An exact copy of the
    /// same periodic system, used to build large benchmark configurations.
    /// Velocities are copied unchanged, which is exact for systems at rest.
    pub fn replicate(&self, k: usize) -> Result<Self> {
        if k == 0 {
            return Err(Error::param("replicate", k, "must be ≥ 1"));
        }
        let total = k
            .checked_mul(k)
            .and_then(|k2| k2.checked_mul(self.len()))
            .unwrap_or(usize::MAX);
        if total > MAX_PARTICLES {
            return Err(Error::param(
                "replicate",
                k,
                format!(
                    "N k² = {} × {k}² exceeds the largest supported N = {MAX_PARTICLES} (particle indices are 32-bit)",
                    self.len()
                ),
            ));
        }
        let (a, b) = self.cell.lattice();
        let cell = ShearBox::new(self.cell.side() * k as f64, self.cell.strain())?;
        let mut out = Self {
            cell,
            pos: Vec::with_capacity(total),
            vel: Vec::with_capacity(total),
            radius: Vec::with_capacity(total),
            kind: Vec::with_capacity(total),
        };
        for q in 0..k {
            for p in 0..k {
                let shift = a * p as f64 + b * q as f64;
                for i in 0..self.len() {
                    out.pos.push(self.pos[i] + shift);
                    out.vel.push(self.vel[i]); // copied: meant for systems at rest

                    out.radius.push(self.radius[i]);
                    out.kind.push(self.kind[i]);
                }
            }
        }
        out.wrap_all(0.0);
        Ok(out)
    }

    /// Wraps every particle into the box with the `remap v` rule at `rate`.
    pub fn wrap_all(&mut self, rate: f64) {
        for (r, v) in self.pos.iter_mut().zip(self.vel.iter_mut()) {
            self.cell.wrap(r, v, rate);
        }
    }

    /// Applies an affine shear `δγ`: `x_i += δγ y_i` and the box strain `+= δγ`,
    /// then wraps (the `change_box … remap` of LAMMPS).
    pub fn shear_affinely(&mut self, dgamma: f64) {
        for r in &mut self.pos {
            r.x += ShearBox::affine_shift(dgamma, r.y);
        }
        self.cell.shear_by(dgamma);
        self.wrap_all(0.0);
    }
}

/// Total disk area `Σ π r_i²`.
pub fn disk_area(radius: &[f64]) -> f64 {
    radius.iter().map(|r| std::f64::consts::PI * r * r).sum()
}

/// Box side for packing fraction `φ`: `L = √(Σ π r_i² / φ)`.
pub fn side_for_packing_fraction(radius: &[f64], phi: f64) -> f64 {
    (disk_area(radius) / phi).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packing_fractions_beyond_the_bound_are_refused() {
        let r = vec![0.5, 0.7];
        let area = disk_area(&r);
        let side = (area / MAX_PACKING_FRACTION).sqrt();
        let pos = vec![Vec2::new(0.1, 0.2), Vec2::new(0.3, 0.4)];
        let build = |side: f64| {
            System::new(
                ShearBox::new(side, 0.0).unwrap(),
                pos.clone(),
                vec![Vec2::zeros(); 2],
                r.clone(),
                vec![1, 2],
            )
        };
        // At the bound (to rounding) accepted, beyond it refused with φ, N, L.
        assert!(build(side * (1.0 + 1e-12)).is_ok());
        let e = build(side * 0.999).unwrap_err().to_string();
        assert!(
            e.contains("phi") && e.contains("2 disks") && e.contains("exceeds 4"),
            "{e}"
        );
        // A side whose square underflows gives φ = ∞: refused, not NaN.
        let e = build(1e-200).unwrap_err().to_string();
        assert!(e.contains("inf") && e.contains("exceeds"), "{e}");
    }

    #[test]
    fn affine_strains_beyond_f64_resolution_are_refused() {
        let sys = System::bidisperse(64, 0.84, 3).unwrap();
        let l = sys.cell.side();
        let limit = RESOLUTION / (l * f64::EPSILON); // unit smallest diameter
        for g in [0.0, 5e-5, -0.5, 12.7, -1e3, 0.99 * limit] {
            assert!(sys.check_affine_strain("strain", g).is_ok(), "{g}");
        }
        for g in [1.01 * limit, -1e300, f64::NAN, f64::INFINITY] {
            let e = sys
                .check_affine_strain("strain", g)
                .unwrap_err()
                .to_string();
            assert!(e.contains("strain"), "{e}");
        }
        // Just inside the limit the shear is still the exact one to the tolerance:
        // a shear by g and back by −g returns every particle within it.
        let g = 0.99 * limit;
        let mut s = sys.clone();
        s.shear_affinely(g);
        s.shear_affinely(-g);
        for (a, b) in s.pos.iter().zip(&sys.pos) {
            let (d, _) = s.cell.separation(*a, *b);
            assert!(d.norm() < 4.0 * RESOLUTION, "{a:?} vs {b:?}");
        }
    }

    #[test]
    fn coordinates_f64_cannot_wrap_are_refused() {
        let cell = ShearBox::new(2.3, 0.0).unwrap();
        let make = |c: f64| {
            System::new(
                cell,
                vec![Vec2::new(1.0, c), Vec2::new(0.5, 0.5)],
                vec![Vec2::zeros(); 2],
                vec![0.5, 0.7],
                vec![1, 2],
            )
        };
        let extent = RESOLUTION / f64::EPSILON; // smallest diameter 1
        for c in [0.0, -3.0, 1e3, 0.99 * extent, -0.99 * extent] {
            let s = make(c).unwrap();
            assert!((0.0..2.3).contains(&s.pos[0].y), "{c}: {:?}", s.pos[0]);
        }
        for c in [1.01 * extent, 8.05e17, -1.76e112] {
            let e = make(c).unwrap_err().to_string();
            assert!(e.contains("position y") && e.contains("id 1"), "{e}");
        }
    }

    #[test]
    fn boxes_f64_cannot_resolve_or_whose_areas_underflow_are_refused() {
        let r = vec![0.5, 0.7];
        let pos = vec![Vec2::new(0.1, 0.2), Vec2::new(0.3, 0.4)];
        let build = |side: f64, r: &[f64]| {
            System::new(
                ShearBox::new(side, 0.0).unwrap(),
                pos.clone(),
                vec![Vec2::zeros(); 2],
                r.to_vec(),
                vec![1, 2],
            )
        };
        // The side f64 resolves to RESOLUTION of the smallest diameter (1).
        let limit = max_side(&r);
        assert_eq!(limit, RESOLUTION / f64::EPSILON);
        assert!(build(limit, &r).is_ok());
        // Beyond it (10¹⁶⁰: L² = ∞, φ = 0, every stress 0 or NaN before).
        for side in [limit * (1.0 + 1e-12), 1e7, 1e160, 1e300] {
            let e = build(side, &r).unwrap_err().to_string();
            assert!(
                e.contains("`box side`") && e.contains("exceeds 4.504e6"),
                "{side:e}: {e}"
            );
        }
        // The same rule scales with the smallest diameter.
        let tiny = [1e-3, 0.7];
        assert!(build(0.99 * max_side(&tiny), &tiny).is_ok());
        assert!(build(1.01 * max_side(&tiny), &tiny).is_err());
        // Radii so small that r² underflows: φ would lose its digits.
        let e = build(5e-154, &[1e-160, 1e-160]).unwrap_err().to_string();
        assert!(e.contains("`phi`") && e.contains("normal floats"), "{e}");
        // The generator states the rule as a bound on φ (its own test below).
        let e = System::bidisperse(16, 1e-300, 1).unwrap_err().to_string();
        assert!(e.contains("`phi`") && e.contains("exceeds"), "{e}");
    }

    #[test]
    fn too_many_particles_are_refused_before_allocating() {
        let e = System::bidisperse(MAX_PARTICLES + 1, 0.5, 1).unwrap_err();
        assert!(e.to_string().contains("32-bit"), "{e}");
        let sys = System::bidisperse(8, 0.5, 1).unwrap();
        for k in [1 << 15, 1 << 32, usize::MAX] {
            let e = sys.replicate(k).unwrap_err();
            assert!(e.to_string().contains("32-bit"), "k = {k}: {e}");
        }
    }

    #[test]
    fn generator_is_deterministic_and_has_requested_phi() {
        let a = System::bidisperse(64, 0.836, 7).unwrap();
        let b = System::bidisperse(64, 0.836, 7).unwrap();
        let c = System::bidisperse(64, 0.836, 8).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.pos, c.pos);
        assert!((a.packing_fraction() - 0.836).abs() < 1e-14);
        assert_eq!(a.kind.iter().filter(|&&k| k == 2).count(), 32);
    }

    #[test]
    fn a_packing_fraction_too_small_to_resolve_is_refused_as_phi() {
        for phi in [1e-300, 1e-320, 1e-20] {
            let e = System::bidisperse(16, phi, 1).unwrap_err().to_string();
            assert!(
                e.contains("`phi`") && e.contains("φ must be ≥"),
                "{phi:e}: {e}"
            );
        }
        // The bound itself is usable.
        let area = disk_area(&[SMALL_RADIUS, LARGE_RADIUS].repeat(8));
        let extent = resolved_extent(2.0 * SMALL_RADIUS);
        let phi_min = area / (extent * extent);
        assert!(System::bidisperse(16, phi_min * 1.01, 1).is_ok());
    }

    #[test]
    fn replica_has_same_phi_and_energy_per_particle() {
        use crate::potential::{evaluate, Harmonic, Pairs};
        let mut s = System::bidisperse(16, 0.9, 4).unwrap();
        s.shear_affinely(0.3);
        let r = s.replicate(3).unwrap();
        assert_eq!(r.len(), 144);
        assert!((r.packing_fraction() - s.packing_fraction()).abs() < 1e-14);
        let e1 = evaluate(&s, Pairs::AllImages, Harmonic::default(), false).energy;
        let e9 = evaluate(&r, Pairs::AllImages, Harmonic::default(), false).energy;
        assert!((e9 - 9.0 * e1).abs() < 1e-11 * e9, "{e9} vs 9 × {e1}");
    }

    #[test]
    fn generator_rejects_bad_parameters() {
        assert!(System::bidisperse(3, 0.8, 1).is_err());
        assert!(System::bidisperse(0, 0.8, 1).is_err());
        assert!(System::bidisperse(4, 0.0, 1).is_err());
        assert!(System::bidisperse(4, 1.2, 1).is_err());
        assert!(System::bidisperse(4, f64::NAN, 1).is_err());
    }

    #[test]
    fn new_rejects_negative_radius_and_nan() {
        let cell = ShearBox::new(5.0, 0.0).unwrap();
        let p = vec![Vec2::new(1.0, 1.0)];
        let v = vec![Vec2::zeros()];
        assert!(System::new(cell, p.clone(), v.clone(), vec![-0.5], vec![1]).is_err());
        assert!(System::new(cell, vec![Vec2::new(f64::NAN, 0.0)], v, vec![0.5], vec![1]).is_err());
    }
}
