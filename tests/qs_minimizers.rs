//! Minimisers (issue "quasistatic shear", part 1): CG and FIRE 2.0 on the disk
//! energy below and above jamming, and CG on strictly convex quadratics.
//!
//! - Below jamming (φ = 0.80) both reach `E = 0` *exactly* from the same random
//!   start with the force tolerance switched off (`ftol = 0`), so only the
//!   zero-energy criterion (or a limit) can stop them; the all-images oracle agrees.
//! - Above jamming (φ = 0.86, 0.90) both reach force balance `‖F‖₂ < 10⁻¹¹` (on the
//!   all-images oracle too) at a positive energy; they may find different minima,
//!   so each is checked to be one (a 10⁻⁷ kick relaxes back to the same energy).
//! - CG minimises `E = c + ½(x − x*)ᵀA(x − x*)`, `A` SPD with condition number 4
//!   (n = 2 … 40), in ≤ n iterations to machine precision (`‖F‖₂ < 10⁻¹²`,
//!   `|x − x*| < 10⁻¹¹`) with the Newton step (the objective supplies `hᵀAh`), and
//!   in ≤ 2n to `‖F‖₂ < 10⁻⁹` with the pure secant search (no curvature,
//!   `grad_tol = 10⁻⁶`; its slopes carry the rounding of `E(x)` near the minimum).
//! - A transiently jammed QS step at N = 1024 (tests/data/qs_transient_jam.data),
//!   whose energy decreases fall below the rounding of `E`, reaches the force
//!   tolerance (it ended on `line_search_failed` before the line search's
//!   rounding-aware slack).

use jamflow::minimize::{
    Cg, Criteria, DiskObjective, Fire, ForceNorm, LineSearch, Objective, Stop,
};
use jamflow::neighbors::{Method, NeighborList};
use jamflow::potential::{evaluate, Harmonic};
use jamflow::system::System;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn list(sys: &System) -> NeighborList {
    NeighborList::new(sys, Method::Auto { skin: 0.3 }).unwrap()
}

fn cg(ftol: f64) -> Cg {
    let mut c = Cg::default();
    c.criteria.ftol = ftol;
    c
}

fn fire(ftol: f64) -> Fire {
    Fire {
        ftol,
        force_norm: ForceNorm::Two,
        max_evaluations: 2_000_000,
        max_iterations: 2_000_000,
        ..Fire::default()
    }
}

/// Exact energy and force 2-norm of `sys` by the all-images oracle.
fn oracle(sys: &System) -> (f64, f64) {
    let ev = evaluate(
        sys,
        jamflow::potential::Pairs::AllImages,
        Harmonic::default(),
        false,
    );
    let f2: f64 = ev.forces.iter().map(|f| f.norm_squared()).sum();
    (ev.energy, f2.sqrt())
}

#[test]
fn cg_and_fire_reach_zero_energy_below_jamming() {
    // The QS objective: the disk energy with radii inflated by 1 + 1e−9 while
    // searching; the run stops when the TRUE energy is exactly zero. No force
    // tolerance, so nothing but E = 0 (or a limit) can stop them.
    for (n, seed) in [(64usize, 11u64), (256, 12)] {
        let start = System::bidisperse(n, 0.80, seed).unwrap();
        let mut results = Vec::new();
        for name in ["CG", "FIRE"] {
            let mut s = start.clone();
            let mut x = DiskObjective::flatten(&s);
            let out = {
                let mut obj = DiskObjective::new(&mut s, Harmonic::default(), 0.3)
                    .unwrap()
                    .with_margin(1e-9)
                    .unwrap();
                match name {
                    "CG" => cg(0.0).minimize_objective(&mut obj, &mut x),
                    _ => fire(0.0).minimize_objective(&mut obj, &mut x),
                }
                .unwrap()
            };
            DiskObjective::unflatten(&x, &mut s);
            s.wrap_all(0.0);
            eprintln!("N = {n}: {name} {out:?}");
            assert_eq!(out.stop, Stop::ZeroEnergy, "{name}, N = {n}: {out:?}");
            assert_eq!(out.energy, 0.0);
            assert_eq!(
                oracle(&s),
                (0.0, 0.0),
                "{name}: all-images oracle on the wrapped state"
            );
            results.push(out);
        }
    }
    // FIRE through the particle-wise API (true energy, no margin) can also end on
    // E = 0 exactly: its inertia carries it into the overlap-free region.
    let mut s = System::bidisperse(64, 0.80, 11).unwrap();
    let mut l = list(&s);
    let out = fire(0.0)
        .minimize(&mut s, &mut l, Harmonic::default())
        .unwrap();
    assert_eq!(out.stop, Stop::ZeroEnergy, "{out:?}");
    assert_eq!(oracle(&s), (0.0, 0.0));
}

#[test]
fn cg_and_fire_reach_force_balance_above_jamming() {
    for (phi, seed) in [(0.86, 21u64), (0.90, 22)] {
        let start = System::bidisperse(128, phi, seed).unwrap();
        for name in ["CG", "FIRE"] {
            let mut s = start.clone();
            let mut l = list(&s);
            let o = match name {
                "CG" => cg(1e-11).minimize(&mut s, &mut l, Harmonic::default()),
                _ => fire(1e-11).minimize(&mut s, &mut l, Harmonic::default()),
            }
            .unwrap();
            eprintln!("φ = {phi}: {name} {o:?}");
            assert_eq!(o.stop, Stop::ForceTolerance, "{name} φ = {phi}: {o:?}");
            let (e, f) = oracle(&s);
            assert!(e > 1e-6, "{name} φ = {phi}: jammed state has E = {e}");
            assert!(f < 1e-11, "{name} φ = {phi}: oracle ‖F‖₂ = {f}");
            // A minimum: a small kick relaxes back to an energy that is not lower
            // than the minimum by more than rounding-level amounts.
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let mut k = s.clone();
            for r in &mut k.pos {
                r.x += 1e-7 * (rng.random::<f64>() - 0.5);
                r.y += 1e-7 * (rng.random::<f64>() - 0.5);
            }
            let mut lk = list(&k);
            let o2 = cg(1e-11)
                .minimize(&mut k, &mut lk, Harmonic::default())
                .unwrap();
            assert!(o2.stop.converged());
            assert!(
                (o2.energy - e).abs() <= 1e-9 * e,
                "{name}: {e} → {}",
                o2.energy
            );
        }
    }
}

/// `E = c + ½ (x − x*)ᵀ A (x − x*)`, `A` symmetric positive definite.
struct Quadratic {
    a: Vec<Vec<f64>>,
    xs: Vec<f64>,
    c: f64,
    newton: bool,
}

impl Quadratic {
    /// `A = Qᵀ diag(λ) Q`, `Q` a random orthogonal matrix (Gram–Schmidt),
    /// eigenvalues `λ` spread over `[1, 4]` (condition number 4).
    fn new(n: usize, seed: u64, newton: bool) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut q: Vec<Vec<f64>> = Vec::new();
        while q.len() < n {
            let mut v: Vec<f64> = (0..n).map(|_| rng.random::<f64>() - 0.5).collect();
            for u in &q {
                let p: f64 = u.iter().zip(&v).map(|(a, b)| a * b).sum();
                v.iter_mut().zip(u).for_each(|(a, b)| *a -= p * b);
            }
            let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
            if norm > 1e-3 {
                q.push(v.into_iter().map(|a| a / norm).collect());
            }
        }
        let lam: Vec<f64> = (0..n)
            .map(|k| 1.0 + 3.0 * k as f64 / (n.max(2) - 1) as f64)
            .collect();
        let mut a = vec![vec![0.0; n]; n];
        for i in 0..n {
            for j in 0..n {
                a[i][j] = (0..n).map(|k| q[k][i] * lam[k] * q[k][j]).sum();
            }
        }
        let xs = (0..n).map(|_| 4.0 * rng.random::<f64>() - 2.0).collect();
        Self {
            a,
            xs,
            c: 3.0,
            newton,
        }
    }
    fn apply(&self, v: &[f64], out: &mut [f64]) {
        for (o, row) in out.iter_mut().zip(&self.a) {
            *o = row.iter().zip(v).map(|(a, b)| a * b).sum();
        }
    }
}

impl Objective for Quadratic {
    fn evaluate(&mut self, x: &[f64], f: &mut [f64]) -> f64 {
        let d: Vec<f64> = x.iter().zip(&self.xs).map(|(a, b)| a - b).collect();
        self.apply(&d, f);
        let e = 0.5 * d.iter().zip(f.iter()).map(|(a, b)| a * b).sum::<f64>();
        f.iter_mut().for_each(|v| *v = -*v);
        self.c + e
    }
    fn curvature(&mut self, h: &[f64]) -> Option<f64> {
        if !self.newton {
            return None;
        }
        let mut ah = vec![0.0; h.len()];
        self.apply(h, &mut ah);
        Some(h.iter().zip(&ah).map(|(a, b)| a * b).sum())
    }
}

#[test]
fn cg_minimises_a_convex_quadratic_in_at_most_n_iterations() {
    for n in [2usize, 5, 10, 20, 40] {
        for newton in [true, false] {
            let mut q = Quadratic::new(n, 100 + n as u64, newton);
            let xs = q.xs.clone();
            let mut cg = Cg {
                criteria: Criteria {
                    zero_energy: false,
                    ftol: if newton { 1e-12 } else { 1e-9 },
                    ..Cg::default().criteria
                },
                line: LineSearch {
                    dmax: 100.0,
                    // The Newton step is exact on a quadratic; the secant needs a
                    // tight tolerance to be near-exact.
                    grad_tol: if newton { 0.1 } else { 1e-6 },
                    ..LineSearch::default()
                },
            };
            // Exact line searches: finite termination in n iterations. The secant
            // search is exact only to its tolerance: allow 2n.
            let limit = if newton { n } else { 2 * n } as u64;
            cg.criteria.max_iterations = limit;
            let mut x = vec![0.0; n];
            let out = cg.minimize_objective(&mut q, &mut x).unwrap();
            let err = x
                .iter()
                .zip(&xs)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            eprintln!("n = {n}, newton = {newton}: {out:?}, max |x − x*| = {err:e}");
            assert_eq!(out.stop, Stop::ForceTolerance, "n = {n}: {out:?}");
            assert!(out.iterations <= limit);
            assert!(
                err < if newton { 1e-11 } else { 1e-8 },
                "n = {n}: |x − x*| = {err}"
            );
            assert!((out.energy - 3.0).abs() < 1e-14 * 3.0, "E = {}", out.energy);
        }
    }
}

#[test]
fn closures_are_objectives_and_limits_are_reported() {
    // Rosenbrock as a closure: CG converges; with a tiny evaluation budget it
    // stops on MaxEvaluations, which is not "converged".
    let mut rosen = |x: &[f64], f: &mut [f64]| {
        let (a, b) = (x[0], x[1]);
        f[0] = -(-2.0 * (1.0 - a) - 400.0 * a * (b - a * a));
        f[1] = -(200.0 * (b - a * a));
        (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2)
    };
    let mut c = Cg::default();
    c.criteria.ftol = 1e-10;
    c.line.dmax = 1.0;
    let mut x = vec![-1.2, 1.0];
    let out = c.minimize_objective(&mut rosen, &mut x).unwrap();
    assert!(out.stop.converged(), "{out:?}");
    assert!(
        (x[0] - 1.0).abs() < 1e-8 && (x[1] - 1.0).abs() < 1e-8,
        "{x:?}"
    );
    c.criteria.max_evaluations = 5;
    let mut x = vec![-1.2, 1.0];
    let out = c.minimize_objective(&mut rosen, &mut x).unwrap();
    assert_eq!(out.stop, Stop::MaxEvaluations, "{out:?}");
    assert!(!out.stop.converged());
    c.criteria.max_evaluations = 1_000_000;
    c.criteria.max_iterations = 3;
    let mut x = vec![-1.2, 1.0];
    assert_eq!(
        c.minimize_objective(&mut rosen, &mut x).unwrap().stop,
        Stop::MaxIterations
    );
}

#[test]
fn energy_tolerance_follows_lammps_rule() {
    // A slowly converging quartic: with etol the run ends on EnergyTolerance with
    // |ΔE| < etol·½(|E| + |E_prev| + 1e−8).
    let mut quartic = |x: &[f64], f: &mut [f64]| {
        let mut e = 0.0;
        for (k, (xk, fk)) in x.iter().zip(f.iter_mut()).enumerate() {
            let w = 1.0 + k as f64;
            e += w * xk.powi(4);
            *fk = -4.0 * w * xk.powi(3);
        }
        e
    };
    let mut c = Cg::default();
    c.criteria.ftol = 0.0;
    c.criteria.etol = 1e-6;
    let mut x = vec![1.0, -0.5, 0.25];
    let out = c.minimize_objective(&mut quartic, &mut x).unwrap();
    assert_eq!(out.stop, Stop::EnergyTolerance, "{out:?}");
    assert!(out.stop.converged());
}

/// Reads `tests/data/NAME.data` and takes one QS step (default parameters)
/// from it: the state after the step and the step's result.
fn next_qs_step(name: &str) -> (System, jamflow::qs::StepResult) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(format!("{name}.data"));
    let (mut sys, _) = jamflow::io::data::read_data(&path).unwrap();
    let r = jamflow::qs::step(&mut sys, &jamflow::qs::QsParams::default(), 1).unwrap();
    (sys, r)
}

/// A transiently jammed packing from the full preset's QS run at φ = 0.835
/// (N = 1024; `tests/data/qs_transient_jam.data`, made by `jamflow qs` from the
/// state at strain 3.74765 of that run, see tests/data/README.md). Its next QS
/// step relaxes to a jammed state with `E ≈ 1.4·10⁻⁶` and `|F| → 0` along very
/// soft modes: there the exact energy decrease of a line search (≈ ½|F|²/κ,
/// ≈ 10⁻¹⁹ at |F| ≈ 10⁻⁹) is far below the rounding of `E` (≈ 10⁻¹⁷), and a
/// strict no-rise test made CG end on `line_search_failed` at |F| ≈ 2·10⁻⁹.
/// With the rounding-aware slack ([`Objective::energy_resolution`]) it reaches
/// the force tolerance.
#[test]
fn cg_converges_at_a_transiently_jammed_qs_step() {
    let (sys, r) = next_qs_step("qs_transient_jam");
    let rec = &r.record;
    assert_eq!(rec.stop, Stop::ForceTolerance, "{rec:?}");
    assert!(rec.force_norm < 1e-12, "{rec:?}");
    assert!(
        rec.energy > 1e-6 && rec.energy < rec.energy_affine,
        "{rec:?}"
    );
    // The oracle agrees to its own rounding (forces of 10⁻⁵ per contact, summed
    // with other rounding: a floor near 10⁻¹² in the 2-norm at N = 1024).
    let (e, f) = oracle(&sys);
    assert!((e - rec.energy).abs() < 1e-12 * e, "{e} vs {}", rec.energy);
    assert!(f < 1e-11, "oracle |F| {f}");
}

/// The rounding floor ([`Stop::RoundingFloor`]): above jamming with the force
/// tolerance switched off (`ftol = 0`), nothing but the floor rule or a limit can
/// stop CG or FIRE (E > 0). Both must stop on the rounding floor, far below their
/// limits, at a force no larger than `3‖δF‖` for an independently measured
/// rounding sample `δF = F(x + t) − F(x)` (a uniform translation, an exact
/// symmetry), at a force-balanced state by the all-images oracle.
#[test]
fn cg_and_fire_stop_at_the_rounding_floor() {
    for (name, n, phi, seed) in [("CG", 1024usize, 0.86, 31u64), ("FIRE", 256, 0.86, 32)] {
        let mut s = System::bidisperse(n, phi, seed).unwrap();
        let mut x = DiskObjective::flatten(&s);
        let limit = 2_000_000;
        let (out, noise) = {
            let mut obj = DiskObjective::new(&mut s, Harmonic::default(), 0.3).unwrap();
            let out = match name {
                "CG" => {
                    let mut c = cg(0.0);
                    c.criteria.max_evaluations = limit;
                    c.criteria.max_iterations = limit;
                    c.minimize_objective(&mut obj, &mut x)
                }
                _ => Fire {
                    max_evaluations: limit,
                    max_iterations: limit,
                    ..fire(0.0)
                }
                .minimize_objective(&mut obj, &mut x),
            }
            .unwrap();
            // An independent noise sample at the final point: translate by t.
            let mut f0 = vec![0.0; x.len()];
            let mut f1 = vec![0.0; x.len()];
            obj.evaluate(&x, &mut f0);
            let xt: Vec<f64> = x
                .iter()
                .enumerate()
                .map(|(k, v)| v + [0.0123, -0.0071][k % 2])
                .collect();
            obj.evaluate(&xt, &mut f1);
            let d2: f64 = f0.iter().zip(&f1).map(|(a, b)| (a - b) * (a - b)).sum();
            (out, d2.sqrt())
        };
        eprintln!("{name} N = {n}: {out:?}, noise sample ‖δF‖₂ = {noise:e}");
        assert_eq!(out.stop, Stop::RoundingFloor, "{name}: {out:?}");
        assert!(out.stop.converged());
        assert!(out.evaluations < limit / 4, "{name}: {out:?}");
        assert!(out.energy > 1e-3, "{name}: jammed, {out:?}");
        assert!(
            out.force_norm > 0.0 && out.force_norm <= 3.0 * noise,
            "{name}: ‖F‖₂ = {:e} against noise {noise:e}",
            out.force_norm
        );
        DiskObjective::unflatten(&x, &mut s);
        s.wrap_all(0.0);
        let (e, f) = oracle(&s);
        assert!((e - out.energy).abs() < 1e-12 * e, "{name}: {e} vs {out:?}");
        assert!(f < 1e-11, "{name}: oracle ‖F‖₂ = {f:e}");
    }
}

/// The hardest QS step of the full preset's job at φ = 0.835 (N = 1024,
/// `tests/data/qs_hard_step.data`, tests/data/README.md): CG stalls for
/// thousands of iterations at ‖F‖ ≈ 10⁻⁷–10⁻⁶, far above the force's rounding
/// noise (≈ 10⁻¹³), on its way to E = 0 after 250 957 iterations. The
/// rounding-floor rule samples the noise at those stalls and must let the run go
/// on (with 904c8db it takes the same 250 957 iterations as the code before the
/// rule; the bound below leaves room for rounding-level changes of the CG path,
/// and is far beyond the 8218 iterations after which a plain stall rule quit).
#[test]
fn the_rounding_floor_rule_does_not_cut_a_hard_step_short() {
    let (sys, r) = next_qs_step("qs_hard_step");
    let rec = &r.record;
    eprintln!("{rec:?}");
    assert_eq!(rec.stop, Stop::ZeroEnergy, "{rec:?}");
    assert!(rec.iterations > 100_000, "{rec:?}");
    assert!(rec.evaluations > rec.iterations, "{rec:?}");
    assert_eq!(oracle(&sys), (0.0, 0.0));
}

/// The largest eigenvalue of the Hessian of `sys` at its positions, by power
/// iteration on central-difference Hessian–vector products of the reference
/// forces (`H v ≈ −(F(x + h v) − F(x − h v))/2h`, `|v| = 1`).
fn hessian_max_eigenvalue(sys: &System, iterations: usize) -> f64 {
    let n = sys.len();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut v: Vec<f64> = (0..2 * n).map(|_| rng.random::<f64>() - 0.5).collect();
    let force = |v: &[f64], h: f64| {
        let mut s = sys.clone();
        for (k, p) in s.pos.iter_mut().enumerate() {
            p.x += h * v[2 * k];
            p.y += h * v[2 * k + 1];
        }
        s.wrap_all(0.0);
        let l = list(&s);
        evaluate(&s, l.pairs(), Harmonic::default(), false).forces
    };
    let mut lambda = 0.0;
    for _ in 0..iterations {
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        v.iter_mut().for_each(|x| *x /= norm);
        let h = 1e-6;
        let (fp, fm) = (force(&v, h), force(&v, -h));
        let hv: Vec<f64> = fp
            .iter()
            .zip(&fm)
            .flat_map(|(a, b)| [-(a.x - b.x) / (2.0 * h), -(a.y - b.y) / (2.0 * h)])
            .collect();
        lambda = hv.iter().zip(&v).map(|(a, b)| a * b).sum::<f64>();
        v = hv;
    }
    lambda
}

/// The QS protocol's FIRE step (`STABLE_DT0`, `Δt_max = 10 Δt₀`) stays below
/// the stability bound `2/√λ_max` of semi-implicit Euler with unit masses, and
/// the Gershgorin bound `λ_max ≤ 24` of the module doc of `minimize::fire`
/// holds, on force-balanced packings above jamming (φ = 0.86, 0.90).
#[test]
fn the_stable_fire_step_is_below_the_bound_of_dense_packings() {
    for (phi, seed) in [(0.86, 1u64), (0.90, 2)] {
        let mut sys = System::bidisperse(256, phi, seed).unwrap();
        jamflow::quench::quench_cg(&mut sys, &cg(1e-12)).unwrap();
        let lambda = hessian_max_eigenvalue(&sys, 200);
        let dt_bound = 2.0 / lambda.sqrt();
        eprintln!("φ = {phi}: λ_max = {lambda:.3}, 2/√λ_max = {dt_bound:.3}");
        assert!(lambda > 1.0 && lambda < 24.0, "φ = {phi}: λ_max = {lambda}");
        assert!(10.0 * jamflow::minimize::STABLE_DT0 < dt_bound, "φ = {phi}");
    }
}

/// QS with FIRE at the stable step needs about as many evaluations per step as
/// CG (measured over 20 steps at N = 1024, φ = 0.836: 991 against CG's 777;
/// 15 156 with `Δt₀ = 0.1`, whose `Δt_max = 1` is past the stability bound).
/// Evaluation counts are deterministic, so this guards the step choice without
/// timing anything.
#[test]
fn qs_fire_at_the_stable_step_costs_about_what_cg_costs() {
    let cfg = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("golden/qs/n1024_phi0.836_seed1.data");
    let (start, _) = jamflow::io::data::read_data(&cfg).unwrap();
    let mut per_step = Vec::new();
    for minimizer in [jamflow::qs::Minimizer::cg(), jamflow::qs::Minimizer::fire()] {
        let params = jamflow::qs::QsParams {
            minimizer,
            ..Default::default()
        };
        let mut sys = start.clone();
        let mut evals = 0;
        for k in 0..5 {
            let r = jamflow::qs::step(&mut sys, &params, k).unwrap();
            assert!(
                r.record.stop.converged(),
                "{:?} step {k}: {:?}",
                params.minimizer.name(),
                r.record.stop
            );
            evals += r.record.evaluations;
        }
        per_step.push(evals as f64 / 5.0);
    }
    eprintln!(
        "evaluations per QS step: CG {}, FIRE {}",
        per_step[0], per_step[1]
    );
    assert!(per_step[1] < 2.0 * per_step[0], "{per_step:?}");
}
