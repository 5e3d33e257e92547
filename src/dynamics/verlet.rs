//! The MD pair list: a half Verlet list stored as flat arrays (`i`, `j`, `σ_ij`),
//! built from [`crate::neighbors::CellList`], kept valid by a bound on how far
//! any pair distance can have moved (one scalar per step, no per-particle
//! bookkeeping), with spatial reordering at rebuilds and an evaluated prefix.
//!
//! Contract:
//! - Reach: a pair *interacts* while its surface gap `g = r − σ_ij` is below the
//!   list's `gap` `a ≥ 0` ([`PairList::gap`]): `a = 0` for the harmonic contacts
//!   (drag models, contact LF), `a > 0` for LF damping across gaps up to `a`
//!   ([`crate::dynamics::Dissipation::Lf`]). Every rule below is stated for the
//!   interaction distance `σ_ij + a`; with `a = 0` it is `σ_ij` bit for bit
//!   (`σ + 0 = σ`). "Contacts" below means interacting pairs.
//! - Pairs: every slot pair `(i, j)`, `i < j`, whose minimum-image distance was
//!   `< σ_ij + a + skin` at the build (the cell list's candidate pairs, exactly
//!   the brute-force set; see [`crate::neighbors`]), with `σ_ij = r_i + r_j`
//!   precomputed.
//! - Order, in three groups by `g − a` at the last build or
//!   [`PairList::repack`]: contacts (`g < a`), then *near* pairs
//!   (`a ≤ g < a + h`, `h = skin/16`, [`PairList::near_gap`]), then *far* pairs. At a
//!   build each of the first two groups is in the cell list's order with its
//!   chunks of 4 dealt round-robin from [`SEGMENTS`] contiguous segments (so that
//!   chunks evaluated one after the other touch different, distant particles: no
//!   store→load dependency between their force scatters, while each segment still
//!   sweeps space in cell order), its partial chunk last; far pairs keep the cell
//!   order. A repack is a stable three-way partition of the current order.
//!   Contacts persist over many steps, so the kernel's chunks of 4 are mostly
//!   all-contact or all-gap, and an all-gap chunk costs only its distance test;
//!   between repacks [`PairList::pack_contacts`] moves the contacts of the last
//!   evaluation back to the front of the prefix by swaps (the prefix keeps its
//!   pairs; their order inside it changes).
//! - Evaluated prefix: [`PairList::pairs`] returns the contacts and near pairs
//!   only (rounded up to whole chunks of 4): a far pair cannot touch before the
//!   bound has grown by `h` since the partition, and the engine repacks before
//!   that ([`PairList::near_expired`]). The far pairs add nothing to any sum, so
//!   the kernel's result is bit for bit that of the whole list in the same order.
//! - The bound ([`PairList::advance`], once per step): between two force
//!   evaluations a pair separation `d_ij` (minimum image, box of the evaluation)
//!   changes by exactly
//!   `Δd = dt (c̃_i − c̃_j) + γ̇ dt d_y x̂ + n_y (γ̇ dt L − L Δγ_eval) x̂`, with
//!   `c̃ = v − γ̇ y x̂` the peculiar velocity of the drift (the engine's loop 1),
//!   `n_y ∈ {−1, 0, 1}` the image index and `Δγ_eval` the change of the strain of
//!   the box the forces are evaluated in (the streaming motion of the two
//!   particles and the moving image cancel: Lees–Edwards). While a pair is within
//!   `σ_ij + a + skin`, `|d_y| ≤ σ_max + a + skin`, so per step
//!   `|Δd| ≤ δ = 2 dt max_i|c̃_i| + |γ̇| dt (σ_max + a + skin) + L |Δγ_eval − γ̇ dt|`.
//!   The bound `B = Σ δ` since the build: a pair at `r ≥ σ + a + s` at the build
//!   cannot interact while `B < s`. It must cross the shell `[σ + a, σ + a + s]`,
//!   inside which the estimate holds; on the step that enters the shell from
//!   `r ≥ ρ = σ + a + s`, `|d + γ̇ dt d_y x̂| ≥ r (1 − |γ̇| dt) ≥ ρ − |γ̇| dt ρ`,
//!   so that step moves it inwards by at most `δ` too. So the list is valid
//!   while `B < skin` ([`PairList::stale`]), and the far group while
//!   `B − B_partition < h`. Unlike a bound on the lab-frame displacements
//!   (`2 max|Δr_i| + L|Δγ|`, which grows with `γ̇ L`), this one does not grow
//!   with the box: rebuilds are as frequent at N = 10⁶ as at N = 10³. A tilt flip
//!   (`t → t ∓ L`) changes neither `d` nor `B`: it is a change of lattice basis,
//!   and every force evaluation recomputes the minimum image.
//! - Reordering: at each build the particle slots are sorted by cell (row-major over
//!   the fractional cell grid, stable within a cell); [`spatial_order`] returns the
//!   permutation, which the engine applies to every per-particle array together
//!   with the slot → id map, so results stay attributable to ids.
//! - Everything is deterministic and serialisable: a restored list continues with
//!   the same pairs in the same order and the same bound.

use crate::error::Result;
use crate::geometry::min_image_in_box;
use crate::neighbors::CellList;
use crate::system::System;
use serde::{Deserialize, Serialize};

/// Number of interleaved segments of the pair order (module doc).
pub const SEGMENTS: usize = 8;

/// A half Verlet list (structure of arrays) plus its validity bookkeeping.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairList {
    skin: f64,
    /// Largest surface gap of an interacting pair (module doc, "Reach").
    gap: f64,
    /// First slot of each pair.
    pi: Vec<u32>,
    /// Second slot of each pair (`> i`).
    pj: Vec<u32>,
    /// Contact distance `σ_ij = r_i + r_j` of each pair.
    sigma: Vec<f64>,
    /// Pairs evaluated: the contacts and near pairs, rounded up to chunks of 4.
    eval_len: usize,
    /// Largest interaction distance `σ_ij + a` (`2 r_max + a`).
    sigma_max: f64,
    /// `B`: bound on the change of any pair distance since the build.
    bound: f64,
    /// `B` at the last partition (build or repack).
    bound_at_partition: f64,
    /// Strain of the box of the last force evaluation the bound accounts for.
    eval_strain: f64,
    builds: u64,

    /// Build and repack buffers (not part of the list's value).
    #[serde(skip)]
    tmp: Scratch,
}

/// Buffers of [`PairList::build`] and the repacks, kept to avoid re-allocating:
/// scratch, so every two of them compare equal (a restored list has empty ones).
#[derive(Clone, Debug, Default)]
struct Scratch {
    /// Candidate pairs of the last build, in cell order.
    pairs: Vec<[u32; 2]>,
    /// Pair indices by group.
    groups: [Vec<u32>; 3],
    /// Pair indices in their new order (build); the permute buffer of slots.
    seq: Vec<u32>,
    /// The permute buffer of contact distances.
    seq_f: Vec<f64>,
    /// The group of each pair (repack).
    group_of: Vec<u8>,
}

impl PartialEq for Scratch {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl PairList {
    /// An empty list (call [`PairList::build`] before use) for pairs that
    /// interact up to the surface gap `gap` (0: contacts).
    pub fn new(skin: f64, gap: f64) -> Self {
        Self {
            skin,
            gap,
            pi: Vec::new(),
            pj: Vec::new(),
            sigma: Vec::new(),
            eval_len: 0,
            sigma_max: 0.0,
            bound: 0.0,
            bound_at_partition: 0.0,
            eval_strain: 0.0,
            builds: 0,
            tmp: Scratch::default(),
        }
    }

    /// Interaction reach of a cell: `2 r_max + a + skin`.
    pub fn reach(&self, sys: &System) -> f64 {
        2.0 * sys.max_radius() + self.gap + self.skin
    }

    /// The largest surface gap `a` of an interacting pair (module doc).
    pub fn gap(&self) -> f64 {
        self.gap
    }

    /// The gap `h = skin/16` below which a non-touching pair is evaluated (module
    /// doc, "Order").
    pub fn near_gap(&self) -> f64 {
        self.skin / 16.0
    }

    /// Builds the rows for `sys` (positions in `[0, L)²`; `sys.cell` is the box
    /// the next forces are evaluated in) and resets the bound. Errors with
    /// [`crate::Error::BoxTooSmall`] when the box has fewer than 3 cells of reach
    /// in a direction.
    pub fn build(&mut self, sys: &System) -> Result<()> {
        let cells = CellList::build(sys, self.reach(sys))?;
        cells.pairs_into(sys, self.gap + self.skin, &mut self.tmp.pairs);
        self.pi.clear();
        self.pj.clear();
        self.sigma.clear();
        let h = self.near_gap();
        for g in &mut self.tmp.groups {
            g.clear();
        }
        for (p, &[i, j]) in self.tmp.pairs.iter().enumerate() {
            let (iu, ju) = (i as usize, j as usize);
            let s = sys.radius[iu] + sys.radius[ju];
            let (d, _) = sys.cell.separation(sys.pos[iu], sys.pos[ju]);
            self.tmp.groups[group(d.norm_squared(), s + self.gap, h)].push(p as u32);
        }
        self.tmp.seq.clear();
        for g in &self.tmp.groups[..2] {
            let mut tail = Vec::new();
            interleave(g, 4, &mut self.tmp.seq, &mut tail);
            self.tmp.seq.append(&mut tail);
        }
        self.tmp.seq.extend_from_slice(&self.tmp.groups[2]);
        for &p in &self.tmp.seq {
            let [i, j] = self.tmp.pairs[p as usize];
            self.pi.push(i);
            self.pj.push(j);
            self.sigma
                .push(sys.radius[i as usize] + sys.radius[j as usize]);
        }
        self.set_eval_len(self.tmp.groups[0].len() + self.tmp.groups[1].len());
        self.sigma_max = 2.0 * sys.max_radius() + self.gap;
        self.bound = 0.0;
        self.bound_at_partition = 0.0;
        self.eval_strain = sys.cell.strain();
        self.builds += 1;
        Ok(())
    }

    /// The evaluated prefix for `live` contacts and near pairs: whole chunks.
    fn set_eval_len(&mut self, live: usize) {
        self.eval_len = live.next_multiple_of(4).min(self.pi.len());
    }

    /// Re-partitions the pairs by their gaps now (minimum image in `sys.cell`,
    /// the box of the evaluation just made): contacts, near, far, each group in
    /// its current relative order (the same pairs, so the list stays valid; the
    /// kernel's all-gap chunks become common again once contacts have changed,
    /// and the near group is measured afresh, restarting its bound).
    pub fn repack(&mut self, sys: &System) {
        self.partition(sys);
        self.bound_at_partition = self.bound;
    }

    /// Moves the contacts of the evaluation just made to the front of the
    /// evaluated prefix. `masks` are the kernel's chunk masks of that evaluation
    /// (bit `k` of `masks[c]`: pair `4c + k` of [`Self::pairs`] touched) and
    /// `contacts` their number of set bits. Each pair before position
    /// `contacts` that does not touch swaps with the next touching pair after
    /// it, in order, so the contacts then fill the first `⌈contacts/4⌉` chunks.
    /// The prefix keeps the same pairs (nothing else changes: the list stays
    /// valid, the bound and the far group are untouched), and only the
    /// misplaced pairs move: the cost is one byte per chunk plus the swaps (a
    /// repack classifies and moves every pair). Matching the misplaced pairs in
    /// order keeps a moved pair near its old place in the spatial sweep when
    /// the new and broken contacts are spread evenly over the list.
    pub fn pack_contacts(&mut self, masks: &[u8], contacts: usize) {
        let m = self.eval_len;
        assert!(
            masks.len() == m.div_ceil(4) && contacts <= m,
            "masks of another prefix"
        );
        let (mut hole, mut late) = (0, contacts);
        loop {
            hole = next_with_bit(masks, hole, contacts, false);
            if hole == contacts {
                return;
            }
            late = next_with_bit(masks, late, m, true);
            assert!(late < m, "contact count does not match the masks");
            self.pi.swap(hole, late);
            self.pj.swap(hole, late);
            self.sigma.swap(hole, late);
            (hole, late) = (hole + 1, late + 1);
        }
    }

    /// Stable three-way partition of the pairs by their [`group`] now
    /// (classified by [`classify`], moved by a counting partition); sets the
    /// evaluated prefix to the first two groups.
    fn partition(&mut self, sys: &System) {
        let h = self.near_gap();
        let m = self.pi.len();
        let (pi, pj, sg) = (&mut self.pi, &mut self.pj, &mut self.sigma);
        let t = &mut self.tmp;
        t.group_of.resize(m, 0);
        let rows = Rows {
            pi: &*pi,
            pj: &*pj,
            sigma: &*sg,
        };
        classify(sys, rows, self.gap, h, &mut t.group_of);
        // Counters in registers (an array indexed by the group would chain every
        // pair to the previous one through memory).
        let (mut c0, mut c1) = (0usize, 0usize);
        for &g in &t.group_of {
            c0 += (g == 0) as usize;
            c1 += (g == 1) as usize;
        }
        let live = c0 + c1;
        let (mut n0, mut n1, mut n2) = (0, c0, live);
        t.seq.resize(2 * m, 0);
        t.seq_f.resize(m, 0.0);
        let (si, sj) = t.seq.split_at_mut(m);
        let rows = pi.iter().zip(pj.iter()).zip(sg.iter()).zip(&t.group_of);
        for (((&i, &j), &s), &g) in rows {
            let o = if g == 0 {
                n0
            } else if g == 1 {
                n1
            } else {
                n2
            };
            n0 += (g == 0) as usize;
            n1 += (g == 1) as usize;
            n2 += (g == 2) as usize;
            (si[o], sj[o], t.seq_f[o]) = (i, j, s);
        }
        pi.copy_from_slice(si);
        pj.copy_from_slice(sj);
        sg.copy_from_slice(&t.seq_f);
        self.set_eval_len(live);
    }

    /// The evaluated pairs (module doc) as `(i, j, σ_ij)` arrays.
    #[inline]
    pub fn pairs(&self) -> (&[u32], &[u32], &[f64]) {
        let m = self.eval_len;
        (&self.pi[..m], &self.pj[..m], &self.sigma[..m])
    }

    /// `B` at the last full partition (tests: a contact pack keeps it).
    #[cfg(test)]
    pub(crate) fn bound_at_partition(&self) -> f64 {
        self.bound_at_partition
    }

    /// Every pair of the list, evaluated prefix first (tests).
    #[cfg(test)]
    pub(crate) fn all_pairs(&self) -> (&[u32], &[u32], &[f64]) {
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
            && self.eval_len <= self.pi.len()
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

    /// The bound `B` since the build (module doc).
    pub fn bound(&self) -> f64 {
        self.bound
    }

    /// Adds one step to the bound: `max_c2 = max_i |c̃_i|²` of the drift just made
    /// (time step `dt`, rate `γ̇`), `strain` that of the box the next forces are
    /// evaluated in, `side` = L: `B += 2 dt √max_c2 + |γ̇| dt (σ_max + skin) +
    /// L |Δγ_eval − γ̇ dt|` (module doc). A NaN makes the list stale.
    #[inline]
    pub fn advance(&mut self, max_c2: f64, dt: f64, rate: f64, strain: f64, side: f64) {
        let lag = side * ((strain - self.eval_strain) - rate * dt).abs();
        self.bound +=
            2.0 * dt * max_c2.sqrt() + rate.abs() * dt * (self.sigma_max + self.skin) + lag;
        self.eval_strain = strain;
    }

    /// Whether the list may miss a pair (`B ≥ skin`, or NaN): rebuild before the
    /// next evaluation.
    #[inline]
    pub fn stale(&self) -> bool {
        !(self.bound < self.skin)
    }

    /// Whether a far pair may have come within reach of contact since the last
    /// partition (`B − B_partition ≥ h`, the bound including the step to the
    /// next evaluation): repack before that evaluation.
    #[inline]
    pub fn near_expired(&self) -> bool {
        !(self.bound - self.bound_at_partition < self.near_gap())
    }
}

/// The first position `p` in `from..end` whose bit in the chunk masks (bit
/// `p % 4` of `masks[p / 4]`) is `want`, or `end`. Chunks that lie wholly in the
/// range with all four bits the other way are skipped whole, eight at a time
/// where possible.
fn next_with_bit(masks: &[u8], from: usize, end: usize, want: bool) -> usize {
    let other: u8 = if want { 0 } else { 0b1111 };
    let other8 = u64::from_le_bytes([other; 8]);
    let mut p = from;
    while p < end {
        if p.is_multiple_of(32) && p + 32 <= end {
            let w = &masks[p / 4..p / 4 + 8];
            if u64::from_le_bytes(w.try_into().unwrap()) == other8 {
                p += 32;
                continue;
            }
        }
        if p.is_multiple_of(4) && p + 4 <= end && masks[p / 4] == other {
            p += 4;
        } else if (masks[p / 4] >> (p % 4) & 1 == 1) == want {
            return p;
        } else {
            p += 1;
        }
    }
    end
}

/// The group of a pair with `r² = r2` and contact distance `s`: 0 contact,
/// 1 near (`r < s + h`), 2 far.
#[inline]
fn group(r2: f64, s: f64, h: f64) -> usize {
    if r2 < s * s {
        0
    } else if r2 < (s + h) * (s + h) {
        1
    } else {
        2
    }
}

/// Pairs to classify: slots `pi[p]`, `pj[p]`, contact distance `sigma[p]`.
#[derive(Clone, Copy)]
struct Rows<'a> {
    pi: &'a [u32],
    pj: &'a [u32],
    sigma: &'a [f64],
}

/// `out[p]` = the [`group`] of pair `p` of `rows` now at the interaction
/// distance `σ_p + a`, minimum image by [`min_image_in_box`]. Four pairs at a
/// time with AVX2 where available, with the same operations (the same groups).
fn classify(sys: &System, rows: Rows<'_>, a: f64, h: f64, out: &mut [u8]) {
    let np = rows.pi.len();
    assert!(rows.pj.len() == np && rows.sigma.len() == np && out.len() == np);
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is available; `avx2::classify` checks the slot indices.
            done = unsafe { avx2::classify(sys, rows, a, h, out) };
        }
    }
    classify_scalar(sys, rows, a, h, out, done);
}

/// [`classify`] of the pairs `from..` one at a time (the reference rule).
fn classify_scalar(sys: &System, rows: Rows<'_>, a: f64, h: f64, out: &mut [u8], from: usize) {
    let (l, tilt) = (sys.cell.side(), sys.cell.tilt());
    let Rows { pi, pj, sigma } = rows;
    for p in from..pi.len() {
        let (ri, rj) = (sys.pos[pi[p] as usize], sys.pos[pj[p] as usize]);
        let (dx, dy, _) = min_image_in_box(ri.x - rj.x, ri.y - rj.y, l, 0.5 * l, tilt);
        out[p] = group(dx * dx + dy * dy, sigma[p] + a, h) as u8;
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    //! [`super::classify`] four pairs at a time.
    use super::Rows;
    use crate::simd::{diff_t, min_image_t, slot_order, BoxT, LANE_OF_SLOT};
    use crate::system::System;
    use std::arch::x86_64::*;

    /// The four groups in lane order for slot masks `near << 4 | touch`:
    /// `group = 2 − [near] − [touch]` (a contact is near too).
    const GROUPS: [[u8; 4]; 256] = {
        let mut t = [[0u8; 4]; 256];
        let mut m = 0;
        while m < 256 {
            let mut slot = 0;
            while slot < 4 {
                let (touch, near) = ((m >> slot) & 1, (m >> (4 + slot)) & 1);
                t[m][LANE_OF_SLOT[slot]] = (2 - near - touch) as u8;
                slot += 1;
            }
            m += 1;
        }
        t
    };

    /// Classifies the pairs `0..4⌊np/4⌋` into `out` and returns that count.
    #[target_feature(enable = "avx2")]
    pub(super) fn classify(sys: &System, rows: Rows<'_>, a: f64, h: f64, out: &mut [u8]) -> usize {
        let Rows { pi, pj, sigma } = rows;
        let n = sys.len();
        let top = pi.iter().chain(pj).fold(0u32, |a, &b| a.max(b));
        assert!(
            pi.is_empty() || (top as usize) < n,
            "pair list slot out of range"
        );
        let bx = BoxT::new(sys.cell.side(), sys.cell.tilt());
        let vh = _mm256_set1_pd(h);
        let va = _mm256_set1_pd(a);
        let pos = sys.pos.as_ptr() as *const f64;
        let (ci, _) = pi.as_chunks::<4>();
        let (cj, _) = pj.as_chunks::<4>();
        let (cs, _) = sigma.as_chunks::<4>();
        let (co, _) = out.as_chunks_mut::<4>();
        for (((a, b), s), o) in ci.iter().zip(cj).zip(cs).zip(co.iter_mut()) {
            let i = a.map(|k| k as usize);
            let j = b.map(|k| k as usize);
            // SAFETY: every slot index is < n (checked above), `pos` holds n Vec2.
            let (dx0, dy0) = unsafe { diff_t(pos, i, j) };
            let (dx, dy, _) = min_image_t(dx0, dy0, &bx);
            let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
            // SAFETY: `s` holds four f64.
            let sg = _mm256_add_pd(slot_order(unsafe { _mm256_loadu_pd(s.as_ptr()) }), va);
            let sh = _mm256_add_pd(sg, vh);
            let touch = _mm256_cmp_pd::<_CMP_LT_OQ>(r2, _mm256_mul_pd(sg, sg));
            let near = _mm256_cmp_pd::<_CMP_LT_OQ>(r2, _mm256_mul_pd(sh, sh));
            let (t, nr) = (_mm256_movemask_pd(touch), _mm256_movemask_pd(near));
            *o = GROUPS[(nr << 4 | t) as usize];
        }
        4 * ci.len()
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

    /// `(i, j, σ bits)` of every pair, in list order.
    fn triples(l: &PairList) -> Vec<(u32, u32, u64)> {
        let (pi, pj, sg) = l.all_pairs();
        (0..pi.len())
            .map(|k| (pi[k], pj[k], sg[k].to_bits()))
            .collect()
    }

    /// The group (0 contact, 1 near, 2 far) of every pair of `l` now.
    fn groups_now(sys: &System, l: &PairList) -> Vec<usize> {
        triples(l)
            .iter()
            .map(|&(i, j, s)| {
                let (d, _) = sys
                    .cell
                    .separation(sys.pos[i as usize], sys.pos[j as usize]);
                group(d.norm_squared(), f64::from_bits(s), l.near_gap())
            })
            .collect()
    }

    /// Whether `g` is sorted (contacts, near, far), and the number of pairs
    /// evaluated for it (contacts and near, rounded up to chunks of 4).
    fn check_groups(g: &[usize]) -> usize {
        assert!(g.windows(2).all(|w| w[0] <= w[1]), "groups out of order");
        let live = g.iter().filter(|&&k| k < 2).count();
        live.next_multiple_of(4).min(g.len())
    }

    #[test]
    fn rows_hold_exactly_the_brute_force_pairs() {
        for &strain in &[0.0, 0.37, -0.5, 3.2] {
            let mut sys = System::bidisperse(300, 0.84, 11).unwrap();
            sys.shear_affinely(strain);
            let mut list = PairList::new(0.3, 0.0);
            list.build(&sys).unwrap();
            let (pi, pj, sg) = list.all_pairs();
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
        let mut list = PairList::new(0.3, 0.0);
        list.build(&sys).unwrap();
        (sys, list)
    }

    /// Moves every particle by `a` in a direction that varies with its slot
    /// (within the skin: the groups change, the list stays valid).
    fn nudge(sys: &mut System, a: f64) {
        for (k, r) in sys.pos.iter_mut().enumerate() {
            let t = k as f64 * 0.7;
            *r += crate::geometry::Vec2::new(a * t.sin(), a * t.cos());
        }
        sys.wrap_all(0.0);
    }

    #[test]
    fn contacts_then_near_pairs_come_first_and_only_they_are_evaluated() {
        let (sys, list) = dense_sheared_list();
        let g = groups_now(&sys, &list);
        for k in 0..3 {
            let c = g.iter().filter(|&&x| x == k).count();
            assert!(c > 10, "test setup: group {k} has {c} pairs");
        }
        assert_eq!(list.pairs().0.len(), check_groups(&g));
        assert_eq!(&triples(&list)[..list.pairs().0.len()], {
            let (pi, pj, sg) = list.pairs();
            &(0..pi.len())
                .map(|k| (pi[k], pj[k], sg[k].to_bits()))
                .collect::<Vec<_>>()[..]
        });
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
    fn vector_classification_equals_the_scalar_rule() {
        for (k, &(n, phi, strain)) in [(400, 0.88, 0.21), (254, 0.84, -0.5), (90, 0.9, 7.4)]
            .iter()
            .enumerate()
        {
            let mut sys = System::bidisperse(n, phi, k as u64).unwrap();
            sys.shear_affinely(strain);
            // Contacts, and pairs interacting across gaps below 0.1.
            for gap in [0.0, 0.1] {
                let mut list = PairList::new(0.3, gap);
                list.build(&sys).unwrap();
                let (pi, pj, sg) = list.all_pairs();
                // Odd lengths: the last pairs go through the scalar tail.
                for m in [pi.len(), pi.len() - 1, pi.len() - 3] {
                    let (mut a, mut b) = (vec![9u8; m], vec![9u8; m]);
                    let rows = Rows {
                        pi: &pi[..m],
                        pj: &pj[..m],
                        sigma: &sg[..m],
                    };
                    classify(&sys, rows, gap, list.near_gap(), &mut a);
                    classify_scalar(&sys, rows, gap, list.near_gap(), &mut b, 0);
                    assert_eq!(a, b, "case {k}, gap {gap}, {m} pairs");
                    assert!(
                        (0..3).all(|g| a.contains(&g)),
                        "test setup: all groups occur"
                    );
                }
            }
        }
    }

    #[test]
    fn pack_contacts_swaps_only_the_misplaced_pairs_in_order() {
        let (mut sys, mut list) = dense_sheared_list();
        nudge(&mut sys, 0.04);
        list.advance(0.01, 1.0, 0.0, sys.cell.strain(), sys.cell.side());
        let before = triples(&list);
        let m = list.pairs().0.len();
        // The kernel's masks, from the contacts now.
        let touch: Vec<bool> = groups_now(&sys, &list)[..m]
            .iter()
            .map(|&g| g == 0)
            .collect();
        let mut masks = vec![0u8; m.div_ceil(4)];
        for (p, &t) in touch.iter().enumerate() {
            masks[p / 4] |= (t as u8) << (p % 4);
        }
        let c = touch.iter().filter(|&&t| t).count();
        let holes: Vec<usize> = (0..c).filter(|&p| !touch[p]).collect();
        let late: Vec<usize> = (c..m).filter(|&p| touch[p]).collect();
        assert!(
            holes.len() > 8,
            "test setup: the move breaks and makes contacts"
        );
        let (bound, expired) = (list.bound(), list.near_expired());
        list.pack_contacts(&masks, c);
        let after = triples(&list);
        let mut want = before.clone();
        for (&h, &l) in holes.iter().zip(&late) {
            want.swap(h, l);
        }
        assert_eq!(after, want, "k-th hole swapped with the k-th late contact");
        assert_eq!(list.pairs().0.len(), m, "the prefix keeps its pairs");
        assert_eq!((list.bound(), list.near_expired()), (bound, expired));
        let g = groups_now(&sys, &list);
        assert!(g[..c].iter().all(|&k| k == 0) && g[c..m].iter().all(|&k| k != 0));
        // Packed already: nothing moves.
        let mut packed = vec![0u8; m.div_ceil(4)];
        for p in 0..c {
            packed[p / 4] |= 1 << (p % 4);
        }
        list.pack_contacts(&packed, c);
        assert_eq!(triples(&list), after);
    }

    #[test]
    fn repack_partitions_by_the_current_gaps_and_keeps_every_pair() {
        let (mut sys, mut list) = dense_sheared_list();
        nudge(&mut sys, 0.06);
        let before = triples(&list);
        let g_before = groups_now(&sys, &list);
        assert!(
            g_before.windows(2).any(|w| w[0] > w[1]),
            "test setup: the move mixes the groups"
        );
        list.advance(0.01, 1.0, 0.0, sys.cell.strain(), sys.cell.side());
        list.repack(&sys);
        let after = triples(&list);
        let g_after = groups_now(&sys, &list);
        assert_eq!(list.pairs().0.len(), check_groups(&g_after));
        assert!(
            !list.near_expired(),
            "a repack restarts the near group's bound"
        );
        // A stable partition of the same pairs.
        let (mut a, mut b) = (before.clone(), after.clone());
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b);
        for k in 0..3 {
            let was: Vec<_> = (0..before.len())
                .filter(|&p| g_before[p] == k)
                .map(|p| before[p])
                .collect();
            let now: Vec<_> = (0..after.len())
                .filter(|&p| g_after[p] == k)
                .map(|p| after[p])
                .collect();
            assert_eq!(was, now, "group {k} keeps its relative order");
        }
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
    fn the_bound_adds_the_peculiar_motion_the_streaming_shell_and_the_box_lag() {
        let sys = System::bidisperse(100, 0.8, 1).unwrap();
        let mut list = PairList::new(0.3, 0.0);
        list.build(&sys).unwrap();
        let (l, g0) = (sys.cell.side(), sys.cell.strain());
        let s_max = 2.0 * sys.max_radius();
        assert!(!list.stale() && !list.near_expired() && list.bound() == 0.0);
        // Peculiar motion alone: 2 dt |c| per step.
        list.advance(0.01f64.powi(2), 0.5, 0.0, g0, l);
        assert_eq!(list.bound(), 0.01);
        assert!(!list.near_expired(), "0.01 < h = 0.01875");
        for _ in 0..3 {
            list.advance(0.01f64.powi(2), 0.5, 0.0, g0, l);
        }
        assert!(list.near_expired() && !list.stale(), "B = 0.04");
        // Shear: the box the forces see moves with the rate (no lag): only the
        // shell term |γ̇| dt (σ_max + skin) is added, not γ̇ dt L.
        let (rate, dt) = (-1e-3, 0.05);
        let b = list.bound();
        list.advance(0.0, dt, rate, g0 + rate * dt, l);
        let shell = rate.abs() * dt * (s_max + 0.3);
        assert!((list.bound() - b - shell).abs() < 1e-15);
        // A step whose box did not move (LAMMPS's first step) adds L |γ̇| dt.
        let b = list.bound();
        list.advance(0.0, dt, rate, g0 + rate * dt, l);
        assert!((list.bound() - b - shell - l * rate.abs() * dt).abs() < 1e-12);
        // Staleness at the skin, and for NaN.
        list.advance(0.3f64.powi(2), 0.5, 0.0, g0 + rate * dt, l);
        assert!(list.stale(), "B ≥ 0.3");
        list.build(&sys).unwrap();
        assert!(!list.stale());
        list.advance(f64::NAN, 0.5, 0.0, g0, l);
        assert!(list.stale(), "NaN must force a rebuild");
    }
}
