//! Exact identities of the statics (DESIGN §3), checked on random overlapping and
//! quenched bidisperse configurations:
//!
//! - `F = −∇E` by central finite differences, per coordinate, through the
//!   all-images brute force and through a Verlet list;
//! - `Σ_i F_i = 0`;
//! - the virial as a strain derivative, `∂E/∂γ = −W_xy` under an affine shear of
//!   particles and box together (including a step across the tilt flip), and the
//!   dilation identity `∂E/∂(ln A) = −(W_xx + W_yy)/2`;
//! - invariance of energy, forces and virial under `γ → γ ± 1, γ ± 7`;
//! - cell and Verlet lists find exactly the brute-force pair set at many tilts
//!   (±½ exactly, huge and negative strains);
//! - a Verlet list kept by `update` stays exact along a sheared random walk that
//!   crosses a flip, and rebuilds at the flip.
//!
//! Every finite-difference tolerance comes from [`FdBudget`]: an explicit bound on
//! the truncation error (from the third derivative of the pair energy), the error
//! of a difference that straddles a contact (where `E` is only C¹), and the
//! floating-point round-off of the two energy sums. A real error (a missing image,
//! a wrong factor, a sign) is of the order of the force or stress itself, many
//! orders of magnitude above these budgets.

use jamflow::geometry::{ShearBox, Vec2};
use jamflow::minimize::Fire;
use jamflow::neighbors::{CellList, Method, NeighborList};
use jamflow::potential::{evaluate, for_each_image_pair, Evaluation, Harmonic, Pairs};
use jamflow::quench::quench;
use jamflow::System;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const EPS: f64 = f64::EPSILON;

fn brute(sys: &System) -> Evaluation {
    evaluate(sys, Pairs::AllImages, Harmonic::default(), false)
}

/// Random (unquenched) bidisperse configuration: at φ = 0.85 a few hundred
/// overlapping pairs, some of them deep.
fn random_system(n: usize, phi: f64, seed: u64, strain: f64) -> System {
    let mut sys = System::bidisperse(n, phi, seed).unwrap();
    sys.shear_affinely(strain);
    sys
}

/// All (pair, image) separations within `σ_ij + extra`, from the brute-force oracle.
fn image_pairs(sys: &System, extra: f64) -> Vec<(usize, usize, Vec2, f64)> {
    let mut v = Vec::new();
    for_each_image_pair(sys, extra, |i, j, d| {
        v.push((i, j, d, sys.radius[i] + sys.radius[j]))
    });
    v
}

/// Error budget of a central difference `(E(+h) − E(−h)) / 2h` of the total
/// energy along a path `d_ij(s)` of every pair separation.
///
/// - Truncation: `h²/6 · max|E'''|`. For one pair `E = 1 − 2r/σ + r²/σ²`; the
///   quadratic part is differentiated exactly, so only `−2r/σ` contributes, and
///   `|∂³r/∂x³| = 3|x|y²/r⁵ ≤ (2/√3)/r²` (maximum of `cos θ sin²θ` is `2/(3√3)`).
/// - Contact: a pair whose distance crosses `σ` inside the stencil is only C¹
///   there (`E''` jumps by at most `2/σ²` per unit path length²); a central
///   difference of a C¹ function with `|f''| ≤ M` is off by at most `h·M/2`.
/// - Round-off: each energy sum of `K` terms is off by at most `K·ε·Σ|E_ij|`
///   (standard summation bound), and each perturbed coordinate by one ulp of the
///   box side, which moves the energy by `|f|·ulp`; divided by `2h`.
///
/// The budget is multiplied by a safety factor 4 in [`FdBudget::tolerance`].
struct FdBudget {
    truncation: f64,
    contact: f64,
    roundoff: f64,
}

impl FdBudget {
    fn tolerance(&self) -> f64 {
        4.0 * (self.truncation + self.contact + self.roundoff)
    }
}

/// Budget for moving coordinate `axis` of particle `i` by `±h`.
fn coordinate_budget(sys: &System, ev: &Evaluation, i: usize, h: f64) -> FdBudget {
    let mut b = FdBudget {
        truncation: 0.0,
        contact: 0.0,
        roundoff: 0.0,
    };
    let pairs = image_pairs(sys, 2.0 * h);
    let k = pairs.len() as f64 + 1.0;
    let ulp = EPS * sys.cell.side();
    for &(a, c, d, sigma) in &pairs {
        if a != i && c != i {
            continue;
        }
        let r = d.norm();
        let rmin = (r - h).max(1e-300);
        if r - h < sigma {
            // third derivative of −2r/σ along one coordinate
            b.truncation += h * h / 6.0 * (2.0 / sigma) * (2.0 / 3f64.sqrt()) / (rmin * rmin);
        }
        if (r - sigma).abs() <= h {
            b.contact += h * (2.0 / (sigma * sigma)) / 2.0;
        }
    }
    let max_f = ev.forces.iter().map(|f| f.norm()).fold(0.0, f64::max);
    b.roundoff = (2.0 * k * EPS * ev.energy.abs() + 2.0 * max_f * ulp) / (2.0 * h);
    b
}

/// Budget for an affine strain step `±h` (`δd = h d_y x̂`) or a dilation step
/// `δ ln A = ±h` (`δd = (h/2) d`): every pair moves by at most `h·r` along the path.
fn strain_budget(sys: &System, ev: &Evaluation, h: f64, dilation: bool) -> FdBudget {
    let mut b = FdBudget {
        truncation: 0.0,
        contact: 0.0,
        roundoff: 0.0,
    };
    let pairs = image_pairs(sys, 2.0 * h * 3.0);
    let k = pairs.len() as f64 + 1.0;
    let mut sum_f = 0.0;
    for &(_, _, d, sigma) in &pairs {
        let r = d.norm();
        if r * (1.0 - h) < sigma {
            b.truncation += if dilation {
                // E(u) = 1 − 2r e^u/σ + r² e^{2u}/σ², u = ln A / 2:
                // |d³E/d(ln A)³| = |−2r e^u/σ + 8r² e^{2u}/σ²| / 8 ≤ (2 + 8)/8 (·1.01 margin)
                h * h / 6.0 * (10.0 / 8.0) * 1.01
            } else {
                // d_x → d_x + s d_y: |d_y|³ · (2/σ) · (2/√3)/r² ≤ (2/σ)(2/√3) r (·1.01 margin)
                h * h / 6.0 * (2.0 / sigma) * (2.0 / 3f64.sqrt()) * r * 1.01
            };
            sum_f += 2.0 / sigma * (1.0 - r / sigma).max(0.0);
        }
        if (r - sigma).abs() <= 2.0 * h * r {
            // a pair crossing contact: E'' along the path ≤ (2/σ²)|δd/δs|² with
            // |δd/δs| ≤ r (shear: |d_y|; dilation: r/2), and r ≈ σ here
            b.contact += h * (2.0 * (r / sigma).powi(2) * 1.01) / 2.0;
        }
    }
    // every coordinate rounds to one ulp of the side (plus the wrap), both signs
    let ulp = 2.0 * EPS * sys.cell.side();
    b.roundoff = (2.0 * k * EPS * ev.energy.abs() + 2.0 * sum_f * ulp) / (2.0 * h);
    b
}

/// Central-difference gradient check of coordinate `(i, axis)` with the pair set
/// given by `eval`; returns (error, tolerance). Coordinates are changed in place
/// without re-wrapping (a wrap would add an ulp-sized jump), and the actual step
/// `(x + h) − (x − h)` (exact by Sterbenz) is used instead of `2h`.
fn fd_force(
    sys: &System,
    i: usize,
    axis: usize,
    h: f64,
    eval: &dyn Fn(&System) -> Evaluation,
) -> (f64, f64) {
    let ev = eval(sys);
    let x0 = sys.pos[i][axis];
    let mut plus = sys.clone();
    plus.pos[i][axis] = x0 + h;
    let mut minus = sys.clone();
    minus.pos[i][axis] = x0 - h;
    let step = plus.pos[i][axis] - minus.pos[i][axis];
    let fd = -(eval(&plus).energy - eval(&minus).energy) / step;
    let err = (fd - ev.forces[i][axis]).abs();
    (err, coordinate_budget(sys, &ev, i, h).tolerance())
}

#[test]
fn force_is_minus_gradient_brute_force() {
    let h = 1e-5;
    let mut worst: f64 = 0.0;
    let mut worst_tol: f64 = 0.0;
    for (seed, strain) in [(1u64, 0.0), (2, 0.37), (3, -0.5), (4, 12.21)] {
        let sys = random_system(64, 0.85, seed, strain);
        let ev = brute(&sys);
        assert!(
            ev.contacts > 50,
            "a useful test needs many overlaps (got {})",
            ev.contacts
        );
        for i in 0..sys.len() {
            for axis in 0..2 {
                let (err, tol) = fd_force(&sys, i, axis, h, &brute);
                assert!(
                    err <= tol,
                    "seed {seed}, strain {strain}: F[{i}][{axis}] = {} vs −∂E/∂x: error {err:e} > tolerance {tol:e}",
                    ev.forces[i][axis]
                );
                worst = worst.max(err / tol);
                worst_tol = worst_tol.max(tol);
            }
        }
    }
    eprintln!("F = −∇E (all images): worst error/tolerance = {worst:.3e}, largest tolerance {worst_tol:.1e}");
}

#[test]
fn force_is_minus_gradient_with_verlet_list() {
    // The list is built once with skin 0.3 ≫ h; moving one particle by h keeps
    // it valid, so the same pair set serves both energies of the difference.
    let h = 1e-5;
    let mut worst: f64 = 0.0;
    for (seed, strain) in [(5u64, 0.0), (6, 0.5), (7, -3.2)] {
        let sys = random_system(256, 0.85, seed, strain);
        let list = NeighborList::new(&sys, Method::Verlet { skin: 0.3 }).unwrap();
        assert!(!list.is_brute_force());
        let with_list = |s: &System| evaluate(s, list.pairs(), Harmonic::default(), false);
        let ev = with_list(&sys);
        let reference = brute(&sys);
        let scale = reference
            .forces
            .iter()
            .map(|f| f.norm())
            .fold(0.0, f64::max);
        for i in 0..sys.len() {
            assert!((ev.forces[i] - reference.forces[i]).norm() <= 1e-12 * scale);
        }
        // every fourth particle keeps the test fast; all particles are covered by
        // the brute-force test above
        for i in (0..sys.len()).step_by(4) {
            for axis in 0..2 {
                let (err, tol) = fd_force(&sys, i, axis, h, &with_list);
                assert!(
                    err <= tol,
                    "seed {seed}: particle {i} axis {axis}: error {err:e} > {tol:e}"
                );
                worst = worst.max(err / tol);
            }
        }
    }
    eprintln!("F = −∇E (Verlet list): worst error/tolerance = {worst:.3e}");
}

#[test]
fn total_force_vanishes() {
    // Each pair adds +f to i and −f to j, so ΣF is a sum of exactly cancelling
    // terms up to the rounding of the per-particle accumulations: |ΣF| ≤
    // N·ε·Σ|F_i| ≈ 1e-13 max|F| here; 1e-12 relative to max|F| is the bound asked for.
    for (seed, strain, n) in [
        (11u64, 0.0, 64),
        (12, 0.5, 256),
        (13, -7.3, 1024),
        (14, 1e6 + 0.3, 256),
    ] {
        let sys = random_system(n, 0.85, seed, strain);
        let ev = brute(&sys);
        let max_f = ev.forces.iter().map(|f| f.norm()).fold(0.0, f64::max);
        let total: Vec2 = ev.forces.iter().sum();
        assert!(max_f > 0.0);
        assert!(
            total.norm() <= 1e-12 * max_f,
            "N {n}, seed {seed}: |ΣF| = {:e}, max|F| = {max_f:e}",
            total.norm()
        );
        if n >= 256 {
            let list = NeighborList::new(&sys, Method::Cells).unwrap();
            let ev = evaluate(&sys, list.pairs(), Harmonic::default(), false);
            let total: Vec2 = ev.forces.iter().sum();
            assert!(total.norm() <= 1e-12 * max_f);
        }
    }
}

/// `∂E/∂γ` by central differences of `System::shear_affinely`, with its budget.
fn shear_derivative(sys: &System, h: f64) -> (f64, f64) {
    let mut plus = sys.clone();
    plus.shear_affinely(h);
    let mut minus = sys.clone();
    minus.shear_affinely(-h);
    let step = plus.cell.strain() - minus.cell.strain();
    let fd = (brute(&plus).energy - brute(&minus).energy) / step;
    (fd, strain_budget(sys, &brute(sys), h, false).tolerance())
}

/// `∂E/∂(ln A)` by central differences of a uniform dilation (positions and side
/// scaled by `e^{±h/2}`, strain kept), with its budget.
fn dilation_derivative(sys: &System, h: f64) -> (f64, f64) {
    let scaled = |s: f64| {
        let cell = ShearBox::new(sys.cell.side() * s, sys.cell.strain()).unwrap();
        let pos = sys.pos.iter().map(|r| r * s).collect();
        System::new(
            cell,
            pos,
            sys.vel.clone(),
            sys.radius.clone(),
            sys.kind.clone(),
        )
        .unwrap()
    };
    let plus = scaled((0.5 * h).exp());
    let minus = scaled((-0.5 * h).exp());
    let step = plus.cell.area().ln() - minus.cell.area().ln();
    let fd = (brute(&plus).energy - brute(&minus).energy) / step;
    (fd, strain_budget(sys, &brute(sys), h, true).tolerance())
}

fn check_stress_identities(sys: &System, label: &str) -> (f64, f64) {
    // h = 1e-5 balances the two main terms of the budget: truncation ∝ h²
    // (≈ 1e-8 here) and round-off ∝ 1/h (≈ 2e-7 for E ≈ 30).
    let h = 1e-5;
    let ev = brute(sys);
    let w = ev.virial;
    assert!(
        (w[(0, 1)] - w[(1, 0)]).abs() <= 1e-12 * w.norm(),
        "{label}: virial of central forces is symmetric"
    );
    let (de_dgamma, tol) = shear_derivative(sys, h);
    let err_shear = (de_dgamma + w[(0, 1)]).abs();
    assert!(
        err_shear <= tol,
        "{label}: ∂E/∂γ = {de_dgamma:e} but −W_xy = {:e} (error {err_shear:e} > tolerance {tol:e})",
        -w[(0, 1)]
    );
    let (de_dlna, tol_d) = dilation_derivative(sys, h);
    let expected = -(w[(0, 0)] + w[(1, 1)]) / 2.0;
    let err_dil = (de_dlna - expected).abs();
    assert!(
        err_dil <= tol_d,
        "{label}: ∂E/∂lnA = {de_dlna:e} but −tr W/2 = {expected:e} (error {err_dil:e} > tolerance {tol_d:e})"
    );
    eprintln!(
        "{label}: ∂E/∂γ tolerance {tol:.1e} (|W_xy| = {:.2e}), ∂E/∂lnA tolerance {tol_d:.1e} (|tr W|/2 = {:.2e})",
        w[(0, 1)].abs(),
        expected.abs()
    );
    (err_shear / tol, err_dil / tol_d)
}

#[test]
fn virial_is_strain_derivative_random_configurations() {
    let mut worst: (f64, f64) = (0.0, 0.0);
    // 0.5 − 1e-7 and 0.5: the ± steps cross the tilt flip (t jumps by −L).
    for (seed, strain) in [
        (21u64, 0.0),
        (22, 0.3),
        (23, 0.5 - 1e-7),
        (24, 0.5),
        (25, -0.5),
        (26, -4.75),
    ] {
        let sys = random_system(128, 0.85, seed, strain);
        let ev = brute(&sys);
        assert!(
            ev.virial[(0, 1)].abs() > 1e-3,
            "need a non-trivial shear virial"
        );
        let (a, b) = check_stress_identities(&sys, &format!("seed {seed}, strain {strain}"));
        worst = (worst.0.max(a), worst.1.max(b));
    }
    eprintln!(
        "stress identities (random): worst error/tolerance shear {:.3e}, dilation {:.3e}",
        worst.0, worst.1
    );
}

#[test]
fn virial_is_strain_derivative_quenched_jammed_configuration() {
    // Above jamming (φ = 0.9) the quenched state is force-balanced with a finite
    // pressure and shear stress; the identities must hold there too.
    let mut sys = System::bidisperse(64, 0.9, 31).unwrap();
    sys.shear_affinely(0.2);
    let fire = Fire {
        ftol: 1e-10,
        ..Fire::default()
    };
    quench(&mut sys, &fire).unwrap();
    let ev = brute(&sys);
    assert!(
        ev.contacts > 64,
        "jammed state has Z > 2 (got {} contacts)",
        ev.contacts
    );
    let (a, b) = check_stress_identities(&sys, "quenched φ = 0.9");
    eprintln!("stress identities (quenched): error/tolerance shear {a:.3e}, dilation {b:.3e}");
}

/// Energy, forces and virial agree to `1e-12` relative (or bitwise when `exact`).
fn assert_same_physics(a: &Evaluation, b: &Evaluation, exact: bool, label: &str) {
    if exact {
        assert_eq!(a, b, "{label}: expected bitwise-identical evaluations");
        return;
    }
    let max_f = a.forces.iter().map(|f| f.norm()).fold(0.0, f64::max);
    assert_eq!(a.contacts, b.contacts, "{label}: contacts");
    assert!(
        (a.energy - b.energy).abs() <= 1e-12 * a.energy.abs(),
        "{label}: energy {} vs {}",
        a.energy,
        b.energy
    );
    for (fa, fb) in a.forces.iter().zip(&b.forces) {
        assert!(
            (fa - fb).norm() <= 1e-12 * max_f,
            "{label}: force {fa:?} vs {fb:?}"
        );
    }
    assert!(
        (a.virial - b.virial).norm() <= 1e-12 * a.virial.norm(),
        "{label}: virial"
    );
}

#[test]
fn strain_shifted_by_integers_gives_identical_physics() {
    // Same particle positions, box strain γ versus γ + k: the folded tilt is the
    // same number up to the rounding of γ + k (exact for dyadic γ, then the
    // evaluation must be bitwise identical; otherwise within 1e-12 relative, the
    // rounding of γ + k being ≤ 8 ulp of 8, i.e. 1e-14 L in the tilt).
    let mut bitwise = 0;
    for (seed, strain) in [
        (41u64, 0.3),
        (42, -0.2),
        (43, 0.5),
        (44, -0.5),
        (45, 0.25),
        (46, 0.4999),
        (47, -0.375),
    ] {
        let sys = random_system(128, 0.85, seed, 0.0);
        let at = |g: f64| {
            let mut s = sys.clone();
            s.cell = ShearBox::new(sys.cell.side(), g).unwrap();
            s
        };
        let base = at(strain);
        let ev0 = brute(&base);
        let cells0 = NeighborList::new(&base, Method::Cells).unwrap();
        let evc0 = evaluate(&base, cells0.pairs(), Harmonic::default(), false);
        for k in [1.0, -1.0, 7.0, -7.0] {
            let other = at(strain + k);
            let exact = other.cell.tilt() == base.cell.tilt();
            bitwise += exact as usize;
            let label = format!("strain {strain} vs {}", strain + k);
            assert_same_physics(&ev0, &brute(&other), exact, &label);
            let cells = NeighborList::new(&other, Method::Cells).unwrap();
            assert_same_physics(
                &evc0,
                &evaluate(&other, cells.pairs(), Harmonic::default(), false),
                exact,
                &label,
            );
        }
    }
    assert!(
        bitwise >= 16,
        "dyadic strains fold exactly (got {bitwise} bitwise cases)"
    );
}

fn sorted_brute_pairs(sys: &System, skin: f64) -> Vec<[u32; 2]> {
    let mut v = Vec::new();
    for_each_image_pair(sys, skin, |i, j, _| {
        assert_ne!(
            i, j,
            "no self-image within reach in a box that allows cells"
        );
        v.push([i as u32, j as u32]);
    });
    v.sort();
    let len = v.len();
    v.dedup();
    assert_eq!(v.len(), len, "at most one image per pair within reach");
    v
}

fn list_pairs(list: &NeighborList) -> Vec<[u32; 2]> {
    match list.pairs() {
        Pairs::MinImage(p) => {
            let mut v = p.to_vec();
            v.sort();
            v
        }
        Pairs::AllImages => panic!("expected a real list, not the brute-force fallback"),
    }
}

#[test]
fn cell_and_verlet_lists_equal_brute_force_at_many_tilts() {
    let mut strains = vec![
        0.0,
        0.5,
        -0.5,
        0.5 - 1e-16,
        -0.5 + 1e-16,
        0.5 + 1e-16,
        0.25,
        -0.25,
        0.4999999,
        1e6 + 0.3,
        -1e6 - 0.3,
        1e9 + 0.5,
        -1e9 + 0.5,
        -3.75,
        17.5,
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    strains.extend((0..25).map(|_| rng.random_range(-20.0..20.0)));
    let mut checked = 0;
    for (k, &strain) in strains.iter().enumerate() {
        for phi in [0.85, 0.5] {
            // both ways of reaching the strain: moving particles affinely, and
            // only setting the box strain
            let affine = random_system(300, phi, 100 + k as u64, strain);
            let mut set = random_system(300, phi, 200 + k as u64, 0.0);
            set.cell = ShearBox::new(set.cell.side(), strain).unwrap();
            for sys in [affine, set] {
                let reference = brute(&sys);
                for skin in [0.0, 0.3, 1.0] {
                    let want = sorted_brute_pairs(&sys, skin);
                    let cells = CellList::build(&sys, 2.0 * sys.max_radius() + skin).unwrap();
                    let mut got = Vec::new();
                    cells.pairs_into(&sys, skin, &mut got);
                    got.sort();
                    assert_eq!(got, want, "CellList, strain {strain}, φ {phi}, skin {skin}");
                    let method = if skin == 0.0 {
                        Method::Cells
                    } else {
                        Method::Verlet { skin }
                    };
                    let list = NeighborList::new(&sys, method).unwrap();
                    assert_eq!(
                        list_pairs(&list),
                        want,
                        "{method:?}, strain {strain}, φ {phi}"
                    );
                    let ev = evaluate(&sys, list.pairs(), Harmonic::default(), false);
                    assert_same_physics(
                        &reference,
                        &ev,
                        false,
                        &format!("{method:?} strain {strain}"),
                    );
                    checked += 1;
                }
            }
        }
    }
    assert_eq!(checked, strains.len() * 2 * 2 * 3);
}

/// Sheared random walk: each step moves every particle by a small random
/// displacement, adds a strain increment (box only, or affinely), wraps, and
/// updates the list; the list's evaluation must equal the brute force.
fn sheared_random_walk(affine: bool) {
    let mut sys = random_system(256, 0.85, 77, 0.42);
    let skin = 0.3;
    let mut list = NeighborList::new(&sys, Method::Verlet { skin }).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(78);
    let steps = 400;
    let dgamma = 4e-4; // total 0.16: from 0.42 across the flip at 0.5
    let mut flips_seen = 0;
    let mut rebuilds = 0;
    for step in 0..steps {
        for r in &mut sys.pos {
            r.x += rng.random_range(-0.004..0.004);
            r.y += rng.random_range(-0.004..0.004);
        }
        let flips_before = sys.cell.flips();
        if affine {
            sys.shear_affinely(dgamma);
        } else {
            sys.cell.shear_by(dgamma);
            sys.wrap_all(0.0);
        }
        let rebuilt = list.update(&sys).unwrap();
        rebuilds += rebuilt as usize;
        if sys.cell.flips() != flips_before {
            flips_seen += 1;
            assert!(rebuilt, "step {step}: the list must rebuild at a flip");
        }
        let reference = brute(&sys);
        let ev = evaluate(&sys, list.pairs(), Harmonic::default(), false);
        assert_same_physics(
            &reference,
            &ev,
            false,
            &format!("step {step}, strain {}", sys.cell.strain()),
        );
    }
    assert_eq!(flips_seen, 1, "the walk crosses exactly one flip");
    assert!(
        rebuilds > 1 && rebuilds < steps / 2,
        "the list is both rebuilt and reused (rebuilds: {rebuilds})"
    );
    eprintln!("sheared random walk (affine = {affine}): {steps} steps, {rebuilds} rebuilds");
}

#[test]
fn verlet_list_stays_exact_along_sheared_random_walk_box_only() {
    sheared_random_walk(false);
}

#[test]
fn verlet_list_stays_exact_along_sheared_random_walk_affine() {
    sheared_random_walk(true);
}
