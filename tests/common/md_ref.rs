//! Helpers for the MD differential tests against LAMMPS (`tests/md_lammps*.rs`,
//! `tests/live_md.rs`; references made by `reference/md/regen_md.py` into
//! `golden/md/`): reading LAMMPS dumps and thermo logs, comparing a LAMMPS frame
//! with a jamflow configuration through the minimum image and peculiar
//! velocities, running jamflow's engine frame by frame, the chaos-bounded check of
//! a trajectory case, and the statistics used to compare long runs (blocking
//! errors, the Kolmogorov distribution for the two-sample KS test).
#![allow(dead_code)]

use jamflow::dynamics::{Dissipation, Md, MdParams};
use jamflow::geometry::{fold_strain, ShearBox};
use jamflow::io::data::read_data;
use jamflow::io::dump::{DumpReader, Frame};
use jamflow::observe::Sample;
use jamflow::System;
use std::path::Path;

/// All frames of a LAMMPS text dump.
pub fn read_frames(path: &Path) -> Vec<Frame> {
    let f = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut r = DumpReader::new(std::io::BufReader::new(f), path);
    let mut out = Vec::new();
    while let Some(fr) = r
        .next_frame()
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()))
    {
        out.push(fr);
    }
    out
}

/// Deviation of one LAMMPS frame from a jamflow configuration (id order).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Deviation {
    pub step: u64,
    /// `max_i |r_L − r_J|` through the minimum image of jamflow's box.
    pub pos: f64,
    /// `max_i |c_L − c_J|`, peculiar velocities `c = v − γ̇ y x̂` (each code its own y).
    pub pec: f64,
    /// `|L·fold(xy_L/L) − t_J|` (tilts compared modulo L).
    pub tilt: f64,
    /// Id (1-based) of the particle with the largest position deviation.
    pub worst_id: u64,
    /// Particles outside `[0, L)` in `y` in the LAMMPS frame (not yet wrapped).
    pub outside_y: usize,
}

/// Compares frame `f` (LAMMPS, ids 1..=N in any order) with `sys` (jamflow, id
/// order) at shear rate `rate`.
///
/// Positions are compared through the minimum image of the box the step's forces
/// were evaluated in (strain `γ − γ̇ dt` after a step, the initial box at step 0):
/// an atom LAMMPS has not wrapped yet sits at its jamflow image plus the lattice
/// vector `b = (t, L)` of *that* box, because the tilt advances at the end of the
/// step while remap v keeps the two descriptions consistent at the next force
/// evaluation (`x_L − x_J = t_{n−1}` after step n for an atom that crossed
/// `y = L` earlier). With the end-of-step box the residual would be `γ̇ L dt`.
pub fn deviation(f: &Frame, sys: &System, rate: f64, image_box: &ShearBox) -> Deviation {
    let n = sys.len();
    assert_eq!(
        f.id.len(),
        n,
        "frame at step {} has {} atoms, jamflow {n}",
        f.timestep,
        f.id.len()
    );
    let vel = f.vel.as_ref().expect("dump has vx vy");
    let l = sys.cell.side();
    let mut d = Deviation {
        step: f.timestep,
        tilt: {
            let tl = l * fold_strain(f.tilt / f.side);
            let tj = sys.cell.tilt();
            let dt = (tl - tj).abs();
            dt.min((dt - l).abs())
        },
        ..Deviation::default()
    };
    #[allow(clippy::needless_range_loop)] // parallel per-row arrays of one frame
    for k in 0..n {
        let i = f.id[k] as usize - 1;
        let (rl, vl) = (f.pos[k] - f.origin, vel[k]);
        if !(0.0..l).contains(&rl.y) {
            d.outside_y += 1;
        }
        let dr = image_box.minimum_image(rl - sys.pos[i]).norm();
        let cl = vl - ShearBox::streaming(rate, rl.y);
        let cj = sys.vel[i] - ShearBox::streaming(rate, sys.pos[i].y);
        let dc = (cl - cj).norm();
        if dr > d.pos {
            d.pos = dr;
            d.worst_id = i as u64 + 1;
        }
        d.pec = d.pec.max(dc);
    }
    d
}

/// Deviation between two jamflow configurations (same ids).
pub fn self_deviation(a: &System, b: &System, rate: f64) -> (f64, f64) {
    let mut out = (0.0f64, 0.0f64);
    for i in 0..a.len() {
        let dr = a.cell.minimum_image(a.pos[i] - b.pos[i]).norm();
        let ca = a.vel[i] - ShearBox::streaming(rate, a.pos[i].y);
        let cb = b.vel[i] - ShearBox::streaming(rate, b.pos[i].y);
        out.0 = out.0.max(dr);
        out.1 = out.1.max((ca - cb).norm());
    }
    out
}

/// A jamflow configuration at a dump step and the box its forces used.
#[derive(Clone, Debug)]
pub struct Snapshot {
    pub step: u64,
    pub sys: System,
    /// The box of the step's force evaluation (`Sample::force_strain`).
    pub force_box: ShearBox,
}

/// Boundary crossings counted along a jamflow run (wraps in `x` and in `y`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Crossings {
    pub x: u64,
    pub y: u64,
    /// Tilt flips of the box.
    pub flips: i64,
}

/// What a jamflow run recorded.
#[derive(Clone, Debug, Default)]
pub struct Run {
    /// Configurations at the requested dump steps.
    pub snaps: Vec<Snapshot>,
    /// Samples every `thermo_every` steps (step 0 included).
    pub thermo: Vec<Sample>,
    pub crossings: Crossings,
}

/// Runs jamflow's engine from `sys`: configurations at the steps `at` (ascending,
/// step 0 allowed) and samples every `thermo_every` steps up to the last of `at`,
/// counting boundary crossings.
pub fn run_jamflow(sys: &System, params: MdParams, at: &[u64], thermo_every: u64) -> Run {
    let mut md = Md::new(sys.clone(), params).expect("jamflow Md starts");
    let mut out = Run::default();
    let flips0 = md.system().cell.flips();
    let mut prev = md.system();
    let l = prev.cell.side();
    out.thermo.push(*md.sample());
    for &s in at {
        assert!(s >= md.step_count(), "snapshot steps must ascend");
        while md.step_count() < s {
            md.step().expect("jamflow step");
            let now = md.system();
            for i in 0..now.len() {
                let (a, b) = (prev.pos[i], now.pos[i]);
                if (a.y - b.y).abs() > 0.5 * l {
                    out.crossings.y += 1;
                } else if (a.x - b.x).abs() > 0.5 * l {
                    out.crossings.x += 1;
                }
            }
            prev = now;
            if md.step_count().is_multiple_of(thermo_every) {
                out.thermo.push(*md.sample());
            }
        }
        let force_box = ShearBox::new(l, md.sample().force_strain).unwrap();
        out.snaps.push(Snapshot {
            step: s,
            sys: md.system(),
            force_box,
        });
    }
    out.crossings.flips = md.system().cell.flips() - flips0;
    out
}

/// The dissipation model named in a golden case (`"nu=0.6666…"`, `"lf"`, `"nve"`).
pub fn dissipation(model: &str, zeta: f64) -> Dissipation {
    match model {
        "lf" => Dissipation::lf(zeta),
        m if m.starts_with("lf-gap=") => Dissipation::Lf {
            zeta,
            gap: m["lf-gap=".len()..]
                .parse()
                .unwrap_or_else(|_| panic!("unknown model {m}")),
        },
        "nve" => Dissipation::None,
        m => Dissipation::Drag {
            zeta,
            nu: m
                .strip_prefix("nu=")
                .and_then(|x| x.parse().ok())
                .unwrap_or_else(|| panic!("unknown model {m}")),
        },
    }
}

/// Thermo rows of a LAMMPS log: `(column names, rows)` of the last thermo block
/// whose header starts with `Step`.
pub fn read_thermo(log: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut header = Vec::new();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut inside = false;
    for line in log.lines() {
        let t = line.trim();
        if t.starts_with("Step ") {
            header = t.split_whitespace().map(str::to_string).collect();
            rows.clear();
            inside = true;
            continue;
        }
        if inside {
            let v: Option<Vec<f64>> = t.split_whitespace().map(|x| x.parse().ok()).collect();
            match v {
                Some(v) if v.len() == header.len() && !v.is_empty() => rows.push(v),
                _ => inside = false,
            }
        }
    }
    (header, rows)
}

/// Mean and Flyvbjerg–Petersen blocking error of a series (the largest
/// standard error over blocking levels with ≥ 16 blocks; jamflow's rule, see
/// `jamflow::observe::BlockAverage`).
pub fn block_mean(x: &[f64]) -> (f64, f64) {
    let mut b = jamflow::observe::BlockAverage::new();
    for &v in x {
        b.push(v);
    }
    (b.mean(), b.error())
}

/// Mean and blocking error of `x` with the plateau searched down to `min_blocks`
/// blocks (the largest standard error over the levels that hold at least that
/// many blocks; [`block_mean`] uses jamflow's `MIN_BLOCKS` = 16). Fewer blocks
/// reach longer correlation times, at the price of a noisier error (relative
/// uncertainty ≈ 1/√(2(b − 1)) at `b` blocks: 27 % at 8).
pub fn block_mean_to(x: &[f64], min_blocks: u64) -> (f64, f64) {
    let mut b = jamflow::observe::BlockAverage::new();
    for &v in x {
        b.push(v);
    }
    let e = b
        .levels()
        .iter()
        .filter(|l| l.1 >= min_blocks)
        .map(|l| l.2)
        .fold(f64::NAN, f64::max);
    (b.mean(), e)
}

/// Asymptotic Kolmogorov survival function `Q(λ) = 2 Σ (−1)^(k−1) e^(−2k²λ²)`.
pub fn ks_q(lambda: f64) -> f64 {
    if lambda < 0.2 {
        return 1.0;
    }
    let mut s = 0.0;
    for k in 1..=100 {
        let k = k as f64;
        let t = 2.0
            * (if k as u64 % 2 == 1 { 1.0 } else { -1.0 })
            * (-2.0 * k * k * lambda * lambda).exp();
        s += t;
        if t.abs() < 1e-16 {
            break;
        }
    }
    s.clamp(0.0, 1.0)
}

/// p-value of the two-sample KS distance `d` for effective sizes `n1`, `n2`
/// (Stephens' finite-size correction of λ).
pub fn ks_pvalue(d: f64, n1: f64, n2: f64) -> f64 {
    let ne = n1 * n2 / (n1 + n2);
    let s = ne.sqrt();
    ks_q((s + 0.12 + 0.11 / s) * d)
}

// ------------------------------------------------------------ trajectory cases

/// Chaos factor: LAMMPS may deviate from jamflow by this much more than a 1e−15
/// initial perturbation makes jamflow deviate from itself (both codes inject
/// rounding differences every step; measured ratios are below 10).
pub const CHAOS_FACTOR: f64 = 100.0;
/// Floor of the per-frame bound (rounding of a few steps, ≈ 50 ulp of L).
pub const FLOOR: f64 = 1e-13;
/// The expected agreement where chaos has not amplified rounding yet.
pub const TIGHT: f64 = 1e-8;
/// Envelope below which `TIGHT` must hold.
pub const HORIZON_ENVELOPE: f64 = 1e-10;

/// A stored trajectory case.
pub struct TrajCase {
    pub name: String,
    pub start: System,
    pub params: MdParams,
    pub thermo_every: u64,
    pub frames: Vec<jamflow::io::dump::Frame>,
    /// `(step, pxx, pyy, pxy virial, pxy total)` from LAMMPS's thermo.
    pub thermo: Vec<[f64; 5]>,
}

pub fn load_traj(dir: &Path) -> TrajCase {
    let prov: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("provenance.json")).expect("provenance.json"),
    )
    .unwrap();
    let inp = &prov["input"];
    let f = |k: &str| inp[k].as_f64().unwrap_or_else(|| panic!("input.{k}"));
    let (start, extras) = read_data(&dir.join("input.data")).unwrap();
    assert!(extras.had_velocities && extras.strain_from_title);
    let params = MdParams::new(
        f("dt"),
        f("rate"),
        dissipation(inp["model"].as_str().unwrap(), f("zeta")),
    );
    let thermo = std::fs::read_to_string(dir.join("lammps_thermo.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[0], v[2], v[3], v[4], v[5]]
        })
        .collect();
    TrajCase {
        name: dir.file_name().unwrap().to_string_lossy().into_owned(),
        start,
        params,
        thermo_every: f("thermo_every") as u64,
        frames: read_frames(&dir.join("lammps.dump")),
        thermo,
    }
}

/// Per-frame comparison of a case: LAMMPS vs jamflow, jamflow vs jamflow with
/// x += 1e−15.
pub struct Comparison {
    pub dev: Vec<Deviation>,
    /// `max(pos, pec)` of jamflow against its perturbed run, per frame.
    pub selfdev: Vec<f64>,
    pub run: Run,
    pub perturbed: Run,
}

pub fn compare(c: &TrajCase, params: MdParams) -> Comparison {
    let at: Vec<u64> = c.frames.iter().map(|f| f.timestep).collect();
    let run = run_jamflow(&c.start, params, &at, c.thermo_every);
    let mut pert = c.start.clone();
    for p in pert.pos.iter_mut() {
        p.x += 1e-15;
    }
    let perturbed = run_jamflow(&pert, params, &at, c.thermo_every);
    let rate = params.rate;
    let dev = c
        .frames
        .iter()
        .zip(&run.snaps)
        .map(|(f, s)| deviation(f, &s.sys, rate, &s.force_box))
        .collect();
    let selfdev = run
        .snaps
        .iter()
        .zip(&perturbed.snaps)
        .map(|(a, b)| {
            let (p, v) = self_deviation(&a.sys, &b.sys, rate);
            p.max(v)
        })
        .collect();
    Comparison {
        dev,
        selfdev,
        run,
        perturbed,
    }
}

/// Least-squares growth rate of ln(y) against x over the points with y > floor.
pub fn growth_rate(x: &[f64], y: &[f64], floor: f64) -> f64 {
    let pts: Vec<(f64, f64)> = x
        .iter()
        .zip(y)
        .filter(|(_, &v)| v > floor)
        .map(|(&a, &b)| (a, b.ln()))
        .collect();
    let n = pts.len() as f64;
    if n < 3.0 {
        return f64::NAN;
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    sxy / sxx
}

/// Checks one case; returns the failures (empty when it passes).
pub fn check_case(c: &TrajCase, cmp: &Comparison, print: bool) -> Vec<String> {
    let mut fails = Vec::new();
    let mut envelope = 0.0f64;
    let mut horizon = 0;
    let rate = c.params.rate;
    let dt = c.params.dt;
    let strain0 = c.start.cell.strain();
    let flip_step = ((0.5 - jamflow::geometry::fold_strain(strain0)) / (rate * dt)).ceil() as u64;
    if print {
        println!(
            "{}: {} frames, crossings {:?}, flip at step ≈ {flip_step}",
            c.name,
            c.frames.len(),
            cmp.run.crossings
        );
        println!("   step   strain   |Δr| LAMMPS  |Δc| LAMMPS  1e-15 self  ratio");
    }
    let mut worst_ratio = 0.0f64;
    for (k, d) in cmp.dev.iter().enumerate() {
        envelope = envelope.max(cmp.selfdev[k]);
        let dev = d.pos.max(d.pec);
        let bound = CHAOS_FACTOR * envelope + FLOOR;
        if envelope > 1e-14 {
            worst_ratio = worst_ratio.max(dev / envelope);
        }
        if print {
            println!(
                "  {:5}  {:.4}   {:.3e}    {:.3e}    {:.3e}   {:.1}",
                d.step,
                strain0 + rate * dt * d.step as f64,
                d.pos,
                d.pec,
                cmp.selfdev[k],
                dev / envelope.max(1e-300)
            );
        }
        if !(dev <= bound) {
            fails.push(format!(
                "{} step {}: deviation {dev:.3e} (pos {:.3e} id {}, pec {:.3e}) > bound {bound:.3e} = {CHAOS_FACTOR} × self envelope {envelope:.3e} + {FLOOR:e}",
                c.name, d.step, d.pos, d.worst_id, d.pec
            ));
        }
        if envelope <= HORIZON_ENVELOPE {
            horizon = d.step;
            if !(dev <= TIGHT) {
                fails.push(format!(
                    "{} step {}: deviation {dev:.3e} > {TIGHT:e} inside the horizon (self envelope {envelope:.3e})",
                    c.name, d.step
                ));
            }
        }
        if !(d.tilt <= 1e-13 * c.start.cell.side()) {
            fails.push(format!(
                "{} step {}: tilt differs by {:.3e}",
                c.name, d.step, d.tilt
            ));
        }
    }
    if horizon < flip_step {
        fails.push(format!(
            "{}: the 1e-8 horizon (step {horizon}) ends before the flip (step {flip_step})",
            c.name
        ));
    }
    if cmp.run.crossings.flips < 1 {
        fails.push(format!("{}: no tilt flip in the run", c.name));
    }
    if print {
        let t: Vec<f64> = cmp.dev.iter().map(|d| d.step as f64 * dt).collect();
        let dl: Vec<f64> = cmp.dev.iter().map(|d| d.pos.max(d.pec)).collect();
        let ls = growth_rate(&t, &dl, 1e-14);
        let ss = growth_rate(&t, &cmp.selfdev, 1e-14);
        println!(
            "  growth rate of the deviation: LAMMPS–jamflow {ls:.4} per time unit ({:.1} per unit strain), jamflow 1e-15 self {ss:.4} ({:.1} per unit strain); 1e-8 horizon ≥ step {horizon}; worst deviation/envelope {worst_ratio:.2}",
            ls / rate,
            ss / rate
        );
    }
    fails
}
