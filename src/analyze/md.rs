//! MD mode of [`super::analyze`] (the "MD mode" rules of [`super`]): frames of
//! a sheared trajectory through [`crate::observe::Observer::observe_state`];
//! drag frames with [`crate::potential::evaluate`] and the drag power here, LF
//! frames with the MD engine's own evaluation ([`crate::dynamics::Md::sample_at`]).

use super::{
    analysis, json_err, pair_sum, radii_label, radii_of, set_common, system_at, Analysis,
    FrameStream, Loaded, Options, Particles, Provenance, RATE_TOLERANCE,
};
use crate::dynamics::{set_streaming_velocities, Dissipation, Md, MdParams};
use crate::error::{Error, Result};
use crate::geometry::ShearBox;
use crate::observe::{LedgerSummary, ObserveConfig, Observer, RunFacts, Sample};

/// Keys of the MD summary that need radii (elastic stress, energy, Z).
const MD_RADIUS_KEYS: [&str; 14] = [
    "phi",
    "eta",
    "eta_err",
    "shear_stress",
    "shear_stress_err",
    "shear_stress_blocking",
    "shear_stress_el",
    "stress_power",
    "stress_power_err",
    "z",
    "z_err",
    "e_pot",
    "p_xx",
    "p_yy",
];

/// The MD analysis of `stream` (module doc of [`super`], "MD mode").
pub(super) fn analyze_md(
    stream: &mut FrameStream,
    opts: &Options,
    particles: Option<&Particles>,
    progress: &mut dyn FnMut(u64),
    mut prov: Provenance,
) -> Result<Analysis> {
    let zeta = opts.zeta;
    let model = if opts.lf {
        Dissipation::Lf {
            zeta,
            gap: opts.lf_pairs.gap(),
        }
    } else {
        Dissipation::Drag {
            zeta,
            nu: opts.nus[0],
        }
    };
    // One frame of look-ahead for the time step and the rate inference.
    let Some(first) = stream.next_frame()? else {
        return Err(Error::param(
            "dump files",
            stream.describe(),
            "hold no frame to analyse",
        ));
    };
    let mut pending = stream.next_frame()?;
    progress(stream.bytes_read());
    let timing = Timing::of(&first, pending.as_ref(), opts, model.nu())?;
    prov.rate_source = Some(
        if timing.inferred {
            "inferred"
        } else {
            "--rate"
        }
        .into(),
    );
    prov.strain_per_step = timing.strain_per_step;
    prov.dt = Some(timing.dt);
    prov.dt_source = Some(timing.dt_source.into());
    prov.radii = radii_label(&first, particles);
    let ocfg = ObserveConfig {
        transient_strain: 0.0,
        every: 1,
        histogram: opts.histogram,
    };
    let mut obs: Option<Observer> = None;
    let mut index = 0usize;
    let (mut last_ts, mut last_strain, mut last_check) = (first.frame.timestep, first.strain, None);
    let mut phi = None;
    let mut frame = Some(first.clone());
    let mut c = Vec::new();
    while let Some(f) = frame.take() {
        index += 1;
        let step_strain = timing.check_frame(&first, &f, last_check)?;
        last_check = Some((f.frame.timestep, f.strain));
        last_ts = f.frame.timestep;
        last_strain = f.strain;
        if index > opts.transient_frames {
            let (sample, frame_phi) =
                frame_sample(&f, opts, model, &timing, step_strain, particles, &mut c)?;
            phi = frame_phi.or(phi);
            let o = match obs.as_mut() {
                Some(o) => o,
                None => obs.insert(Observer::new(ocfg, f.strain)?),
            };
            o.observe_state(&sample, model.nu(), c.iter().copied());
        }
        frame = match pending.take() {
            Some(p) => {
                pending = stream.next_frame()?;
                Some(p)
            }
            None => None,
        };
        progress(stream.bytes_read());
    }
    let Some(obs) = obs else {
        return Err(Error::param(
            "transient-frames",
            opts.transient_frames,
            format!(
                "drops every frame ({} read from {})",
                stream.frames,
                stream.describe()
            ),
        ));
    };
    set_common(&mut prov, stream, &first, last_ts);
    let summary = obs.summary_of(&RunFacts {
        n: first.frame.id.len(),
        phi: phi.unwrap_or(f64::NAN),
        rate: timing.rate,
        dt: timing.dt,
        dissipation: model,
        steps: last_ts,
        strain: last_strain,
        list_builds: 0,
        ledger: LedgerSummary {
            from_step: None,
            work: f64::NAN,
            dissipated: f64::NAN,
            delta_energy: f64::NAN,
            residual: f64::NAN,
            relative_residual: f64::NAN,
            dissipated_formula: f64::NAN,
            residual_formula: f64::NAN,
        },
    });
    prov.samples = summary.steady_samples;
    let mut doc = serde_json::to_value(&summary).map_err(json_err)?;
    let map = doc
        .as_object_mut()
        .expect("a struct serialises to an object");
    map.remove("ledger");
    map.remove("list_builds");
    if phi.is_none() {
        for k in MD_RADIUS_KEYS {
            map.remove(k);
        }
    }
    analysis(doc, obs.blocked_histogram(), prov)
}

/// The time step and the shear rate of a trajectory, and where they came from.
struct Timing {
    dt: f64,
    dt_source: &'static str,
    rate: f64,
    /// The rate was inferred from the tilts (no `--rate`).
    inferred: bool,
    /// Strain per timestep between the first two frames (`None`: one frame).
    strain_per_step: Option<f64>,
}

impl Timing {
    /// From the options and the first two frames: dt by [`time_step`]; γ̇ is
    /// the strain per step of the first two frames over dt, which `--rate` must
    /// agree with (relative [`RATE_TOLERANCE`]) when it is given; `--rate` alone
    /// when the tilt does not change between them (an unsheared box) or there
    /// is one frame (without it, an error).
    fn of(first: &Loaded, second: Option<&Loaded>, opts: &Options, nu: f64) -> Result<Self> {
        let (dt, dt_source) = time_step(first, second, opts.dt)?;
        let strain_per_step = second
            .map(|b| (b.strain - first.strain) / (b.frame.timestep - first.frame.timestep) as f64);
        let (rate, inferred) = match (opts.rate, strain_per_step, second) {
            (Some(r), Some(s), Some(b)) if s != 0.0 => {
                if (r * dt - s).abs() > RATE_TOLERANCE * s.abs() {
                    return Err(b.origin.error(format!(
                        "--rate {r:e} disagrees with the shear rate {:e} of the dump's tilts \
                         (strain per step {s:e} between the first two frames over dt = {dt} \
                         from {dt_source}; relative tolerance {RATE_TOLERANCE:e}): leave \
                         --rate out to use the tilts' rate",
                        s / dt
                    )));
                }
                (r, false)
            }
            (Some(r), _, _) => (r, false),
            (None, Some(s), _) if s != 0.0 && s.is_finite() => (s / dt, true),
            (None, _, Some(b)) => return Err(b.origin.error(
                "no strain between the first two frames: the shear rate cannot be inferred; give --rate (taken for an unsheared box: the tilt must then never change)",
            )),
            (None, _, None) => return Err(first.origin.error(
                "a single frame: the shear rate cannot be inferred from the tilt; give --rate",
            )),
        };
        if let (true, Some(b)) = (inferred, second) {
            crate::observe::viscosity_scale(rate, nu, "inferred from the tilts")
                .map_err(|e| b.origin.error(e.to_string()))?;
        }
        Ok(Timing {
            dt,
            dt_source,
            rate,
            inferred,
            strain_per_step,
        })
    }

    /// The strain per timestep of the interval ending at frame `f` (the first
    /// frame: that of the first interval; a single frame: γ̇ dt), after checking
    /// that it is that of the first two frames (relative [`RATE_TOLERANCE`]; 0
    /// exactly when they had no tilt change), whether the rate was given or
    /// inferred, since the previous check (`last`: its timestep and strain), and
    /// that `f`'s `ITEM: TIME` follows dt.
    fn check_frame(&self, first: &Loaded, f: &Loaded, last: Option<(u64, f64)>) -> Result<f64> {
        let mut step_strain = self.strain_per_step.unwrap_or(self.rate * self.dt);
        if let (Some(s0), Some((ts, g))) = (self.strain_per_step, last) {
            let s: f64 = (f.strain - g) / (f.frame.timestep - ts) as f64;
            if (s - s0).abs() > RATE_TOLERANCE * s0.abs() {
                let why = if s0 == 0.0 {
                    "the tilt did not change between the first two frames (an unsheared box, for which --rate is taken as given) but changes here"
                } else {
                    "the shear rate changes along the trajectory, and analyze takes one rate"
                };
                return Err(f.origin.error(format!(
                    "strain per step {s:e} since the previous frame differs from {s0:e} (first two frames; relative tolerance {RATE_TOLERANCE:e}): {why}"
                )));
            }
            step_strain = s;
        }
        if let (Some(t0), Some(t)) = (first.frame.time, f.frame.time) {
            let want = t0 + (f.frame.timestep - first.frame.timestep) as f64 * self.dt;
            if (t - want).abs() > TIME_TOLERANCE * want.abs().max(self.dt) {
                return Err(f.origin.error(format!(
                    "ITEM: TIME {t} is not {want} (the first frame's time plus {} per step): the time step changed along the trajectory",
                    self.dt
                )));
            }
        }
        Ok(step_strain)
    }
}

/// The observer's sample of frame `f`, with the peculiar velocities
/// `c_i = v_i − γ̇ y_i x̂` left in `c`, and φ when radii are known. Forces,
/// energy and virial are evaluated in the box of the dumped step's force
/// evaluation (the analyze module doc: the previous step's box, except at the
/// setup frame, timestep 0). Drag frames: pair sum and the drag power
/// `Γ = (ζ/A) Σ |c_i|^(1+ν)` here (without radii: kinetic part only). LF
/// frames: the MD engine's own sample (Γ and the damping stress from the
/// contacts; radii required).
fn frame_sample(
    f: &Loaded,
    opts: &Options,
    model: Dissipation,
    timing: &Timing,
    step_strain: f64,
    particles: Option<&Particles>,
    c: &mut Vec<nalgebra::Vector2<f64>>,
) -> Result<(Sample, Option<f64>)> {
    let (rate, dt, nu) = (timing.rate, timing.dt, model.nu());
    let vel = f
        .frame
        .vel
        .as_ref()
        .ok_or_else(|| f.origin.error("MD mode needs the velocity columns `vx vy`"))?;
    // Unwrapped input: wrapped into the dumped box (whose tilt the unwrapped
    // coordinates carry), the analyze module doc.
    let mut pos = f.frame.pos.clone();
    if f.frame.unwrapped {
        let dumped = f.cell()?;
        for r in &mut pos {
            dumped.wrap_position(r);
        }
    }
    let force_strain = if f.frame.timestep == 0 {
        f.strain
    } else {
        f.strain - step_strain
    };
    let cell = ShearBox::new(f.frame.side, force_strain)?;
    let area = cell.area();
    c.clear();
    let (mut kxx, mut kxy, mut kyy, mut pow) = (0.0, 0.0, 0.0, 0.0);
    for (r, v) in pos.iter().zip(vel) {
        let ci = v - ShearBox::streaming(rate, r.y);
        kxx += ci.x * ci.x;
        kxy += ci.x * ci.y;
        kyy += ci.y * ci.y;
        // The drag power (LF frames take Γ from the pair damping).
        if !opts.lf {
            let c2 = ci.norm_squared();
            pow += if nu == 1.0 {
                c2
            } else {
                c2.powf(0.5 * (1.0 + nu))
            };
        }
        c.push(ci);
    }
    let time = f.frame.time.unwrap_or(f.frame.timestep as f64 * dt);
    let radii = radii_of(f, particles)?;
    if opts.lf {
        let Some((radius, kind)) = radii else {
            return Err(f.origin.error(
                "LF frames need radii (the pair damping acts on contacts): give --data CONFIG.data or dump the `radius` column",
            ));
        };
        let mut sys = system_at(&f.origin, cell, pos, &radius, &kind)?;
        let phi = sys.packing_fraction();
        // Lab-frame velocities of the wrapped positions (`remap v`):
        // `v_i = c_i + γ̇ y_i x̂`, `c_i` from the dumped `y` above.
        set_streaming_velocities(&mut sys, rate, Some(c));
        let s = Md::sample_at(sys, MdParams::new(dt, rate, model)).map_err(|e| {
            f.origin.error(format!(
                "the LF frame is evaluated by the MD engine, which refuses it: {e}"
            ))
        })?;
        let sample = Sample {
            step: f.frame.timestep,
            time,
            strain: f.strain,
            force_strain,
            ..s
        };
        return Ok((sample, Some(phi)));
    }
    let gamma = opts.zeta * pow / area;
    let mut sample = Sample {
        step: f.frame.timestep,
        time,
        strain: f.strain,
        force_strain,
        n: pos.len(),
        area,
        rate,
        energy: 0.0,
        kinetic: 0.5 * (kxx + kyy),
        virial: [0.0; 3],
        virial_diss_xy: 0.0,
        kinetic_tensor: [kxx, kxy, kyy],
        dissipation: gamma,
        dissipation_formula: gamma,
        contacts: 0,
        damped_pairs: 0,
        max_overlap: 0.0,
    };
    let Some((radius, kind)) = radii else {
        return Ok((sample, None));
    };
    let sys = system_at(&f.origin, cell, pos, &radius, &kind)?;
    let phi = sys.packing_fraction();
    let ev = pair_sum(&sys, 0.0)?;
    sample.energy = ev.energy;
    sample.virial = [ev.virial[(0, 0)], ev.virial[(0, 1)], ev.virial[(1, 1)]];
    sample.contacts = ev.contacts as u64;
    sample.max_overlap = ev.max_overlap;
    Ok((sample, Some(phi)))
}

/// Relative tolerance of the `ITEM: TIME` checks (LAMMPS accumulates the time
/// in floating point across runs).
const TIME_TOLERANCE: f64 = 1e-9;

/// The time step and where it came from: the first two frames' `ITEM: TIME`
/// (`Δt/Δstep`), which `--dt` must then agree with; without times, `--dt`.
/// Unknown (no times, no `--dt`) is an error: a guessed time step would scale
/// the inferred rate and every time silently.
fn time_step(
    first: &Loaded,
    second: Option<&Loaded>,
    given: Option<f64>,
) -> Result<(f64, &'static str)> {
    let timed = match (first.frame.time, second) {
        (Some(t0), Some(b)) => b.frame.time.map(|t1| (t0, t1, b)),
        _ => None,
    };
    let Some((t0, t1, b)) = timed else {
        return given.map(|dt| (dt, "--dt")).ok_or_else(|| {
            let why = if first.frame.time.is_some() {
                "a single frame: its ITEM: TIME does not give the time step"
            } else {
                "the dump has no ITEM: TIME (LAMMPS: `dump_modify ID time yes`)"
            };
            first
                .origin
                .error(format!("{why}; give --dt (the run's time step)"))
        });
    };
    let dt = (t1 - t0) / (b.frame.timestep - first.frame.timestep) as f64;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(b.origin.error(format!(
            "ITEM: TIME {t1} does not come after the first frame's {t0}: no time step"
        )));
    }
    if let Some(g) = given {
        if (g - dt).abs() > TIME_TOLERANCE * dt {
            return Err(b.origin.error(format!(
                "--dt {} disagrees with the time step {} of the dump's ITEM: TIME (first two frames)",
                crate::error::readable(g),
                crate::error::readable(dt)
            )));
        }
    }
    Ok((dt, "ITEM: TIME"))
}
