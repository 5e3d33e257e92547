//! The particle loops of an MD step: loop 1 ([`kick_drift`]: half kick, drift,
//! wrap) and loop 2 (per-particle drag laws, the total force, the second half kick
//! and the kinetic sums, in one pass over the particles).
//!
//! Contract:
//! - Drag relative to the streaming flow, `c = v − γ̇ y x̂` (the half-step velocity
//!   the force sees): `F^d = −ζ c |c|^(ν−1)`, `0` at `c = 0` for every ν.
//!   - ν = 1 ([`Linear`]): `F^d = −ζ c`, no power function.
//!   - ν = 2/3 and ν = 4/3 exactly ([`Exponent::MinusThird`], [`Exponent::PlusThird`]):
//!     `|c|^(−1/3)` by Newton's iteration for the inverse cube root
//!     ([`inv_cbrt`], ≤ 1.5 ulp from `1/cbrt`), and `|c|^(1/3) = |c| (|c|^(−1/3))²`.
//!     This is *more* accurate than `powf(c², ∓1/6)`, whose exponent is not
//!     representable (an error of `1.9·10⁻¹⁷ |ln c²|`, up to tens of ulp).
//!   - any other ν ([`Exponent::General`]): `(c²)^((ν−1)/2)` by `powf`.
//! - The factors `|c|^(ν−1)` are computed first for all particles in a separate,
//!   vectorisable pass (the iteration uses only IEEE `+ − × √`, so vector and
//!   scalar code give the same bits); `|c|²` outside `[10⁻²⁸⁰, 10²⁸⁰]` (where the
//!   seed's bit trick does not hold) falls back to `powf`.
//! - Sums: `K_ab = Σ c_a c_b` and `max |c|²` with the post-kick velocities,
//!   `Σ c·F^d` (post-kick `c`, the force as applied), `Σ |c̃|^(1+ν)` (the velocities
//!   the force saw), accumulated in slot order into two interleaved partial sums,
//!   even and odd slots (and `Σ c·F^d` per component), combined at the end
//!   ([`Lanes`]): the layout of a 4-wide register holding two particles.
//! - With AVX2 (run-time detection) both loops run on the flat coordinates, two
//!   particles per vector ([`avx2`]), with the same operations and partial sums
//!   as the scalar code: positions, velocities, forces and sums are identical bit
//!   for bit on every x86-64 and every other target (tested). [`finish_fast`]
//!   also compiles the factor pass for AVX2 (Rust never contracts to FMA, so the
//!   bits are those of the baseline build).

use crate::geometry::{ShearBox, Vec2};

#[cfg(target_arch = "x86_64")]
mod avx2;

/// The per-particle dissipation law of loop 2.
pub(super) trait Law: Copy {
    /// Whether [`Law::drag`] needs the factors of [`Law::factors`].
    const FACTORS: bool = false;
    /// Turns `|c_i|²` into the factor `|c_i|^(ν−1)` (0 at `c = 0`), in place.
    fn factors(&self, _c2: &mut [f64]) {}
    /// `(F^d, |c|^(1+ν))` for the peculiar velocity `c` the force sees, with `p`
    /// its factor (when [`Law::FACTORS`]).
    fn drag(&self, c: Vec2, p: f64) -> (Vec2, f64);
    /// The same law for the AVX2 loop.
    fn vector(&self) -> VectorLaw;
}

/// No per-particle drag (NVE, or LF: the dissipation is in the pair forces).
#[derive(Clone, Copy)]
pub(super) struct NoDrag;
impl Law for NoDrag {
    #[inline(always)]
    fn drag(&self, _: Vec2, _: f64) -> (Vec2, f64) {
        (Vec2::zeros(), 0.0)
    }
    fn vector(&self) -> VectorLaw {
        VectorLaw::None
    }
}

/// ν = 1: `F = −ζ c` (no power function).
#[derive(Clone, Copy)]
pub(super) struct Linear(pub f64);
impl Law for Linear {
    #[inline(always)]
    fn drag(&self, c: Vec2, _: f64) -> (Vec2, f64) {
        (c * -self.0, c.norm_squared())
    }
    fn vector(&self) -> VectorLaw {
        VectorLaw::Linear(self.0)
    }
}

/// How `|c|^(ν−1)` is computed (module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Exponent {
    /// ν = 2/3: `|c|^(−1/3)`.
    MinusThird,
    /// ν = 4/3: `|c|^(1/3)`.
    PlusThird,
    /// Any other ν: `(c²)^h`, `h = (ν − 1)/2`.
    General(f64),
}

impl Exponent {
    /// The method for the drag exponent ν.
    pub(super) fn of(nu: f64) -> Self {
        if nu == 2.0 / 3.0 {
            Exponent::MinusThird
        } else if nu == 4.0 / 3.0 {
            Exponent::PlusThird
        } else {
            Exponent::General(0.5 * (nu - 1.0))
        }
    }
}

/// `F = −ζ c |c|^(ν−1)`, 0 at `c = 0`.
#[derive(Clone, Copy)]
pub(super) struct Power {
    pub zeta: f64,
    pub exp: Exponent,
}

/// Seed of [`inv_cbrt`]: `x^(−1/3)` from the bit pattern (relative error ≤ 3.5 %
/// for normal `x`): `bits(y₀) = M − 2³² ⌊⌊bits(x)/2³²⌋/3⌋` (the division on the
/// high 32 bits only, so that it vectorises; the low bits change the seed by
/// < 2⁻²⁰).
const INV_CBRT_MAGIC: u64 = 0x553e_f0ff_289d_d796;

/// `x^(−1/3)` for normal positive `x`: the seed above, then four Newton steps
/// `y ← y + y (1 − x y³)/3` (error `e → 2e²`: 3.5·10⁻² → 2.5·10⁻³ → 1.2·10⁻⁵ →
/// 3·10⁻¹⁰ → rounding), within 1.5 ulp of `1/cbrt(x)` (tested).
#[inline(always)]
pub(super) fn inv_cbrt(x: f64) -> f64 {
    let hi = ((x.to_bits() >> 32) as u32 / 3) as u64;
    let mut y = f64::from_bits(INV_CBRT_MAGIC - (hi << 32));
    for _ in 0..4 {
        let t = 1.0 - x * (y * y * y);
        y += y * t * (1.0 / 3.0);
    }
    y
}

/// Range of `|c|²` where the cube-root iteration is used (module doc).
const FAST_RANGE: (f64, f64) = (1e-280, 1e280);

impl Law for Power {
    const FACTORS: bool = true;

    // Inlined into loop 2, so that it is compiled (and vectorised) for AVX2 too.
    #[inline(always)]
    fn factors(&self, c2: &mut [f64]) {
        let h = match self.exp {
            Exponent::General(h) => {
                for x in c2.iter_mut() {
                    *x = if *x > 0.0 { x.powf(h) } else { 0.0 };
                }
                return;
            }
            Exponent::MinusThird => -1.0 / 6.0,
            Exponent::PlusThird => 1.0 / 6.0,
        };
        let plus = self.exp == Exponent::PlusThird;
        let mut rare = false;
        // Branch-free (vectorisable) pass; out-of-range inputs are redone below,
        // except 0, which is already its own factor (a particle at rest in the
        // flow, e.g. a rattler without contacts, stays exactly there: it must not
        // send every step through the slow pass).
        for x in c2.iter_mut() {
            let ok = *x >= FAST_RANGE.0 && *x <= FAST_RANGE.1;
            rare |= !ok && *x != 0.0;
            let a = if ok { x.sqrt() } else { 1.0 };
            let y = inv_cbrt(a);
            let p = if plus { a * (y * y) } else { y };
            *x = if ok { p } else { *x };
        }
        if rare {
            for x in c2.iter_mut() {
                // Values still holding |c|² (the fast ones hold factors ≤ 10⁴⁷ or
                // ≥ 10⁻⁴⁷, never outside the range) are redone with powf.
                if !(*x >= FAST_RANGE.0 && *x <= FAST_RANGE.1) {
                    *x = if *x > 0.0 { x.powf(h) } else { 0.0 };
                }
            }
        }
    }

    #[inline(always)]
    fn drag(&self, c: Vec2, p: f64) -> (Vec2, f64) {
        (c * (-self.zeta * p), c.norm_squared() * p)
    }
    fn vector(&self) -> VectorLaw {
        VectorLaw::Power(self.zeta)
    }
}

/// Loop 1: `v += (dt/2) F`, `r += dt v` and the wrap into the box with the
/// `remap v` velocity rule ([`ShearBox::wrap`]). Returns `max_i |c̃_i|²` with
/// `c̃_i = v_i − γ̇ y_i x̂` the peculiar velocity of the drift (half-step `v`,
/// pre-drift `y`; invariant under the wrap: `dt c̃_i` is the non-affine part of
/// the step, which the pair list's bound accumulates, see
/// [`super::verlet::PairList::advance`]), and the first slot whose position or
/// velocity is not finite (it is left unwrapped).
///
/// Two passes, so that the common one is branch-free: the kick and drift on the
/// flat coordinates (the same operations per component as on 2-vectors; with
/// AVX2, detected at run time, two particles per vector) with a running maximum
/// (`max` is exact in any order: the bits of a serial loop), then, only when some
/// coordinate left `[0, L)`, a pass that wraps exactly the particles outside the
/// box, in slot order. `SIMD = false` turns the AVX2 body off (tests compare
/// both).
#[allow(clippy::too_many_arguments)]
pub(super) fn kick_drift<const SIMD: bool>(
    pos: &mut [Vec2],
    vel: &mut [Vec2],
    force: &[Vec2],
    cell: &ShearBox,
    half_dt: f64,
    dt: f64,
    rate: f64,
) -> (f64, Option<usize>) {
    let n = pos.len();
    assert!(vel.len() == n && force.len() == n);
    let l = cell.side();
    let p: &mut [f64] = bytemuck::cast_slice_mut(pos);
    let v: &mut [f64] = bytemuck::cast_slice_mut(vel);
    let f: &[f64] = bytemuck::cast_slice(force);
    let (mut max_c2, mut outside) = (0.0f64, false);
    let mut body = 0;
    #[cfg(target_arch = "x86_64")]
    if SIMD && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 is available (checked just above).
        (max_c2, outside, body) = unsafe { avx2::kick_drift(p, v, f, half_dt, dt, l, rate) };
    }
    // The rest (everything without AVX2), 2-vector by 2-vector.
    for k in (body..p.len()).step_by(2) {
        let y = p[k + 1];
        let (vx, o0) = component(&mut p[k], &mut v[k], f[k], half_dt, dt, l);
        let (vy, o1) = component(&mut p[k + 1], &mut v[k + 1], f[k + 1], half_dt, dt, l);
        outside |= o0 | o1;
        // Compare-select: a NaN velocity comes with a NaN position, which the
        // box test catches.
        let cx = vx - y * rate;
        let c2 = cx * cx + vy * vy;
        max_c2 = if c2 > max_c2 { c2 } else { max_c2 };
    }
    let mut bad = None;
    if outside {
        for (i, (r, v)) in pos.iter_mut().zip(vel.iter_mut()).enumerate() {
            if !(r.x >= 0.0 && r.x < l && r.y >= 0.0 && r.y < l) {
                if r.x.is_finite() && r.y.is_finite() && v.x.is_finite() && v.y.is_finite() {
                    cell.wrap(r, v, rate);
                } else if bad.is_none() {
                    bad = Some(i);
                }
            }
        }
    }
    (max_c2, bad)
}

/// One coordinate of loop 1: `v += (dt/2) f`, `r += dt v`; returns the new `v`
/// and whether `r` left `[0, L)` (`&`, not `&&`: no branch).
#[inline(always)]
fn component(r: &mut f64, v: &mut f64, f: f64, half_dt: f64, dt: f64, l: f64) -> (f64, bool) {
    let vn = *v + f * half_dt;
    let rn = *r + vn * dt;
    *v = vn;
    *r = rn;
    (vn, !((rn >= 0.0) & (rn < l)))
}

/// `|u|² → |u|^(ν−1)` in place (0 at `u = 0`), by the method `Exponent::of` picks:
/// the one place that evaluates powers of the drag exponent (the drag itself and
/// the `⟨|Δ|^(1+ν)⟩` observable).
pub fn power_factors(nu: f64, u2: &mut [f64]) {
    Power {
        zeta: 0.0,
        exp: Exponent::of(nu),
    }
    .factors(u2);
}

/// Sums of loop 2.
#[derive(Clone, Copy, Default)]
pub(super) struct KickSums {
    pub kxx: f64,
    pub kxy: f64,
    pub kyy: f64,
    /// `Σ c_i·F^d_i` with the post-kick peculiar velocities.
    pub c_fd: f64,
    /// `Σ |c̃|^(1+ν)` (drag formula, velocities the force saw).
    pub pow_sum: f64,
    /// `max |c|²` (post-kick).
    pub max_c2: f64,
}

/// The arrays and constants loop 2 works on (slot order).
pub(super) struct Loop2<'a> {
    pub pos: &'a [Vec2],
    pub vel: &'a mut [Vec2],
    /// In: pair forces (except LF); out: total forces.
    pub force: &'a mut [Vec2],
    /// LF only: per slot the pair force and its dissipative part,
    /// `(F_x, F_y, F^d_x, F^d_y)` (the kernel's output); zeroed as they are read,
    /// so that the next kernel pass can add into them without a fill.
    pub lf_rows: &'a mut [[f64; 4]],
    /// Scratch for the drag factors.
    pub buf: &'a mut Vec<f64>,
    pub rate: f64,
    pub half_dt: f64,
}

/// Loop 2: dissipative forces from `(x, v)` as they are, total force into
/// `force`, then (if `KICK`) `v += (dt/2) F`, and the kinetic sums with the final
/// velocities.
#[inline(always)]
fn finish<L: Law, const LF: bool, const KICK: bool, const SIMD: bool>(
    law: L,
    a: Loop2<'_>,
) -> KickSums {
    let Loop2 {
        pos,
        vel,
        force,
        lf_rows,
        buf,
        rate,
        half_dt,
    } = a;
    let n = pos.len();
    assert!(vel.len() == n && force.len() == n && (!LF || lf_rows.len() == n));
    let peculiar = |r: Vec2, v: Vec2| Vec2::new(v.x - rate * r.y, v.y);
    if L::FACTORS {
        buf.clear();
        buf.extend(
            pos.iter()
                .zip(vel.iter())
                .map(|(&r, &v)| peculiar(r, v).norm_squared()),
        );
        law.factors(buf);
    }
    let mut acc = Lanes::default();
    let mut start = 0;
    #[cfg(target_arch = "x86_64")]
    if SIMD && std::arch::is_x86_feature_detected!("avx2") {
        let io = avx2::Io {
            pos: bytemuck::cast_slice(pos),
            vel: bytemuck::cast_slice_mut(vel),
            force: bytemuck::cast_slice_mut(force),
            lf_rows: bytemuck::cast_slice_mut(lf_rows),
            buf,
            rate,
            half_dt,
        };
        // SAFETY: AVX2 is available (checked just above).
        start = unsafe { avx2::loop2::<LF, KICK>(law.vector(), io, &mut acc) };
    }
    for i in start..n {
        let v = vel[i];
        let ct = peculiar(pos[i], v);
        let p = if L::FACTORS { buf[i] } else { 0.0 };
        let row = if LF {
            std::mem::take(&mut lf_rows[i])
        } else {
            [0.0; 4]
        };
        let (fdi, pw) = if LF {
            (Vec2::new(row[2], row[3]), 0.0)
        } else {
            law.drag(ct, p)
        };
        let f = if LF {
            Vec2::new(row[0], row[1])
        } else {
            force[i] + fdi
        };
        force[i] = f;
        let v = if KICK { v + f * half_dt } else { v };
        vel[i] = v;
        let c = peculiar(pos[i], v);
        let l = i % 2;
        acc.sq[2 * l] += c.x * c.x;
        acc.sq[2 * l + 1] += c.y * c.y;
        acc.xy[2 * l] += c.x * c.y;
        acc.cf[2 * l] += c.x * fdi.x;
        acc.cf[2 * l + 1] += c.y * fdi.y;
        acc.pw[2 * l] += pw;
        // Compare-select (not f64::max: no NaN handling on the loop-carried chain;
        // a NaN is caught by the finiteness check of the sums).
        let c2 = c.x * c.x + c.y * c.y;
        acc.mx[2 * l] = if c2 > acc.mx[2 * l] {
            c2
        } else {
            acc.mx[2 * l]
        };
    }
    acc.finish()
}

/// Partial sums of loop 2 (module doc, "Sums"): entry `2 (i mod 2) + a` collects
/// particle `i`'s term of component `a` (`x` = 0, `y` = 1; `xy`, `pw` and `mx`
/// use `a` = 0 only), the layout of the AVX2 registers (two particles each).
#[derive(Clone, Copy, Default)]
struct Lanes {
    sq: [f64; 4],
    xy: [f64; 4],
    cf: [f64; 4],
    pw: [f64; 4],
    mx: [f64; 4],
}

impl Lanes {
    fn finish(&self) -> KickSums {
        let mx = |a: f64, b: f64| if a > b { a } else { b };
        KickSums {
            kxx: self.sq[0] + self.sq[2],
            kxy: self.xy[0] + self.xy[2],
            kyy: self.sq[1] + self.sq[3],
            c_fd: (self.cf[0] + self.cf[1]) + (self.cf[2] + self.cf[3]),
            pow_sum: self.pw[0] + self.pw[2],
            max_c2: mx(self.mx[0], self.mx[2]),
        }
    }
}

/// The drag law as the AVX2 loop sees it.
#[derive(Clone, Copy)]
pub(super) enum VectorLaw {
    /// No per-particle force.
    None,
    /// `F = (−ζ) c`, `pw = |c|²`.
    Linear(f64),
    /// `F = c ((−ζ) p)`, `pw = |c|² p`, `p` the factor of the particle.
    Power(f64),
}

/// [`finish`], compiled for AVX2 when the CPU has it (module doc).
#[inline(always)]
pub(super) fn finish_fast<L: Law, const LF: bool, const KICK: bool>(
    law: L,
    a: Loop2<'_>,
) -> KickSums {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        fn avx2<L: Law, const LF: bool, const KICK: bool>(law: L, a: Loop2<'_>) -> KickSums {
            finish::<L, LF, KICK, true>(law, a)
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is available (checked just above).
            return unsafe { avx2::<L, LF, KICK>(law, a) };
        }
    }
    finish::<L, LF, KICK, true>(law, a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_vecs(rng: &mut ChaCha8Rng, n: usize, scale: f64, shift: f64) -> Vec<Vec2> {
        (0..n)
            .map(|_| {
                Vec2::new(
                    scale * rng.random::<f64>() + shift,
                    scale * rng.random::<f64>() + shift,
                )
            })
            .collect()
    }

    fn bits(v: &[Vec2]) -> Vec<[u64; 2]> {
        v.iter().map(|a| [a.x.to_bits(), a.y.to_bits()]).collect()
    }

    #[test]
    fn vector_and_scalar_loops_agree_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let cell = ShearBox::new(6.0, 0.41).unwrap();
        for n in [1usize, 2, 7, 64, 101] {
            // Loop 1: particles near the edges, some leaving the box, one NaN.
            let pos = random_vecs(&mut rng, n, 6.2, -0.1)
                .into_iter()
                .map(|r| Vec2::new(r.x.clamp(0.0, 5.999), r.y.clamp(0.0, 5.999)))
                .collect::<Vec<_>>();
            let vel = random_vecs(&mut rng, n, 4.0, -2.0);
            let mut force = random_vecs(&mut rng, n, 2.0, -1.0);
            if n == 101 {
                force[60].y = f64::NAN;
            }
            let run = |simd: bool| {
                let (mut p, mut v) = (pos.clone(), vel.clone());
                let args = (&cell, 0.025, 0.05, 0.3);
                let out = if simd {
                    kick_drift::<true>(&mut p, &mut v, &force, args.0, args.1, args.2, args.3)
                } else {
                    kick_drift::<false>(&mut p, &mut v, &force, args.0, args.1, args.2, args.3)
                };
                (out.0.to_bits(), out.1, bits(&p), bits(&v))
            };
            let (a, b) = (run(true), run(false));
            assert_eq!(a, b, "loop 1, n = {n}");
            assert_eq!(a.1, (n == 101).then_some(60));
            // Loop 2, every law, with and without the kick and for LF.
            let lf_rows: Vec<[f64; 4]> = force
                .iter()
                .zip(random_vecs(&mut rng, n, 0.2, -0.1))
                .map(|(f, d)| [f.x + d.x, f.y + d.y, d.x, d.y])
                .collect();
            let laws = [
                Power {
                    zeta: 0.3,
                    exp: Exponent::MinusThird,
                },
                Power {
                    zeta: 0.3,
                    exp: Exponent::PlusThird,
                },
                Power {
                    zeta: 0.3,
                    exp: Exponent::General(0.1),
                },
            ];
            let loop2 = |kind: usize, simd: bool| {
                let (mut v, mut f, mut buf) = (vel.clone(), force.clone(), Vec::new());
                let mut rows = lf_rows.clone();
                let a = Loop2 {
                    pos: &pos,
                    vel: &mut v,
                    force: &mut f,
                    lf_rows: &mut rows,
                    buf: &mut buf,
                    rate: 0.3,
                    half_dt: 0.025,
                };
                let k = match (kind, simd) {
                    (0, true) => finish::<_, false, true, true>(Linear(0.3), a),
                    (0, false) => finish::<_, false, true, false>(Linear(0.3), a),
                    (1, true) => finish::<_, true, true, true>(NoDrag, a),
                    (1, false) => finish::<_, true, true, false>(NoDrag, a),
                    (2, true) => finish::<_, false, false, true>(NoDrag, a),
                    (2, false) => finish::<_, false, false, false>(NoDrag, a),
                    (k, true) => finish::<_, false, true, true>(laws[k - 3], a),
                    (k, false) => finish::<_, false, true, false>(laws[k - 3], a),
                };
                let s = [k.kxx, k.kxy, k.kyy, k.c_fd, k.pow_sum, k.max_c2].map(f64::to_bits);
                let zeroed = rows.iter().all(|r| r.iter().all(|x| x.to_bits() == 0));
                assert_eq!(zeroed, kind == 1 || n == 0, "LF rows are zeroed as read");
                (s, bits(&v), bits(&f))
            };
            for kind in 0..6 {
                assert_eq!(
                    loop2(kind, true),
                    loop2(kind, false),
                    "loop 2, law {kind}, n = {n}"
                );
            }
            if n == 101 {
                continue; // a NaN force: NaN sums
            }
            // The sums are the plain sums (to rounding): ν = 1 from its outputs.
            let (s, v, _) = loop2(0, true);
            let v: Vec<Vec2> = v
                .iter()
                .map(|b| Vec2::new(f64::from_bits(b[0]), f64::from_bits(b[1])))
                .collect();
            let c: Vec<Vec2> = pos
                .iter()
                .zip(&v)
                .map(|(r, v)| Vec2::new(v.x - 0.3 * r.y, v.y))
                .collect();
            let ct: Vec<Vec2> = pos
                .iter()
                .zip(&vel)
                .map(|(r, v)| Vec2::new(v.x - 0.3 * r.y, v.y))
                .collect();
            let want = [
                c.iter().map(|c| c.x * c.x).sum::<f64>(),
                c.iter().map(|c| c.x * c.y).sum::<f64>(),
                c.iter().map(|c| c.y * c.y).sum::<f64>(),
                c.iter().zip(&ct).map(|(c, t)| -0.3 * c.dot(t)).sum::<f64>(),
                ct.iter().map(|t| t.norm_squared()).sum::<f64>(),
                c.iter().map(|c| c.norm_squared()).fold(0.0, f64::max),
            ];
            for (got, want) in s.iter().map(|b| f64::from_bits(*b)).zip(want) {
                assert!(
                    (got - want).abs() <= 1e-12 * (1.0 + want.abs()),
                    "{got} vs {want}"
                );
            }
        }
    }

    fn factor(law: Power, c: Vec2) -> f64 {
        let mut b = vec![c.norm_squared()];
        law.factors(&mut b);
        b[0]
    }

    fn drag(law: Power, c: Vec2) -> (Vec2, f64) {
        law.drag(c, factor(law, c))
    }

    #[test]
    fn drag_exponent_one_and_general_power_agree() {
        // ν = 1 through the Power law (forced) must agree with the Linear path.
        let c = Vec2::new(0.3, -0.4);
        let (a, pa) = Linear(0.7).drag(c, 0.0);
        let general = |zeta, h| Power {
            zeta,
            exp: Exponent::General(h),
        };
        let (b, pb) = drag(general(0.7, 0.0), c);
        assert!((a - b).norm() < 1e-16 && (pa - pb).abs() < 1e-16);
        for exp in [Exponent::General(-1.0 / 6.0), Exponent::MinusThird] {
            let law = Power { zeta: 0.7, exp };
            let (z, pz) = drag(law, Vec2::zeros());
            assert_eq!(
                (z, pz),
                (Vec2::zeros(), 0.0),
                "zero at c = 0, no NaN for ν < 1"
            );
            let (f, pw) = drag(Power { zeta: 2.0, exp }, c); // ν = 2/3, |c| = 0.5
            assert!((f.norm() - 2.0 * 0.5f64.powf(2.0 / 3.0)).abs() < 1e-14);
            assert!((pw - 0.5f64.powf(5.0 / 3.0)).abs() < 1e-14);
        }
        assert_eq!(Exponent::of(2.0 / 3.0), Exponent::MinusThird);
        assert_eq!(Exponent::of(4.0 / 3.0), Exponent::PlusThird);
        assert_eq!(Exponent::of(0.5), Exponent::General(-0.25));
    }

    #[test]
    fn cube_root_factors_match_the_closed_form_over_the_whole_range() {
        // |c|^(−1/3) against 1/cbrt(|c|) (libm, ≤ 1 ulp), |c|^(1/3) against cbrt,
        // and the out-of-range fallback (0, subnormal, huge, inf, NaN).
        let mut c2: Vec<f64> = Vec::new();
        let mut x = 1e-279f64;
        while x < 1e279 {
            c2.push(x);
            x *= 1.000_731;
        }
        let extra = [
            0.0,
            5e-324,
            1e-300,
            1e300,
            f64::MAX,
            f64::INFINITY,
            f64::NAN,
        ];
        c2.extend(extra);
        for (exp, want) in [
            (
                Exponent::MinusThird,
                (|a: f64| 1.0 / a.cbrt()) as fn(f64) -> f64,
            ),
            (Exponent::PlusThird, |a: f64| a.cbrt()),
        ] {
            let mut p = c2.clone();
            Power { zeta: 1.0, exp }.factors(&mut p);
            let mut worst: f64 = 0.0;
            for (&x, &got) in c2.iter().zip(&p) {
                let h = if exp == Exponent::PlusThird {
                    1.0 / 6.0
                } else {
                    -1.0 / 6.0
                };
                let w = if !(x > 0.0) {
                    0.0 // 0 and NaN give no drag factor (as the general law)
                } else if (FAST_RANGE.0..=FAST_RANGE.1).contains(&x) {
                    want(x.sqrt())
                } else {
                    x.powf(h)
                };
                if w == 0.0 || w.is_infinite() {
                    assert_eq!(got, w, "{exp:?} at {x:e}");
                } else {
                    worst = worst.max(((got - w) / w).abs() / f64::EPSILON);
                }
            }
            let bound = if exp == Exponent::PlusThird { 3.0 } else { 1.5 };
            assert!(worst <= bound, "{exp:?}: {worst} ulp");
        }
    }
}
