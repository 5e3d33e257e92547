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

#[test]
fn md_dumps_agree_with_jamflow_md_and_its_observer() {
    let run = md_run();
    let dir = &run.dir;
    let dump = dir.join("traj.dump");
    write_dump(&dump, &run.frames, &run.steps, Some(0.05));

    // The jamflow md binary on the same data file: the same trajectory.
    let mdout = dir.join("md");
    ok(&jamflow(&[
        "md",
        run.data.to_str().unwrap(),
        "--rate",
        &RATE.to_string(),
        "--zeta",
        &ZETA.to_string(),
        "--nu",
        "1",
        "--strain",
        &STRAIN.to_string(),
        "--sample-every",
        &EVERY.to_string(),
        "--dump-every",
        &EVERY.to_string(),
        "-o",
        mdout.to_str().unwrap(),
    ]));
    let md_summary = read_json(&mdout.join("summary.json"));
    // Its own trajectory dump is exactly the frames of the in-process run.
    assert!(
        std::fs::read(mdout.join("traj.dump")).unwrap() == std::fs::read(&dump).unwrap(),
        "jamflow md --dump-every wrote other frames than the run's"
    );

    // analyze through the CLI, the rate inferred from the tilt (dt = 0.05).
    let an = dir.join("an");
    ok(&jamflow(&[
        "analyze",
        dump.to_str().unwrap(),
        "--mode",
        "md",
        "--zeta",
        &ZETA.to_string(),
        "--transient-frames",
        "1",
        "-o",
        an.to_str().unwrap(),
    ]));
    let a = read_json(&an.join("summary.json"));
    assert_eq!(
        std::fs::read_to_string(an.join("p_delta_y.csv")).unwrap(),
        std::fs::read_to_string(mdout.join("p_delta_y.csv")).unwrap(),
        "P(Δ_y) differs from jamflow md's"
    );
    assert_eq!(a["analyze"]["rate_source"], "inferred");
    close("inferred rate", a["rate"].as_f64().unwrap(), RATE, 1e-9);
    close(
        "final strain",
        a["strain"].as_f64().unwrap(),
        run.md.strain(),
        1e-9,
    );
    assert_eq!(
        a["steady_samples"].as_u64().unwrap(),
        run.steps.len() as u64 - 1
    );
    assert_eq!(a["analyze"]["radii"], "dump column radius");
    for k in ["delta_y2", "delta_pow", "delta2"] {
        let (m1, e1) = est(&a, k);
        let (m2, e2) = est(&md_summary, k);
        close(k, m1, m2, 1e-12);
        close(&format!("{k} error"), e1, e2, 1e-9);
    }
    for k in ["n", "model", "zeta", "nu", "histogram_outliers"] {
        assert_eq!(a[k], md_summary[k], "{k}");
    }
    close(
        "phi",
        a["phi"].as_f64().unwrap(),
        md_summary["phi"].as_f64().unwrap(),
        1e-14,
    );
    // The observer in process saw the same Δ.
    let obs = run.observer.summary(&run.md);
    close(
        "observer <Δ_y²>",
        est(&a, "delta_y2").0,
        obs.delta_y2.mean,
        1e-12,
    );

    // Per-frame quantities against jamflow's own samples at the dumped steps.
    let r = &run.refs;
    for (key, b) in [
        ("shear_stress_el", &r.sigma_el),
        ("shear_stress_kin", &r.sigma_kin),
        ("e_pot", &r.e_pot),
        ("k_pec", &r.k_pec),
    ] {
        let (m, e) = est(&a, key);
        close(key, m, b.mean(), 1e-10);
        close(&format!("{key} error"), e, b.error(), 1e-6);
    }
    close("z", a["z"].as_f64().unwrap(), r.z.mean(), 1e-12);
    let sigma = r.sigma_el.mean() + r.sigma_kin.mean();
    close("eta", a["eta"].as_f64().unwrap(), sigma / RATE, 1e-10);
    // Γ = (ζ/A)Σ|c|² at the dumped velocities = 2ζK/A.
    let area = run.frames[0].cell.area();
    close(
        "dissipation",
        a["dissipation"].as_f64().unwrap(),
        2.0 * ZETA * r.k_pec.mean() / area,
        1e-10,
    );
    // η sampled every 10 steps vs every step: the same within errors.
    let (e1, de1) = (a["eta"].as_f64().unwrap(), a["eta_err"].as_f64().unwrap());
    let (e2, de2) = (obs.eta, obs.eta_err);
    assert!(
        (e1 - e2).abs() < 3.0 * (de1 * de1 + de2 * de2).sqrt(),
        "eta {e1} ± {de1} vs every-step {e2} ± {de2}"
    );
    for k in ["ledger", "list_builds"] {
        assert!(a.get(k).is_none(), "{k} cannot come from a dump");
    }

    // With the setup frame (step 0): its forces are evaluated in its own box,
    // as the run's setup did, so it agrees with the run's step-0 sample too.
    let mut o = md_options();
    o.transient_frames = 0;
    let all = analyze(std::slice::from_ref(&dump), &o, None, &mut |_| {}).unwrap();
    let r = &run.with_setup;
    for (key, b) in [
        ("shear_stress_el", &r.sigma_el),
        ("shear_stress_kin", &r.sigma_kin),
        ("e_pot", &r.e_pot),
        ("k_pec", &r.k_pec),
    ] {
        close(
            &format!("{key} with step 0"),
            est(&all.summary, key).0,
            b.mean(),
            1e-10,
        );
    }
    close(
        "z with step 0",
        all.summary["z"].as_f64().unwrap(),
        r.z.mean(),
        1e-12,
    );

    // The library call gives the same document; --rate given gives the same Δ.
    let mut o = md_options();
    let lib = analyze(std::slice::from_ref(&dump), &o, None, &mut |_| {}).unwrap();
    assert_eq!(lib.summary, a);
    o.rate = Some(RATE);
    let given = analyze(std::slice::from_ref(&dump), &o, None, &mut |_| {}).unwrap();
    assert_eq!(given.histogram(), lib.histogram());
    close(
        "<Δ_y²> with --rate",
        est(&given.summary, "delta_y2").0,
        est(&a, "delta_y2").0,
        1e-9,
    );

    // Styles: image flags + shuffled rows; unwrapped xu yu; radii from a data file.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let parts = Particles::from_system(&read_data(&run.data).unwrap().0, &run.data);
    for st in [
        Style {
            unwrapped: false,
            image_flags: true,
            shuffle: true,
            velocities: true,
            radius: false,
        },
        Style {
            unwrapped: true,
            image_flags: false,
            shuffle: true,
            velocities: true,
            radius: true,
        },
    ] {
        let mut s = String::new();
        for (f, &k) in run.frames.iter().zip(&run.steps) {
            custom_frame(&mut s, f, k, st, &mut rng);
        }
        let p = dir.join("styled.dump");
        std::fs::write(&p, s).unwrap();
        let pr = if st.radius { None } else { Some(&parts) };
        let b = analyze(&[p], &md_options(), pr, &mut |_| {}).unwrap();
        assert_eq!(b.histogram(), lib.histogram(), "{st:?}: P(Δ_y)");
        for k in [
            "delta_y2",
            "delta_pow",
            "delta2",
            "shear_stress_el",
            "shear_stress_kin",
            "e_pot",
            "k_pec",
        ] {
            close(
                &format!("{st:?} {k}"),
                est(&b.summary, k).0,
                est(&lib.summary, k).0,
                1e-9,
            );
        }
        assert_eq!(b.summary["z"], lib.summary["z"], "{st:?}: Z");
        close(
            "strain",
            b.summary["strain"].as_f64().unwrap(),
            run.md.strain(),
            1e-9,
        );
    }

    // Two files, the second repeating the boundary frame.
    let cut = run.frames.len() / 2;
    let (p1, p2) = (dir.join("part1.dump"), dir.join("part2.dump"));
    write_dump(&p1, &run.frames[..=cut], &run.steps[..=cut], Some(0.05));
    write_dump(&p2, &run.frames[cut..], &run.steps[cut..], Some(0.05));
    let two = analyze(&[p1.clone(), p2.clone()], &md_options(), None, &mut |_| {}).unwrap();
    assert_eq!(two.provenance.repeated_frames_skipped, 1);
    let strip = |v: &Value| {
        let mut v = v.clone();
        v.as_object_mut().unwrap().remove("analyze");
        v
    };
    assert_eq!(strip(&two.summary), strip(&lib.summary));
    // Out of order: the error names the file, line 1 and frame 1.
    let e = analyze(&[p2.clone(), p1.clone()], &md_options(), None, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("{}:1:", p1.display())) && e.contains("frame 1") && e.contains("order"),
        "{e}"
    );
    // Without radii: no Z, no stress, no η; Δ statistics all the same.
    let mut s = String::new();
    let st = Style {
        unwrapped: false,
        image_flags: false,
        shuffle: false,
        velocities: true,
        radius: false,
    };
    for (f, &k) in run.frames.iter().zip(&run.steps) {
        custom_frame(&mut s, f, k, st, &mut rng);
    }
    let p = dir.join("noradius.dump");
    std::fs::write(&p, s).unwrap();
    let b = analyze(&[p], &md_options(), None, &mut |_| {}).unwrap();
    for k in ["z", "eta", "shear_stress_el", "e_pot"] {
        assert!(b.summary.get(k).is_none(), "{k} needs radii");
    }
    assert_eq!(b.histogram(), lib.histogram());
}

/// Mean of `f` over `samples`.
fn mean_of(samples: &[Sample], f: impl Fn(&Sample) -> f64) -> f64 {
    samples.iter().map(f).sum::<f64>() / samples.len() as f64
}

#[test]
fn md_lf_dumps_agree_with_jamflow_md_lf_samples() {
    lf_dumps_agree_with_the_run(0.0);
}

#[test]
fn md_lf_gap_dumps_agree_with_jamflow_md_lf_gap_samples() {
    lf_dumps_agree_with_the_run(0.1);
}

/// `md --lf [--lf-gap GAP]` dumps through `analyze --mode md --lf [--lf-gap
/// GAP]` against the run's own samples.
fn lf_dumps_agree_with_the_run(gap: f64) {
    // N = 128 above jamming (contacts from the start), pre-sheared to 0.45 so
    // that the run flips the tilt (contacts across y = L with the Lees–Edwards
    // velocity jump), every step dumped and sampled.
    const RATE_LF: f64 = 1e-2;
    const ZETA_LF: f64 = 0.5;
    const STEPS: u64 = 300;
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (start, data) = sheared_start(dir, (128, 0.85, 3), 0.45);
    let strain = STEPS as f64 * RATE_LF * 0.05;
    let mdout = dir.join("md");
    let gap_s = gap.to_string();
    ok(&jamflow(&[
        "md",
        data.to_str().unwrap(),
        "--rate",
        &RATE_LF.to_string(),
        "--zeta",
        &ZETA_LF.to_string(),
        "--lf",
        "--lf-gap",
        &gap_s,
        "--strain",
        &strain.to_string(),
        "--sample-every",
        "1",
        "--dump-every",
        "1",
        "-o",
        mdout.to_str().unwrap(),
    ]));
    let dump = mdout.join("traj.dump");

    // The in-process twin (the same code and parameters; its frames are the
    // binary's dump byte for byte): the run's own sample of every step, and the
    // engine's evaluation of the dumped state itself (`Md::sample_at`: forces in
    // the step's force box, the dissipative ones at the dumped velocities v(t+dt)
    // instead of the run's v(t+dt/2)).
    let (mut sys, _) = read_data(&data).unwrap();
    set_streaming_velocities(&mut sys, RATE_LF, None);
    let params = MdParams::new(0.05, RATE_LF, Dissipation::Lf { zeta: ZETA_LF, gap });
    let mut md = Md::new(sys, params).unwrap();
    let (mut text, mut run, mut at) = (String::new(), Vec::new(), Vec::new());
    loop {
        let smp = *md.sample();
        let frame = md.system();
        write_frame(
            &mut text,
            &frame,
            md.step_count(),
            Some(md.step_count() as f64 * 0.05),
        );
        let mut box_of_forces = frame;
        box_of_forces.cell.set_strain(smp.force_strain);
        at.push(Md::sample_at(box_of_forces, params).unwrap());
        run.push(smp);
        if md.step_count() == STEPS {
            break;
        }
        md.step().unwrap();
    }
    assert!(
        std::fs::read(&dump).unwrap() == text.as_bytes(),
        "jamflow md --lf --dump-every 1 wrote other frames than the run's"
    );
    assert!(
        start.cell.flips() != md.system().cell.flips(),
        "the run must flip the tilt"
    );
    assert_eq!(run.len() as u64, STEPS + 1);
    // At the setup frame the run's forces saw the dumped velocities: the same state.
    for (k, (a, b)) in [
        ("virial_xy", (at[0].virial[1], run[0].virial[1])),
        (
            "virial_diss_xy",
            (at[0].virial_diss_xy, run[0].virial_diss_xy),
        ),
        ("dissipation", (at[0].dissipation, run[0].dissipation)),
    ] {
        close(&format!("step 0 {k}"), a, b, 1e-12);
    }
    // The applied power and the formula coincide at the velocities the forces saw.
    for s in &at {
        close(
            "Γ applied vs formula",
            s.dissipation,
            s.dissipation_formula,
            1e-12,
        );
    }

    // analyze --lf of the binary's dump, every frame (the setup frame included).
    let an = dir.join("an");
    ok(&jamflow(&[
        "analyze",
        dump.to_str().unwrap(),
        "--mode",
        "md",
        "--lf",
        "--lf-gap",
        &gap_s,
        "--zeta",
        &ZETA_LF.to_string(),
        "-o",
        an.to_str().unwrap(),
    ]));
    let a = read_json(&an.join("summary.json"));
    assert_eq!(a["model"], "lf");
    assert_eq!(a["lf_gap"].as_f64(), Some(gap));
    assert_eq!(a["nu"].as_f64(), Some(1.0));
    assert_eq!(a["steady_samples"].as_u64(), Some(STEPS + 1));
    close("inferred rate", a["rate"].as_f64().unwrap(), RATE_LF, 1e-9);
    // The run's own samples, to rounding: everything but the dissipative forces.
    let cons = |s: &Sample| s.sigma_el() - s.sigma_diss();
    close(
        "conservative σ_el",
        est(&a, "shear_stress_el").0 - est(&a, "shear_stress_diss").0,
        mean_of(&run, cons),
        1e-10,
    );
    for (key, f) in [
        ("shear_stress_kin", Sample::sigma_kin as fn(&Sample) -> f64),
        ("e_pot", |s: &Sample| s.energy),
        ("k_pec", |s: &Sample| s.kinetic),
    ] {
        close(key, est(&a, key).0, mean_of(&run, f), 1e-10);
    }
    close(
        "z",
        a["z"].as_f64().unwrap(),
        mean_of(&run, Sample::z),
        1e-12,
    );
    // The dissipative parts: the engine's evaluation of the same dumped states.
    let sigma = |(r, s): (&Sample, &Sample)| cons(r) + s.sigma_diss() + r.sigma_kin();
    let pairs = || run.iter().zip(&at);
    let want_sigma = pairs().map(sigma).sum::<f64>() / run.len() as f64;
    close(
        "shear_stress",
        a["shear_stress"].as_f64().unwrap(),
        want_sigma,
        1e-10,
    );
    close(
        "eta",
        a["eta"].as_f64().unwrap(),
        want_sigma / RATE_LF,
        1e-10,
    );
    close(
        "shear_stress_diss",
        est(&a, "shear_stress_diss").0,
        mean_of(&at, Sample::sigma_diss),
        1e-10,
    );
    close(
        "dissipation",
        a["dissipation"].as_f64().unwrap(),
        mean_of(&at, |s| s.dissipation),
        1e-10,
    );
    close(
        "dissipation_formula",
        est(&a, "dissipation_formula").0,
        mean_of(&at, |s| s.dissipation_formula),
        1e-10,
    );
    // Against the run's half-step values: equal in the mean up to O(dt) (the
    // drag analysis of the same dump, the old behaviour, is far off).
    let gamma_run = mean_of(&run, |s| s.dissipation);
    let gamma = a["dissipation"].as_f64().unwrap();
    let diss_run = mean_of(&run, Sample::sigma_diss);
    let diss = est(&a, "shear_stress_diss").0;
    eprintln!(
        "LF analyze vs the run's samples: Γ {gamma:e} vs {gamma_run:e} (rel {:.2e}), σ_diss {diss:e} vs {diss_run:e} (rel {:.2e})",
        rel(gamma, gamma_run),
        rel(diss, diss_run)
    );
    assert!(rel(gamma, gamma_run) < 0.1 && rel(diss, diss_run) < 0.1);
    let mut drag = Options::new(Mode::Md);
    drag.zeta = ZETA_LF;
    let d = analyze(std::slice::from_ref(&dump), &drag, None, &mut |_| {}).unwrap();
    assert!(
        rel(d.summary["dissipation"].as_f64().unwrap(), gamma_run) > 0.5,
        "drag Γ of an LF run"
    );
    // The library call gives the same document.
    let mut o = Options::new(Mode::Md);
    o.zeta = ZETA_LF;
    o.lf = true;
    o.lf_pairs = if gap > 0.0 {
        LfPairs::Gap(gap)
    } else {
        LfPairs::Overlap
    };
    let lib = analyze(std::slice::from_ref(&dump), &o, None, &mut |_| {}).unwrap();
    assert_eq!(lib.summary, a);

    // --lf with --nu is a usage error; so is --lf in QS mode. Nothing is written.
    for extra in [&["--mode", "md", "--nu", "1"][..], &["--mode", "qs"][..]] {
        let out = dir.join("refused");
        let mut args = vec!["analyze", dump.to_str().unwrap(), "--lf", "-o"];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        let o = jamflow(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{extra:?} must be refused");
        assert!(err.contains("--lf"), "{err}");
        assert!(!out.exists());
    }
}

/// LAMMPS's golden MD runs (golden/md/, LAMMPS 29 Sep 2021): `analyze` of its
/// own dumps reproduces its own thermo output. Drag (ν = 1): the virial and the
/// total `P_xy` at every dumped step (setup frame included), as means over the
/// 21 frames. LF: the setup frame alone, where granular damping saw the dumped
/// velocities, so its virial includes the dissipative pair forces exactly.
#[test]
fn lammps_golden_dumps_reproduce_lammps_thermo() {
    let golden = Path::new(env!("CARGO_MANIFEST_DIR")).join("golden/md");
    let thermo = |case: &str| -> Vec<(u64, f64, f64)> {
        let text = std::fs::read_to_string(golden.join(case).join("lammps_thermo.csv")).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("step,xy,pxx_virial,pyy_virial,pxy_virial,pxy_total")
        );
        lines
            .map(|l| {
                let v: Vec<&str> = l.split(',').collect();
                (
                    v[0].parse().unwrap(),
                    v[4].parse().unwrap(),
                    v[5].parse().unwrap(),
                )
            })
            .collect()
    };
    let parts = |case: &str| {
        let p = golden.join(case).join("input.data");
        Particles::from_system(&read_data(&p).unwrap().0, &p)
    };
    // Drag, every frame.
    let case = "traj_nu1";
    let mut o = Options::new(Mode::Md);
    o.zeta = 0.1;
    let dump = golden.join(case).join("lammps.dump");
    let a = analyze(&[dump], &o, Some(&parts(case)), &mut |_| {}).unwrap();
    // The time step from LAMMPS's ITEM: TIME, the rate from the tilts.
    assert_eq!(a.summary["analyze"]["dt_source"], "ITEM: TIME");
    let dt = a.summary["analyze"]["dt"].as_f64().unwrap();
    assert!((dt - 0.05).abs() < 1e-12, "dt {dt}");
    let rate = a.summary["rate"].as_f64().unwrap();
    assert!((rate - 0.01).abs() < 1e-9 * 0.01, "rate {rate}");
    let rows: Vec<_> = thermo(case)
        .into_iter()
        .filter(|r| r.0 % 100 == 0)
        .collect();
    assert_eq!(
        a.summary["steady_samples"].as_u64(),
        Some(rows.len() as u64)
    );
    let n = rows.len() as f64;
    let scale = rows.iter().map(|r| r.1.abs()).fold(0.0, f64::max);
    let pxy_virial = rows.iter().map(|r| r.1).sum::<f64>() / n;
    let pxy_total = rows.iter().map(|r| r.2).sum::<f64>() / n;
    let d = (est(&a.summary, "shear_stress_el").0 + pxy_virial).abs();
    assert!(d < 1e-12 * scale, "{case}: σ_el vs pxy_virial: {d:e}");
    let d = (a.summary["shear_stress"].as_f64().unwrap() + pxy_total).abs();
    assert!(d < 1e-12 * scale, "{case}: σ vs pxy_total: {d:e}");

    // LF, the setup frame (its 11 + 128 lines) with the run's rate and time
    // step (one frame's ITEM: TIME does not give it).
    let case = "traj_lf";
    let text = std::fs::read_to_string(golden.join(case).join("lammps.dump")).unwrap();
    let first: String = text
        .lines()
        .take(11 + 128)
        .map(|l| format!("{l}\n"))
        .collect();
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("setup.dump");
    std::fs::write(&p, first).unwrap();
    let mut o = Options::new(Mode::Md);
    o.zeta = 0.1;
    o.lf = true;
    o.rate = Some(0.01);
    o.dt = Some(0.05);
    let a = analyze(&[p], &o, Some(&parts(case)), &mut |_| {}).unwrap();
    let (step, pv, pt) = thermo(case)[0];
    assert_eq!(
        (step, a.summary["analyze"]["first_timestep"].as_u64()),
        (0, Some(0))
    );
    let sd = est(&a.summary, "shear_stress_diss").0;
    assert!(
        sd.abs() > 1e-2 * pv.abs(),
        "the damping is part of it: {sd:e}"
    );
    let d = (est(&a.summary, "shear_stress_el").0 + pv).abs();
    assert!(
        d < 1e-12 * pv.abs(),
        "{case}: σ_el vs pxy_virial at step 0: {d:e}"
    );
    let d = (a.summary["shear_stress"].as_f64().unwrap() + pt).abs();
    assert!(
        d < 1e-12 * pt.abs(),
        "{case}: σ vs pxy_total at step 0: {d:e}"
    );
}

#[test]
fn qs_frames_agree_with_the_qs_observer_through_a_flip() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (mut sys, data) = sheared_start(dir, (64, 0.84, 4), 0.49);
    let params = QsParams {
        gamma0: 1e-3,
        ..QsParams::default()
    };
    let cfg = QsObserveConfig {
        zeta: 0.1,
        ..QsObserveConfig::default()
    };
    let mut obs = QsObserver::new(cfg, sys.len(), sys.cell.area()).unwrap();
    let mut frames = vec![sys.clone()];
    let steps = 25u64;
    for k in 1..=steps {
        let r = step(&mut sys, &params, k).unwrap();
        obs.observe(&r);
        frames.push(sys.clone());
    }
    assert!(
        frames[0].cell.flips() != sys.cell.flips(),
        "the run must flip"
    );
    let want = serde_json::to_value(obs.summary()).unwrap();
    assert!(est(&want, "eta_qs_lf").0 > 0.0 && est(&want, "z").0 > 3.0);
    assert!(est(&want, "delta_y2").0 > 0.1);
    // `jamflow qs --dump-every 1` writes exactly these frames (timestep = step).
    let qsout = dir.join("qs");
    ok(&jamflow(&[
        "qs",
        data.to_str().unwrap(),
        "--steps",
        &steps.to_string(),
        "--gamma0",
        "1e-3",
        "--zeta",
        "0.1",
        "--dump-every",
        "1",
        "-o",
        qsout.to_str().unwrap(),
    ]));
    let own = dir.join("own.dump");
    write_dump(&own, &frames, &(0..=steps).collect::<Vec<_>>(), None);
    assert!(
        std::fs::read(qsout.join("traj.dump")).unwrap() == std::fs::read(&own).unwrap(),
        "jamflow qs --dump-every 1 wrote other frames than the run's"
    );
    // Timesteps as a LAMMPS minimisation leaves them (non-decreasing).
    let ts: Vec<u64> = (0..=steps).map(|k| 7 * k).collect();

    let dump = dir.join("qs.dump");
    write_dump(&dump, &frames, &ts, None);
    let out = dir.join("an");
    ok(&jamflow(&[
        "analyze",
        dump.to_str().unwrap(),
        "--mode",
        "qs",
        "--zeta",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ]));
    let got = read_json(&out.join("summary.json"));
    let check = |got: &Value, tol: f64| {
        assert_eq!(got["steps"], want["steps"]);
        for key in ["eta_qs", "eta_qs_y"] {
            for nu in ["0.6667", "1", "1.3333"] {
                let (a, b) = (&got[key][nu], &want[key][nu]);
                close(
                    &format!("{key}[{nu}]"),
                    a["mean"].as_f64().unwrap(),
                    b["mean"].as_f64().unwrap(),
                    tol,
                );
                close(
                    &format!("{key}[{nu}] err"),
                    a["err"].as_f64().unwrap(),
                    b["err"].as_f64().unwrap(),
                    1e3 * tol,
                );
            }
        }
        for key in ["eta_qs_lf", "delta_y2", "delta2", "delta_y_rms"] {
            close(key, est(got, key).0, est(&want, key).0, tol);
        }
        for key in ["z_affine", "z"] {
            assert_eq!(got[key]["mean"], want[key]["mean"], "{key}");
        }
        close("energy", est(got, "energy").0, est(&want, "energy").0, 1e-9);
        for key in ["n", "area", "zeta", "histogram_outliers"] {
            assert_eq!(got[key], want[key], "{key}");
        }
        close("gamma0", got["gamma0"].as_f64().unwrap(), 1e-3, 1e-9);
        close(
            "strain",
            got["strain"].as_f64().unwrap(),
            sys.cell.strain(),
            1e-9,
        );
        assert!(got.get("stop_reasons").is_none());
    };
    check(&got, 1e-9);
    let hist_ref = obs.histogram();
    let csv = std::fs::read_to_string(out.join("p_delta_y.csv")).unwrap();
    assert_eq!(csv, hist_ref.to_csv(), "P(Δ_y) of the QS run");

    // Unwrapped xu yu with random images, shuffled rows, radii from the data file.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut s = String::new();
    let st = Style {
        unwrapped: true,
        image_flags: false,
        shuffle: true,
        velocities: false,
        radius: false,
    };
    for (f, &k) in frames.iter().zip(&ts) {
        custom_frame(&mut s, f, k, st, &mut rng);
    }
    let p = dir.join("qs_unwrapped.dump");
    std::fs::write(&p, s).unwrap();
    let parts = Particles::from_system(&read_data(&data).unwrap().0, &data);
    let mut o = Options::new(Mode::Qs);
    o.zeta = 0.1;
    let u = analyze(std::slice::from_ref(&p), &o, Some(&parts), &mut |_| {}).unwrap();
    check(&u.summary, 1e-9);
    assert_eq!(u.summary["analyze"]["coordinates"], "xu yu");
    // No radii: a clear error.
    let e = analyze(&[p], &o, None, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("needs radii") && e.contains("frame 1"), "{e}");
    // Transient frames: the first step used is between frames K+1 and K+2.
    o.transient_frames = 5;
    let t = analyze(&[dump], &o, None, &mut |_| {}).unwrap();
    assert_eq!(t.summary["steps"].as_u64().unwrap(), steps - 5);
}

/// A small MD dump of 4 frames of 6 atoms (9 header + 6 rows = 15 lines each),
/// 10 timesteps and a strain of 0.001 apart.
fn small_dump() -> String {
    dump_sheared_by(&[0.001; 3])
}

/// Frames of 6 atoms 10 timesteps apart, frame `k + 1` sheared by
/// `increments[k]` from frame `k`.
fn dump_sheared_by(increments: &[f64]) -> String {
    let mut sys = System::bidisperse(6, 0.5, 3).unwrap();
    for (k, v) in sys.vel.iter_mut().enumerate() {
        *v = Vec2::new(0.01 * k as f64, -0.02);
    }
    let mut s = String::new();
    write_frame(&mut s, &sys, 0, None);
    for (k, d) in increments.iter().enumerate() {
        sys.shear_affinely(*d);
        write_frame(&mut s, &sys, 10 * (k as u64 + 1), None);
    }
    s
}

#[test]
fn the_shear_rate_is_inferred_from_the_tilts_and_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let p = dir.join("small.dump");
    std::fs::write(&p, small_dump()).unwrap();
    // Inferred: strain per step over dt, 0.001 / (10 × 0.05); or given.
    let v = analyze_md_ok(dir, &p, &["--dt", "0.05"], "inferred");
    close("rate", v["rate"].as_f64().unwrap(), 0.002, 1e-9);
    assert_eq!(v["analyze"]["rate_source"], "inferred");
    let v = analyze_md_ok(dir, &p, &["--dt", "0.05", "--rate", "0.003"], "given");
    assert_eq!(v["rate"].as_f64(), Some(0.003));
    assert_eq!(v["analyze"]["rate_source"], "--rate");
    // One frame: nothing to infer from; --rate makes it analysable.
    let p = dir.join("one.dump");
    let one: String = small_dump()
        .lines()
        .take(15)
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&p, one).unwrap();
    expect_failure(
        dir,
        &p,
        &["a single frame: the shear rate cannot be inferred from the tilt; give --rate".into()],
    );
    analyze_md_ok(dir, &p, &["--dt", "0.05", "--rate", "0.002"], "one");
    // No strain between the first two frames: refused, naming frame 2 (line 16).
    let p = dir.join("still.dump");
    std::fs::write(&p, dump_sheared_by(&[0.0, 0.001, 0.001])).unwrap();
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:16:", p.display()),
            "no strain between the first two frames".into(),
        ],
    );
    // A rate that changes along the trajectory (frame 4) is refused when
    // inferred, and accepted when given (the given rate is the model's).
    let p = dir.join("changed.dump");
    std::fs::write(&p, dump_sheared_by(&[0.001, 0.001, 0.003])).unwrap();
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:46:", p.display()),
            "frame 4".into(),
            "since the previous frame differs from 1e-4 (first two frames)".into(),
        ],
    );
    analyze_md_ok(dir, &p, &["--dt", "0.05", "--rate", "0.002"], "changed");
}

/// Writes `lines` to `path` with token `col` (space-separated) of line `row`
/// (0-based; atom 4's row of frame 2 in the test below) replaced by `value`.
fn write_with_token(path: &Path, lines: &[&str], row: usize, col: usize, value: &str) {
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    let mut tok: Vec<&str> = lines[row].split(' ').collect();
    assert_eq!(tok[0], "4", "test setup: the row of atom 4");
    tok[col] = value;
    out[row] = tok.join(" ");
    std::fs::write(path, out.join("\n") + "\n").unwrap();
}

/// Runs `analyze DUMP --mode md ARGS -o DIR/NAME`.
fn analyze_md(dir: &Path, dump: &Path, args: &[&str], name: &str) -> std::process::Output {
    let out = dir.join(name);
    let mut argv = vec!["analyze", dump.to_str().unwrap(), "--mode", "md"];
    argv.extend_from_slice(args);
    argv.extend(["-o", out.to_str().unwrap()]);
    jamflow(&argv)
}

/// [`analyze_md`] succeeds; its summary.json.
fn analyze_md_ok(dir: &Path, dump: &Path, args: &[&str], name: &str) -> Value {
    ok(&analyze_md(dir, dump, args, name));
    read_json(&dir.join(name).join("summary.json"))
}

/// `analyze --mode md --dt 0.05` of `dump` fails naming every needle.
fn expect_failure(dir: &Path, dump: &Path, needles: &[String]) {
    expect_failure_with(dir, dump, &["--dt", "0.05"], needles)
}

fn expect_failure_with(dir: &Path, dump: &Path, args: &[&str], needles: &[String]) {
    let out = dir.join("out");
    let o = analyze_md(dir, dump, args, "out");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "must fail: {err}");
    for n in needles {
        assert!(err.contains(n.as_str()), "`{n}` missing in: {err}");
    }
    assert!(!out.exists(), "no output may be written");
}

#[test]
fn truncated_and_malformed_dumps_name_file_frame_and_line() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let text = small_dump();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 60);

    // Truncated inside the atom rows of frame 3 (lines 31..45): 40 lines kept.
    let p = dir.join("cut.dump");
    let cut: String = lines[..40].iter().map(|l| format!("{l}\n")).collect();
    std::fs::write(&p, cut).unwrap();
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:40:", p.display()),
            "frame 3".into(),
            "truncated".into(),
        ],
    );

    // A malformed velocity in frame 2, row of atom 4 (line 15 + 9 + 4 = 28).
    let p = dir.join("bad.dump");
    write_with_token(&p, &lines, 27, 5, "0.0.3"); // vx
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:28:", p.display()),
            "frame 2".into(),
            "vx".into(),
            "0.0.3".into(),
        ],
    );

    // One byte that is not UTF-8 in the same row: named with its line and frame.
    let p = dir.join("bad8.dump");
    let mut bytes = Vec::new();
    for (k, l) in lines.iter().enumerate() {
        bytes.extend_from_slice(l.as_bytes());
        if k == 27 {
            bytes.push(0xff);
        }
        bytes.push(b'\n');
    }
    std::fs::write(&p, bytes).unwrap();
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:28:", p.display()),
            "frame 2".into(),
            "invalid UTF-8".into(),
        ],
    );

    // A coordinate so far outside the box that f64 cannot wrap it (frame 2,
    // atom 4): refused, naming the frame (by the line of its `ITEM: TIMESTEP`).
    let p = dir.join("far.dump");
    write_with_token(&p, &lines, 27, 3, "8e17"); // y (columns: id type x y z vx vy vz radius)
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:16:", p.display()),
            "frame 2".into(),
            "position y".into(),
            "box lengths".into(),
        ],
    );

    // A frame whose atom count differs (frame 4 has an atom fewer): named by the
    // line of its `ITEM: TIMESTEP`.
    let p = dir.join("short.dump");
    let mut s: Vec<String> = lines[..45].iter().map(|l| l.to_string()).collect();
    s.extend(lines[45..].iter().map(|l| l.to_string()));
    s[48] = "5".into(); // NUMBER OF ATOMS of frame 4
    s.remove(59);
    std::fs::write(&p, s.join("\n") + "\n").unwrap();
    expect_failure(
        dir,
        &p,
        &[
            format!("{}:46:", p.display()),
            "frame 4".into(),
            "5 atoms".into(),
        ],
    );

    // A valid dump passes (and the rate is inferred from --dt).
    let p = dir.join("good.dump");
    std::fs::write(&p, &text).unwrap();
    let v = analyze_md_ok(dir, &p, &["--dt", "0.05"], "good");
    close(
        "rate",
        v["rate"].as_f64().unwrap(),
        0.001 / (10.0 * 0.05),
        1e-9,
    );
    assert_eq!(v["analyze"]["dt_source"], "--dt");

    // Without ITEM: TIME and without --dt the time step is unknown: refused
    // (not guessed), naming the first frame — also when --rate is given.
    for args in [&[][..], &["--rate", "0.002"][..]] {
        expect_failure_with(
            dir,
            &p,
            args,
            &[
                format!("{}:1:", p.display()),
                "no ITEM: TIME".into(),
                "--dt".into(),
            ],
        );
    }
}

#[test]
fn the_time_step_comes_from_item_time_and_is_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // The frames of small_dump timed with dt = 0.02 (LAMMPS's `time yes`).
    let timed = |dt: f64, bad: Option<(u64, f64)>| -> String {
        let mut out = String::new();
        let mut k = 0u64;
        for frame in small_dump().split_inclusive("ITEM: TIMESTEP\n") {
            if frame.ends_with("ITEM: TIMESTEP\n") {
                let t = match bad {
                    Some((at, t)) if at == k => t,
                    _ => 10.0 * k as f64 * dt,
                };
                let head = frame.strip_suffix("ITEM: TIMESTEP\n").unwrap();
                out.push_str(&format!("{head}ITEM: TIME\n{t:?}\nITEM: TIMESTEP\n"));
                k += 1;
            } else {
                out.push_str(frame);
            }
        }
        out
    };
    let p = dir.join("timed.dump");
    std::fs::write(&p, timed(0.02, None)).unwrap();
    let v = analyze_md_ok(dir, &p, &[], "timed");
    close(
        "rate",
        v["rate"].as_f64().unwrap(),
        0.001 / (10.0 * 0.02),
        1e-9,
    );
    assert_eq!(v["analyze"]["dt_source"], "ITEM: TIME");
    close("dt", v["analyze"]["dt"].as_f64().unwrap(), 0.02, 1e-12);
    // A --dt that disagrees with the times is refused, naming frame 2 (line 18:
    // frames of 17 lines); one that agrees is accepted.
    expect_failure(
        dir,
        &p,
        &[format!("{}:18:", p.display()), "--dt 0.05 disagrees".into()],
    );
    let v = analyze_md_ok(dir, &p, &["--dt", "0.02"], "timed2");
    assert_eq!(v["analyze"]["dt_source"], "ITEM: TIME");
    // ζ is not in a dump either: without --zeta, ζ = 1 with a warning.
    for (zeta, warned) in [(None, true), (Some("0.1"), false)] {
        let out = dir.join("zeta");
        let args: Vec<&str> = zeta.map(|z| ["--zeta", z]).into_iter().flatten().collect();
        let o = analyze_md(dir, &p, &args, "zeta");
        ok(&o);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            err.contains("no --zeta given, ζ = 1 assumed"),
            warned,
            "{err}"
        );
        let z = read_json(&out.join("summary.json"))["zeta"].as_f64();
        assert_eq!(z, Some(zeta.map_or(1.0, |z| z.parse().unwrap())));
        std::fs::remove_dir_all(&out).unwrap();
    }
    // A time step that changes along the trajectory (frame 3's time) is refused.
    let p = dir.join("changed.dump");
    std::fs::write(&p, timed(0.02, Some((2, 0.5)))).unwrap();
    expect_failure_with(
        dir,
        &p,
        &[],
        &[
            format!("{}:35:", p.display()),
            "frame 3".into(),
            "time step changed".into(),
        ],
    );
    // Times in some frames only.
    let p = dir.join("mixed.dump");
    let t = timed(0.02, None);
    let cut = t.rfind("ITEM: TIME\n").unwrap();
    let mixed = format!(
        "{}{}",
        &t[..cut],
        &t[cut..].replacen("ITEM: TIME\n0.6\n", "", 1)
    );
    assert!(mixed.len() < t.len());
    std::fs::write(&p, mixed).unwrap();
    expect_failure_with(
        dir,
        &p,
        &[],
        &[
            "frame 4".into(),
            "has no ITEM: TIME and the first frame has one".into(),
        ],
    );
}
