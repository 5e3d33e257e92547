//! AVX2 building blocks shared by the pair loops over 2-vector arrays (the MD
//! kernel, [`crate::dynamics`], and the QS fast path, [`crate::minimize`]).
//!
//! Contract:
//! - Arrays of 2-vectors are flat `f64` pairs (`Vec2` or `[x0, y0, x1, y1, …]`).
//! - Four pairs ("lanes" `0..4`, in memory order) are held transposed as two
//!   vectors `(x, y)` whose slots hold the lanes in the order [`LANE_OF_SLOT`]
//!   (`[0, 2, 1, 3]`: what the unpack-based transpose produces without a lane
//!   crossing); [`scatter`] undoes it, so scattering happens in lane order.
//! - Only correctly rounded IEEE operations: a value computed here has the bits of
//!   the same scalar expression.
//!
//! Every function needs AVX2 (callers detect it at run time) and raw pointers whose
//! offsets the caller has checked.

use std::arch::x86_64::*;

/// Lane held by each vector slot.
pub(crate) const LANE_OF_SLOT: [usize; 4] = [0, 2, 1, 3];

/// `(a_k − b_k)` for four 2-vectors `a_k = p[2 i_k ..]`, `b_k = p[2 j_k ..]`,
/// transposed into `(x, y)` vectors (slot order [`LANE_OF_SLOT`]).
///
/// # Safety
/// AVX2; `p` holds at least `2 max(i, j) + 2` values.
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn diff_t(p: *const f64, i: [usize; 4], j: [usize; 4]) -> (__m256d, __m256d) {
    let d = |k: usize| _mm_sub_pd(_mm_loadu_pd(p.add(2 * i[k])), _mm_loadu_pd(p.add(2 * j[k])));
    let d01 = _mm256_set_m128d(d(1), d(0));
    let d23 = _mm256_set_m128d(d(3), d(2));
    (_mm256_unpacklo_pd(d01, d23), _mm256_unpackhi_pd(d01, d23))
}

/// The 2-vectors at `p[k]` (`k = 0..4`, two values each) transposed into
/// `(first, second)` vectors (slot order [`LANE_OF_SLOT`]).
///
/// # Safety
/// AVX2; each `p[k]` points at two readable values.
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn load_t(p: [*const f64; 4]) -> (__m256d, __m256d) {
    let a01 = _mm256_set_m128d(_mm_loadu_pd(p[1]), _mm_loadu_pd(p[0]));
    let a23 = _mm256_set_m128d(_mm_loadu_pd(p[3]), _mm_loadu_pd(p[2]));
    (_mm256_unpacklo_pd(a01, a23), _mm256_unpackhi_pd(a01, a23))
}

/// Broadcast constants of [`min_image_t`]: side `L`, `±L/2`, the folded tilt, 1.
#[derive(Clone, Copy)]
pub(crate) struct BoxT {
    pub l: __m256d,
    pub half: __m256d,
    pub nhalf: __m256d,
    pub tilt: __m256d,
    pub one: __m256d,
}

impl BoxT {
    /// The constants of a box of side `l` and folded tilt `tilt`.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn new(l: f64, tilt: f64) -> Self {
        Self {
            l: _mm256_set1_pd(l),
            half: _mm256_set1_pd(0.5 * l),
            nhalf: _mm256_set1_pd(-0.5 * l),
            tilt: _mm256_set1_pd(tilt),
            one: _mm256_set1_pd(1.0),
        }
    }
}

/// [`crate::geometry::min_image_in_box`] on four lanes, operation for operation
/// (the same bits): `(d'_x, d'_y, n_y)` of `(dx, dy)`.
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) fn min_image_t(dx: __m256d, dy: __m256d, b: &BoxT) -> (__m256d, __m256d, __m256d) {
    let ny = _mm256_sub_pd(
        _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(dy, b.half), b.one),
        _mm256_and_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(dy, b.nhalf), b.one),
    );
    let dy = _mm256_sub_pd(dy, _mm256_mul_pd(ny, b.l));
    let dx1 = _mm256_sub_pd(dx, _mm256_mul_pd(ny, b.tilt));
    let nx = _mm256_sub_pd(
        _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(dx1, b.half), b.one),
        _mm256_and_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(dx1, b.nhalf), b.one),
    );
    (_mm256_sub_pd(dx1, _mm256_mul_pd(nx, b.l)), dy, ny)
}

/// Scatters `(fx, fy)` (slot order) in lane order: `p[i_k] += f_k`, `p[j_k] −= f_k`.
///
/// # Safety
/// AVX2; `p` holds at least `2 max(i, j) + 2` values and no other live borrow.
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn scatter(p: *mut f64, i: [usize; 4], j: [usize; 4], fx: __m256d, fy: __m256d) {
    let f = lanes(fx, fy);
    for k in 0..4 {
        let a = p.add(2 * i[k]);
        _mm_storeu_pd(a, _mm_add_pd(_mm_loadu_pd(a), f[k]));
        let b = p.add(2 * j[k]);
        _mm_storeu_pd(b, _mm_sub_pd(_mm_loadu_pd(b), f[k]));
    }
}

/// Four vectors (slot order) as four rows `(a_k, b_k, c_k, d_k)` in lane order.
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) fn rows(a: __m256d, b: __m256d, c: __m256d, d: __m256d) -> [__m256d; 4] {
    let (ab_lo, ab_hi) = (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b));
    let (cd_lo, cd_hi) = (_mm256_unpacklo_pd(c, d), _mm256_unpackhi_pd(c, d));
    [
        _mm256_permute2f128_pd::<0x20>(ab_lo, cd_lo),
        _mm256_permute2f128_pd::<0x31>(ab_lo, cd_lo),
        _mm256_permute2f128_pd::<0x20>(ab_hi, cd_hi),
        _mm256_permute2f128_pd::<0x31>(ab_hi, cd_hi),
    ]
}

/// Scatters four rows in lane order into an array of 4-vectors:
/// `p[i_k] += (a_k, b_k, c_k, d_k)`, `p[j_k] −= (…)` (vectors in slot order).
///
/// # Safety
/// AVX2; `p` holds at least `4 max(i, j) + 4` values and no other live borrow.
#[inline]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn scatter_rows(
    p: *mut f64,
    i: [usize; 4],
    j: [usize; 4],
    a: __m256d,
    b: __m256d,
    c: __m256d,
    d: __m256d,
) {
    let r = rows(a, b, c, d);
    for k in 0..4 {
        let x = p.add(4 * i[k]);
        _mm256_storeu_pd(x, _mm256_add_pd(_mm256_loadu_pd(x), r[k]));
        let y = p.add(4 * j[k]);
        _mm256_storeu_pd(y, _mm256_sub_pd(_mm256_loadu_pd(y), r[k]));
    }
}

/// `(x, y)` (slot order) as four `(x_k, y_k)` 2-vectors in lane order.
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) fn lanes(x: __m256d, y: __m256d) -> [__m128d; 4] {
    let lo = _mm256_unpacklo_pd(x, y); // lanes 0, 1
    let hi = _mm256_unpackhi_pd(x, y); // lanes 2, 3
    [
        _mm256_castpd256_pd128(lo),
        _mm256_extractf128_pd::<1>(lo),
        _mm256_castpd256_pd128(hi),
        _mm256_extractf128_pd::<1>(hi),
    ]
}

/// A vector's slots in lane order.
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) fn to_lanes(x: __m256d) -> [f64; 4] {
    let mut t = [0.0; 4];
    // SAFETY: `t` holds four f64.
    unsafe { _mm256_storeu_pd(t.as_mut_ptr(), x) };
    let mut a = [0.0; 4];
    for (s, &k) in LANE_OF_SLOT.iter().enumerate() {
        a[k] = t[s];
    }
    a
}

/// Four values loaded in lane order, moved into slot order ([`LANE_OF_SLOT`]).
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) fn slot_order(v: __m256d) -> __m256d {
    _mm256_permute4x64_pd::<0b11_01_10_00>(v)
}

/// Four lane values as a vector (slot order).
#[inline]
#[target_feature(enable = "avx2")]
pub(crate) fn from_lanes(a: &[f64; 4]) -> __m256d {
    _mm256_setr_pd(
        a[LANE_OF_SLOT[0]],
        a[LANE_OF_SLOT[1]],
        a[LANE_OF_SLOT[2]],
        a[LANE_OF_SLOT[3]],
    )
}
