//! QS mode of [`super::analyze`] (the "QS mode" rules of [`super`]):
//! consecutive frames as the states before and after one QS step, through
//! [`crate::qs::observe::QsObserver::observe`].

use super::{
    analysis, json_err, pair_sum, radii_label, radii_of, set_common, system_at, Analysis,
    FrameStream, Loaded, Options, Particles, Provenance,
};
use crate::error::{Error, Result};
use crate::geometry::{ShearBox, Vec2};
use crate::minimize::{Outcome, Stop};
use crate::qs::observe::{QsObserveConfig, QsObserver};
use crate::qs::{lf_pair_set, LfPairs, StepRecord, StepResult};

/// Skin of the QS pair lists (that of [`crate::qs::QsParams::default`]).
const QS_SKIN: f64 = 0.05;

/// Keys of a `jamflow qs` summary that only the minimiser knows.
const QS_MINIMIZER_KEYS: [&str; 5] = [
    "unconverged_steps",
    "stop_reasons",
    "force_evaluations",
    "force_evaluations_per_step",
    "iterations",
];

/// One QS step from the frames before (`b`) and after (`a`) it (the QS rules of [`super`]).
pub fn qs_step(
    b: &Loaded,
    a: &Loaded,
    radius: &[f64],
    kind: &[u32],
    lf_pairs: LfPairs,
    index: u64,
) -> Result<StepResult> {
    let gamma0 = a.strain - b.strain;
    if gamma0 == 0.0 {
        return Err(a
            .origin
            .error("no strain since the previous frame: QS mode needs one frame per QS step"));
    }
    let cell = a.cell()?;
    let affine: Vec<Vec2> = b
        .frame
        .pos
        .iter()
        .map(|r| Vec2::new(r.x + ShearBox::affine_shift(gamma0, r.y), r.y))
        .collect();
    let inv = 1.0 / gamma0;
    let delta: Vec<Vec2> = a
        .frame
        .pos
        .iter()
        .zip(&affine)
        .map(|(ra, r0)| cell.minimum_image(ra - r0) * inv)
        .collect();
    let sys_affine = system_at(&a.origin, cell, affine, radius, kind)?;
    let ev = pair_sum(&sys_affine, QS_SKIN)?;
    let (energy_affine, contacts_affine, max_overlap_affine) =
        (ev.energy, ev.contacts as u64, ev.max_overlap);
    let lf = lf_pair_set(&sys_affine, lf_pairs)?;
    let sys_after = system_at(&a.origin, cell, a.frame.pos.clone(), radius, kind)?;
    let ev = pair_sum(&sys_after, QS_SKIN)?;
    // A dump holds no minimiser bookkeeping: zero counts, and the stop keys are
    // left out of the summary.
    let none = Outcome {
        stop: Stop::ZeroEnergy,
        iterations: 0,
        evaluations: 0,
        energy: ev.energy,
        max_force: 0.0,
        force_norm: 0.0,
        curvatures: 0,
    };
    let record = StepRecord::new(
        index,
        a.strain,
        (energy_affine, contacts_affine, max_overlap_affine),
        &ev,
        &delta,
        &lf,
        &none,
    );
    Ok(StepResult { record, delta, lf })
}

/// The QS analysis of `stream`: one step per pair of consecutive frames
/// (module doc of [`super`], "QS mode").
pub(super) fn analyze_qs(
    stream: &mut FrameStream,
    opts: &Options,
    particles: Option<&Particles>,
    progress: &mut dyn FnMut(u64),
    mut prov: Provenance,
) -> Result<Analysis> {
    let mut first: Option<Loaded> = None;
    let mut prev: Option<Loaded> = None;
    let mut consts: Option<(Vec<f64>, Vec<u32>)> = None;
    let mut obs: Option<QsObserver> = None;
    let mut index = 0usize;
    let (mut last_ts, mut last_strain) = (0, f64::NAN);
    let (mut g_min, mut g_max, mut g_sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    let mut d_max = 0.0f64;
    let mut steps = 0u64;
    while let Some(f) = stream.next_frame()? {
        progress(stream.bytes_read());
        index += 1;
        last_ts = f.frame.timestep;
        last_strain = f.strain;
        if first.is_none() {
            prov.radii = radii_label(&f, particles);
            first = Some(f.clone());
        }
        if index <= opts.transient_frames {
            continue;
        }
        let (radius, kind) = match radii_of(&f, particles)? {
            Some(rk) => rk,
            None => {
                return Err(f.origin.error(
                    "QS mode needs radii: give --data CONFIG.data or dump the `radius` column",
                ))
            }
        };
        if let Some((r0, _)) = &consts {
            if let Some(k) = (0..r0.len()).find(|&k| r0[k] != radius[k]) {
                return Err(f.origin.error(format!(
                    "atom id {} changed its radius from {} to {}",
                    f.frame.id[k], r0[k], radius[k]
                )));
            }
        }
        if let Some(b) = prev.take() {
            steps += 1;
            let r = qs_step(&b, &f, &radius, &kind, opts.lf_pairs, steps)?;
            g_sum += f.strain - b.strain;
            let g = (f.strain - b.strain).abs();
            g_min = g_min.min(g);
            g_max = g_max.max(g);
            d_max = d_max.max(r.record.delta_max);
            let o = match obs.as_mut() {
                Some(o) => o,
                None => {
                    let cfg = QsObserveConfig {
                        zeta: opts.zeta,
                        nus: opts.nus.clone(),
                        histogram: opts.histogram,
                        // `--transient-frames` frames never reach the observer.
                        transient_steps: 0,
                    };
                    obs.insert(QsObserver::new(cfg, f.frame.id.len(), f.cell()?.area())?)
                }
            };
            o.observe(&r);
        }
        consts = Some((radius, kind));
        prev = Some(f);
    }
    let first =
        first.ok_or_else(|| Error::param("dump files", stream.describe(), "hold no frame"))?;
    let Some(obs) = obs else {
        return Err(Error::param(
            "dump files",
            format!("{} ({} frames)", stream.describe(), stream.frames),
            format!(
                "QS mode needs at least two frames after the {} transient ones",
                opts.transient_frames
            ),
        ));
    };
    set_common(&mut prov, stream, &first, last_ts);
    prov.samples = steps;
    prov.gamma0_min = Some(g_min);
    prov.gamma0_max = Some(g_max);
    prov.delta_bound = Some(first.frame.side / (2.0 * g_max));
    prov.delta_max = Some(d_max);
    let (radius, _) = consts.expect("radii of the frames");
    let area = first.frame.side * first.frame.side;
    let phi = crate::system::disk_area(&radius) / area;
    let summary = obs.summary();
    let mut doc = serde_json::to_value(&summary).map_err(json_err)?;
    let map = doc
        .as_object_mut()
        .expect("a struct serialises to an object");
    for k in QS_MINIMIZER_KEYS {
        map.remove(k);
    }
    map.insert("phi".into(), phi.into());
    map.insert("side".into(), first.frame.side.into());
    map.insert("gamma0".into(), (g_sum / steps as f64).into());
    map.insert("strain".into(), last_strain.into());
    map.insert(
        "lf_pairs".into(),
        match opts.lf_pairs {
            LfPairs::Overlap => "overlap after the affine move".to_string(),
            LfPairs::Gap(h) => format!("gap < {h} after the affine move"),
        }
        .into(),
    );
    analysis(doc, obs.blocked_histogram(), prov)
}
