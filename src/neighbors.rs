//! Neighbour search: a cell list that is exact in the tilted box, and a Verlet
//! list with skin on top of it. Brute force over all images is
//! [`crate::potential::Pairs::AllImages`] / [`crate::potential::for_each_image_pair`].
//!
//! Contract:
//! - Candidate pairs are unique `(i, j)`, `i < j`, with minimum-image distance
//!   `< σ_ij + skin`, in a deterministic order (cell by cell, then by index).
//! - Cells are laid out in fractional coordinates `s = (s_x, s_y)`, `r = s_x a + s_y b`,
//!   with `n_x = ⌊w_min/r_c⌋`, `n_y = ⌊L/r_c⌋`, `r_c = 2 r_max + skin` and
//!   `w_min = L/√(5/4)` the perpendicular width at the worst folded tilt `|t| = L/2`,
//!   so the grid never changes with the tilt and two particles closer than `r_c`
//!   always sit in the same or adjacent cells (a 3×3 stencil; half of it is visited).
//! - At most `max(3, ⌈2√N⌉)` cells per direction ([`CellList::layout`]): a dilute
//!   box gets wider cells, not memory ∝ `L²`.
//! - A box with fewer than 3 cells in a direction is refused
//!   ([`crate::Error::BoxTooSmall`]): there a pair may meet several images of
//!   one neighbour, which only the all-images brute force handles. [`Method::Auto`]
//!   falls back to it by itself.
//! - The Verlet list is rebuilt when `2·max_i |Δr_i| + |Δt| ≥ skin`, with `Δr_i` the
//!   displacement since the last build and `Δt = L·(γ − γ_build)` the (unfolded) tilt
//!   change (a pair across the `y` boundary moves by `Δt` relative to its image),
//!   and at every flip. Between rebuilds no pair can enter `σ_ij`: a pair outside
//!   `σ_ij + skin` at the build has moved by at most `2 max|Δr| + |Δt| < skin`.

use crate::error::{readable, Error, Result};
use crate::geometry::Vec2;
use crate::potential::Pairs;
use crate::system::System;

/// A cell list over the fractional coordinates of the sheared box.
#[derive(Clone, Debug)]
pub struct CellList {
    nx: usize,
    ny: usize,
    /// `start[c]..start[c+1]` indexes `atoms` for cell `c`.
    start: Vec<u32>,
    atoms: Vec<u32>,
}

impl CellList {
    /// Grid for a box of side `side` and interaction reach `reach`; refuses boxes
    /// with fewer than 3 cells in a direction.
    pub fn grid(side: f64, reach: f64) -> Result<(usize, usize)> {
        let w = side / 1.25f64.sqrt();
        let nx = (w / reach).floor();
        let ny = (side / reach).floor();
        if !(nx >= 3.0 && ny >= 3.0) {
            return Err(Error::BoxTooSmall {
                method: "cell/Verlet",
                reason: format!(
                    "side L = {} with reach {} (2·r_max + skin, plus the LF gap in MD) gives {nx}×{ny} cells; 3×3 are needed",
                    readable(side),
                    readable(reach)
                ),
            });
        }
        Ok((nx as usize, ny as usize))
    }

    /// The grid [`CellList::build`] uses for `n` particles: [`CellList::grid`]
    /// with at most `max(3, ⌈2√n⌉)` cells per direction. Cells wider than the
    /// reach keep every pair in adjacent cells, so the cap changes only the
    /// order of the pairs, and only in dilute boxes (≲ 1/4 particle per cell of
    /// side `reach`; every packing jamflow studies has far more), where an
    /// uncapped grid would need memory ∝ `(L/reach)²` (L = 10⁷ with 2 disks:
    /// 3·10¹³ cells).
    pub fn layout(side: f64, reach: f64, n: usize) -> Result<(usize, usize)> {
        let (nx, ny) = Self::grid(side, reach)?;
        let cap = ((2.0 * (n as f64).sqrt()).ceil() as usize).max(3);
        Ok((nx.min(cap), ny.min(cap)))
    }

    /// Bins the particles of `sys` for reach `reach` (grid: [`CellList::layout`]).
    pub fn build(sys: &System, reach: f64) -> Result<Self> {
        let n = sys.len();
        let (nx, ny) = Self::layout(sys.cell.side(), reach, n)?;
        let mut cell_of = Vec::with_capacity(n);
        let mut count = vec![0u32; nx * ny + 1];
        for &r in &sys.pos {
            let s = sys.cell.to_fractional(r);
            let cx = cell_index(s.x, nx);
            let cy = cell_index(s.y, ny);
            let c = cy * nx + cx;
            cell_of.push(c as u32);
            count[c + 1] += 1;
        }
        for c in 0..nx * ny {
            count[c + 1] += count[c];
        }
        let start = count.clone();
        let mut fill = count;
        let mut atoms = vec![0u32; n];
        for (i, &c) in cell_of.iter().enumerate() {
            let slot = &mut fill[c as usize];
            atoms[*slot as usize] = i as u32;
            *slot += 1;
        }
        Ok(Self {
            nx,
            ny,
            start,
            atoms,
        })
    }

    /// Grid dimensions `(n_x, n_y)`.
    pub fn dims(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// The particle indices cell by cell (row-major over `(c_y, c_x)`, by index
    /// within a cell): a permutation of `0..N`.
    pub fn order(&self) -> &[u32] {
        &self.atoms
    }

    fn cell(&self, cx: usize, cy: usize) -> &[u32] {
        let c = cy * self.nx + cx;
        &self.atoms[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// Unique pairs `i < j` closer than `σ_ij + skin` (minimum image), appended to `out`.
    pub fn pairs_into(&self, sys: &System, skin: f64, out: &mut Vec<[u32; 2]>) {
        out.clear();
        let cell = sys.cell;
        let tilt = cell.tilt();
        let (nx, ny) = (self.nx as isize, self.ny as isize);
        // Half stencil: self cell, then (+1,0), (−1,+1), (0,+1), (+1,+1).
        const HALF: [(isize, isize); 4] = [(1, 0), (-1, 1), (0, 1), (1, 1)];
        let close = |i: u32, j: u32| {
            let (i, j) = (i as usize, j as usize);
            let (d, _) = cell.reduce(sys.pos[i] - sys.pos[j], tilt);
            let cut = sys.radius[i] + sys.radius[j] + skin;
            d.norm_squared() < cut * cut
        };
        let ordered = |i: u32, j: u32| if i < j { [i, j] } else { [j, i] };
        for cy in 0..ny {
            for cx in 0..nx {
                let here = self.cell(cx as usize, cy as usize);
                for (k, &i) in here.iter().enumerate() {
                    for &j in &here[k + 1..] {
                        if close(i, j) {
                            out.push(ordered(i, j));
                        }
                    }
                }
                for (ox, oy) in HALF {
                    let other = self.cell(
                        (cx + ox).rem_euclid(nx) as usize,
                        (cy + oy).rem_euclid(ny) as usize,
                    );
                    for &i in here {
                        for &j in other {
                            if close(i, j) {
                                out.push(ordered(i, j));
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Cell index of a fractional coordinate, wrapped into `0..n`.
#[inline]
pub(crate) fn cell_index(s: f64, n: usize) -> usize {
    let w = s - s.floor();
    ((w * n as f64) as usize).min(n - 1)
}

/// The Verlet criterion (module contract): whether a list built with `skin` may
/// miss a pair after the largest displacement `√max_disp2` and the strain change
/// `strain_change` of a box of side `side`: `2·max|Δr| + L|Δγ| ≥ skin`. True for
/// a NaN displacement.
#[inline]
pub fn verlet_stale(max_disp2: f64, strain_change: f64, side: f64, skin: f64) -> bool {
    !(2.0 * max_disp2.sqrt() + strain_change.abs() * side < skin)
}

/// How the pairs are found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// All pairs through all images, O(N²): the oracle, exact in any box.
    Brute,
    /// A fresh cell list at every update (skin 0).
    Cells,
    /// Verlet list with the given skin, built from a cell list.
    Verlet { skin: f64 },
    /// Verlet if the box allows it, brute force otherwise.
    Auto { skin: f64 },
}

/// A neighbour list that keeps itself valid as the system moves and shears.
#[derive(Clone, Debug)]
pub struct NeighborList {
    method: Method,
    skin: f64,
    pairs: Vec<[u32; 2]>,
    brute: bool,
    ref_pos: Vec<Vec2>,
    ref_strain: f64,
    ref_flips: i64,
    builds: u64,
}

impl NeighborList {
    /// A list for `sys` (built immediately). Errors if the box is too small for
    /// the requested method or the skin is negative / not finite.
    pub fn new(sys: &System, method: Method) -> Result<Self> {
        let (skin, brute) = match method {
            Method::Brute => (0.0, true),
            Method::Cells => (0.0, false),
            Method::Verlet { skin } | Method::Auto { skin } => {
                if !(skin.is_finite() && skin >= 0.0) {
                    return Err(Error::param("skin", skin, "must be finite and ≥ 0"));
                }
                (skin, false)
            }
        };
        let reach = 2.0 * sys.max_radius() + skin;
        let brute = brute
            || match (method, CellList::grid(sys.cell.side(), reach)) {
                (_, Ok(_)) => false,
                (Method::Auto { .. }, Err(_)) => true,
                (_, Err(Error::BoxTooSmall { method, reason })) => {
                    return Err(Error::BoxTooSmall {
                        method,
                        reason: format!(
                            "{reason} (use the brute-force all-images method for such boxes)"
                        ),
                    })
                }
                (_, Err(e)) => return Err(e),
            };
        let mut list = Self {
            method,
            skin,
            pairs: Vec::new(),
            brute,
            ref_pos: Vec::new(),
            ref_strain: sys.cell.strain(),
            ref_flips: sys.cell.flips(),
            builds: 0,
        };
        list.rebuild(sys)?;
        Ok(list)
    }

    /// Rebuilds the list now.
    pub fn rebuild(&mut self, sys: &System) -> Result<()> {
        if !self.brute {
            let cells = CellList::build(sys, 2.0 * sys.max_radius() + self.skin)?;
            cells.pairs_into(sys, self.skin, &mut self.pairs);
        }
        self.ref_pos.clone_from(&sys.pos);
        self.ref_strain = sys.cell.strain();
        self.ref_flips = sys.cell.flips();
        self.builds += 1;
        Ok(())
    }

    /// True when the list may have missed a pair (see the module contract; the
    /// criterion is [`verlet_stale`]).
    pub fn needs_rebuild(&self, sys: &System) -> bool {
        if self.brute {
            return false;
        }
        if matches!(self.method, Method::Cells) || sys.cell.flips() != self.ref_flips {
            return true;
        }
        let mut max2: f64 = 0.0;
        for (r, r0) in sys.pos.iter().zip(&self.ref_pos) {
            max2 = max2.max(sys.cell.minimum_image(r - r0).norm_squared());
        }
        verlet_stale(
            max2,
            sys.cell.strain() - self.ref_strain,
            sys.cell.side(),
            self.skin,
        )
    }

    /// Rebuilds if needed; returns whether it did.
    pub fn update(&mut self, sys: &System) -> Result<bool> {
        if self.needs_rebuild(sys) {
            self.rebuild(sys)?;
            Ok(true)
        } else {
            Ok(false)
        }
    }

    /// The pairs to sum over.
    pub fn pairs(&self) -> Pairs<'_> {
        if self.brute {
            Pairs::AllImages
        } else {
            Pairs::MinImage(&self.pairs)
        }
    }

    /// Whether this list fell back to (or is) the all-images brute force.
    pub fn is_brute_force(&self) -> bool {
        self.brute
    }

    /// Number of builds so far.
    pub fn builds(&self) -> u64 {
        self.builds
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::potential::brute_pairs;

    #[test]
    fn a_dilute_box_gets_wide_cells_and_the_same_pairs() {
        use crate::geometry::ShearBox;
        use rand::{RngExt, SeedableRng};
        // L = 10⁶ would be 3.5·10¹¹ cells of side 1.7: capped at 2√N per side.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for &(side, n) in &[(1e6, 4usize), (300.0, 64)] {
            let mut pos: Vec<Vec2> = (0..n)
                .map(|_| Vec2::new(rng.random::<f64>() * side, rng.random::<f64>() * side))
                .collect();
            pos[1] = pos[0] + Vec2::new(0.9, 0.3); // one pair in contact
            pos[1].x = pos[1].x.rem_euclid(side);
            let mut sys = System::new(
                ShearBox::new(side, 0.0).unwrap(),
                pos,
                vec![Vec2::zeros(); n],
                vec![0.5; n],
                vec![1; n],
            )
            .unwrap();
            sys.shear_affinely(0.37);
            let (nx, ny) = CellList::layout(side, 1.3, n).unwrap();
            let cap = ((2.0 * (n as f64).sqrt()).ceil() as usize).max(3);
            assert!(nx <= cap && ny <= cap, "{nx}×{ny}");
            let cells = CellList::build(&sys, 1.3).unwrap();
            let mut got = Vec::new();
            cells.pairs_into(&sys, 0.3, &mut got);
            got.sort();
            assert_eq!(got, brute_pairs(&sys, 0.3), "L = {side}");
            assert!(!got.is_empty());
        }
    }

    #[test]
    fn cells_equal_brute_force_in_tilted_box() {
        for &strain in &[0.0, 0.3, -0.5, 0.5, 17.49] {
            let mut sys = System::bidisperse(400, 0.85, 3).unwrap();
            sys.shear_affinely(strain);
            let cells = CellList::build(&sys, 1.4 + 0.3).unwrap();
            let mut got = Vec::new();
            cells.pairs_into(&sys, 0.3, &mut got);
            got.sort();
            assert_eq!(got, brute_pairs(&sys, 0.3), "strain {strain}");
        }
    }

    #[test]
    fn too_small_box_is_refused_or_falls_back() {
        let sys = System::bidisperse(4, 0.85, 1).unwrap();
        assert!(matches!(
            NeighborList::new(&sys, Method::Cells),
            Err(Error::BoxTooSmall { .. })
        ));
        let auto = NeighborList::new(&sys, Method::Auto { skin: 0.3 }).unwrap();
        assert!(auto.is_brute_force());
    }
}
