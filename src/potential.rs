//! Exact harmonic soft disks and the pair sum: energy, forces, virial, contacts.
//!
//! Contract:
//! - Pair energy for `r < σ_ij = r_i + r_j`, else 0 (no factor ½):
//!   `E_ij = ε (1 − r/σ_ij)²`.
//! - Force on `i` from `j`: `f_ij = (2ε/σ_ij)(1 − r/σ_ij) r̂_ij`,
//!   `r̂_ij = (r_i − r_j)/r` (through the minimum image).
//! - Coincident centres (`r = 0`, only possible for `i ≠ j`): the direction is
//!   defined as `r̂_ij = +x̂` for `i < j` (so `i` is pushed to `+x`, `j` to `−x`;
//!   [`coincident_direction`], the one definition every kernel uses), the
//!   magnitude is the exact limit `2ε/σ_ij`, the energy is `ε`. Deterministic, never
//!   NaN. LAMMPS gives NaN there; no golden case contains coincident centres.
//! - Virial `W_ab = Σ_pairs r_ij,a f_ij,b`; the virial pressure is `P = W/A`
//!   (LAMMPS convention, compression positive), shear stress `σ = −P_xy`.
//! - A particle overlapping its own periodic image (tiny boxes only) contributes
//!   energy and virial once per image pair `±n`, and no net force.
//! - One pass over the pairs computes everything; the result does not depend on
//!   anything but the pair order (which the neighbour lists fix deterministically).

use crate::geometry::Vec2;
use crate::system::System;
use nalgebra::Matrix2;

/// The harmonic disk potential `E = ε(1 − r/σ)²` for `r < σ`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Harmonic {
    /// Energy scale ε (1 in the model's units).
    pub epsilon: f64,
}

impl Default for Harmonic {
    fn default() -> Self {
        Self { epsilon: 1.0 }
    }
}

/// One overlapping pair's contribution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairTerm {
    /// `ε(1 − r/σ)²`.
    pub energy: f64,
    /// Force on `i` (the first particle of the pair).
    pub force: Vec2,
    /// Overlap `1 − r/σ` (> 0).
    pub overlap: f64,
}

impl Harmonic {
    /// Energy at distance `r` for contact distance `sigma`: `ε(1 − r/σ)²` if `r < σ`.
    #[inline]
    pub fn energy(&self, r: f64, sigma: f64) -> f64 {
        if r < sigma {
            let x = 1.0 - r / sigma;
            self.epsilon * x * x
        } else {
            0.0
        }
    }

    /// Energy and force on `i` for separation `d = r_i − r_j`, or `None` when
    /// `|d| ≥ σ`. `f = (2ε/σ)(1 − r/σ) d/r`; at `d = 0` the direction is `+x̂`.
    #[inline]
    pub fn pair(&self, d: Vec2, sigma: f64) -> Option<PairTerm> {
        let r2 = d.norm_squared();
        (r2 < sigma * sigma).then(|| self.pair_inside(d, r2, sigma))
    }

    /// [`Harmonic::pair`] for a separation already known to overlap
    /// (`r2 = |d|² < σ²`). One division and one square root.
    #[inline(always)]
    pub fn pair_inside(&self, d: Vec2, r2: f64, sigma: f64) -> PairTerm {
        let r = r2.sqrt();
        let inv_sigma = 1.0 / sigma;
        let x = 1.0 - r * inv_sigma;
        // |f| = 2ε x/σ; f = |f| d/r = (2ε x/σ) d / r.
        let magnitude = 2.0 * self.epsilon * inv_sigma * x;
        let force = if r > 0.0 {
            d * (magnitude / r)
        } else {
            coincident_direction(true) * magnitude
        };
        PairTerm {
            energy: self.epsilon * x * x,
            force,
            overlap: x,
        }
    }
}

/// `r̂_ij` for coincident centres (`r = 0`): `+x̂` when `i` is the pair member with
/// the smaller id, `−x̂` otherwise (so `i` is pushed to `+x`). The one place this
/// rule is defined; every pair kernel (this module, the MD kernel, the minimiser's
/// frozen-list kernel, the QS LF sums) takes its direction from here.
#[inline(always)]
pub fn coincident_direction(i_has_smaller_id: bool) -> Vec2 {
    Vec2::new(if i_has_smaller_id { 1.0 } else { -1.0 }, 0.0)
}

/// The unit vector `d/r` of a pair `(i, j)` with `i` the smaller id, `r = |d|`;
/// at `r = 0` [`coincident_direction`].
#[inline(always)]
pub fn unit_separation(d: Vec2, r: f64) -> Vec2 {
    if r > 0.0 {
        d / r
    } else {
        coincident_direction(true)
    }
}

/// Which pairs (and which images) a pair sum runs over.
#[derive(Clone, Copy, Debug)]
pub enum Pairs<'a> {
    /// Unique pairs `(i, j)`, each through its minimum image (valid when every
    /// interacting image is shorter than `L/2`, which the lists guarantee).
    MinImage(&'a [[u32; 2]]),
    /// Every pair `i ≤ j` through every periodic image (brute force, exact in any
    /// box; self-images included).
    AllImages,
}

/// Result of one pair sum (`Default`: empty, zero energy and virial, no forces;
/// what [`evaluate_into`] starts from).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Evaluation {
    /// Total potential energy `Σ_pairs E_ij`.
    pub energy: f64,
    /// Force on each particle.
    pub forces: Vec<Vec2>,
    /// Virial `W_ab = Σ_pairs r_ij,a f_ij,b` (not divided by the area).
    pub virial: Matrix2<f64>,
    /// Number of overlapping (pair, image) combinations.
    pub contacts: usize,
    /// Overlapping pairs `(i, j, r_ij)` if requested, in evaluation order.
    pub contact_list: Option<Vec<Contact>>,
    /// Largest overlap `1 − r/σ` over all contacts (0 if none).
    pub max_overlap: f64,
}

/// One overlapping pair (through one image).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// First particle (index, not id).
    pub i: u32,
    /// Second particle (`j ≥ i`; `j = i` for a self-image).
    pub j: u32,
    /// Separation `r_i − r_j` through the image in contact.
    pub d: Vec2,
}

impl Evaluation {
    /// Virial pressure tensor `P = W/A` (LAMMPS convention).
    pub fn pressure(&self, area: f64) -> Matrix2<f64> {
        self.virial / area
    }

    /// Elastic shear stress `σ_el = −P_xy = −W_xy/A`.
    pub fn shear_stress(&self, area: f64) -> f64 {
        -self.virial[(0, 1)] / area
    }

    /// Coordination number `Z = 2·contacts/N`.
    pub fn coordination(&self, n: usize) -> f64 {
        2.0 * self.contacts as f64 / n as f64
    }
}

/// Running sums of a pair pass, kept in locals (not behind `&mut Evaluation`) so
/// the compiler can hold them in registers while the force array is written.
#[derive(Default)]
struct Sums {
    energy: f64,
    w: [f64; 4],
    contacts: usize,
    max_overlap: f64,
}

impl Sums {
    /// Adds one overlapping pair (force on `i`, minus on `j`; none for a self-image).
    #[inline(always)]
    fn add(&mut self, forces: &mut [Vec2], i: usize, j: usize, d: Vec2, t: PairTerm) {
        self.energy += t.energy;
        let f = t.force;
        if i != j {
            forces[i] += f;
            forces[j] -= f;
        }
        self.w[0] += d.x * f.x;
        self.w[1] += d.x * f.y;
        self.w[2] += d.y * f.x;
        self.w[3] += d.y * f.y;
        self.contacts += 1;
        if t.overlap > self.max_overlap {
            self.max_overlap = t.overlap;
        }
    }
}

/// The hot loop: unique pairs through their minimum image. `collect` sees each
/// contact (a no-op closure when no contact list is wanted, so the loop then has
/// no call in it).
#[inline(always)]
fn min_image_pass(
    sys: &System,
    pairs: &[[u32; 2]],
    pot: Harmonic,
    sums: &mut Sums,
    forces: &mut [Vec2],
    collect: &mut impl FnMut(Contact),
) {
    let cell = sys.cell;
    let tilt = cell.tilt();
    let (pos, radius) = (&sys.pos[..], &sys.radius[..]);
    for &[i, j] in pairs {
        let (i, j) = (i as usize, j as usize);
        let (d, _) = cell.reduce(pos[i] - pos[j], tilt);
        let sigma = radius[i] + radius[j];
        let r2 = d.norm_squared();
        if r2 < sigma * sigma {
            let term = pot.pair_inside(d, r2, sigma);
            sums.add(forces, i, j, d, term);
            collect(Contact {
                i: i as u32,
                j: j as u32,
                d,
            });
        }
    }
}

/// The sorted `[i, j]` of [`for_each_image_pair`] (one entry per image): the
/// brute-force pair set that every neighbour list is tested against.
pub fn brute_pairs(sys: &System, extra: f64) -> Vec<[u32; 2]> {
    let mut v = Vec::new();
    for_each_image_pair(sys, extra, |i, j, _| v.push([i as u32, j as u32]));
    v.sort_unstable();
    v
}

/// Calls `visit(i, j, d)` for every image of every pair `i ≤ j` with
/// `|d| < σ_ij + extra`, where `d = r_i − r_j − n_a a − n_b b` (self-images:
/// one of each `±n`). This is the brute-force oracle over all images. Its cost
/// grows as `N² (reach/L)²`; callers bound `extra` (the LF gap:
/// [`crate::qs::check_lf_gap`]), and a reach that is not finite or beyond
/// `10³ L` (which would overflow or run for ever) is a bug that panics here.
pub fn for_each_image_pair(sys: &System, extra: f64, mut visit: impl FnMut(usize, usize, Vec2)) {
    let cell = &sys.cell;
    let l = cell.side();
    let (a, b) = cell.lattice();
    let rmax = sys.max_radius();
    let reach = 2.0 * rmax + extra;
    assert!(
        reach.is_finite() && reach <= 1e3 * l,
        "all-images pass with reach {reach:e} in a box of side {l}: callers must bound it"
    );
    // After reduction |d_y| ≤ L/2 and |d_x| ≤ L/2; images within `reach` have
    // |n_b| ≤ kb and |n_a| ≤ ka.
    let kb = ((reach + 0.5 * l) / l).ceil() as i64 + 1;
    let ka = ((reach + 0.5 * l + kb as f64 * 0.5 * l) / l).ceil() as i64 + 1;
    let n = sys.len();
    for i in 0..n {
        for j in i..n {
            let cut = sys.radius[i] + sys.radius[j] + extra;
            let cut2 = cut * cut;
            let d0 = cell.minimum_image(sys.pos[i] - sys.pos[j]);
            for nb in -kb..=kb {
                for na in -ka..=ka {
                    if i == j && (nb < 0 || (nb == 0 && na <= 0)) {
                        continue; // self: skip n = 0 and one of each ±n
                    }
                    let d = d0 - a * na as f64 - b * nb as f64;
                    if d.norm_squared() < cut2 {
                        visit(i, j, d);
                    }
                }
            }
        }
    }
}

/// Energy, forces, virial and contacts of `sys` over `pairs`, in one pass.
pub fn evaluate(sys: &System, pairs: Pairs<'_>, pot: Harmonic, contact_list: bool) -> Evaluation {
    let mut ev = Evaluation::default();
    evaluate_into(sys, pairs, pot, contact_list, &mut ev);
    ev
}

/// [`evaluate`] into an existing [`Evaluation`], reusing its buffers (no
/// allocation once the force array has the right length).
pub fn evaluate_into(
    sys: &System,
    pairs: Pairs<'_>,
    pot: Harmonic,
    contact_list: bool,
    ev: &mut Evaluation,
) {
    let n = sys.len();
    ev.forces.clear();
    ev.forces.resize(n, Vec2::zeros());
    let mut list = ev
        .contact_list
        .take()
        .filter(|_| contact_list)
        .map(|mut v| {
            v.clear();
            v
        });
    if contact_list && list.is_none() {
        list = Some(Vec::new());
    }
    let mut sums = Sums::default();
    let forces = &mut ev.forces[..];
    match (pairs, list.as_mut()) {
        (Pairs::MinImage(pairs), None) => {
            min_image_pass(sys, pairs, pot, &mut sums, forces, &mut |_| {})
        }
        (Pairs::MinImage(pairs), Some(l)) => {
            min_image_pass(sys, pairs, pot, &mut sums, forces, &mut |c| l.push(c))
        }
        (Pairs::AllImages, l) => {
            let mut l = l;
            for_each_image_pair(sys, 0.0, |i, j, d| {
                if let Some(term) = pot.pair(d, sys.radius[i] + sys.radius[j]) {
                    sums.add(forces, i, j, d, term);
                    if let Some(l) = l.as_mut() {
                        l.push(Contact {
                            i: i as u32,
                            j: j as u32,
                            d,
                        });
                    }
                }
            });
        }
    }
    ev.energy = sums.energy;
    ev.virial = Matrix2::new(sums.w[0], sums.w[1], sums.w[2], sums.w[3]);
    ev.contacts = sums.contacts;
    ev.max_overlap = sums.max_overlap;
    ev.contact_list = list;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::ShearBox;

    #[test]
    fn kernel_matches_formula_and_fd() {
        let p = Harmonic::default();
        let sigma = 1.2;
        let d = Vec2::new(0.7, 0.4);
        let t = p.pair(d, sigma).unwrap();
        let r = d.norm();
        assert!((t.energy - (1.0 - r / sigma).powi(2)).abs() < 1e-15);
        let h = 1e-6;
        let fx = -(p.energy((d + Vec2::new(h, 0.0)).norm(), sigma)
            - p.energy((d - Vec2::new(h, 0.0)).norm(), sigma))
            / (2.0 * h);
        assert!((fx - t.force.x).abs() < 1e-9);
        assert!(p.pair(Vec2::new(1.2, 0.0), sigma).is_none());
    }

    #[test]
    fn coincident_centres_are_finite_and_deterministic() {
        let p = Harmonic::default();
        let t = p.pair(Vec2::zeros(), 1.0).unwrap();
        assert_eq!(t.energy, 1.0);
        assert_eq!(t.force, Vec2::new(2.0, 0.0));
    }

    #[test]
    fn two_disks_one_contact() {
        let cell = ShearBox::new(10.0, 0.0).unwrap();
        let sys = System::new(
            cell,
            vec![Vec2::new(1.0, 1.0), Vec2::new(1.9, 1.0)],
            vec![Vec2::zeros(); 2],
            vec![0.5, 0.5],
            vec![1, 1],
        )
        .unwrap();
        let ev = evaluate(&sys, Pairs::AllImages, Harmonic::default(), true);
        assert_eq!(ev.contacts, 1);
        assert!((ev.energy - 0.01).abs() < 1e-15);
        assert!((ev.forces[0].x + 0.2).abs() < 1e-14);
        assert!((ev.forces[1].x - 0.2).abs() < 1e-14);
    }
}
