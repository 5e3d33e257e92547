//! The MD pair kernel: conservative harmonic forces, optionally the LF pair
//! dissipation, energy, virial, contacts and largest overlap, in one pass over the
//! Verlet pairs, without allocation.
//!
//! Contract:
//! - Same physics as [`crate::potential::evaluate`] (tested against it): for
//!   `r < σ_ij`, `E_ij = ε(1 − r/σ)²`, `f_ij = (2ε/σ)(1 − r/σ) r̂_ij`; evaluated with
//!   one division and one square root per pair, independent of each other (they
//!   overlap in the pipeline): `r = √r²`, `q = 1/(σ r²)`, `1/σ = r² q`,
//!   `1/r = (σ r) q` (agrees with `evaluate` to a few ulps, not bit for bit).
//! - LF (`LF = true`): for every pair with `r < σ_ij + a` (`a` = the damping
//!   gap, [`PairInput::gap`]; `a = 0` damps the overlapping pairs),
//!   `f^d_ij(on i) = −ζ r̂ (r̂·v_ij) = −ζ d (d·v_ij)/r²` with
//!   `v_ij = v_i − v_j − n_y γ̇L x̂`, `n_y` the image index of the minimum image
//!   ([`crate::ShearBox::relative_velocity`]'s rule). The dissipative pair force is
//!   added to the forces *and* to the virial (as LAMMPS's granular pair style
//!   does); it is also accumulated alone (the second half of each LF output row,
//!   see [`pair_forces`]) and into `W^d_xy`, and
//!   `Σ (r̂·v_ij)²` over the damped pairs is returned (the formula value of
//!   Γ·A/ζ). The harmonic force, energy, contacts and largest overlap are those
//!   of the overlapping pairs (`r < σ_ij`) whatever `a`. Without LF, `a` is
//!   ignored: a pair interacts iff it overlaps.
//! - Coincident centres (`r = 0`): `r̂ = +x̂` for the pair member with the smaller
//!   id (the rule of [`crate::potential`], stated on ids so that it does not depend
//!   on the slot order).
//! - Minimum image: positions are in `[0, L)²`, so the comparison rule of
//!   [`crate::geometry::min_image_in_box`] applies (the one place that defines it;
//!   the AVX2 lanes below compute the same operations vectorised, tested bit for
//!   bit against the scalar path).
//! - Evaluation order (what makes the result reproducible bit for bit): pairs are
//!   taken in chunks of four "lanes"; a chunk without any interacting pair
//!   (`r < σ + a` with LF, `r < σ` without) adds nothing; otherwise every lane
//!   of it is evaluated branch-free with 0/1 contact and damping masks, each
//!   lane accumulates into its own partial sums, and the
//!   forces are scattered in lane order. The partial sums are combined as
//!   `(s₀ + s₁) + (s₂ + s₃)`. On x86-64 with AVX2 (detected at run time) the
//!   chunks run as 4-wide vectors, two chunks side by side (their long
//!   sqrt/division chains overlap; identical bits, see `avx2::block`); elsewhere
//!   the same operations run lane by lane. Both paths use only correctly rounded
//!   IEEE operations (no fused multiply–add) in the same order and give identical
//!   bits (tested).
//! - Interaction masks: every chunk `c` writes its mask to `masks[c]` (bit `k`
//!   set iff pair `4c + k` interacts, `r² < (σ + a)²` with LF, `r² < σ²`
//!   without; 0 for a chunk without), the same bytes on every path (tested), and
//!   their number of set bits is [`PairSums::live_pairs`]. The engine packs the list by them
//!   ([`crate::dynamics::verlet::PairList::pack_contacts`]).

use crate::geometry::{min_image_in_box, ShearBox, Vec2};
use crate::potential::{coincident_direction, Harmonic};

/// Sums returned by one pass (virial not divided by the area).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct PairSums {
    /// `Σ E_ij`.
    pub energy: f64,
    /// `W_xx = Σ d_x f_x` (conservative + LF dissipative).
    pub w_xx: f64,
    /// `W_xy = Σ d_x f_y` (= `W_yx` for central forces).
    pub w_xy: f64,
    /// `W_yy = Σ d_y f_y`.
    pub w_yy: f64,
    /// LF dissipative part of `W_xy` alone.
    pub wd_xy: f64,
    /// `Σ (r̂·v_ij)²` over the damped pairs (gap below the LF gap; the
    /// overlapping pairs when it is 0; LF only).
    pub lf_sq: f64,
    /// Overlapping pairs.
    pub contacts: u64,
    /// Interacting pairs (module doc: the set bits of the masks; `contacts`
    /// unless LF damps across a gap).
    pub live_pairs: u64,
    /// Chunks of four list pairs holding at least one interacting pair
    /// (overlapping, or damped across a gap; the chunks the kernel evaluates in
    /// full; the same on every path).
    pub live_chunks: u64,
    /// Largest `1 − r/σ` (0 without contacts).
    pub max_overlap: f64,
}

/// Read-only inputs of the kernel (slot order).
pub(crate) struct PairInput<'a> {
    pub cell: &'a ShearBox,
    pub pos: &'a [Vec2],
    pub vel: &'a [Vec2],
    pub id: &'a [u32],
    /// Pairs `(pi[p], pj[p])` with contact distance `sigma[p]`.
    pub pi: &'a [u32],
    pub pj: &'a [u32],
    pub sigma: &'a [f64],
    pub pot: Harmonic,
    pub rate: f64,
    pub zeta: f64,
    /// LF: largest surface gap `r − σ` of a damped pair (≥ 0; ignored without LF).
    pub gap: f64,
}

/// Constants of one pass.
#[derive(Clone, Copy)]
struct Consts {
    l: f64,
    half: f64,
    tilt: f64,
    /// `γ̇L`: Lees–Edwards velocity jump of one image.
    shift: f64,
    eps: f64,
    two_eps: f64,
    zeta: f64,
    gap: f64,
}

impl Consts {
    fn new(inp: &PairInput<'_>) -> Self {
        let l = inp.cell.side();
        Self {
            l,
            half: 0.5 * l,
            tilt: inp.cell.tilt(),
            shift: inp.rate * l,
            eps: inp.pot.epsilon,
            two_eps: 2.0 * inp.pot.epsilon,
            zeta: inp.zeta,
            gap: inp.gap,
        }
    }
}

/// Per-lane partial sums.
#[derive(Clone, Copy, Default)]
struct Acc {
    energy: [f64; 4],
    wxx: [f64; 4],
    wxy: [f64; 4],
    wyy: [f64; 4],
    wdxy: [f64; 4],
    lfsq: [f64; 4],
    maxx: [f64; 4],
    contacts: u64,
    live_pairs: u64,
    live_chunks: u64,
}

impl Acc {
    fn finish(&self) -> PairSums {
        let red = |a: &[f64; 4]| (a[0] + a[1]) + (a[2] + a[3]);
        let m = &self.maxx;
        let mx = |a: f64, b: f64| if a > b { a } else { b };
        PairSums {
            energy: red(&self.energy),
            w_xx: red(&self.wxx),
            w_xy: red(&self.wxy),
            w_yy: red(&self.wyy),
            wd_xy: red(&self.wdxy),
            lf_sq: red(&self.lfsq),
            contacts: self.contacts,
            live_pairs: self.live_pairs,
            live_chunks: self.live_chunks,
            max_overlap: mx(mx(m[0], m[1]), mx(m[2], m[3])),
        }
    }
}

/// Values per particle of the output array: `(F_x, F_y)`, or with LF
/// `(F_x, F_y, F^d_x, F^d_y)` (total pair force, then its dissipative part).
pub(crate) const fn stride(lf: bool) -> usize {
    if lf {
        4
    } else {
        2
    }
}

fn check_lengths<const LF: bool>(inp: &PairInput<'_>, out: &[f64], masks: &[u8]) {
    let n = inp.pos.len();
    assert!(inp.vel.len() == n && inp.id.len() == n && out.len() == stride(LF) * n);
    assert!(inp.pi.len() == inp.pj.len() && inp.pi.len() == inp.sigma.len());
    assert!(masks.len() == inp.pi.len().div_ceil(4));
}

/// The pairs `base..base+len` (`len ≤ 4`) as one chunk, lane by lane: the
/// reference semantics of the kernel (module doc).
#[inline(always)]
#[allow(clippy::needless_range_loop)] // lanes index several arrays in step
fn chunk_scalar<const LF: bool>(
    inp: &PairInput<'_>,
    c: &Consts,
    base: usize,
    len: usize,
    out: &mut [f64],
    acc: &mut Acc,
) -> u8 {
    let mut g = [[0.0f64; 5]; 4]; // dx, dy, n_y, r², σ
    let mut mask = 0u8;
    for k in 0..len {
        let (i, j) = (inp.pi[base + k] as usize, inp.pj[base + k] as usize);
        let (ri, rj) = (inp.pos[i], inp.pos[j]);
        let (dx, dy, ny) = min_image_in_box(ri.x - rj.x, ri.y - rj.y, c.l, c.half, c.tilt);
        let r2 = dx * dx + dy * dy;
        let s = inp.sigma[base + k];
        let reach = if LF { s + c.gap } else { s };
        mask |= ((r2 < reach * reach) as u8) << k;
        g[k] = [dx, dy, ny, r2, s];
    }
    if mask == 0 {
        return 0;
    }
    acc.live_chunks += 1;
    acc.live_pairs += mask.count_ones() as u64;
    let mut f = [Vec2::zeros(); 4];
    let mut fdl = [Vec2::zeros(); 4];
    for k in 0..len {
        let [dx, dy, ny, r2, s] = g[k];
        let (i, j) = (inp.pi[base + k] as usize, inp.pj[base + k] as usize);
        let inside = r2 < s * s;
        let m = inside as u64 as f64;
        // Damped (LF): the lane's bit of the interaction mask.
        let md = ((mask >> k) & 1) as f64;
        // (direction e with |e| = r, or the unit vector at r = 0), x, scalar force, 1/r
        let (ex, ey, x, fs, inv_r) = if r2 > 0.0 {
            // sqrt and the division start together (no dependency between them).
            let r = r2.sqrt();
            let q = 1.0 / (s * r2);
            let inv_s = r2 * q; // 1/σ
            let inv_r = (s * r) * q; // 1/r
            let x = (1.0 - r * inv_s) * m; // 1 − r/σ, masked
            (dx, dy, x, c.two_eps * inv_s * x * inv_r, inv_r)
        } else {
            // Coincident centres (always inside): r̂ = +x̂ for the smaller id.
            let sign = coincident_direction(inp.id[i] < inp.id[j]).x;
            (sign, 0.0, 1.0, c.two_eps / s, 1.0)
        };
        acc.energy[k] += c.eps * x * x;
        acc.maxx[k] = if x > acc.maxx[k] { x } else { acc.maxx[k] };
        acc.contacts += inside as u64;
        let mut fsum = fs;
        if LF {
            let (vi, vj) = (inp.vel[i], inp.vel[j]);
            let vx = vi.x - vj.x - ny * c.shift;
            let vy = vi.y - vj.y;
            let dv = (ex * vx + ey * vy) * md;
            let fds = -c.zeta * dv * inv_r * inv_r;
            acc.lfsq[k] += dv * dv * inv_r * inv_r;
            fdl[k] = Vec2::new(ex * fds, ey * fds);
            acc.wdxy[k] += dx * fdl[k].y;
            fsum = fs + fds;
        }
        f[k] = Vec2::new(ex * fsum, ey * fsum);
        acc.wxx[k] += dx * f[k].x;
        acc.wxy[k] += dx * f[k].y;
        acc.wyy[k] += dy * f[k].y;
    }
    let s = stride(LF);
    for k in 0..len {
        let (i, j) = (s * inp.pi[base + k] as usize, s * inp.pj[base + k] as usize);
        out[i] += f[k].x;
        out[i + 1] += f[k].y;
        out[j] -= f[k].x;
        out[j + 1] -= f[k].y;
        if LF {
            out[i + 2] += fdl[k].x;
            out[i + 3] += fdl[k].y;
            out[j + 2] -= fdl[k].x;
            out[j + 3] -= fdl[k].y;
        }
    }
    mask
}

/// The lane-by-lane path (any target).
pub(crate) fn pair_forces_scalar<const LF: bool>(
    inp: &PairInput<'_>,
    out: &mut [f64],
    masks: &mut [u8],
) -> PairSums {
    check_lengths::<LF>(inp, out, masks);
    let c = Consts::new(inp);
    let mut acc = Acc::default();
    let np = inp.pi.len();
    let mut base = 0;
    while base < np {
        let len = (np - base).min(4);
        masks[base / 4] = chunk_scalar::<LF>(inp, &c, base, len, out, &mut acc);
        base += 4;
    }
    acc.finish()
}

/// One pass over the pairs: adds the pair forces into `out`, which the caller
/// zeroes (the engine's loop 2 zeroes the LF rows as it reads them, so no
/// separate fill pass is needed there). [`stride`] values per particle: with LF
/// the total pair force and its dissipative part side by side, one 32-byte row
/// per particle, so that a pair updates each of its particles with one vector
/// add. Writes one contact mask per chunk into `masks` (`⌈pairs/4⌉` bytes; module
/// doc). Returns the sums.
pub(crate) fn pair_forces<const LF: bool>(
    inp: &PairInput<'_>,
    out: &mut [f64],
    masks: &mut [u8],
) -> PairSums {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            check_lengths::<LF>(inp, out, masks);
            // SAFETY: AVX2 is available (checked just above); the lengths were
            // checked, and the AVX2 path checks every slot index before use.
            return unsafe { avx2::pair_forces::<LF>(inp, out, masks) };
        }
    }
    pair_forces_scalar::<LF>(inp, out, masks)
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    //! The 4-wide AVX2 form of [`super::chunk_scalar`], operation for operation.
    //! Vector slots hold the lanes in the order of [`crate::simd::LANE_OF_SLOT`];
    //! the partial sums are kept in that order and mapped back to lanes whenever
    //! the scalar path takes over.
    use super::{chunk_scalar, Acc, Consts, PairInput, PairSums};
    use crate::geometry::Vec2;
    use crate::simd::{
        diff_t, from_lanes, min_image_t, scatter, scatter_rows, slot_order, to_lanes, BoxT,
    };
    use std::arch::x86_64::*;

    #[derive(Clone, Copy)]
    struct VAcc {
        energy: __m256d,
        wxx: __m256d,
        wxy: __m256d,
        wyy: __m256d,
        wdxy: __m256d,
        lfsq: __m256d,
        maxx: __m256d,
    }

    /// Vector partial sums → lane partial sums.
    #[target_feature(enable = "avx2")]
    fn spill(v: &VAcc, acc: &mut Acc) {
        acc.energy = to_lanes(v.energy);
        acc.wxx = to_lanes(v.wxx);
        acc.wxy = to_lanes(v.wxy);
        acc.wyy = to_lanes(v.wyy);
        acc.wdxy = to_lanes(v.wdxy);
        acc.lfsq = to_lanes(v.lfsq);
        acc.maxx = to_lanes(v.maxx);
    }

    /// Lane partial sums → vector partial sums.
    #[target_feature(enable = "avx2")]
    fn load(acc: &Acc) -> VAcc {
        VAcc {
            energy: from_lanes(&acc.energy),
            wxx: from_lanes(&acc.wxx),
            wxy: from_lanes(&acc.wxy),
            wyy: from_lanes(&acc.wyy),
            wdxy: from_lanes(&acc.wdxy),
            lfsq: from_lanes(&acc.lfsq),
            maxx: from_lanes(&acc.maxx),
        }
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn pair_forces<const LF: bool>(
        inp: &PairInput<'_>,
        out: &mut [f64],
        masks: &mut [u8],
    ) -> PairSums {
        const _: () = assert!(std::mem::size_of::<Vec2>() == 16);
        let c = Consts::new(inp);
        let n = inp.pos.len();
        let np = inp.pi.len();
        let pos = inp.pos.as_ptr() as *const f64;
        let vel = inp.vel.as_ptr() as *const f64;
        let fp = out.as_mut_ptr();
        let k = K {
            bx: BoxT::new(c.l, c.tilt),
            veps: _mm256_set1_pd(c.eps),
            vtwo_eps: _mm256_set1_pd(c.two_eps),
            vshift: _mm256_set1_pd(c.shift),
            vnzeta: _mm256_set1_pd(-c.zeta),
            vgap: _mm256_set1_pd(c.gap),
        };
        let mut acc = Acc::default();
        let mut v = load(&acc);
        // One vectorisable pass instead of a bounds check per chunk.
        let top = inp.pi.iter().chain(inp.pj).fold(0u32, |a, &b| a.max(b));
        assert!(np == 0 || (top as usize) < n, "pair list slot out of range");
        let full = np / 4;
        let ptrs = Ptrs { pos, vel, fp, n };
        let masks_p = masks.as_mut_ptr();
        // Two chunks per iteration, each statement for both (their dependency
        // chains then run side by side), then a last odd chunk.
        let mut b = 0;
        while b + 8 <= 4 * full {
            // SAFETY: b + 8 ≤ np; see `block`.
            unsafe { block::<LF, 2>(inp, &c, &k, &ptrs, b, masks_p, &mut v, &mut acc) };
            b += 8;
        }
        if b < 4 * full {
            // SAFETY: b + 4 ≤ np; see `block`.
            unsafe { block::<LF, 1>(inp, &c, &k, &ptrs, b, masks_p, &mut v, &mut acc) };
        }
        spill(&v, &mut acc);
        if full * 4 < np {
            // SAFETY: the slice is rebuilt from the exclusive borrow held above.
            let o = unsafe { out_slice::<LF>(fp, n) };
            masks[full] = chunk_scalar::<LF>(inp, &c, full * 4, np - full * 4, o, &mut acc);
        }
        acc.finish()
    }

    /// Broadcast constants of one pass.
    struct K {
        bx: BoxT,
        veps: __m256d,
        vtwo_eps: __m256d,
        vshift: __m256d,
        vnzeta: __m256d,
        vgap: __m256d,
    }

    /// The per-slot arrays of one pass, as raw pointers (`n` slots).
    struct Ptrs {
        pos: *const f64,
        vel: *const f64,
        /// The output array ([`super::stride`] values per slot).
        fp: *mut f64,
        n: usize,
    }

    /// `H` consecutive chunks starting at pair `b`, statement by statement for all
    /// of them, with exactly the arithmetic, accumulation order and scatter order
    /// of `H` calls of the one-chunk rule (module doc): the chunks are accumulated
    /// and scattered in order, and a chunk without contacts that is evaluated
    /// beside one with contacts contributes only signed zeros (masked lanes), which
    /// leave every sum and force unchanged bit for bit (a sum started at +0 never
    /// becomes −0, and `s ± 0 = s` for every other `s`).
    ///
    /// # Safety
    /// AVX2 is available; `b + 4H ≤ np`; every slot index of the pairs is `< n`;
    /// the pointers hold `n` 2-vectors (forces: the only live borrow); `masks`
    /// holds `np.div_ceil(4)` bytes.
    #[inline(always)]
    #[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
    unsafe fn block<const LF: bool, const H: usize>(
        inp: &PairInput<'_>,
        c: &Consts,
        k: &K,
        p: &Ptrs,
        b: usize,
        masks: *mut u8,
        v: &mut VAcc,
        acc: &mut Acc,
    ) {
        let vzero = _mm256_setzero_pd();
        // One range check per block; the chunks inside it are arrays.
        let (ci, _) = inp.pi[b..b + 4 * H].as_chunks::<4>();
        let (cj, _) = inp.pj[b..b + 4 * H].as_chunks::<4>();
        let mut i = [[0usize; 4]; H];
        let mut j = [[0usize; 4]; H];
        for h in 0..H {
            let (ci, cj) = (&ci[h], &cj[h]);
            i[h] = [
                ci[0] as usize,
                ci[1] as usize,
                ci[2] as usize,
                ci[3] as usize,
            ];
            j[h] = [
                cj[0] as usize,
                cj[1] as usize,
                cj[2] as usize,
                cj[3] as usize,
            ];
        }
        let mut dx = [vzero; H];
        let mut dy = [vzero; H];
        let mut ny = [vzero; H];
        let mut sg = [vzero; H];
        let mut r2 = [vzero; H];
        // Interacting (damped, with LF) and overlapping lanes.
        let mut inside = [vzero; H];
        let mut touch = [vzero; H];
        let mut mask = [0i32; H];
        for h in 0..H {
            let (dx0, dy0) = diff_t(p.pos, i[h], j[h]);
            sg[h] = slot_order(_mm256_loadu_pd(inp.sigma.as_ptr().add(b + 4 * h)));
            (dx[h], dy[h], ny[h]) = min_image_t(dx0, dy0, &k.bx);
            r2[h] = _mm256_add_pd(_mm256_mul_pd(dx[h], dx[h]), _mm256_mul_pd(dy[h], dy[h]));
            touch[h] = _mm256_cmp_pd::<_CMP_LT_OQ>(r2[h], _mm256_mul_pd(sg[h], sg[h]));
            inside[h] = if LF {
                let reach = _mm256_add_pd(sg[h], k.vgap);
                _mm256_cmp_pd::<_CMP_LT_OQ>(r2[h], _mm256_mul_pd(reach, reach))
            } else {
                touch[h]
            };
            mask[h] = _mm256_movemask_pd(inside[h]);
            *masks.add(b / 4 + h) = LANE_MASK[mask[h] as usize];
        }
        if mask.iter().all(|&m| m == 0) {
            return;
        }
        let mut coincident = false;
        for h in 0..H {
            let z = _mm256_and_pd(_mm256_cmp_pd::<_CMP_EQ_OQ>(r2[h], vzero), inside[h]);
            coincident |= _mm256_movemask_pd(z) != 0;
        }
        if coincident {
            // Coincident centres: these chunks lane by lane (their masks, written
            // above, are the ones the lane path returns).
            spill(v, acc);
            for h in 0..H {
                chunk_scalar::<LF>(inp, c, b + 4 * h, 4, out_slice::<LF>(p.fp, p.n), acc);
            }
            *v = load(acc);
            return;
        }
        let mut x = [vzero; H];
        let mut fsum = [vzero; H];
        let mut inv_r = [vzero; H];
        let mut m = [vzero; H];
        for h in 0..H {
            acc.contacts += contacts_in(_mm256_movemask_pd(touch[h]));
            acc.live_pairs += contacts_in(mask[h]);
            acc.live_chunks += (mask[h] != 0) as u64;
            m[h] = _mm256_and_pd(touch[h], k.bx.one);
            let r = _mm256_sqrt_pd(r2[h]);
            let q = _mm256_div_pd(k.bx.one, _mm256_mul_pd(sg[h], r2[h]));
            let inv_s = _mm256_mul_pd(r2[h], q);
            inv_r[h] = _mm256_mul_pd(_mm256_mul_pd(sg[h], r), q);
            x[h] = _mm256_mul_pd(_mm256_sub_pd(k.bx.one, _mm256_mul_pd(r, inv_s)), m[h]);
            fsum[h] = _mm256_mul_pd(
                _mm256_mul_pd(_mm256_mul_pd(k.vtwo_eps, inv_s), x[h]),
                inv_r[h],
            );
        }
        for h in 0..H {
            v.energy = _mm256_add_pd(v.energy, _mm256_mul_pd(_mm256_mul_pd(k.veps, x[h]), x[h]));
            v.maxx = _mm256_max_pd(x[h], v.maxx);
        }
        let mut lf_parts = ([vzero; H], [vzero; H]);
        if LF {
            let mut fdx = [vzero; H];
            let mut fdy = [vzero; H];
            for h in 0..H {
                let (evx, evy) = diff_t(p.vel, i[h], j[h]);
                let vx = _mm256_sub_pd(evx, _mm256_mul_pd(ny[h], k.vshift));
                let dv = _mm256_mul_pd(
                    _mm256_add_pd(_mm256_mul_pd(dx[h], vx), _mm256_mul_pd(dy[h], evy)),
                    _mm256_and_pd(inside[h], k.bx.one),
                );
                let fds = _mm256_mul_pd(
                    _mm256_mul_pd(_mm256_mul_pd(k.vnzeta, dv), inv_r[h]),
                    inv_r[h],
                );
                v.lfsq = _mm256_add_pd(
                    v.lfsq,
                    _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(dv, dv), inv_r[h]), inv_r[h]),
                );
                fdx[h] = _mm256_mul_pd(dx[h], fds);
                fdy[h] = _mm256_mul_pd(dy[h], fds);
                v.wdxy = _mm256_add_pd(v.wdxy, _mm256_mul_pd(dx[h], fdy[h]));
                fsum[h] = _mm256_add_pd(fsum[h], fds);
            }
            lf_parts = (fdx, fdy);
        }
        let mut fx = [vzero; H];
        let mut fy = [vzero; H];
        for h in 0..H {
            fx[h] = _mm256_mul_pd(dx[h], fsum[h]);
            fy[h] = _mm256_mul_pd(dy[h], fsum[h]);
            v.wxx = _mm256_add_pd(v.wxx, _mm256_mul_pd(dx[h], fx[h]));
            v.wxy = _mm256_add_pd(v.wxy, _mm256_mul_pd(dx[h], fy[h]));
            v.wyy = _mm256_add_pd(v.wyy, _mm256_mul_pd(dy[h], fy[h]));
        }
        for h in 0..H {
            if LF {
                let (fdx, fdy) = lf_parts;
                scatter_rows(p.fp, i[h], j[h], fx[h], fy[h], fdx[h], fdy[h]);
            } else {
                scatter(p.fp, i[h], j[h], fx[h], fy[h]);
            }
        }
    }

    /// A `_mm256_movemask_pd` result (bit `s` = slot `s`) as a lane mask (bit `k`
    /// = lane `k`, [`crate::simd::LANE_OF_SLOT`]: slots 1 and 2 swap).
    const LANE_MASK: [u8; 16] = {
        let mut t = [0u8; 16];
        let mut m = 0;
        while m < 16 {
            t[m] = ((m & 0b1001) | ((m & 0b0010) << 1) | ((m & 0b0100) >> 1)) as u8;
            m += 1;
        }
        t
    };

    /// Number of set bits of a 4-bit `_mm256_movemask_pd` result, by table (with
    /// only AVX2 enabled, `count_ones` compiles to a dozen instructions, no
    /// `popcnt`).
    #[inline(always)]
    fn contacts_in(mask: i32) -> u64 {
        const POP: [u8; 16] = [0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4];
        POP[(mask & 0xf) as usize] as u64
    }

    /// Re-borrows the output array from its raw pointer (the kernel holds the only
    /// borrow of it for the whole pass).
    #[inline(always)]
    unsafe fn out_slice<'a, const LF: bool>(p: *mut f64, n: usize) -> &'a mut [f64] {
        std::slice::from_raw_parts_mut(p, super::stride(LF) * n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::verlet::PairList;
    use crate::potential::{evaluate, Pairs};
    use crate::system::System;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// One pass through `pair_forces` (or the lane path if `scalar`): the sums,
    /// the pair forces and (LF) their dissipative parts, per slot, and the chunk
    /// contact masks.
    fn run<const LF: bool>(
        inp: &PairInput<'_>,
        scalar: bool,
    ) -> (PairSums, Vec<Vec2>, Vec<Vec2>, Vec<u8>) {
        let s = stride(LF);
        let mut out = vec![0.0; s * inp.pos.len()];
        // Filled with a value no chunk produces: every chunk must write its mask.
        let mut masks = vec![0xff; inp.pi.len().div_ceil(4)];
        let sums = if scalar {
            pair_forces_scalar::<LF>(inp, &mut out, &mut masks)
        } else {
            pair_forces::<LF>(inp, &mut out, &mut masks)
        };
        let row = |k: usize| {
            out.chunks(s)
                .map(|c| Vec2::new(c[k], c[k + 1]))
                .collect::<Vec<_>>()
        };
        (sums, row(0), if LF { row(2) } else { Vec::new() }, masks)
    }

    #[test]
    fn min_image_matches_the_box_rule() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for &strain in &[0.0, 0.2, -0.5, 0.4999, 7.3] {
            let cell = ShearBox::new(9.0, strain).unwrap();
            let l = cell.side();
            for _ in 0..20_000 {
                let ri = Vec2::new(rng.random::<f64>() * l, rng.random::<f64>() * l);
                let rj = Vec2::new(rng.random::<f64>() * l, rng.random::<f64>() * l);
                let (want, want_ny) = cell.separation(ri, rj);
                let (dx, dy, ny) =
                    min_image_in_box(ri.x - rj.x, ri.y - rj.y, l, 0.5 * l, cell.tilt());
                if want.norm() < 0.49 * l {
                    assert_eq!(
                        (dx, dy, ny),
                        (want.x, want.y, want_ny),
                        "strain {strain}, {ri:?} {rj:?}"
                    );
                }
            }
        }
    }

    struct Fixture {
        sys: System,
        list: PairList,
        id: Vec<u32>,
        gap: f64,
    }

    impl Fixture {
        fn new(sys: System) -> Self {
            Self::with_gap(sys, 0.0)
        }
        /// The list and kernel input for LF damping across gaps below `gap`.
        fn with_gap(sys: System, gap: f64) -> Self {
            let mut list = PairList::new(0.3, gap);
            list.build(&sys).unwrap();
            let id = (0..sys.len() as u32).collect();
            Self { sys, list, id, gap }
        }
        fn input(&self, rate: f64, zeta: f64) -> PairInput<'_> {
            let (pi, pj, sigma) = self.list.all_pairs();
            PairInput {
                cell: &self.sys.cell,
                pos: &self.sys.pos,
                vel: &self.sys.vel,
                id: &self.id,
                pi,
                pj,
                sigma,
                pot: Harmonic::default(),
                rate,
                zeta,
                gap: self.gap,
            }
        }
    }

    #[test]
    fn conservative_part_equals_the_reference_pair_sum() {
        for &(strain, phi) in &[(0.0, 0.9), (0.31, 0.86), (-0.5, 0.95), (12.7, 0.88)] {
            let mut sys = System::bidisperse(256, phi, 9).unwrap();
            sys.shear_affinely(strain);
            let fx = Fixture::new(sys);
            let (sums, force, _, _) = run::<false>(&fx.input(0.0, 0.0), false);
            let ev = evaluate(&fx.sys, Pairs::AllImages, Harmonic::default(), false);
            assert_eq!(sums.contacts as usize, ev.contacts);
            let tol = 1e-13 * (1.0 + ev.energy.abs());
            assert!(
                (sums.energy - ev.energy).abs() < tol,
                "{} vs {}",
                sums.energy,
                ev.energy
            );
            assert!((sums.w_xy - ev.virial[(0, 1)]).abs() < 1e-12);
            assert!((sums.w_xx - ev.virial[(0, 0)]).abs() < 1e-12);
            assert!((sums.w_yy - ev.virial[(1, 1)]).abs() < 1e-12);
            assert!((sums.max_overlap - ev.max_overlap).abs() < 1e-14);
            for (a, b) in force.iter().zip(&ev.forces) {
                assert!((a - b).norm() < 1e-13, "{a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn vector_and_lane_paths_agree_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        // Coverage of the two-chunk blocks of the AVX2 path: blocks where one chunk
        // has contacts and the other none, and an odd last chunk.
        let (mut mixed_blocks, mut odd_chunk) = (0, false);
        for (k, &(n, phi, strain)) in [(256, 0.9, 0.3), (254, 0.86, -0.45), (98, 0.95, 3.1)]
            .iter()
            .enumerate()
        {
            let mut sys = System::bidisperse(n, phi, k as u64).unwrap();
            sys.shear_affinely(strain);
            for v in &mut sys.vel {
                *v = Vec2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            }
            if k == 2 {
                sys.pos[7] = sys.pos[40]; // a coincident pair takes the lane path inside the vector loop
            }
            // LF damping in contacts, then across gaps below 0.1 (another list).
            for (lf, gap) in [(false, 0.0), (true, 0.0), (true, 0.1)] {
                let fx = Fixture::with_gap(sys.clone(), gap);
                let inp = fx.input(0.013, 0.7);
                let (pi, pj, sg) = fx.list.all_pairs();
                let contact = |p: usize| {
                    let (d, _) = fx
                        .sys
                        .cell
                        .separation(fx.sys.pos[pi[p] as usize], fx.sys.pos[pj[p] as usize]);
                    d.norm_squared() < (sg[p] + gap) * (sg[p] + gap)
                };
                let chunk_has = |c: usize| (4 * c..(4 * c + 4).min(pi.len())).any(contact);
                let full = pi.len() / 4;
                mixed_blocks += (0..full / 2)
                    .filter(|&b| chunk_has(2 * b) != chunk_has(2 * b + 1))
                    .count();
                odd_chunk |= full % 2 == 1;
                let ((a, fa, da, ma), (b, fb, db, mb)) = if lf {
                    (run::<true>(&inp, false), run::<true>(&inp, true))
                } else {
                    (run::<false>(&inp, false), run::<false>(&inp, true))
                };
                assert_eq!(a, b, "sums, lf = {lf}, gap {gap}, case {k}");
                assert_eq!(ma, mb, "masks, lf = {lf}, gap {gap}, case {k}");
                let bits: u32 = ma.iter().map(|m| m.count_ones()).sum();
                assert_eq!(a.live_pairs, bits as u64, "live pairs, gap {gap}, case {k}");
                for (p, m) in (0..pi.len()).map(|p| (p, ma[p / 4] >> (p % 4) & 1)) {
                    assert_eq!(m == 1, contact(p), "mask bit of pair {p}, case {k}");
                }
                assert_eq!(fa, fb, "forces, lf = {lf}, gap {gap}, case {k}");
                assert_eq!(da, db, "LF forces, gap {gap}, case {k}");
                assert!(a.energy.is_finite() && fa.iter().all(|f| f.x.is_finite()));
            }
        }
        assert!(
            mixed_blocks > 0 && odd_chunk,
            "coverage: {mixed_blocks} mixed blocks, odd chunk {odd_chunk}"
        );
    }

    #[test]
    fn lf_gap_damps_exactly_the_pairs_within_the_gap() {
        // Brute force over every pair (minimum image, Lees–Edwards velocity):
        // the harmonic force where r < σ, the damping where r < σ + a.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (rate, zeta, gap) = (0.02, 0.3, 0.1);
        for &(phi, strain) in &[(0.80, 0.37), (0.84, -0.5)] {
            let mut sys = System::bidisperse(200, phi, 3).unwrap();
            sys.shear_affinely(strain);
            for v in &mut sys.vel {
                *v = Vec2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            }
            let fx = Fixture::with_gap(sys, gap);
            let (s, force, fd, _) = run::<true>(&fx.input(rate, zeta), false);
            let (pos, vel, rad) = (&fx.sys.pos, &fx.sys.vel, &fx.sys.radius);
            let n = pos.len();
            let mut want_f = vec![Vec2::zeros(); n];
            let mut want_fd = vec![Vec2::zeros(); n];
            let (mut contacts, mut damped, mut lf_sq) = (0u64, 0u64, 0.0);
            for i in 0..n {
                for j in i + 1..n {
                    let (d, vij) = fx
                        .sys
                        .cell
                        .separation_and_velocity(pos[i], pos[j], vel[i], vel[j], rate);
                    let (sg, r) = (rad[i] + rad[j], d.norm());
                    if r < sg {
                        contacts += 1;
                        let f = Harmonic::default().pair(d, sg).unwrap().force;
                        want_f[i] += f;
                        want_f[j] -= f;
                    }
                    if r < sg + gap {
                        damped += 1;
                        let u = d.dot(&vij) / r;
                        let f = -zeta * u * d / r;
                        want_fd[i] += f;
                        want_fd[j] -= f;
                        lf_sq += u * u;
                    }
                }
            }
            assert_eq!(s.contacts, contacts, "φ = {phi}");
            assert_eq!(s.live_pairs, damped, "φ = {phi}");
            assert!(
                damped > contacts,
                "the gap adds pairs: {damped} vs {contacts}"
            );
            for i in 0..n {
                assert!((fd[i] - want_fd[i]).norm() < 1e-13, "particle {i}");
                assert!(
                    (force[i] - want_f[i] - want_fd[i]).norm() < 1e-12,
                    "particle {i}"
                );
            }
            assert!((s.lf_sq - lf_sq).abs() < 1e-12 * lf_sq);
        }
    }

    #[test]
    fn lf_force_is_the_boundary_corrected_normal_damping() {
        // Two disks in contact across the y boundary of a sheared box, with a
        // shear rate: the pair force must use v_ij = v_i − v_j − n_y γ̇L x̂.
        let cell = ShearBox::new(10.0, 0.13).unwrap();
        let (rate, zeta) = (0.07, 0.4);
        let pos = vec![Vec2::new(4.0, 9.7), Vec2::new(4.2 - 1.3, 0.2)];
        let vel = vec![Vec2::new(0.3, -0.1), Vec2::new(-0.2, 0.05)];
        let sys = System::new(cell, pos, vel, vec![0.5, 0.5], vec![1, 1]).unwrap();
        let (d, vij) =
            cell.separation_and_velocity(sys.pos[0], sys.pos[1], sys.vel[0], sys.vel[1], rate);
        assert!(
            d.norm() < 1.0,
            "test setup: the disks overlap through the boundary"
        );
        let rhat = d / d.norm();
        let want_fd = -zeta * rhat * rhat.dot(&vij);
        let want_fc = Harmonic::default().pair(d, 1.0).unwrap().force;
        let (pi, pj, sigma, id) = (vec![0], vec![1], vec![1.0], vec![0, 1]);
        let inp = PairInput {
            cell: &cell,
            pos: &sys.pos,
            vel: &sys.vel,
            id: &id,
            pi: &pi,
            pj: &pj,
            sigma: &sigma,
            pot: Harmonic::default(),
            rate,
            zeta,
            gap: 0.0,
        };
        let (s, force, fd, _) = run::<true>(&inp, false);
        assert!((fd[0] - want_fd).norm() < 1e-15);
        assert!((fd[1] + want_fd).norm() < 1e-15);
        assert!((force[0] - want_fc - want_fd).norm() < 1e-15);
        assert!((s.lf_sq - rhat.dot(&vij).powi(2)).abs() < 1e-15);
        assert!((s.wd_xy - d.x * want_fd.y).abs() < 1e-15);
        assert!((s.w_xy - d.x * (want_fc.y + want_fd.y)).abs() < 1e-15);
    }

    #[test]
    fn coincident_centres_follow_the_id_rule() {
        let cell = ShearBox::new(10.0, 0.0).unwrap();
        let pos = vec![Vec2::new(3.0, 3.0); 2];
        let vel = vec![Vec2::zeros(); 2];
        let (pi, pj, sigma) = (vec![0], vec![1], vec![1.0]);
        for (id, sign) in [(vec![0u32, 1], 1.0), (vec![1u32, 0], -1.0)] {
            let inp = PairInput {
                cell: &cell,
                pos: &pos,
                vel: &vel,
                id: &id,
                pi: &pi,
                pj: &pj,
                sigma: &sigma,
                pot: Harmonic::default(),
                rate: 0.0,
                zeta: 0.0,
                gap: 0.0,
            };
            let (s, force, _, _) = run::<false>(&inp, false);
            assert_eq!(force[0], Vec2::new(2.0 * sign, 0.0));
            assert_eq!(s.energy, 1.0);
        }
    }
}
