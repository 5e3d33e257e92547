//! The MD pair list: a half Verlet list stored as flat arrays (`i`, `j`, `σ_ij`),
//! built from [`crate::neighbors::CellList`], with a displacement check that costs
//! one multiply–add per particle and step, and spatial reordering at rebuilds.
//!
//! Contract:
//! - Pairs: every slot pair `(i, j)`, `i < j`, whose minimum-image distance was
//!   `< σ_ij + skin` at the build (the cell list's candidate pairs, exactly the
//!   brute-force set; see [`crate::neighbors`]), with `σ_ij = r_i + r_j`
//!   precomputed. Order: the pairs that overlap at the build (`r < σ_ij`) come
//!   first, then the others, each group in the cell list's order. Contacts persist
//!   over many steps, so the kernel's chunks of 4 pairs are then mostly all-contact
//!   or all-gap, and an all-gap chunk costs only its distance test (the kernel
//!   skips it). Within each group the chunks of 4 are dealt round-robin from
//!   [`SEGMENTS`] contiguous segments, so that chunks evaluated one after the other
//!   touch different, distant particles (no store→load dependency between their
//!   force scatters), while each segment still sweeps space in cell order; the
//!   partial chunks of both groups come last. Between builds, [`PairList::repack`]
//!   moves the pairs overlapping *now* to the front again (a stable partition of
//!   the current order); the MD engine calls it when the contacts occupy more
//!   than 1/4 more chunks than they would packed (with LF every ≈ 10–20 steps at
//!   γ̇ = 10⁻⁴: its contacts change fast).
//! - Validity: between builds the list still contains every pair with
//!   `r < σ_ij` as long as `2 max_i |Δr_i| + L |γ − γ_build| < skin`, with `Δr_i` the
//!   *true* displacement since the build (accumulated `Σ dt v`, unaffected by
//!   wrapping) and `γ` the strain of the box the forces are evaluated in. A pair
//!   across the `y` boundary moves by `L Δγ` relative to its image; any other pair
//!   by at most `2 max|Δr|`. A tilt flip (`t → t ∓ L`) does not invalidate the
//!   list: it is a change of lattice basis, and every force evaluation recomputes
//!   the minimum image.
//! - Reordering: at each build the particle slots are sorted by cell (row-major over
//!   the fractional cell grid, stable within a cell); [`spatial_order`] returns the
//!   permutation, which the engine applies to every per-particle array together
//!   with the slot → id map, so results stay attributable to ids.
//! - Everything is deterministic and serialisable: a restored list continues with
//!   the same pairs in the same order.

use crate::error::Result;
use crate::geometry::{min_image_in_box, Vec2};
use crate::neighbors::{verlet_stale, CellList};
use crate::system::System;
use serde::{Deserialize, Serialize};

/// Number of interleaved segments of the pair order (module doc).
pub const SEGMENTS: usize = 8;

/// A half Verlet list (structure of arrays) plus its validity bookkeeping.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairList {
    skin: f64,
    /// First slot of each pair.
    pi: Vec<u32>,
    /// Second slot of each pair (`> i`).
    pj: Vec<u32>,
    /// Contact distance `σ_ij = r_i + r_j` of each pair.
    sigma: Vec<f64>,
    /// True displacement of each slot since the build.
    pub(crate) disp: Vec<Vec2>,
    /// Strain of the box at the build.
    ref_strain: f64,
    builds: u64,

    /// Candidate pairs of the last build, in cell order (scratch, kept to avoid
    /// re-allocating).
    #[serde(skip)]
    scratch: Vec<[u32; 2]>,
    /// Build scratch: candidate indices by group, then in their final order.
    #[serde(skip)]
    order: Vec<u32>,
    #[serde(skip)]
    seq: Vec<u32>,
}

impl PairList {
    /// An empty list (call [`PairList::build`] before use).
    pub fn new(n: usize, skin: f64) -> Self {
        Self {
            skin,
            pi: Vec::new(),
            pj: Vec::new(),
            sigma: Vec::new(),
            disp: vec![Vec2::zeros(); n],
            ref_strain: 0.0,
            builds: 0,

            scratch: Vec::new(),
            order: Vec::new(),
            seq: Vec::new(),
        }
    }

    /// Interaction reach of a cell: `2 r_max + skin`.
    pub fn reach(&self, sys: &System) -> f64 {
        2.0 * sys.max_radius() + self.skin
    }

    /// Builds the rows for `sys` (positions in `[0, L)²`) and resets the
    /// displacements. Errors with [`crate::Error::BoxTooSmall`] when the box has
    /// fewer than 3 cells of reach in a direction.
    pub fn build(&mut self, sys: &System) -> Result<()> {
        let n = sys.len();
        let cells = CellList::build(sys, self.reach(sys))?;
        cells.pairs_into(sys, self.skin, &mut self.scratch);
        self.pi.clear();
        self.pj.clear();
        self.sigma.clear();
        // Overlapping pairs first, then the others (module doc, "Order"); `order`
        // collects the candidates' indices by group, `seq` the final order.
        self.order.clear();
        self.seq.clear();
        for (p, &[i, j]) in self.scratch.iter().enumerate() {
            let (iu, ju) = (i as usize, j as usize);
            let s = sys.radius[iu] + sys.radius[ju];
            let (d, _) = sys.cell.separation(sys.pos[iu], sys.pos[ju]);
            if d.norm_squared() < s * s {
                self.order.push(p as u32);
            } else {
                self.seq.push(p as u32);
            }
        }
        let n_near = self.order.len();
        self.order.append(&mut self.seq);
        let (near, far) = self.order.split_at(n_near);
        let mut tail = Vec::new();
        interleave(near, 4, &mut self.seq, &mut tail);
        interleave(far, 4, &mut self.seq, &mut tail);
        self.seq.append(&mut tail);
        for &p in &self.seq {
            let [i, j] = self.scratch[p as usize];
            self.pi.push(i);
            self.pj.push(j);
            self.sigma
                .push(sys.radius[i as usize] + sys.radius[j as usize]);
        }
        self.disp.clear();
        self.disp.resize(n, Vec2::zeros());
        self.ref_strain = sys.cell.strain();
        self.builds += 1;
        Ok(())
    }

    /// Moves the pairs that overlap now (`r < σ_ij`, minimum image in `sys.cell`)
    /// to the front, both groups in their current relative order (a stable
    /// partition: the same pairs, so the list stays valid; the kernel's all-gap
    /// chunks become common again once contacts have changed since the build).
    pub fn repack(&mut self, sys: &System) {
        let (l, tilt) = (sys.cell.side(), sys.cell.tilt());
        self.order.clear();
        self.seq.clear();
        for p in 0..self.pi.len() {
            let (ri, rj) = (sys.pos[self.pi[p] as usize], sys.pos[self.pj[p] as usize]);
            let (dx, dy, _) = min_image_in_box(ri.x - rj.x, ri.y - rj.y, l, 0.5 * l, tilt);
            let s = self.sigma[p];
            if dx * dx + dy * dy < s * s {
                &mut self.order
            } else {
                &mut self.seq
            }
            .push(p as u32);
        }
        self.order.append(&mut self.seq);
        let order = &self.order;
        self.pi = order.iter().map(|&p| self.pi[p as usize]).collect();
        self.pj = order.iter().map(|&p| self.pj[p as usize]).collect();
        self.sigma = order.iter().map(|&p| self.sigma[p as usize]).collect();
    }

    /// The pairs as `(i, j, σ_ij)` arrays.
    #[inline]
    pub fn pairs(&self) -> (&[u32], &[u32], &[f64]) {
        (&self.pi, &self.pj, &self.sigma)
    }

    /// Number of pairs in the list.
    pub fn len(&self) -> usize {
        self.pi.len()
    }

    /// True when the list holds no pair.
    pub fn is_empty(&self) -> bool {
        self.pi.is_empty()
    }

    /// Whether every slot index is `< n` and the arrays agree in length (checked
    /// on restore; the kernel relies on it).
    pub fn is_consistent(&self, n: usize) -> bool {
        self.pi.len() == self.pj.len()
            && self.pi.len() == self.sigma.len()
            && self.disp.len() == n
            && self.pi.iter().chain(&self.pj).all(|&k| (k as usize) < n)
    }

    /// Builds so far.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// The skin.
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// Whether the list may miss a pair, given `max_i |Δr_i|²` and the strain of
    /// the box the next forces are evaluated in (the contract's criterion).
    #[inline]
    pub fn stale(&self, max_disp2: f64, strain: f64, side: f64) -> bool {
        verlet_stale(max_disp2, strain - self.ref_strain, side, self.skin)
    }
}

/// Appends `group` to `out` interleaved: cut into blocks of `block` elements,
/// the full blocks dealt round-robin from [`SEGMENTS`] contiguous segments (block
/// `t` of segment 0, of segment 1, …, then block `t + 1`), so that consecutive
/// blocks come from distant parts of `group`; the partial last block goes to `tail`.
pub(crate) fn interleave(group: &[u32], block: usize, out: &mut Vec<u32>, tail: &mut Vec<u32>) {
    let full = group.len() / block;
    let seg = full.div_ceil(SEGMENTS);
    for t in 0..seg {
        for s in 0..SEGMENTS {
            let b = s * seg + t;
            if b < full {
                out.extend_from_slice(&group[block * b..block * (b + 1)]);
            }
        }
    }
    tail.extend_from_slice(&group[block * full..]);
}

/// The slot permutation that sorts `sys` by cell of the grid of reach `reach`:
/// new slot `k` takes old slot `perm[k]`. Row-major over `(c_y, c_x)`, stable
/// (the cell list's order, [`CellList::order`]).
pub fn spatial_order(sys: &System, reach: f64, perm: &mut Vec<u32>) -> Result<()> {
    let cells = CellList::build(sys, reach)?;
    perm.clear();
    perm.extend_from_slice(cells.order());
    Ok(())
}

/// Applies `perm` (new slot `k` ← old slot `perm[k]`) to `v`, using `scratch`.
pub(crate) fn permute<T: Copy>(v: &mut Vec<T>, perm: &[u32], scratch: &mut Vec<T>) {
    scratch.clear();
    scratch.extend(perm.iter().map(|&p| v[p as usize]));
    std::mem::swap(v, scratch);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbors::cell_index;
    use crate::potential::brute_pairs;

    #[test]
    fn rows_hold_exactly_the_brute_force_pairs() {
        for &strain in &[0.0, 0.37, -0.5, 3.2] {
            let mut sys = System::bidisperse(300, 0.84, 11).unwrap();
            sys.shear_affinely(strain);
            let mut list = PairList::new(sys.len(), 0.3);
            list.build(&sys).unwrap();
            let (pi, pj, sg) = list.pairs();
            let mut got: Vec<[u32; 2]> = pi.iter().zip(pj).map(|(&i, &j)| [i, j]).collect();
            assert!(got.iter().all(|&[i, j]| i < j));
            for k in 0..pi.len() {
                assert_eq!(
                    sg[k],
                    sys.radius[pi[k] as usize] + sys.radius[pj[k] as usize]
                );
            }
            assert!(list.is_consistent(sys.len()));
            got.sort();
            assert_eq!(got, brute_pairs(&sys, 0.3), "strain {strain}");
        }
    }

    /// A dense sheared system (a mix of contacts and gaps) and its built list.
    fn dense_sheared_list() -> (System, PairList) {
        let mut sys = System::bidisperse(400, 0.88, 2).unwrap();
        sys.shear_affinely(0.21);
        let mut list = PairList::new(sys.len(), 0.3);
        list.build(&sys).unwrap();
        (sys, list)
    }

    #[test]
    fn overlapping_pairs_come_first_and_interleaving_keeps_every_element() {
        let (sys, list) = dense_sheared_list();
        let (pi, pj, sg) = list.pairs();
        let overlap: Vec<bool> = (0..pi.len())
            .map(|k| {
                let (d, _) = sys
                    .cell
                    .separation(sys.pos[pi[k] as usize], sys.pos[pj[k] as usize]);
                d.norm() < sg[k]
            })
            .collect();
        let n_near = overlap.iter().filter(|&&o| o).count();
        assert!(
            n_near > 100 && n_near < pi.len(),
            "test setup: a mix of contacts and gaps"
        );
        // Apart from the (< 4 + < 4) partial chunks at the end, contacts precede gaps.
        let body = pi.len() - (n_near % 4) - ((pi.len() - n_near) % 4);
        let first_gap = overlap.iter().position(|&o| !o).unwrap();
        assert!(first_gap >= n_near - n_near % 4);
        assert!(overlap[first_gap..body].iter().all(|&o| !o));
        for block in [1, 3, 4] {
            for len in [0, 1, 5, 31, 32, 33, 100] {
                let g: Vec<u32> = (0..len).collect();
                let (mut out, mut tail) = (Vec::new(), Vec::new());
                interleave(&g, block, &mut out, &mut tail);
                assert_eq!(out.len(), (len as usize / block) * block);
                out.extend(&tail);
                out.sort();
                assert_eq!(out, g, "block {block}, len {len}");
            }
        }
    }

    #[test]
    fn repack_moves_the_current_contacts_first_and_keeps_every_pair() {
        let (mut sys, mut list) = dense_sheared_list();
        // Move the particles a little (within the skin): the contact set changes.
        for (k, r) in sys.pos.iter_mut().enumerate() {
            let t = k as f64 * 0.7;
            *r += Vec2::new(0.06 * t.sin(), 0.06 * t.cos());
        }
        sys.wrap_all(0.0);
        let triples = |l: &PairList| {
            let (pi, pj, sg) = l.pairs();
            (0..pi.len())
                .map(|k| (pi[k], pj[k], sg[k].to_bits()))
                .collect::<Vec<_>>()
        };
        let before = triples(&list);
        list.repack(&sys);
        let after = triples(&list);
        let overlap: Vec<bool> = after
            .iter()
            .map(|&(i, j, s)| {
                let (d, _) = sys
                    .cell
                    .separation(sys.pos[i as usize], sys.pos[j as usize]);
                d.norm() < f64::from_bits(s)
            })
            .collect();
        let n_near = overlap.iter().filter(|&&o| o).count();
        assert!(n_near > 100 && n_near < after.len(), "test setup");
        assert!(overlap[..n_near].iter().all(|&o| o) && overlap[n_near..].iter().all(|&o| !o));
        // A stable partition of the same pairs.
        let (mut a, mut b) = (before.clone(), after.clone());
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b);
        let near: Vec<_> = before
            .iter()
            .filter(|p| after[..n_near].contains(p))
            .collect();
        assert_eq!(near, after[..n_near].iter().collect::<Vec<_>>());
    }

    #[test]
    fn spatial_order_is_a_permutation_sorted_by_cell() {
        let sys = System::bidisperse(200, 0.8, 5).unwrap();
        let mut perm = Vec::new();
        spatial_order(&sys, 1.7, &mut perm).unwrap();
        let mut seen = perm.clone();
        seen.sort();
        assert_eq!(seen, (0..200).collect::<Vec<u32>>());
        let mut pos = sys.pos.clone();
        let mut scratch = Vec::new();
        permute(&mut pos, &perm, &mut scratch);
        let (nx, ny) = CellList::grid(sys.cell.side(), 1.7).unwrap();
        let keys: Vec<usize> = pos
            .iter()
            .map(|&r| {
                let s = sys.cell.to_fractional(r);
                cell_index(s.y, ny) * nx + cell_index(s.x, nx)
            })
            .collect();
        assert!(keys.windows(2).all(|w| w[0] <= w[1]));
    }

    #[test]
    fn staleness_criterion() {
        let sys = System::bidisperse(100, 0.8, 1).unwrap();
        let mut list = PairList::new(sys.len(), 0.3);
        list.build(&sys).unwrap();
        let l = sys.cell.side();
        assert!(!list.stale(0.1f64.powi(2), 0.0, l));
        assert!(list.stale(0.15f64.powi(2), 0.0, l));
        assert!(list.stale(0.0, 0.3 / l, l));
        assert!(!list.stale(0.0, 0.29 / l, l));
        assert!(
            list.stale(f64::NAN, 0.0, l),
            "NaN displacement must force a rebuild"
        );
    }
}
