//! AVX2 forms of the MD particle loops ([`super`]): loop 1 and loop 2 on the flat
//! coordinates `(x₀, y₀, x₁, y₁, …)`, two particles per 4-wide vector.
//!
//! Contract: the same IEEE operations per component, in the same order, as the
//! scalar code of [`super::kick_drift`] and [`super::finish`] (no FMA), and the
//! same partial sums ([`super::Lanes`]: even and odd particles in separate
//! lanes): every result is the scalar one bit for bit (tested). The callers detect
//! AVX2 at run time and run the last odd particle themselves.

use super::{Lanes, VectorLaw};
use std::arch::x86_64::*;

/// Loop 1 on the flat coordinates, two particles per vector, with exactly the
/// operations of [`super::component`] and of the peculiar velocity of
/// [`super::kick_drift`]; returns `(max |c̃|², any coordinate outside [0, L),
/// coordinates done)` (a multiple of 4).
///
/// # Safety
/// AVX2 is available.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn kick_drift(
    p: &mut [f64],
    v: &mut [f64],
    f: &[f64],
    half_dt: f64,
    dt: f64,
    l: f64,
    rate: f64,
) -> (f64, bool, usize) {
    let m = p.len();
    assert!(v.len() == m && f.len() == m);
    let body = m - m % 4;
    let (vh, vdt, vl, vz) = (
        _mm256_set1_pd(half_dt),
        _mm256_set1_pd(dt),
        _mm256_set1_pd(l),
        _mm256_setzero_pd(),
    );
    // (γ̇, 0) per particle: y γ̇ in the x lanes, y·0 = +0 (y ≥ 0 or NaN) in the y lanes.
    let vr = _mm256_setr_pd(rate, 0.0, rate, 0.0);
    let (mut mx, mut out) = (vz, vz);
    let mut k = 0;
    while k < body {
        // SAFETY: k + 4 ≤ m for all three arrays (checked above).
        let (pp, vp) = (p.as_mut_ptr().add(k), v.as_mut_ptr().add(k));
        let vn = _mm256_add_pd(
            _mm256_loadu_pd(vp),
            _mm256_mul_pd(_mm256_loadu_pd(f.as_ptr().add(k)), vh),
        );
        let r0 = _mm256_loadu_pd(pp);
        let rn = _mm256_add_pd(r0, _mm256_mul_pd(vn, vdt));
        _mm256_storeu_pd(vp, vn);
        _mm256_storeu_pd(pp, rn);
        // !(r ≥ 0 && r < L), true for NaN.
        let o = _mm256_or_pd(
            _mm256_cmp_pd::<_CMP_NGE_UQ>(rn, vz),
            _mm256_cmp_pd::<_CMP_NLT_UQ>(rn, vl),
        );
        out = _mm256_or_pd(out, o);
        // c̃ = v − (y γ̇, 0) with the pre-drift y; |c̃|² of both particles
        // (c_x² + c_y² = c_y² + c_x² exactly), then the compare-select
        // max(a, b) = a > b ? a : b.
        let c = _mm256_sub_pd(vn, _mm256_mul_pd(_mm256_permute_pd::<0b1111>(r0), vr));
        let cc = _mm256_mul_pd(c, c);
        let c2 = _mm256_add_pd(cc, _mm256_permute_pd::<0b0101>(cc));
        mx = _mm256_max_pd(c2, mx);
        k += 4;
    }
    let mut t = [0.0; 4];
    _mm256_storeu_pd(t.as_mut_ptr(), mx);
    // Lanes 0/1 and 2/3 hold the same values (even and odd particles).
    let max_c2 = if t[2] > t[0] { t[2] } else { t[0] };
    (max_c2, _mm256_movemask_pd(out) != 0, body)
}

/// Flat views of the loop-2 arrays.
pub(super) struct Io<'a> {
    pub pos: &'a [f64],
    pub vel: &'a mut [f64],
    pub force: &'a mut [f64],
    /// LF rows `(F_x, F_y, F^d_x, F^d_y)`, flat (zeroed as they are read).
    pub lf_rows: &'a mut [f64],
    pub buf: &'a [f64],
    pub rate: f64,
    pub half_dt: f64,
}

/// Runs the particles `0..2⌊n/2⌋` into `acc`; returns that count.
///
/// # Safety
/// AVX2 is available.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn loop2<const LF: bool, const KICK: bool>(
    law: VectorLaw,
    io: Io<'_>,
    acc: &mut Lanes,
) -> usize {
    match law {
        VectorLaw::None => run::<LF, KICK, 0>(0.0, io, acc),
        VectorLaw::Linear(z) => run::<LF, KICK, 1>(z, io, acc),
        VectorLaw::Power(z) => run::<LF, KICK, 2>(z, io, acc),
    }
}

#[inline(always)]
unsafe fn run<const LF: bool, const KICK: bool, const LAW: u8>(
    zeta: f64,
    io: Io<'_>,
    acc: &mut Lanes,
) -> usize {
    let m = io.pos.len();
    let n = m / 2;
    assert!(io.vel.len() == m && io.force.len() == m);
    assert!((!LF || io.lf_rows.len() == 2 * m) && (LAW != 2 || io.buf.len() == n));
    let body = m - m % 4;
    let vz = _mm256_setzero_pd();
    let xmask = _mm256_castsi256_pd(_mm256_setr_epi64x(-1, 0, -1, 0));
    let (vrate, vh, vnz) = (
        _mm256_set1_pd(io.rate),
        _mm256_set1_pd(io.half_dt),
        _mm256_set1_pd(-zeta),
    );
    let load = |a: &[f64; 4]| _mm256_loadu_pd(a.as_ptr());
    let (mut sq, mut xy, mut cf) = (load(&acc.sq), load(&acc.xy), load(&acc.cf));
    let (mut pws, mut mx) = (load(&acc.pw), load(&acc.mx));
    // (y₀, x₀, y₁, x₁) → (u₀, u₀, u₁, u₁) sums and swaps within each particle.
    let swap = |a: __m256d| _mm256_permute_pd::<0b0101>(a);
    let (pp, vp, fp) = (io.pos.as_ptr(), io.vel.as_mut_ptr(), io.force.as_mut_ptr());
    let mut k = 0;
    while k < body {
        // SAFETY (all loads and stores): k + 4 ≤ m for every flat array
        // (checked above), k/2 + 2 ≤ n for `buf`.
        let r = _mm256_loadu_pd(pp.add(k));
        let v = _mm256_loadu_pd(vp.add(k));
        // c = v − γ̇ y x̂ (the y components: v_y − (+0) = v_y exactly).
        let shift = _mm256_and_pd(_mm256_mul_pd(vrate, swap(r)), xmask);
        let ct = _mm256_sub_pd(v, shift);
        let (fdi, pw) = match LAW {
            1 => {
                let cc = _mm256_mul_pd(ct, ct);
                (_mm256_mul_pd(ct, vnz), _mm256_add_pd(cc, swap(cc)))
            }
            2 => {
                let p2 = _mm_loadu_pd(io.buf.as_ptr().add(k / 2));
                let p = _mm256_permute4x64_pd::<0b01_01_00_00>(_mm256_castpd128_pd256(p2));
                let cc = _mm256_mul_pd(ct, ct);
                (
                    _mm256_mul_pd(ct, _mm256_mul_pd(vnz, p)),
                    _mm256_mul_pd(_mm256_add_pd(cc, swap(cc)), p),
                )
            }
            _ => (vz, vz),
        };
        // LF: the rows of the two particles, (F₀, F^d₀) and (F₁, F^d₁).
        let (f_lf, fd_lf) = if LF {
            let rp = io.lf_rows.as_mut_ptr().add(2 * k);
            let (r0, r1) = (_mm256_loadu_pd(rp), _mm256_loadu_pd(rp.add(4)));
            _mm256_storeu_pd(rp, vz);
            _mm256_storeu_pd(rp.add(4), vz);
            (
                _mm256_permute2f128_pd::<0x20>(r0, r1),
                _mm256_permute2f128_pd::<0x31>(r0, r1),
            )
        } else {
            (vz, vz)
        };
        let (fdi, pw) = if LF { (fd_lf, vz) } else { (fdi, pw) };
        let f = if LF {
            f_lf
        } else {
            _mm256_add_pd(_mm256_loadu_pd(fp.add(k)), fdi)
        };
        _mm256_storeu_pd(fp.add(k), f);
        let v = if KICK {
            _mm256_add_pd(v, _mm256_mul_pd(f, vh))
        } else {
            v
        };
        _mm256_storeu_pd(vp.add(k), v);
        let c = _mm256_sub_pd(v, shift);
        let cc = _mm256_mul_pd(c, c);
        sq = _mm256_add_pd(sq, cc);
        xy = _mm256_add_pd(xy, _mm256_mul_pd(c, swap(c)));
        cf = _mm256_add_pd(cf, _mm256_mul_pd(c, fdi));
        pws = _mm256_add_pd(pws, pw);
        // Compare-select max(a, b) = a > b ? a : b (c_x² + c_y² both ways: equal).
        mx = _mm256_max_pd(_mm256_add_pd(cc, swap(cc)), mx);
        k += 4;
    }
    let store = |x: __m256d, a: &mut [f64; 4]| _mm256_storeu_pd(a.as_mut_ptr(), x);
    store(sq, &mut acc.sq);
    store(xy, &mut acc.xy);
    store(cf, &mut acc.cf);
    store(pws, &mut acc.pw);
    store(mx, &mut acc.mx);
    body / 2
}
