//! Property tests of the geometry, the pair sum and the neighbour lists over
//! random and adversarial configurations: particles exactly on the box edges
//! (0, −0, L − ulp, L before wrapping, far outside), coincident centres, copies
//! of a neighbour's position, exact contact `r = σ` and `r = σ(1 − 1e−12)`,
//! tilts exactly ±L/2, huge strains (1e6, −1e9 + ½, ±1e9), tiny boxes (N = 2, 4
//! up to φ = 0.9, where a disk meets several images of a neighbour or itself).
//!
//! Properties: no panic, no NaN; `Σ F = 0`; the all-images sum equals an
//! independent naive lattice sum written here; cell and Verlet lists find exactly
//! the brute-force pairs where the box allows them and refuse the box with
//! `Error::BoxTooSmall` otherwise; the minimum image is the shortest image when
//! one is shorter than `L/2`; `wrap` lands in `[0, L)²`, moves by a lattice
//! vector and keeps the peculiar velocity `v − γ̇ y x̂` continuous.
//!
//! Case counts are chosen so the whole file runs in a few seconds.

use jamflow::geometry::{ShearBox, Vec2};
use jamflow::neighbors::{CellList, Method, NeighborList};
use jamflow::potential::{brute_pairs, evaluate, Evaluation, Harmonic, Pairs};
use jamflow::{Error, System};
use nalgebra::Matrix2;
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;

/// One coordinate, resolved against the box side `L` (adversarial values weighted in).
#[derive(Clone, Copy, Debug)]
enum Coord {
    Frac(f64),
    Zero,
    NegZero,
    BelowSide,
    Side,
    TinyNegative,
    /// `k L + f L`, far outside the box before wrapping.
    Outside(i32, f64),
}

impl Coord {
    fn resolve(self, l: f64) -> f64 {
        match self {
            Coord::Frac(f) => f * l,
            Coord::Zero => 0.0,
            Coord::NegZero => -0.0,
            Coord::BelowSide => f64::from_bits(l.to_bits() - 1),
            Coord::Side => l,
            Coord::TinyNegative => -1e-300,
            Coord::Outside(k, f) => k as f64 * l + f * l,
        }
    }
}

fn coord() -> impl Strategy<Value = Coord> {
    prop_oneof![
        8 => (0.0..1.0f64).prop_map(Coord::Frac),
        1 => Just(Coord::Zero),
        1 => Just(Coord::NegZero),
        1 => Just(Coord::BelowSide),
        1 => Just(Coord::Side),
        1 => Just(Coord::TinyNegative),
        1 => (-3i32..4, 0.0..1.0f64).prop_map(|(k, f)| Coord::Outside(k, f)),
    ]
}

/// Accumulated strains: ordinary, exactly at the flip, huge, half-integers.
fn strain() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -3.0..3.0f64,
        1 => Just(0.0),
        1 => Just(0.5),
        1 => Just(-0.5),
        1 => Just(1e6),
        1 => Just(-1e9 + 0.5),
        1 => Just(1e6 + 0.3),
        1 => -1e9..1e9f64,
        1 => (-1_000_000i32..1_000_000).prop_map(|k| k as f64 + 0.5),
    ]
}

/// Per particle: x, y, radius in [0.3, 0.8], and whether to copy the previous
/// particle's position (coincident centres).
type Particle = (Coord, Coord, f64, bool);

fn particles(n: std::ops::RangeInclusive<usize>) -> impl Strategy<Value = Vec<Particle>> {
    prop::collection::vec(
        (coord(), coord(), 0.3..0.8f64, prop::bool::weighted(0.05)),
        n,
    )
}

/// Builds a system of packing fraction `phi` (bidisperse radii 0.5/0.7 when
/// `bidisperse`, else the drawn radii).
fn build(parts: &[Particle], phi: f64, strain: f64, bidisperse: bool) -> System {
    let radius: Vec<f64> = parts
        .iter()
        .enumerate()
        .map(|(i, p)| if bidisperse { [0.5, 0.7][i % 2] } else { p.2 })
        .collect();
    let area: f64 = radius.iter().map(|r| std::f64::consts::PI * r * r).sum();
    let l = (area / phi).sqrt();
    let cell = ShearBox::new(l, strain).unwrap();
    let mut pos: Vec<Vec2> = Vec::with_capacity(parts.len());
    for (i, p) in parts.iter().enumerate() {
        let r = if p.3 && i > 0 {
            pos[i - 1]
        } else {
            Vec2::new(p.0.resolve(l), p.1.resolve(l))
        };
        pos.push(r);
    }
    let n = parts.len();
    System::new(cell, pos, vec![Vec2::zeros(); n], radius, vec![1; n]).unwrap()
}

fn brute(sys: &System) -> Evaluation {
    evaluate(sys, Pairs::AllImages, Harmonic::default(), false)
}

fn finite_eval(ev: &Evaluation) -> bool {
    ev.energy.is_finite()
        && ev.max_overlap.is_finite()
        && ev.forces.iter().all(|f| f.x.is_finite() && f.y.is_finite())
        && ev.virial.iter().all(|w| w.is_finite())
}

/// `|Σ F|` against its rounding bound: every pair adds `+f` and `−f`, so the
/// total is zero up to `N ε Σ|F_i|`; 1e-12 relative is far above that for N ≤ 64.
fn assert_total_force_zero(ev: &Evaluation) {
    let sum_abs: f64 = ev.forces.iter().map(|f| f.norm()).sum();
    let total: Vec2 = ev.forces.iter().sum();
    assert!(
        total.norm() <= 1e-12 * sum_abs + 1e-300,
        "|ΣF| = {:e} (Σ|F| = {sum_abs:e})",
        total.norm()
    );
}

/// The cell-list criterion restated from the `neighbors` contract: 3 cells of
/// width `2 r_max + skin` across the narrowest folded box (`L/√(5/4)`) and along `y`.
fn box_allows_cells(sys: &System, skin: f64) -> bool {
    let reach = 2.0 * sys.max_radius() + skin;
    let l = sys.cell.side();
    (l / 1.25f64.sqrt() / reach).floor() >= 3.0 && (l / reach).floor() >= 3.0
}

fn list_pairs(list: &NeighborList) -> Vec<[u32; 2]> {
    match list.pairs() {
        Pairs::MinImage(p) => {
            let mut v = p.to_vec();
            v.sort();
            v
        }
        Pairs::AllImages => panic!("expected a real list"),
    }
}

/// Naive lattice sum written independently of `potential`: every pair `i < j`
/// through every image `d − n_a a − n_b b`, `|n| ≤ K`, plus self-images (each `±n`
/// once, i.e. half of the sum over `n ≠ 0`). The tilt is folded here into
/// `[0, L)` (the library folds into `[−L/2, L/2)`: the same lattice).
struct Naive {
    energy: f64,
    forces: Vec<Vec2>,
    virial: Matrix2<f64>,
    contacts: usize,
    /// Some `|r² − σ²|` within rounding of zero: contact counts may differ.
    borderline: bool,
    sum_abs_force: f64,
    /// Per particle: how much its force may move when each separation moves by
    /// the rounding `δ` of the image arithmetic: `|δf| ≤ (2/σ)(1/σ + 2/r)·δ`
    /// (the direction `d/r` is ill-conditioned as `r → 0`, so nearly coincident
    /// centres can point anywhere within rounding; for `r < 4δ`, `2|f|`).
    force_slack: Vec<f64>,
}

/// `|δf| ≤ (2/σ)(1/σ + 2/r)·δ` for a separation error `|δd| ≤ δ`.
fn fmag_slack(sigma: f64, r: f64, delta: f64) -> f64 {
    2.0 / sigma * (1.0 / sigma + 2.0 / r) * delta
}

fn naive(sys: &System, k: i64) -> Naive {
    let l = sys.cell.side();
    let g = sys.cell.strain();
    let t = l * (g - g.floor());
    let (a, b) = (Vec2::new(l, 0.0), Vec2::new(t, l));
    let n = sys.len();
    let mut out = Naive {
        energy: 0.0,
        forces: vec![Vec2::zeros(); n],
        virial: Matrix2::zeros(),
        contacts: 0,
        borderline: false,
        sum_abs_force: 0.0,
        force_slack: vec![0.0; n],
    };
    // rounding of `d − n_a a − n_b b` here and of `reduce` + image shift in the
    // library: a few ulp of the largest term, |n| ≤ K
    let delta = 16.0 * f64::EPSILON * l * (2 * k + 1) as f64;
    let mut self_contacts = 0;
    for i in 0..n {
        for j in i..n {
            let sigma = sys.radius[i] + sys.radius[j];
            for nb in -k..=k {
                for na in -k..=k {
                    if i == j && na == 0 && nb == 0 {
                        continue;
                    }
                    let d = sys.pos[i] - sys.pos[j] - a * na as f64 - b * nb as f64;
                    let r = (d.x * d.x + d.y * d.y).sqrt();
                    if (r - sigma).abs() < 1e-9 {
                        out.borderline = true;
                    }
                    if r >= sigma {
                        continue;
                    }
                    let e = (1.0 - r / sigma).powi(2);
                    let fmag = 2.0 / sigma * (1.0 - r / sigma);
                    let f = if r > 0.0 {
                        d * (fmag / r)
                    } else {
                        Vec2::new(fmag, 0.0)
                    };
                    let w = d * f.transpose();
                    out.sum_abs_force += fmag;
                    if i == j {
                        out.energy += 0.5 * e;
                        out.virial += 0.5 * w;
                        self_contacts += 1;
                    } else {
                        let slack = if r < 4.0 * delta {
                            2.0 * fmag
                        } else {
                            fmag_slack(sigma, r, delta)
                        };
                        out.force_slack[i] += slack;
                        out.force_slack[j] += slack;
                        out.energy += e;
                        out.virial += w;
                        out.forces[i] += f;
                        out.forces[j] -= f;
                        out.contacts += 1;
                    }
                }
            }
        }
    }
    assert_eq!(self_contacts % 2, 0, "self-images come in ±n pairs");
    out.contacts += self_contacts / 2;
    out
}

/// All-images evaluation equals the naive lattice sum. Tolerance: the two sums
/// differ in order and in how the image vector is rounded (the library reduces
/// first), so each separation may differ by a few ulp of the coordinates, i.e.
/// `~1e-15 (L + K L)`; that moves each term by `|f|` times that. 1e-12 relative
/// to `1 + Σ|f|·(1 + L)` covers it with a wide margin; a missed or doubled
/// image is an O(1) relative error.
fn assert_matches_naive(sys: &System, ev: &Evaluation, k: i64) {
    let nv = naive(sys, k);
    let l = sys.cell.side();
    let scale = 1.0 + nv.sum_abs_force * (1.0 + l);
    assert!(
        (ev.energy - nv.energy).abs() <= 1e-12 * scale,
        "energy {} vs naive {}",
        ev.energy,
        nv.energy
    );
    for (i, (f, g)) in ev.forces.iter().zip(&nv.forces).enumerate() {
        let tol = 1e-12 * scale + nv.force_slack[i];
        assert!(
            (f - g).norm() <= tol,
            "force {i}: {f:?} vs naive {g:?} (tolerance {tol:e})"
        );
    }
    assert!(
        (ev.virial - nv.virial).norm() <= 1e-12 * scale * (1.0 + l),
        "virial {:?} vs naive {:?}",
        ev.virial,
        nv.virial
    );
    if !nv.borderline {
        assert_eq!(ev.contacts, nv.contacts, "contacts");
    }
}

proptest! {
    // Failures are saved (and replayed first on the next run) beside this file.
    #![proptest_config(ProptestConfig {
        cases: 1500,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "tests/proptest-regressions/proptest_geometry.txt",
        ))),
        ..ProptestConfig::default()
    })]

    /// Random and adversarial configurations of 2–64 disks at any density and strain.
    #[test]
    fn random_configurations(
        parts in particles(2..=64),
        phi in 0.05..0.9f64,
        strain in strain(),
        bidisperse in any::<bool>(),
        skin in prop_oneof![Just(0.0), 0.0..1.0f64],
    ) {
        let sys = build(&parts, phi, strain, bidisperse);
        let l = sys.cell.side();
        for r in &sys.pos {
            prop_assert!((0.0..l).contains(&r.x) && (0.0..l).contains(&r.y), "{r:?} not in [0, {l})²");
        }
        let ev = brute(&sys);
        prop_assert!(finite_eval(&ev));
        assert_total_force_zero(&ev);

        let want = brute_pairs(&sys, skin);
        let allowed = box_allows_cells(&sys, skin);
        let method = if skin == 0.0 { Method::Cells } else { Method::Verlet { skin } };
        match NeighborList::new(&sys, method) {
            Ok(list) => {
                prop_assert!(allowed, "list accepted a box the contract refuses");
                prop_assert!(!list.is_brute_force());
                prop_assert_eq!(list_pairs(&list), want.clone());
                let cells = CellList::build(&sys, 2.0 * sys.max_radius() + skin).unwrap();
                let mut got = Vec::new();
                cells.pairs_into(&sys, skin, &mut got);
                got.sort();
                prop_assert_eq!(got, want);
                let el = evaluate(&sys, list.pairs(), Harmonic::default(), false);
                prop_assert!(finite_eval(&el));
                prop_assert_eq!(el.contacts, ev.contacts);
                let scale = 1.0 + ev.forces.iter().map(|f| f.norm()).sum::<f64>();
                prop_assert!((el.energy - ev.energy).abs() <= 1e-12 * (1.0 + ev.energy));
                for (f, g) in el.forces.iter().zip(&ev.forces) {
                    prop_assert!((f - g).norm() <= 1e-12 * scale);
                }
            }
            Err(Error::BoxTooSmall { .. }) => {
                prop_assert!(!allowed, "list refused a box the contract allows");
                let auto = NeighborList::new(&sys, Method::Auto { skin }).unwrap();
                prop_assert!(auto.is_brute_force());
            }
            Err(e) => prop_assert!(false, "unexpected error {e}"),
        }
        // A small box (L < 8 r_max·…): compare with the naive lattice sum too.
        if l < 6.0 {
            assert_matches_naive(&sys, &ev, 6);
        }
    }

    /// Tiny boxes, N = 2 and 4 up to φ = 0.9: several images of one neighbour (and
    /// of the disk itself) overlap; the all-images sum must equal the naive sum,
    /// and the cell list must refuse the box.
    #[test]
    fn tiny_boxes_match_naive_image_sum(
        parts in prop_oneof![particles(2..=2), particles(4..=4)],
        phi in 0.3..0.9f64,
        strain in strain(),
        bidisperse in any::<bool>(),
    ) {
        let sys = build(&parts, phi, strain, bidisperse);
        let ev = brute(&sys);
        prop_assert!(finite_eval(&ev));
        assert_total_force_zero(&ev);
        assert_matches_naive(&sys, &ev, 6);
        let refused = matches!(NeighborList::new(&sys, Method::Cells), Err(Error::BoxTooSmall { .. }));
        prop_assert!(refused);
        let auto = NeighborList::new(&sys, Method::Auto { skin: 0.3 }).unwrap();
        prop_assert!(auto.is_brute_force());
    }

    /// Coincident centres: finite, energy ε, force `(2ε/σ) x̂` on the lower index.
    #[test]
    fn coincident_centres(
        x in coord(), y in coord(),
        ri in 0.3..0.8f64, rj in 0.3..0.8f64,
        side in 4.0..50.0f64,
        strain in strain(),
    ) {
        let cell = ShearBox::new(side, strain).unwrap();
        let r = Vec2::new(x.resolve(side), y.resolve(side));
        let sys = System::new(cell, vec![r, r], vec![Vec2::zeros(); 2], vec![ri, rj], vec![1, 2]).unwrap();
        let sigma = ri + rj;
        let ev = brute(&sys);
        prop_assert!(finite_eval(&ev));
        prop_assert_eq!(ev.contacts, 1);
        prop_assert_eq!(ev.energy, 1.0);
        prop_assert_eq!(ev.forces[0], Vec2::new(2.0 / sigma, 0.0));
        prop_assert_eq!(ev.forces[1], -ev.forces[0]);
        prop_assert_eq!(ev.virial, Matrix2::zeros());
        if let Ok(list) = NeighborList::new(&sys, Method::Cells) {
            let el = evaluate(&sys, list.pairs(), Harmonic::default(), false);
            prop_assert_eq!(el, ev);
        }
    }

    /// Exact contact `r = σ` (all numbers dyadic, so the separation is exact,
    /// across the tilted boundary too): zero energy, zero force, no contact.
    /// At `r = σ(1 − 1e−12)`: one contact with force `≈ (2/σ)·1e−12` pushing apart.
    #[test]
    fn exact_and_near_contact(
        gx in 0u32..512, gy in 0u32..512,
        case in 0usize..6,
        dir in 0usize..4,
        strain16 in -40i32..=40,
    ) {
        let side = 8.0;
        let strain = strain16 as f64 / 16.0; // tilt multiple of 1/2, exact; includes ±0.5
        let cases: [(f64, f64, Vec2); 6] = [
            (0.5, 0.5, Vec2::new(1.0, 0.0)),
            (0.5, 0.75, Vec2::new(1.25, 0.0)),
            (0.375, 0.625, Vec2::new(1.0, 0.0)),
            (0.625, 0.625, Vec2::new(0.75, 1.0)),
            (0.3125, 0.3125, Vec2::new(0.375, 0.5)),
            (0.75, 0.5, Vec2::new(1.0, 0.75)),
        ];
        let (ri, rj, d) = cases[case];
        let d = match dir { 0 => d, 1 => -d, 2 => Vec2::new(-d.y, d.x), _ => Vec2::new(d.y, -d.x) };
        let sigma = ri + rj;
        prop_assert_eq!(d.norm_squared(), sigma * sigma);
        let cell = ShearBox::new(side, strain).unwrap();
        let ri_pos = Vec2::new(gx as f64 / 64.0, gy as f64 / 64.0);
        let make = |dd: Vec2| {
            // r_i − r_j = dd: j may land outside the box and is wrapped (exactly)
            System::new(cell, vec![ri_pos, ri_pos - dd], vec![Vec2::zeros(); 2], vec![ri, rj], vec![1, 2]).unwrap()
        };
        let at_contact = make(d);
        let ev = brute(&at_contact);
        prop_assert_eq!(ev.contacts, 0);
        prop_assert_eq!(ev.energy, 0.0);
        prop_assert_eq!(ev.forces[0], Vec2::zeros());
        let cells = NeighborList::new(&at_contact, Method::Cells).unwrap();
        prop_assert_eq!(list_pairs(&cells).len(), 0);
        let verlet = NeighborList::new(&at_contact, Method::Verlet { skin: 0.25 }).unwrap();
        prop_assert_eq!(list_pairs(&verlet), vec![[0u32, 1]]);
        prop_assert_eq!(evaluate(&at_contact, verlet.pairs(), Harmonic::default(), false).contacts, 0);

        let near = make(d * (1.0 - 1e-12));
        let ev = brute(&near);
        prop_assert_eq!(ev.contacts, 1);
        prop_assert!(finite_eval(&ev));
        let f = ev.forces[0];
        // rounding of the wrapped positions: ≤ 2 ulp(8) ≈ 4e-15 on an overlap of
        // σ·1e-12 ≥ 6e-13, i.e. < 1 % relative
        let expected = 2.0 / sigma * 1e-12;
        prop_assert!((f.norm() - expected).abs() <= 1e-2 * expected, "|f| = {:e}, expected {expected:e}", f.norm());
        prop_assert!(f.dot(&d) > 0.0, "force on i points along r_i − r_j");
        prop_assert_eq!(ev.forces[1], -f);
        let cells = NeighborList::new(&near, Method::Cells).unwrap();
        prop_assert_eq!(evaluate(&near, cells.pairs(), Harmonic::default(), false), ev);
    }

    /// The minimum image is an image, lies in the reduced cell, and is the
    /// shortest image whenever one is shorter than `L/2`.
    #[test]
    fn minimum_image_is_shortest(
        side in 1.0..100.0f64,
        strain in strain(),
        pi in (coord(), coord()), pj in (coord(), coord()),
    ) {
        let cell = ShearBox::new(side, strain).unwrap();
        let d = Vec2::new(pi.0.resolve(side), pi.1.resolve(side)) - Vec2::new(pj.0.resolve(side), pj.1.resolve(side));
        let (m, ny) = cell.separation(d, Vec2::zeros());
        prop_assert_eq!(m, cell.minimum_image(d));
        prop_assert!(m.x.is_finite() && m.y.is_finite());
        let tol = 1e-12 * side * 16.0; // a few ulp of the largest coordinate (≤ 8 L)
        prop_assert!(m.x.abs() <= 0.5 * side + tol && m.y.abs() <= 0.5 * side + tol, "{m:?} outside the reduced cell");
        // d − m = n_y b + n_x a with integer n_x
        let rest = d - m - Vec2::new(cell.tilt(), side) * ny;
        prop_assert!(rest.y.abs() <= tol);
        let nx = rest.x / side;
        prop_assert!((nx - nx.round()).abs() * side <= tol, "d − m is not a lattice vector: {rest:?}");
        // independent lattice: tilt folded into [0, L)
        let t = side * (strain - strain.floor());
        let mut best = f64::INFINITY;
        for nb in -10i32..=10 {
            for na in -10i32..=10 {
                let e = d - Vec2::new(side, 0.0) * na as f64 - Vec2::new(t, side) * nb as f64;
                best = best.min(e.norm());
            }
        }
        if best < 0.5 * side - tol {
            prop_assert!(m.norm() <= best + tol, "|m| = {} but an image of length {best} exists", m.norm());
        }
    }

    /// `wrap` puts positions in `[0, L)²`, moves them by a lattice vector, and keeps
    /// `c = v − γ̇ y x̂` continuous (`remap v`).
    #[test]
    fn wrap_keeps_peculiar_velocity(
        side in 0.5..100.0f64,
        strain in strain(),
        x in coord(), y in coord(),
        vx in -1.0..1.0f64, vy in -1.0..1.0f64,
        rate in prop_oneof![Just(0.0), -1.0..1.0f64],
    ) {
        let cell = ShearBox::new(side, strain).unwrap();
        let r0 = Vec2::new(x.resolve(side), y.resolve(side));
        let v0 = Vec2::new(vx, vy);
        let (mut r, mut v) = (r0, v0);
        let ny = cell.wrap(&mut r, &mut v, rate);
        prop_assert!((0.0..side).contains(&r.x) && (0.0..side).contains(&r.y), "{r0:?} wrapped to {r:?} (L = {side})");
        let scale = r0.x.abs() + r0.y.abs() + side;
        let tol = 1e-14 * scale;
        prop_assert!((r0.y - r.y - ny as f64 * side).abs() <= tol, "y moved by a non-period");
        let sx = (r0.x - r.x - ny as f64 * cell.tilt()) / side;
        prop_assert!((sx - sx.round()).abs() * side <= tol + 1e-14 * side * ny.unsigned_abs() as f64, "x moved by a non-lattice vector");
        let c0 = v0 - ShearBox::streaming(rate, r0.y);
        let c = v - ShearBox::streaming(rate, r.y);
        prop_assert!((c - c0).norm() <= 1e-14 * (1.0 + rate.abs() * scale), "c: {c0:?} → {c:?}");
        prop_assert_eq!(v.y, v0.y);
        // wrapping a wrapped position is the identity
        let (mut r2, mut v2) = (r, v);
        prop_assert_eq!(cell.wrap(&mut r2, &mut v2, rate), 0);
        prop_assert_eq!((r2, v2), (r, v));
    }
}
