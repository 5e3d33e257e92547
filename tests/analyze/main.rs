//! `jamflow analyze` against jamflow's own observers on the same frames.
//!
//! - MD: an in-process `Md` run (the same code and parameters as `jamflow md`)
//!   dumped every 10 steps with `write_frame` (byte-identical to the binary's own
//!   `--dump-every 10` trajectory); analysed, the histogram and the
//!   file `p_delta_y.csv` are byte-identical to the `jamflow md` binary's, and
//!   `⟨Δ_y²⟩`, `⟨|Δ|^(1+ν)⟩`, `⟨|Δ|²⟩` agree to rounding (the sums run in id order
//!   instead of the engine's slot order). The elastic stress, energy, Z and kinetic
//!   terms agree to rounding with the engine's own `Sample` of the dumped steps
//!   (forces in the box of the previous step), also with the setup frame of
//!   step 0 included (forces in its own box). The shear rate is inferred through
//!   tilt flips.
//! - QS: `jamflow::qs::step` frames (byte-identical to `jamflow qs --dump-every 1`)
//!   analysed agree with the `QsObserver` of the run (Δ through the minimum
//!   image: relative 10⁻⁹, from positions rounded once and divided by γ0),
//!   through a tilt flip.
//! - Wrapped, wrapped with image flags and shuffled rows, and unwrapped `xu yu`
//!   input agree; a trajectory split into two files (the second repeating the
//!   boundary frame, as a restarted LAMMPS run writes) equals the single file.
//! - A truncated dump, a malformed field, a byte that is not UTF-8 and
//!   out-of-order files give errors naming file, line and frame, a non-zero exit,
//!   and no outputs.
//! - MD LF (`jamflow md --lf`, every step dumped, through a tilt flip) analysed
//!   with `--lf`: energy, Z, the kinetic and the conservative elastic stress agree
//!   to rounding with the run's own samples at every step, the setup frame
//!   (step 0) included; the dissipative stress and Γ, taken at the dumped
//!   velocities, agree to rounding with the engine's evaluation of the same
//!   dumped states (`Md::sample_at`) and within O(dt) with the run's half-step
//!   values.
//! - LAMMPS's golden MD dumps (golden/md/) analysed reproduce LAMMPS's own thermo
//!   virial: drag at every dumped step, LF at the setup frame.

use jamflow::analyze::{analyze, Mode, Options, Particles};
use jamflow::dynamics::{set_streaming_velocities, Dissipation, Md, MdParams};
use jamflow::io::data::{read_data, write_data};
use jamflow::io::dump::write_frame;
use jamflow::minimize::Fire;
use jamflow::observe::{BlockAverage, ObserveConfig, Observer, Sample};
use jamflow::qs::observe::{QsObserveConfig, QsObserver};
use jamflow::qs::{step, LfPairs, QsParams};
use jamflow::quench::quench;
use jamflow::system::System;
use jamflow::Vec2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

mod inputs;
mod lammps;
mod md;
mod qs;

const RATE: f64 = 1e-2;
const ZETA: f64 = 0.5;
const EVERY: u64 = 10;
const STRAIN: f64 = 0.6;

fn jamflow(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_jamflow"))
        .args(args)
        .output()
        .expect("run jamflow")
}

fn ok(o: &std::process::Output) {
    assert!(
        o.status.success(),
        "jamflow failed: {}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn quenched(n: usize, phi: f64, seed: u64) -> System {
    let mut s = System::bidisperse(n, phi, seed).unwrap();
    quench(&mut s, &Fire::default()).unwrap();
    s
}

/// A quenched packing sheared affinely by `strain` and quenched again (a start
/// close to a tilt flip), also written to `dir/start.data`.
fn sheared_start(dir: &Path, (n, phi, seed): (usize, f64, u64), strain: f64) -> (System, PathBuf) {
    let mut sys = quenched(n, phi, seed);
    sys.shear_affinely(strain);
    quench(&mut sys, &Fire::default()).unwrap();
    let data = dir.join("start.data");
    write_data(&data, &sys, "analyze test start").unwrap();
    (sys, data)
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

fn close(what: &str, a: f64, b: f64, tol: f64) {
    assert!(rel(a, b) <= tol, "{what}: {a} vs {b} (rel {:e})", rel(a, b));
}

fn est(v: &Value, key: &str) -> (f64, f64) {
    let e = &v[key];
    (
        e["mean"].as_f64().unwrap(),
        e["err"].as_f64().unwrap_or(f64::NAN),
    )
}

/// How a test writes a frame.
#[derive(Clone, Copy, Debug)]
struct Style {
    /// `xu yu` shifted by random lattice vectors.
    unwrapped: bool,
    /// Extra `ix iy` columns (wrapped input).
    image_flags: bool,
    /// Rows in random order.
    shuffle: bool,
    /// Velocities and a `type` column.
    velocities: bool,
    /// A `radius` column.
    radius: bool,
}

/// One frame with LAMMPS's triclinic bounding box, in a chosen style.
fn custom_frame(out: &mut String, sys: &System, timestep: u64, st: Style, rng: &mut ChaCha8Rng) {
    let l = sys.cell.side();
    let t = sys.cell.tilt();
    let (a, b) = sys.cell.lattice();
    let n = sys.len();
    let _ = writeln!(
        out,
        "ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS xy xz yz pp pp pp"
    );
    let _ = writeln!(out, "{:?} {:?} {:?}", t.min(0.0), l + t.max(0.0), t);
    let _ = writeln!(out, "0.0 {l:?} 0.0\n-0.5 0.5 0.0");
    let mut cols = vec!["id"];
    if st.velocities {
        cols.push("type");
    }
    cols.extend(if st.unwrapped {
        ["xu", "yu"]
    } else {
        ["x", "y"]
    });
    if st.image_flags {
        cols.extend(["ix", "iy"]);
    }
    if st.velocities {
        cols.extend(["vx", "vy"]);
    }
    if st.radius {
        cols.push("radius");
    }
    let _ = writeln!(out, "ITEM: ATOMS {}", cols.join(" "));
    let mut order: Vec<usize> = (0..n).collect();
    if st.shuffle {
        for k in (1..n).rev() {
            order.swap(k, rng.random_range(0..=k));
        }
    }
    for i in order {
        let mut p = sys.pos[i];
        let (ix, iy): (i32, i32) = (rng.random_range(-2..=2), rng.random_range(-2..=2));
        if st.unwrapped {
            p += a * ix as f64 + b * iy as f64;
        }
        let mut row = format!("{}", i + 1);
        if st.velocities {
            let _ = write!(row, " {}", sys.kind[i]);
        }
        let _ = write!(row, " {:?} {:?}", p.x, p.y);
        if st.image_flags {
            let _ = write!(row, " {ix} {iy}");
        }
        if st.velocities {
            let _ = write!(row, " {:?} {:?}", sys.vel[i].x, sys.vel[i].y);
        }
        if st.radius {
            let _ = write!(row, " {:?}", sys.radius[i]);
        }
        let _ = writeln!(out, "{row}");
    }
}

/// Per-frame references from jamflow's own code, block-averaged like the observer.
#[derive(Default)]
struct FrameRefs {
    sigma_el: BlockAverage,
    sigma_kin: BlockAverage,
    e_pot: BlockAverage,
    k_pec: BlockAverage,
    z: BlockAverage,
}

impl FrameRefs {
    fn push(&mut self, smp: &Sample) {
        self.sigma_el.push(smp.sigma_el());
        self.sigma_kin.push(smp.sigma_kin());
        self.e_pot.push(smp.energy);
        self.k_pec.push(smp.kinetic);
        self.z.push(smp.z());
    }
}

struct MdRun {
    _tmp: tempfile::TempDir,
    dir: PathBuf,
    data: PathBuf,
    frames: Vec<System>,
    steps: Vec<u64>,
    observer: Observer,
    md: Md,
    /// The samples of the dumped steps after step 0.
    refs: FrameRefs,
    /// The same with the setup sample of step 0 (forces in the initial box).
    with_setup: FrameRefs,
}

/// The in-process twin of `jamflow md DATA --rate RATE --zeta ZETA --nu 1
/// --strain STRAIN --sample-every EVERY`, keeping the frames at multiples of EVERY.
fn md_run() -> MdRun {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().to_path_buf();
    let data = dir.join("start.data");
    write_data(&data, &quenched(64, 0.8, 11), "analyze test").unwrap();
    let (mut sys, _) = read_data(&data).unwrap();
    set_streaming_velocities(&mut sys, RATE, None);
    let params = MdParams::new(
        0.05,
        RATE,
        Dissipation::Drag {
            zeta: ZETA,
            nu: 1.0,
        },
    );
    let mut md = Md::new(sys, params).unwrap();
    let mut observer = Observer::new(
        ObserveConfig {
            transient_strain: 0.0,
            every: EVERY,
            ..Default::default()
        },
        md.strain(),
    )
    .unwrap();
    let total = (STRAIN / (RATE * 0.05) - 1e-9).ceil() as u64;
    let mut frames = vec![md.system()];
    let mut steps = vec![0];
    let mut refs = FrameRefs::default();
    let mut with_setup = FrameRefs::default();
    with_setup.push(md.sample());
    while md.step_count() < total {
        md.step().unwrap();
        observer.observe(&md);
        if md.step_count().is_multiple_of(EVERY) {
            // jamflow's own sample of this step (forces in the box of the previous
            // step, velocities v(t+dt)).
            let smp = md.sample();
            refs.push(smp);
            with_setup.push(smp);
            let s = md.system();
            frames.push(s);
            steps.push(md.step_count());
        }
    }
    assert!(md.strain() > 0.5, "the run must flip the tilt");
    MdRun {
        _tmp: tmp,
        dir,
        data,
        frames,
        steps,
        observer,
        md,
        refs,
        with_setup,
    }
}

/// The frames as `jamflow md` (`dt = Some(0.05)`: timed) or `jamflow qs`
/// (`None`) dumps them.
fn write_dump(path: &Path, frames: &[System], steps: &[u64], dt: Option<f64>) {
    let mut s = String::new();
    for (f, &k) in frames.iter().zip(steps) {
        write_frame(&mut s, f, k, dt.map(|dt| k as f64 * dt));
    }
    std::fs::write(path, s).unwrap();
}

fn md_options() -> Options {
    let mut o = Options::new(Mode::Md);
    o.zeta = ZETA;
    o.transient_frames = 1;
    // The runs' time step: checked against the timed dumps' ITEM: TIME, needed
    // by the LAMMPS-styled frames, which have none.
    o.dt = Some(0.05);
    o
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}
