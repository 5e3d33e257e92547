//! The pair loop of the QS fast path ([`super::disk`]): energy, forces and the
//! contact data for the curvature over pairs with frozen lattice images, in one
//! pass.
//!
//! Contract:
//! - Pair `p = (i, j)` with geometry `g = (s_x, s_y, σ', 1/σ', σ, 1/σ)`:
//!   `d = x_i − x_j − s`; in (surrogate) contact when `r² = |d|² < σ'²`; then
//!   `t = 1 − r/σ'`, `E += ε t²`, `f_i = −f_j = (2ε/σ') t d/r`, and the contact is
//!   recorded with `(a, b, r̂_x, r̂_y)`, `a = 2ε/σ'² + m`, `b = −m`,
//!   `m = (2ε/σ') t/r` ([`super::Objective::curvature`]); at `r = 0`:
//!   `f_i = (2ε/σ') x̂`, `(a, b, r̂) = (0, 2ε/σ'², x̂)`. With `surrogate`, the true
//!   energy `Σ ε max(0, 1 − r/σ)²` over the same contacts is summed too.
//! - [`pair_loop_scalar`] is the reference: pairs in order, the energies summed in
//!   that order, the forces added in that order. [`pair_loop`] uses 4-wide AVX2
//!   when the CPU has it (run-time detection), with the same operations per pair
//!   (correctly rounded IEEE only, no FMA), the energies added one contact at a
//!   time in pair order and the forces scattered in pair order: the result is the
//!   scalar one bit for bit (tested). A chunk of four pairs with no contact is
//!   skipped after its distance test; in a chunk with contacts the others add
//!   signed zeros, which change no force (they start at +0, and `s ± 0 = s`
//!   otherwise). A chunk with coincident centres runs lane by lane.
//! - `force` is overwritten; `contacts` is cleared and refilled.

use crate::potential::coincident_direction;

/// A recorded contact: the pair and `(a, b, r̂_x, r̂_y)` (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub(super) struct Contact {
    pub ij: [u32; 2],
    pub k: [f64; 4],
}

/// Energies of one pass.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct PairEnergy {
    /// `Σ ε t²` with the (surrogate) contact distance `σ'`.
    pub energy: f64,
    /// `Σ ε max(0, 1 − r/σ)²` (only with `surrogate`, else 0).
    pub true_energy: f64,
}

/// Inputs of one pass (slot order).
pub(super) struct Frame<'a> {
    pub ij: &'a [[u32; 2]],
    pub geo: &'a [[f64; 6]],
    /// Flat positions `(x_0, y_0, x_1, …)`.
    pub x: &'a [f64],
    pub eps: f64,
    pub surrogate: bool,
}

/// One pair (module doc); adds into `force` and `out`, pushes the contact.
#[inline(always)]
fn pair(
    f: &Frame<'_>,
    p: usize,
    force: &mut [[f64; 2]],
    out: &mut PairEnergy,
    contacts: &mut Vec<Contact>,
) {
    let (xs, _) = f.x.as_chunks::<2>();
    let ([i, j], g) = (f.ij[p], &f.geo[p]);
    let (xi, xj) = (xs[i as usize], xs[j as usize]);
    let dx = xi[0] - xj[0] - g[0];
    let dy = xi[1] - xj[1] - g[1];
    let r2 = dx * dx + dy * dy;
    if !(r2 < g[2] * g[2]) {
        return; // out of contact: no force, no curvature
    }
    let (eps, inv_sigma) = (f.eps, g[3]);
    // sqrt and the division are independent (they overlap in the pipeline).
    let r = r2.sqrt();
    let q = 1.0 / r2;
    let t = 1.0 - r * inv_sigma;
    out.energy += eps * t * t;
    if f.surrogate {
        let tt = (1.0 - r * g[5]).max(0.0);
        out.true_energy += eps * tt * tt;
    }
    let e2 = 2.0 * eps * inv_sigma * inv_sigma;
    let (fx, fy, cur);
    if r2 > 0.0 {
        let inv_r = r * q;
        // |f| = (2ε/σ) t; f = |f| d/r; E'(r)/r = −|f|/r = −m.
        let m = 2.0 * eps * inv_sigma * t * inv_r;
        fx = m * dx;
        fy = m * dy;
        cur = [e2 + m, -m, dx * inv_r, dy * inv_r];
    } else {
        let m = 2.0 * eps * inv_sigma;
        let u = coincident_direction(i < j);
        fx = m * u.x;
        fy = m * u.y;
        cur = [0.0, e2, u.x, u.y];
    }
    contacts.push(Contact { ij: [i, j], k: cur });
    let fi = &mut force[i as usize];
    fi[0] += fx;
    fi[1] += fy;
    let fj = &mut force[j as usize];
    fj[0] -= fx;
    fj[1] -= fy;
}

fn check(f: &Frame<'_>, force: &[f64]) {
    assert!(f.ij.len() == f.geo.len() && force.len() == f.x.len() && f.x.len().is_multiple_of(2));
    // One vectorisable pass instead of a bounds check per pair.
    let top = f.ij.iter().fold(0u32, |a, p| a.max(p[0]).max(p[1]));
    assert!(
        f.ij.is_empty() || (top as usize) < f.x.len() / 2,
        "pair slot out of range"
    );
}

/// The reference pass (module doc).
pub(super) fn pair_loop_scalar(
    f: &Frame<'_>,
    force: &mut [f64],
    contacts: &mut Vec<Contact>,
) -> PairEnergy {
    check(f, force);
    force.fill(0.0);
    contacts.clear();
    let (fs, _) = force.as_chunks_mut::<2>();
    let mut out = PairEnergy::default();
    for p in 0..f.ij.len() {
        pair(f, p, fs, &mut out, contacts);
    }
    out
}

/// The pass, 4-wide when the CPU has AVX2 (module doc).
pub(super) fn pair_loop(
    f: &Frame<'_>,
    force: &mut [f64],
    contacts: &mut Vec<Contact>,
) -> PairEnergy {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is available (checked just above).
            return unsafe { avx2::pair_loop(f, force, contacts) };
        }
    }
    pair_loop_scalar(f, force, contacts)
}

/// `hᵀ∇²E h` over the recorded contacts, `Σ [a (r̂·u)² + b |u|²]`, `u = h_i − h_j`,
/// in four interleaved partial sums (contact `c` into sum `c mod 4` for the
/// multiple-of-4 body), combined as `(s₀ + s₁) + (s₂ + s₃) + Σ rest`; the same
/// code compiled for AVX2 when the CPU has it (identical bits: no reassociation,
/// no FMA).
pub(super) fn curvature(contacts: &[Contact], h: &[f64]) -> f64 {
    #[inline(always)]
    fn sum(contacts: &[Contact], h: &[f64]) -> f64 {
        let (hs, _) = h.as_chunks::<2>();
        let term = |c: &Contact| {
            let ([i, j], [a, b, ux, uy]) = (c.ij, c.k);
            let (hi, hj) = (hs[i as usize], hs[j as usize]);
            let (wx, wy) = (hi[0] - hj[0], hi[1] - hj[1]);
            let ru = ux * wx + uy * wy;
            a * ru * ru + b * (wx * wx + wy * wy)
        };
        let mut s = [0.0; 4];
        let mut c = contacts.chunks_exact(4);
        for p in &mut c {
            for l in 0..4 {
                s[l] += term(&p[l]);
            }
        }
        (s[0] + s[1]) + (s[2] + s[3]) + c.remainder().iter().map(term).sum::<f64>()
    }
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn avx2(contacts: &[Contact], h: &[f64]) -> f64 {
            sum(contacts, h)
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is available (checked just above).
            return unsafe { avx2(contacts, h) };
        }
    }
    sum(contacts, h)
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    //! [`super::pair`] four pairs at a time (module doc).
    use super::{pair, Contact, Frame, PairEnergy};
    use crate::simd::{diff_t, load_t, rows, scatter, to_lanes, LANE_OF_SLOT};
    use std::arch::x86_64::*;

    /// # Safety
    /// AVX2 is available. (The lengths and slot indices are checked here, by
    /// [`super::check`] compiled for AVX2.)
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn pair_loop(
        f: &Frame<'_>,
        force: &mut [f64],
        contacts: &mut Vec<Contact>,
    ) -> PairEnergy {
        super::check(f, force);
        force.fill(0.0);
        contacts.clear();
        let np = f.ij.len();
        // Room for every pair: the contacts are written branch-free below.
        contacts.reserve(np);
        let mut out = PairEnergy::default();
        let x = f.x.as_ptr();
        let fp = force.as_mut_ptr();
        let vone = _mm256_set1_pd(1.0);
        let vzero = _mm256_setzero_pd();
        let veps = _mm256_set1_pd(f.eps);
        let vtwo_eps = _mm256_set1_pd(2.0 * f.eps);
        let full = np / 4;
        for c in 0..full {
            let b = 4 * c;
            let ij = &f.ij[b..b + 4];
            let i = [0, 1, 2, 3].map(|k| ij[k][0] as usize);
            let j = [0, 1, 2, 3].map(|k| ij[k][1] as usize);
            let g = f.geo[b..b + 4].as_ptr() as *const f64;
            let at = |o: usize| [0, 1, 2, 3].map(|k| g.add(6 * k + o));
            // SAFETY (all loads): the slot indices are < n (checked), the
            // geometry rows b..b+4 exist (b + 4 ≤ np).
            let (dx0, dy0) = diff_t(x, i, j);
            let (sx, sy) = load_t(at(0));
            let dx = _mm256_sub_pd(dx0, sx);
            let dy = _mm256_sub_pd(dy0, sy);
            let r2 = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
            let (sp, inv_sp) = load_t(at(2));
            let inside = _mm256_cmp_pd::<_CMP_LT_OQ>(r2, _mm256_mul_pd(sp, sp));
            let mask = _mm256_movemask_pd(inside);
            if mask == 0 {
                continue;
            }
            let zero = _mm256_and_pd(_mm256_cmp_pd::<_CMP_EQ_OQ>(r2, vzero), inside);
            if _mm256_movemask_pd(zero) != 0 {
                // Coincident centres: this chunk pair by pair.
                let (fs, _) = std::slice::from_raw_parts_mut(fp, force.len()).as_chunks_mut::<2>();
                for p in b..b + 4 {
                    pair(f, p, fs, &mut out, contacts);
                }
                continue;
            }
            let r = _mm256_sqrt_pd(r2);
            let q = _mm256_div_pd(vone, r2);
            let t = _mm256_sub_pd(vone, _mm256_mul_pd(r, inv_sp));
            // Energies masked to +0 outside contact: adding them changes no sum
            // (sums of non-negative terms start at +0).
            let e = _mm256_and_pd(_mm256_mul_pd(_mm256_mul_pd(veps, t), t), inside);
            let te = if f.surrogate {
                let (_, inv_s) = load_t(at(4));
                let tt = _mm256_max_pd(_mm256_sub_pd(vone, _mm256_mul_pd(r, inv_s)), vzero);
                to_lanes(_mm256_and_pd(
                    _mm256_mul_pd(_mm256_mul_pd(veps, tt), tt),
                    inside,
                ))
            } else {
                [0.0; 4]
            };
            let two_eps_s = _mm256_mul_pd(vtwo_eps, inv_sp);
            let e2 = _mm256_mul_pd(two_eps_s, inv_sp);
            let inv_r = _mm256_mul_pd(r, q);
            let m = _mm256_and_pd(_mm256_mul_pd(_mm256_mul_pd(two_eps_s, t), inv_r), inside);
            let fx = _mm256_mul_pd(m, dx);
            let fy = _mm256_mul_pd(m, dy);
            let e = to_lanes(e);
            // (a, b, r̂_x, r̂_y) of each lane, transposed into one vector per lane.
            let (ka, kb) = (_mm256_add_pd(e2, m), _mm256_xor_pd(m, _mm256_set1_pd(-0.0)));
            let (ku, kw) = (_mm256_mul_pd(dx, inv_r), _mm256_mul_pd(dy, inv_r));
            let rows = rows(ka, kb, ku, kw);
            // Contacts in pair order, written branch-free: every lane is written
            // at the end, and the length advances only for lanes in contact.
            let mut len = contacts.len();
            let dst = contacts.as_mut_ptr();
            for k in 0..4 {
                out.energy += e[k];
                if f.surrogate {
                    out.true_energy += te[k];
                }
                // SAFETY: len ≤ (pairs so far) < np ≤ capacity; raw field
                // pointers, no reference to the uninitialised entry.
                let c = dst.add(len);
                std::ptr::addr_of_mut!((*c).ij).write(ij[k]);
                _mm256_storeu_pd(std::ptr::addr_of_mut!((*c).k) as *mut f64, rows[k]);
                // The slot of lane k is LANE_OF_SLOT[k] (the order is an involution).
                len += ((mask >> LANE_OF_SLOT[k]) & 1) as usize;
            }
            // SAFETY: the first `len` entries are initialised.
            contacts.set_len(len);
            scatter(fp, i, j, fx, fy);
        }
        let (fs, _) = std::slice::from_raw_parts_mut(fp, force.len()).as_chunks_mut::<2>();
        for p in 4 * full..np {
            pair(f, p, fs, &mut out, contacts);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{ShearBox, Vec2};
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Pairs within `σ + 0.3` of random disks in a sheared box, their images
    /// frozen, in a shuffled order (chunks mixing contacts and gaps), with one
    /// coincident pair and a partial last chunk.
    fn frame(seed: u64, margin: f64) -> (Vec<[u32; 2]>, Vec<[f64; 6]>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let cell = ShearBox::new(12.0, 0.37 + seed as f64).unwrap();
        let n = 150;
        let mut pos: Vec<Vec2> = (0..n)
            .map(|_| Vec2::new(rng.random::<f64>() * 12.0, rng.random::<f64>() * 12.0))
            .collect();
        pos[11] = pos[5];
        let rad: Vec<f64> = (0..n).map(|k| if k % 2 == 0 { 0.5 } else { 0.7 }).collect();
        let (mut ij, mut geo) = (Vec::new(), Vec::new());
        for i in 0..n {
            for j in i + 1..n {
                let (d, _) = cell.separation(pos[i], pos[j]);
                let s = rad[i] + rad[j];
                if d.norm() < s + 0.3 {
                    let img = (pos[i] - pos[j]) - d;
                    let sp = s * (1.0 + margin);
                    ij.push([i as u32, j as u32]);
                    geo.push([img.x, img.y, sp, 1.0 / sp, s, 1.0 / s]);
                }
            }
        }
        for k in (1..ij.len()).rev() {
            let m = rng.random_range(0..=k);
            ij.swap(k, m);
            geo.swap(k, m);
        }
        if ij.len() % 4 == 0 {
            ij.pop();
            geo.pop();
        }
        let x = pos.iter().flat_map(|r| [r.x, r.y]).collect();
        (ij, geo, x)
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn vector_and_scalar_passes_agree_bit_for_bit() {
        for (seed, margin) in [(1, 0.0), (2, 0.0), (3, 2e-3)] {
            let (ij, geo, x) = frame(seed, margin);
            let f = Frame {
                ij: &ij,
                geo: &geo,
                x: &x,
                eps: 1.0,
                surrogate: margin > 0.0,
            };
            let (mut fa, mut fb) = (vec![1.0; x.len()], vec![2.0; x.len()]);
            let (mut ca, mut cb) = (
                Vec::new(),
                vec![Contact {
                    ij: [0, 0],
                    k: [9.0; 4],
                }],
            );
            let a = pair_loop(&f, &mut fa, &mut ca);
            let b = pair_loop_scalar(&f, &mut fb, &mut cb);
            assert_eq!(a.energy.to_bits(), b.energy.to_bits(), "seed {seed}");
            assert_eq!(a.true_energy.to_bits(), b.true_energy.to_bits());
            assert_eq!(bits(&fa), bits(&fb), "forces, seed {seed}");
            assert_eq!(ca.len(), cb.len());
            for (p, q) in ca.iter().zip(&cb) {
                assert_eq!((p.ij, bits(&p.k)), (q.ij, bits(&q.k)));
            }
            // Coverage: contacts, gaps, a coincident pair, a true energy.
            let coincident = cb.iter().any(|c| c.ij == [5, 11]);
            assert!(coincident && cb.len() > 20 && cb.len() + 20 < ij.len());
            assert!(a.energy > 0.0 && (margin == 0.0 || a.true_energy > 0.0));
            // Newton's third law: the forces sum to zero up to rounding.
            let (sx, sy) = fa
                .chunks(2)
                .fold((0.0, 0.0), |s, c| (s.0 + c[0], s.1 + c[1]));
            assert!(sx.abs() < 1e-12 && sy.abs() < 1e-12);
            // The curvature along a random direction is the contact sum.
            let h: Vec<f64> = (0..x.len()).map(|k| (k as f64 * 0.37).sin()).collect();
            let want: f64 = cb
                .iter()
                .map(|c| {
                    let (i, j) = (c.ij[0] as usize, c.ij[1] as usize);
                    let (wx, wy) = (h[2 * i] - h[2 * j], h[2 * i + 1] - h[2 * j + 1]);
                    let ru = c.k[2] * wx + c.k[3] * wy;
                    c.k[0] * ru * ru + c.k[1] * (wx * wx + wy * wy)
                })
                .sum();
            let got = curvature(&ca, &h);
            assert!((got - want).abs() <= 1e-12 * want.abs(), "{got} vs {want}");
        }
    }

    #[test]
    fn a_slot_out_of_range_is_refused() {
        let (ij, geo, x) = (
            vec![[0u32, 3]],
            vec![[0.0, 0.0, 1.0, 1.0, 1.0, 1.0]],
            vec![0.0; 4],
        );
        let f = Frame {
            ij: &ij,
            geo: &geo,
            x: &x,
            eps: 1.0,
            surrogate: false,
        };
        let r = std::panic::catch_unwind(|| pair_loop(&f, &mut [0.0; 4], &mut Vec::new()));
        assert!(r.is_err());
    }
}
