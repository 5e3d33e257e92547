//! Fuzzing entry points: arbitrary bytes in, assertions out.
//!
//! Contract:
//! - [`check_geometry`] decodes any byte string into a valid sheared system
//!   (every decoded number is finite and bounded: side from a packing fraction in
//!   `[0.02, 0.95]`, `N ≤ 64`, radii in `[0.3, 0.8]`, strains up to `±2·10⁹`
//!   including exact flips `±½`, coordinates anywhere in `[−3L, 4L]` including `0`,
//!   `L − ulp`, `L`, `−10⁻³⁰⁰` and copies of the previous particle's coordinate) and
//!   asserts the geometric invariants of the crate: positions wrapped into
//!   `[0, L)²`; the minimum image is the shortest image; the all-images evaluation
//!   is finite with `ΣF ≈ 0`; cell and Verlet lists find exactly the brute-force
//!   pairs when the box allows them and are refused with
//!   [`Error::BoxTooSmall`] otherwise; a Verlet list kept by
//!   [`NeighborList::update`] along a decoded sequence of moves and shears still
//!   gives the brute-force contacts and energy; and, when the box allows the MD
//!   pair list, a few sheared MD steps with decoded velocities, rate and model
//!   give the brute-force contacts and energy at every step.
//! - [`check_data_reader`] feeds the bytes, as UTF-8-lossy text, to
//!   [`parse_data`]: it must return `Ok` or `Err` naming the file, and never
//!   panic; an `Ok` system is finite, wrapped, and round-trips bit for bit
//!   through [`write_data_string`].
//! - [`check_dump`] feeds the bytes, as a LAMMPS text dump, to
//!   [`DumpReader`] (every frame it returns has `N` rows with ids exactly
//!   `1..=N`, finite positions, velocities and radii, a finite positive side;
//!   every refusal a parse error naming the file, a line `≥ 1` and the frame),
//!   then, written to a temporary file, to the whole [`crate::analyze::analyze`]
//!   pipeline in MD mode (drag with the rate inferred, and given; LF) and in QS
//!   mode (radii from the dump): each must return `Ok` or
//!   `Err` and never panic, with an error naming the file (a parse error: as
//!   `file:N:`, with its line), and an `Ok` analysis
//!   serialises and has a finite histogram (a value that came out NaN becomes
//!   `null` in the JSON tree, like a value absent by design, and is not caught).
//! - [`check_minimize`] decodes the same system plus minimiser settings and
//!   checks CG and FIRE on the QS objective against the all-images oracle (its
//!   doc lists the assertions).
//! - All four functions panic (`assert!`) exactly when an invariant is broken: a
//!   panic is a fuzz finding. They never panic on "bad" input, which cannot exist
//!   here. The `fuzz/` cargo-fuzz project and `tests/fuzz_replay.rs` call them.

use crate::analyze::{analyze, Mode, Options};
use crate::error::Error;
use crate::geometry::{ShearBox, Vec2};
use crate::io::data::{parse_data, write_data_string};
use crate::io::dump::DumpReader;
use crate::minimize::{Cg, DiskObjective, Fire, ForceNorm, Objective, Stop};
use crate::neighbors::{Method, NeighborList};
use crate::potential::{brute_pairs, evaluate, Evaluation, Harmonic, Pairs};
use crate::system::System;

/// Reads bytes from the front; past the end every read is 0.
struct Bytes<'a> {
    data: &'a [u8],
    at: usize,
}

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        let b = self.data.get(self.at).copied().unwrap_or(0);
        self.at += 1;
        b
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
    fn u64(&mut self) -> u64 {
        (self.u32() as u64) | ((self.u32() as u64) << 32)
    }
    fn remaining(&self) -> bool {
        self.at < self.data.len()
    }
    /// `b/255` in `[0, 1]`.
    fn unit(&mut self) -> f64 {
        self.u8() as f64 / 255.0
    }
}

/// Accumulated strain: ordinary, exact dyadic, half-integers (flips), huge, a few
/// ulp around `±½`, or raw bits (when finite and `|γ| ≤ 10¹²`).
fn decode_strain(b: &mut Bytes) -> f64 {
    match b.u8() % 8 {
        0 => (b.u16() as f64 / 65535.0 - 0.5) * 4.0,
        1 => (b.u16() as i16) as f64 * 0.5,
        2 => (b.u16() as i16) as f64 / 64.0,
        3 => (b.u32() as i32) as f64 + b.u16() as f64 / 65536.0,
        4 => {
            let g = f64::from_bits(b.u64());
            if g.is_finite() && g.abs() <= 1e12 {
                g
            } else {
                0.0
            }
        }
        5 => {
            let k = (b.u8() as i8) as i64;
            let half: f64 = if b.u8().is_multiple_of(2) { 0.5 } else { -0.5 };
            f64::from_bits((half.to_bits() as i64 + k) as u64)
        }
        6 => 1e6 + 0.3,
        _ => -1e9 + 0.5,
    }
}

/// One coordinate in `[−3L, 4L]`; `prev` is the previous particle's value.
fn decode_coordinate(v: u16, l: f64, prev: f64) -> f64 {
    match v {
        0xFFFF => l,
        0xFFFE => f64::from_bits(l.to_bits() - 1),
        0xFFFD => -1e-300,
        0xFFFC => -0.0,
        0xFFFB => prev,
        0xF000..=0xFFFA => ((v - 0xF000) as f64 / (0xFFFA - 0xF000) as f64) * 7.0 * l - 3.0 * l,
        _ => v as f64 / 0xF000 as f64 * l,
    }
}

fn brute(sys: &System) -> Evaluation {
    evaluate(sys, Pairs::AllImages, Harmonic::default(), false)
}

fn assert_finite(ev: &Evaluation) {
    assert!(
        ev.energy.is_finite() && ev.energy >= 0.0,
        "energy {}",
        ev.energy
    );
    assert!(
        ev.forces.iter().all(|f| f.x.is_finite() && f.y.is_finite()),
        "non-finite force"
    );
    assert!(ev.virial.iter().all(|w| w.is_finite()), "non-finite virial");
    assert!(ev.max_overlap.is_finite());
}

/// `|ΣF| ≤ 1e-12 Σ|F_i|`: the pair forces cancel exactly up to the rounding of
/// the per-particle sums (`≤ N ε Σ|F_i|`, N ≤ 64).
fn assert_total_force_zero(ev: &Evaluation) {
    let sum_abs: f64 = ev.forces.iter().map(|f| f.norm()).sum();
    let total: Vec2 = ev.forces.iter().sum();
    assert!(
        total.norm() <= 1e-12 * sum_abs,
        "|ΣF| = {:e}, Σ|F| = {sum_abs:e}",
        total.norm()
    );
}

/// A list's evaluation against the brute force: the same contacts (the image
/// `n = 0` is computed identically), the energy to summation order (`1e-12`
/// relative), forces to `1e-10` absolute (a sum of ≤ 64 terms of size ≤ 2/σ ≤ 3.4).
fn assert_same_as_brute(sys: &System, want: &Evaluation, list: &NeighborList, label: &str) {
    let got = evaluate(sys, list.pairs(), Harmonic::default(), false);
    assert_eq!(
        got.contacts, want.contacts,
        "{label}: contacts (list vs brute force)"
    );
    assert!(
        (got.energy - want.energy).abs() <= 1e-12 * want.energy,
        "{label}: energy {} vs brute force {}",
        got.energy,
        want.energy
    );
    for (i, (f, g)) in got.forces.iter().zip(&want.forces).enumerate() {
        assert!(
            (f - g).norm() <= 1e-10,
            "{label}: force on {i}: {f:?} vs brute force {g:?}"
        );
    }
}

/// Decodes a system (the leading bytes of every `geometry` and `minimize`
/// input; module contract) and a skin in `{0} ∪ [0, 1]`.
fn decode_system(b: &mut Bytes) -> (System, f64) {
    let n = 1 + (b.u8() % 64) as usize;
    let phi = 0.02 + 0.93 * b.unit();
    let strain = decode_strain(b);
    let skin_byte = b.u8();
    let skin = if skin_byte < 64 {
        0.0
    } else {
        (skin_byte - 64) as f64 / 191.0
    };
    let bidisperse = b.u8().is_multiple_of(2);
    let mut codes = Vec::with_capacity(n);
    let mut radius = Vec::with_capacity(n);
    for i in 0..n {
        codes.push((b.u16(), b.u16()));
        let r = 0.3 + 0.5 * b.unit();
        radius.push(if bidisperse { [0.5, 0.7][i % 2] } else { r });
    }
    let area: f64 = radius.iter().map(|r| std::f64::consts::PI * r * r).sum();
    let l = (area / phi).sqrt();
    let cell = ShearBox::new(l, strain).expect("decoded side and strain are finite and positive");
    let mut pos: Vec<Vec2> = Vec::with_capacity(n);
    for (i, &(cx, cy)) in codes.iter().enumerate() {
        let prev = if i > 0 { pos[i - 1] } else { Vec2::zeros() };
        pos.push(Vec2::new(
            decode_coordinate(cx, l, prev.x),
            decode_coordinate(cy, l, prev.y),
        ));
    }
    let sys = System::new(cell, pos, vec![Vec2::zeros(); n], radius, vec![1; n])
        .expect("decoded system is valid");
    (sys, skin)
}

/// Decodes `data` into a system and asserts the geometric invariants (see the
/// module contract). Panics only on a broken invariant.
pub fn check_geometry(data: &[u8]) {
    let mut b = Bytes { data, at: 0 };
    let (mut sys, skin) = decode_system(&mut b);
    let l = sys.cell.side();
    let n = sys.len();

    // Wrapped positions.
    for r in &sys.pos {
        assert!(
            (0.0..l).contains(&r.x) && (0.0..l).contains(&r.y),
            "{r:?} not in [0, {l})²"
        );
    }

    // Minimum image vs brute force over images (first 16 particles). After
    // wrapping |d| < L per coordinate and |t| ≤ L/2, so images shorter than L/2
    // have |n_b| ≤ 2, |n_a| ≤ 3.
    let (a, bv) = sys.cell.lattice();
    let tol = 1e-12 * 8.0 * l;
    let m = n.min(16);
    for i in 0..m {
        for j in 0..m {
            let d = sys.pos[i] - sys.pos[j];
            let mi = sys.cell.minimum_image(d);
            assert!(
                mi.x.abs() <= 0.5 * l + tol && mi.y.abs() <= 0.5 * l + tol,
                "minimum image {mi:?} of {d:?} outside the reduced cell"
            );
            let mut best = f64::INFINITY;
            for nb in -3..=3 {
                for na in -4..=4 {
                    best = best.min((d - a * na as f64 - bv * nb as f64).norm());
                }
            }
            if best < 0.5 * l - tol {
                assert!(
                    mi.norm() <= best + tol,
                    "minimum image |{mi:?}| = {} but an image of length {best} exists",
                    mi.norm()
                );
            }
        }
    }

    // All-images evaluation.
    let ev = brute(&sys);
    assert_finite(&ev);
    assert_total_force_zero(&ev);

    // Lists vs brute force, or a clear refusal.
    let reach = 2.0 * sys.max_radius() + skin;
    let allowed = (l / 1.25f64.sqrt() / reach).floor() >= 3.0 && (l / reach).floor() >= 3.0;
    let method = if skin == 0.0 {
        Method::Cells
    } else {
        Method::Verlet { skin }
    };
    let mut list = match NeighborList::new(&sys, method) {
        Ok(list) => {
            assert!(
                allowed,
                "{method:?} accepted a box of side {l} with reach {reach}"
            );
            assert!(!list.is_brute_force());
            let Pairs::MinImage(p) = list.pairs() else {
                panic!("a cell/Verlet list returned the brute-force pair set");
            };
            let mut got = p.to_vec();
            got.sort_unstable();
            assert_eq!(
                got,
                brute_pairs(&sys, skin),
                "{method:?} pairs vs brute force"
            );
            assert_same_as_brute(&sys, &ev, &list, "initial list");
            list
        }
        Err(Error::BoxTooSmall { .. }) => {
            assert!(
                !allowed,
                "{method:?} refused a box of side {l} with reach {reach}"
            );
            let auto =
                NeighborList::new(&sys, Method::Auto { skin }).expect("Auto never refuses a box");
            assert!(auto.is_brute_force());
            auto
        }
        Err(e) => panic!("unexpected error from NeighborList::new: {e}"),
    };

    // A decoded walk: up to 8 steps of small moves and shears, the list updated.
    let mut step = 0;
    while b.remaining() && step < 8 {
        let dgamma = (b.unit() - 0.5) * 0.04;
        let affine = b.u8().is_multiple_of(2);
        for r in &mut sys.pos {
            r.x += (b.unit() - 0.5) * 0.1;
            r.y += (b.unit() - 0.5) * 0.1;
        }
        if affine {
            sys.shear_affinely(dgamma);
        } else {
            sys.cell.shear_by(dgamma);
            sys.wrap_all(0.0);
        }
        list.update(&sys)
            .expect("update keeps a box that was accepted");
        let ev = brute(&sys);
        assert_finite(&ev);
        assert_total_force_zero(&ev);
        assert_same_as_brute(&sys, &ev, &list, &format!("walk step {step}"));
        step += 1;
    }

    check_md_pairs(&mut b, sys);
}

/// Up to 16 sheared MD steps from `sys` with decoded velocities, rate and model:
/// at every step the MD kernel's contacts and energy (its Verlet list, bound,
/// rebuilds and near/far partition, [`crate::dynamics`]) are those of the
/// all-images sum in the box of the evaluation. Boxes too small for the MD list
/// and runs stopped by a guard end the check (no assertion is made on them).
fn check_md_pairs(b: &mut Bytes, mut sys: System) {
    use crate::dynamics::{Dissipation, Guard, Md, MdParams};
    let rate = (b.unit() - 0.5) * 0.2;
    let vmax = [0.0, 1e-3, 0.1, 2.0][(b.u8() % 4) as usize];
    for v in &mut sys.vel {
        *v = Vec2::new((b.unit() - 0.5) * vmax, (b.unit() - 0.5) * vmax);
    }
    let dissipation = match b.u8() % 4 {
        0 => Dissipation::None,
        1 => Dissipation::Drag { zeta: 0.5, nu: 1.0 },
        2 => Dissipation::lf(0.5),
        _ => Dissipation::Lf {
            zeta: 0.5,
            gap: 0.3 * b.unit(),
        },
    };
    let mut params = MdParams::new(0.05, rate, dissipation);
    params.skin = 0.05 + 0.3 * b.unit();
    params.guard = Guard {
        max_overlap: 1.0,
        max_step_displacement: 1e6,
        max_energy_per_particle: 1e12,
        snapshot_every: 0,
    };
    let Ok(mut md) = Md::new(sys, params) else {
        return;
    };
    for step in 0..16 {
        if md.step().is_err() {
            return;
        }
        let s = *md.sample();
        let mut at = md.system();
        at.cell.set_strain(s.force_strain);
        let ev = brute(&at);
        assert_eq!(
            s.contacts as usize, ev.contacts,
            "MD step {step}: the pair list lost a contact"
        );
        assert!(
            (s.energy - ev.energy).abs() <= 1e-10 * (1.0 + ev.energy),
            "MD step {step}: energy {} vs all images {}",
            s.energy,
            ev.energy
        );
        if let Dissipation::Lf { gap, .. } = dissipation {
            // The MD list's box holds ≥ 3 reaches: one image per pair.
            assert_eq!(
                s.damped_pairs,
                pairs_within_gap(&at, gap),
                "MD step {step}: the pair list lost a damped pair (gap {gap})"
            );
        }
    }
}

/// Pairs of `sys` with surface gap `r − σ_ij < gap`, by the minimum image
/// (valid where every pair within reach has a single image).
pub fn pairs_within_gap(sys: &System, gap: f64) -> u64 {
    let n = sys.len();
    let mut count = 0;
    for i in 0..n {
        for j in i + 1..n {
            let (d, _) = sys.cell.separation(sys.pos[i], sys.pos[j]);
            let s = sys.radius[i] + sys.radius[j] + gap;
            count += (d.norm_squared() < s * s) as u64;
        }
    }
    count
}

/// Decodes a system (as [`check_geometry`] does) and minimiser settings, runs
/// CG or FIRE 2.0 on the QS objective ([`DiskObjective::new`], fast path or, in
/// boxes too small for a cell list, the all-images reference path; with or
/// without the surrogate margin) within 2000 evaluations, and asserts: the run
/// returns a stop reason, never [`Stop::Diverged`] (every input is finite);
/// finite coordinates and energy; for CG an energy that did not rise (beyond
/// `10⁻⁹` relative and `10⁻¹²` absolute: the line search's rounding slack is far
/// smaller); and that the claimed stop holds by the all-images oracle at the
/// final, wrapped positions: `E = 0` within rounding (`≤ N·10⁻²⁴`) for
/// [`Stop::ZeroEnergy`], `‖F‖₂ ≤ ftol + 10⁻¹¹` for [`Stop::ForceTolerance`],
/// `‖F‖₂ ≤ 2‖F‖₂(reported) + 10⁻¹¹` for [`Stop::RoundingFloor`].
pub fn check_minimize(data: &[u8]) {
    let mut b = Bytes { data, at: 0 };
    let (mut sys, _) = decode_system(&mut b);
    let n = sys.len();
    let skin = 0.05 + 0.3 * b.unit();
    let margin = [0.0, 1e-9, 1e-6][(b.u8() % 3) as usize];
    let ftol = [1e-12, 1e-8, 0.0][(b.u8() % 3) as usize];
    let use_cg = b.u8().is_multiple_of(2);
    let budget = 2000;
    let mut x = DiskObjective::flatten(&sys);
    let (out, e_start) = {
        let obj = DiskObjective::new(&mut sys, Harmonic::default(), skin)
            .expect("a positive finite skin is accepted");
        let mut obj = obj.with_margin(margin).expect("margin in range");
        let mut f = vec![0.0; x.len()];
        let e_start = obj.evaluate(&x, &mut f);
        let out = if use_cg {
            let mut cg = Cg::default();
            cg.criteria.ftol = ftol;
            cg.criteria.max_evaluations = budget;
            cg.criteria.max_iterations = budget;
            cg.minimize_objective(&mut obj, &mut x)
        } else {
            let fire = Fire {
                ftol,
                force_norm: ForceNorm::Two,
                max_evaluations: budget,
                max_iterations: budget,
                ..Fire::default()
            };
            fire.minimize_objective(&mut obj, &mut x)
        }
        .expect("valid minimiser settings");
        obj.finish()
            .expect("the neighbour list cannot fail in a fixed box");
        (out, e_start)
    };
    assert!(
        e_start.is_finite() && e_start >= 0.0,
        "start energy {e_start}"
    );
    assert_ne!(out.stop, Stop::Diverged, "finite input diverged: {out:?}");
    assert!(
        x.iter().all(|v| v.is_finite()),
        "non-finite coordinate: {out:?}"
    );
    assert!(out.energy.is_finite() && out.energy >= 0.0, "{out:?}");
    if use_cg {
        assert!(
            out.energy <= e_start * (1.0 + 1e-9) + 1e-12,
            "CG raised the energy from {e_start:e}: {out:?}"
        );
    }
    DiskObjective::unflatten(&x, &mut sys);
    sys.wrap_all(0.0);
    let ev = brute(&sys);
    assert_finite(&ev);
    match out.stop {
        Stop::ZeroEnergy => assert!(
            ev.energy <= n as f64 * 1e-24,
            "stopped on E = 0 but the oracle has E = {:e} ({} contacts)",
            ev.energy,
            ev.contacts
        ),
        Stop::ForceTolerance => {
            let f2: f64 = ev.forces.iter().map(|f| f.norm_squared()).sum();
            assert!(
                f2.sqrt() <= ftol + 1e-11,
                "stopped on ‖F‖ < {ftol:e} but the oracle has ‖F‖₂ = {:e}: {out:?}",
                f2.sqrt()
            );
        }
        Stop::RoundingFloor => {
            let f2: f64 = ev.forces.iter().map(|f| f.norm_squared()).sum();
            assert!(
                f2.sqrt() <= 2.0 * out.force_norm + 1e-11,
                "stopped on the rounding floor but the oracle has ‖F‖₂ = {:e}: {out:?}",
                f2.sqrt()
            );
        }
        _ => {}
    }
}

/// Parses `data` (UTF-8-lossy) as a LAMMPS data file and asserts that the reader
/// never panics and that an accepted system is finite and round-trips through
/// the writer bit for bit.
pub fn check_data_reader(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let origin = std::path::Path::new("fuzz-input.data");
    match parse_data(&text, origin) {
        Err(e) => {
            // Every refusal names the file (and, where it has one, the line).
            let msg = e.to_string();
            assert!(msg.contains("fuzz-input.data"), "{msg}");
        }
        Ok((sys, _extras)) => {
            let l = sys.cell.side();
            assert!(l.is_finite() && l > 0.0, "side {l}");
            assert!(
                sys.cell.strain().is_finite(),
                "strain {}",
                sys.cell.strain()
            );
            let n = sys.len();
            assert!(n > 0);
            assert!(sys.vel.len() == n && sys.radius.len() == n && sys.kind.len() == n);
            for i in 0..n {
                let (r, v) = (sys.pos[i], sys.vel[i]);
                assert!(
                    (0.0..l).contains(&r.x) && (0.0..l).contains(&r.y),
                    "position {r:?} not in [0, {l})²"
                );
                assert!(v.x.is_finite() && v.y.is_finite(), "velocity {v:?}");
                assert!(
                    sys.radius[i].is_finite() && sys.radius[i] > 0.0,
                    "radius {}",
                    sys.radius[i]
                );
            }
            let written = write_data_string(&sys, "jamflow fuzz round trip");
            let (back, extras) = match parse_data(&written, origin) {
                Ok(x) => x,
                Err(e) => panic!("the reader rejects the writer's output: {e}\n{written}"),
            };
            assert!(
                extras.strain_from_title,
                "the written title carries the strain"
            );
            assert_eq!(back, sys, "data file round trip changed the system");
        }
    }
}

/// The line `N` of the first `file:N:` in `msg` (how [`Error::Parse`] names a
/// place), if any.
fn names_line(msg: &str, file: &str) -> Option<usize> {
    msg.match_indices(file).find_map(|(k, _)| {
        let rest = msg[k + file.len()..].strip_prefix(':')?;
        let digits = rest.len() - rest.trim_start_matches(|c: char| c.is_ascii_digit()).len();
        if digits == 0 || !rest[digits..].starts_with(':') {
            return None;
        }
        rest[..digits].parse().ok()
    })
}

/// Frames the reader check reads at most (a fuzz input is small; this bounds the
/// work on an input of many tiny frames).
const MAX_DUMP_FRAMES: usize = 64;

/// Reads `data` as a LAMMPS text dump frame by frame, then runs the analysis of
/// both modes on it (module doc).
pub fn check_dump(data: &[u8]) {
    let mut reader = DumpReader::new(data, "fuzz-input.dump");
    for _ in 0..MAX_DUMP_FRAMES {
        match reader.next_frame() {
            Ok(None) => break,
            Err(e) => {
                // A byte slice has no I/O errors: every refusal is a parse
                // error naming file, line (≥ 1) and frame.
                let msg = e.to_string();
                assert!(matches!(e, Error::Parse { .. }), "{msg}");
                assert!(
                    names_line(&msg, "fuzz-input.dump").is_some_and(|l| l >= 1),
                    "{msg}"
                );
                assert!(msg.contains("frame "), "{msg}");
                break;
            }
            Ok(Some(f)) => {
                let n = f.id.len();
                assert!(f.side.is_finite() && f.side > 0.0, "side {}", f.side);
                assert!(f.tilt.is_finite() && f.origin.iter().all(|c| c.is_finite()));
                assert_eq!((f.kind.len(), f.pos.len()), (n, n));
                let mut ids = f.id.clone();
                ids.sort_unstable();
                assert!(ids.iter().enumerate().all(|(k, &id)| id == k as u64 + 1));
                assert!(f.pos.iter().all(|p| p.x.is_finite() && p.y.is_finite()));
                if let Some(v) = &f.vel {
                    assert_eq!(v.len(), n);
                    assert!(v.iter().all(|v| v.x.is_finite() && v.y.is_finite()));
                }
                if let Some(r) = &f.radius {
                    assert_eq!(r.len(), n);
                    assert!(r.iter().all(|r| r.is_finite()));
                }
            }
        }
    }
    let mut file = tempfile::Builder::new()
        .prefix("jamflow-fuzz-")
        .suffix(".dump")
        .tempfile()
        .expect("a temporary file for the dump");
    std::io::Write::write_all(&mut file, data).expect("write the temporary dump");
    let path = file.path().to_path_buf();
    // Untimed frames need a time step, timed ones are checked against it: the
    // MD options with `dt` go past that for both.
    let mut given_dt = Options::new(Mode::Md);
    given_dt.dt = Some(0.05);
    // A given rate must agree with the tilts: the one the run with `dt` inferred
    // (so that path goes on past the check), else 10⁻³ (frames without shear).
    let inferred = analyze(std::slice::from_ref(&path), &given_dt, None, &mut |_| {})
        .ok()
        .and_then(|a| a.summary["rate"].as_f64());
    let mut given_rate = given_dt.clone();
    given_rate.rate = Some(inferred.unwrap_or(1e-3));
    let mut lf = given_dt.clone();
    lf.lf = true;
    for opts in [
        Options::new(Mode::Md),
        given_dt,
        given_rate,
        lf,
        Options::new(Mode::Qs),
    ] {
        match analyze(std::slice::from_ref(&path), &opts, None, &mut |_| {}) {
            Err(e) => {
                // The options are valid: every refusal is about the input, so
                // it names the file; one about a place in it (a parse error:
                // the reader's, or a frame's) names the line too. A refusal of
                // the trajectory as a whole (too few frames) has no line.
                let msg = e.to_string();
                let file = path.to_string_lossy();
                assert!(msg.contains(&*file), "{msg}");
                if matches!(e, Error::Parse { .. }) {
                    assert!(names_line(&msg, &file).is_some(), "{msg}");
                }
            }
            Ok(a) => {
                serde_json::to_string(&a.summary).expect("the summary serialises");
                for (x, _, density) in a.histogram().rows() {
                    assert!(x.is_finite() && density.is_finite() && density >= 0.0);
                }
            }
        }
    }
}
