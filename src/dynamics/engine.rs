//! The MD engine: state, one step in LAMMPS's order, sampling, guard rails and
//! the energy ledger (contract in [`crate::dynamics`]).
//!
//! Ledger contract ([`Ledger`]): with `E = K_pec + U` (U of the step's force
//! evaluation), per step
//! `W += γ̇ A dt (σ_n + σ_{n+1})/2`, `D += A dt (Γ_n + Γ_{n+1})/2` (trapezoid on the
//! sampled values, σ total incl. the LF dissipative virial, Γ the applied power of
//! [`crate::observe::Sample::dissipation`]); `residual = W − D − ΔE`.
//! Why this closes at second order although the dissipative trajectory is first
//! order: velocity Verlet gives exactly
//! `K_{n+1} − K_n = dt v_{n+½}·(F_n + F_{n+1})/2 + (dt²/8)(|F_{n+1}|² − |F_n|²)` for
//! the forces *as applied*; booking `c_n·F^d_n` with those same forces turns the
//! difference to the trapezoid into telescoping `O(dt²)` end terms, and the
//! conservative and shear parts are trapezoid rules of smooth integrands, `O(dt³)`
//! per step. So `residual = O(dt²)` over a fixed time. Booking instead the formula
//! Γ at the sampled velocities leaves an `O(dt²)` error per step, `O(dt)` in total
//! (`residual_formula`, kept as a diagnostic).
//!
//! The ledger is anchored at the state after the first step of a fresh start: the
//! setup force evaluation and the first step's use the same box (LAMMPS does the
//! same), so the box-lags-by-one-step dynamics is uniform only from state 1 on.
//! A restored run continues the ledger unchanged.

use super::kernel::{pair_forces, PairInput, PairSums};
use super::kick::{finish_fast, kick_drift, Exponent, KickSums, Linear, Loop2, NoDrag, Power};
use super::verlet::{permute, spatial_order, PairList};
use super::{Dissipation, MdParams};
use crate::error::{Error, Result};
use crate::geometry::Vec2;
use crate::observe::Sample;
use crate::potential::Harmonic;
use crate::system::System;
use serde::{Deserialize, Serialize};

/// The energy balance `W − D = Δ(K_pec + U)` accumulated along a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ledger {
    from_step: Option<u64>,
    e_start: f64,
    e_now: f64,
    work: f64,
    dissipated: f64,
    dissipated_formula: f64,
    prev: Option<(f64, f64, f64)>,
}

impl Ledger {
    fn record(&mut self, s: &Sample, dt: f64) {
        let e = s.total_energy();
        let a = s.area;
        let now = (s.sigma(), s.dissipation, s.dissipation_formula);
        match self.prev {
            None => {
                self.from_step = Some(s.step);
                self.e_start = e;
            }
            Some((sig, gam, gamf)) => {
                self.work += s.rate * a * dt * 0.5 * (sig + now.0);
                self.dissipated += a * dt * 0.5 * (gam + now.1);
                self.dissipated_formula += a * dt * 0.5 * (gamf + now.2);
            }
        }
        self.e_now = e;
        self.prev = Some(now);
    }

    /// Step at which the ledger starts (`None` before the first step).
    pub fn from_step(&self) -> Option<u64> {
        self.from_step
    }
    /// `W_shear = ∫ γ̇ A σ dt`.
    pub fn work(&self) -> f64 {
        self.work
    }
    /// `D = ∫ A Γ dt`.
    pub fn dissipated(&self) -> f64 {
        self.dissipated
    }
    /// `D` with the formula Γ.
    pub fn dissipated_formula(&self) -> f64 {
        self.dissipated_formula
    }
    /// `Δ(K_pec + U)` since the anchor.
    pub fn delta_energy(&self) -> f64 {
        self.e_now - self.e_start
    }
    /// `W − D − Δ(K_pec + U)`.
    pub fn residual(&self) -> f64 {
        self.work - self.dissipated - self.delta_energy()
    }
    /// The residual with the formula Γ.
    pub fn residual_formula(&self) -> f64 {
        self.work - self.dissipated_formula - self.delta_energy()
    }
}

/// Everything that determines the continuation of a run (serialisable; see
/// [`crate::checkpoint`]). Per-particle arrays are in slot order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MdState {
    pub params: MdParams,
    /// Particles in slot order; `sys.cell` is the box after the last step.
    pub sys: System,
    /// Slot → particle index (id − 1).
    pub id: Vec<u32>,
    /// Total force of the last evaluation (used by the next half kick).
    pub force: Vec<Vec2>,
    pub list: PairList,
    pub step: u64,
    /// The box strain is `strain_origin + γ̇ dt (step − step_origin)`.
    pub step_origin: u64,
    pub strain_origin: f64,
    /// Observables of the current state.
    pub sample: Sample,
    pub ledger: Ledger,
}

/// A running sheared MD simulation.
#[derive(Clone, Debug)]
pub struct Md {
    st: MdState,
    /// LF only: per slot, the pair force and its dissipative part (the kernel's
    /// output rows; loop 2 copies the totals into the force array and leaves
    /// the rows zero for the next pass).
    lf_rows: Vec<[f64; 4]>,
    perm: Vec<u32>,
    scratch_v: Vec<Vec2>,
    scratch_f: Vec<f64>,
    /// Drag factors of loop 2 (scratch).
    drag_buf: Vec<f64>,
    /// The kernel's chunk contact masks of the last evaluation (scratch).
    masks: Vec<u8>,
    scratch_u: Vec<u32>,
    last_good: Option<Box<MdState>>,
    failed: Option<String>,
}

impl Md {
    /// Starts a run from `sys` (lab-frame velocities as given; see
    /// [`super::set_streaming_velocities`]): validates the parameters, builds the
    /// list, evaluates the forces at `(x_0, v_0)` in the initial box (LAMMPS's
    /// setup) and checks the guard on the initial state.
    pub fn new(sys: System, params: MdParams) -> Result<Self> {
        let (mut md, pair, kick) = Self::setup(sys, params)?;
        md.check(&pair, &kick)?;
        md.last_good = Some(Box::new(md.st.clone()));
        Ok(md)
    }

    /// The [`Sample`] of the state `sys` as the engine computes it (step 0, time
    /// 0): positions and lab-frame velocities as given (wrapped with the
    /// `remap v` rule), all forces evaluated at them in the box `sys.cell`, through
    /// the pair kernel and the sample assembly of every step (`make_sample`). It is
    /// the setup sample of [`Md::new`], without the guard: with LF, `W^d_xy`
    /// and `Σ(r̂·v_ij)²` of the kernel at the boundary-corrected
    /// `v_ij = v_i − v_j − n_y γ̇L x̂`, and `Γ = −(1/A)(Σ_i c_i·F^d_i + γ̇ W^d_xy)`,
    /// which at these velocities is `(ζ/A) Σ(r̂·v_ij)²` up to rounding
    /// ([`crate::observe`]). `jamflow analyze --lf` evaluates dump frames with it.
    /// Errors as [`Md::new`] (parameters, a box too small for the MD list).
    pub fn sample_at(sys: System, params: MdParams) -> Result<Sample> {
        Ok(Self::setup(sys, params)?.0.st.sample)
    }

    /// [`Md::new`] up to the guard: the state, its list, the setup evaluation
    /// and its sample, and the sums of that evaluation.
    fn setup(mut sys: System, params: MdParams) -> Result<(Self, PairSums, KickSums)> {
        params.validate()?;
        sys.wrap_all(params.rate);
        let n = sys.len();
        let strain = sys.cell.strain();
        let st = MdState {
            params,
            force: vec![Vec2::zeros(); n],
            id: (0..n as u32).collect(),
            list: PairList::new(params.skin, params.dissipation.pair_gap()),
            step: 0,
            step_origin: 0,
            strain_origin: strain,
            sample: Sample::default(),
            ledger: Ledger::default(),
            sys,
        };
        let mut md = Self::from_parts(st);
        md.rebuild().map_err(|e| match e {
            // The MD list has no all-images fallback: say what to do instead.
            Error::BoxTooSmall { reason, .. } => Error::BoxTooSmall {
                method: "MD",
                reason: format!("{reason}; MD has no all-images fallback (use a larger N)"),
            },
            e => e,
        })?;
        let (pair, kick) = md.evaluate::<false>();
        md.st.sample = md.make_sample(&pair, &kick, strain);
        Ok((md, pair, kick))
    }

    fn from_parts(st: MdState) -> Self {
        let n = st.sys.len();
        let lf = matches!(st.params.dissipation, Dissipation::Lf { .. });
        Self {
            lf_rows: if lf { vec![[0.0; 4]; n] } else { Vec::new() },
            perm: Vec::with_capacity(n),
            scratch_v: Vec::with_capacity(n),
            scratch_f: Vec::with_capacity(n),
            drag_buf: Vec::with_capacity(n),
            masks: Vec::new(),
            scratch_u: Vec::with_capacity(n),
            last_good: None,
            failed: None,
            st,
        }
    }

    /// Continues from a saved state (bit for bit: nothing is recomputed).
    pub fn from_state(st: MdState) -> Result<Self> {
        st.params.validate()?;
        let n = st.sys.len();
        let ok = st.id.len() == n
            && st.list.gap() == st.params.dissipation.pair_gap()
            && st.force.len() == n
            && st.list.is_consistent(n)
            && st.sys.vel.len() == n
            && st.sys.radius.len() == n
            && st.sys.kind.len() == n;
        let mut seen = vec![false; n];
        let perm_ok = st
            .id
            .iter()
            .all(|&i| (i as usize) < n && !std::mem::replace(&mut seen[i as usize], true));
        if !(ok && perm_ok) {
            return Err(Error::param(
                "state",
                "MdState",
                "inconsistent array lengths or slot → id map",
            ));
        }
        let mut md = Self::from_parts(st);
        md.last_good = Some(Box::new(md.st.clone()));
        Ok(md)
    }

    /// The complete state (for checkpoints).
    pub fn state(&self) -> &MdState {
        &self.st
    }

    /// Parameters of the run.
    pub fn params(&self) -> &MdParams {
        &self.st.params
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.st.step
    }

    /// Accumulated strain of the box.
    pub fn strain(&self) -> f64 {
        self.st.sys.cell.strain()
    }

    /// Observables of the current state.
    pub fn sample(&self) -> &Sample {
        &self.st.sample
    }

    /// The energy ledger.
    pub fn ledger(&self) -> &Ledger {
        &self.st.ledger
    }

    /// Packing fraction.
    pub fn packing_fraction(&self) -> f64 {
        self.st.sys.packing_fraction()
    }

    /// Neighbour-list builds so far.
    pub fn list_builds(&self) -> u64 {
        self.st.list.builds()
    }

    /// Pairs in the Verlet list.
    pub fn list_len(&self) -> usize {
        self.st.list.len()
    }

    /// Peculiar velocities `c_i = v_i − γ̇ y_i x̂`, in slot order.
    pub fn peculiar_velocities(&self) -> impl Iterator<Item = Vec2> + '_ {
        let rate = self.st.params.rate;
        self.st
            .sys
            .pos
            .iter()
            .zip(&self.st.sys.vel)
            .map(move |(r, v)| Vec2::new(v.x - rate * r.y, v.y))
    }

    /// The current configuration in id order (box after the last step).
    pub fn system(&self) -> System {
        state_system(&self.st)
    }

    /// Forces of the last evaluation, in id order.
    pub fn forces(&self) -> Vec<Vec2> {
        let mut f = vec![Vec2::zeros(); self.st.force.len()];
        for (k, &i) in self.st.id.iter().enumerate() {
            f[i as usize] = self.st.force[k];
        }
        f
    }

    /// The newest state that passed every guard check (refreshed every
    /// `guard.snapshot_every` steps, and at the start).
    pub fn last_good(&self) -> Option<&MdState> {
        self.last_good.as_deref()
    }

    /// Reorders the slots along the cell grid and rebuilds the list.
    fn rebuild(&mut self) -> Result<()> {
        let st = &mut self.st;
        let reach = st.list.reach(&st.sys);
        spatial_order(&st.sys, reach, &mut self.perm)?;
        let sys = &mut st.sys;
        permute(&mut sys.pos, &self.perm, &mut self.scratch_v);
        permute(&mut sys.vel, &self.perm, &mut self.scratch_v);
        // The force buffer is overwritten by the evaluation that follows every
        // rebuild; it is permuted anyway to keep the state consistent.
        permute(&mut st.force, &self.perm, &mut self.scratch_v);
        permute(&mut sys.radius, &self.perm, &mut self.scratch_f);
        permute(&mut sys.kind, &self.perm, &mut self.scratch_u);
        permute(&mut st.id, &self.perm, &mut self.scratch_u);
        st.list.build(sys)
    }

    /// Pair forces, then dissipative forces and (if `KICK`) the second half kick.
    fn evaluate<const KICK: bool>(&mut self) -> (PairSums, KickSums) {
        let st = &mut self.st;
        let p = st.params;
        let (pi, pj, sigma) = st.list.pairs();
        let (zeta, lf) = match p.dissipation {
            Dissipation::Lf { zeta, .. } => (zeta, true),
            _ => (0.0, false),
        };
        let inp = PairInput {
            cell: &st.sys.cell,
            pos: &st.sys.pos,
            vel: &st.sys.vel,
            id: &st.id,
            pi,
            pj,
            sigma,
            pot: Harmonic::default(),
            rate: p.rate,
            zeta,
            gap: p.dissipation.pair_gap(),
        };
        self.masks.resize(pi.len().div_ceil(4), 0);
        let masks = &mut self.masks;
        // The kernel adds into zeroed rows: loop 2 left the LF rows zero.
        let pair = if lf {
            debug_assert!(self.lf_rows.iter().all(|r| *r == [0.0; 4]));
            pair_forces::<true>(&inp, bytemuck::cast_slice_mut(&mut self.lf_rows), masks)
        } else {
            st.force.fill(Vec2::zeros());
            pair_forces::<false>(&inp, bytemuck::cast_slice_mut(&mut st.force), masks)
        };
        let a = Loop2 {
            pos: &st.sys.pos,
            vel: &mut st.sys.vel,
            force: &mut st.force,
            lf_rows: &mut self.lf_rows,
            buf: &mut self.drag_buf,
            rate: p.rate,
            half_dt: 0.5 * p.dt,
        };
        let kick = match p.dissipation {
            Dissipation::None => finish_fast::<_, false, KICK>(NoDrag, a),
            Dissipation::Lf { .. } => finish_fast::<_, true, KICK>(NoDrag, a),
            Dissipation::Drag { zeta, nu: 1.0 } => finish_fast::<_, false, KICK>(Linear(zeta), a),
            Dissipation::Drag { zeta, nu } => {
                let law = Power {
                    zeta,
                    exp: Exponent::of(nu),
                };
                finish_fast::<_, false, KICK>(law, a)
            }
        };
        (pair, kick)
    }

    fn make_sample(&self, pair: &PairSums, kick: &KickSums, force_strain: f64) -> Sample {
        let st = &self.st;
        let p = st.params;
        let area = st.sys.cell.area();
        let zeta = p.dissipation.zeta();
        let (gamma, gamma_formula) = match p.dissipation {
            Dissipation::None => (0.0, 0.0),
            // A Γ = −Σ c_i·F^d_i.
            Dissipation::Drag { .. } => (-kick.c_fd / area, zeta * kick.pow_sum / area),
            // A Γ = −Σ_pairs v_ij·f^d_ij = −Σ c_i·F^d_i − γ̇ W^d_xy.
            Dissipation::Lf { .. } => (
                (-kick.c_fd - p.rate * pair.wd_xy) / area,
                zeta * pair.lf_sq / area,
            ),
        };
        Sample {
            step: st.step,
            time: st.step as f64 * p.dt,
            strain: st.sys.cell.strain(),
            force_strain,
            n: st.sys.len(),
            area,
            rate: p.rate,
            energy: pair.energy,
            kinetic: 0.5 * (kick.kxx + kick.kyy),
            virial: [pair.w_xx, pair.w_xy, pair.w_yy],
            virial_diss_xy: pair.wd_xy,
            kinetic_tensor: [kick.kxx, kick.kxy, kick.kyy],
            dissipation: gamma,
            dissipation_formula: gamma_formula,
            contacts: pair.contacts,
            damped_pairs: match p.dissipation {
                Dissipation::Lf { .. } => pair.live_pairs,
                _ => 0,
            },
            max_overlap: pair.max_overlap,
        }
    }

    /// One MD step (module contract). On a blow-up the run is stopped: this and
    /// every later call return [`Error::Blowup`]; see [`Md::last_good`].
    pub fn step(&mut self) -> Result<()> {
        if let Some(msg) = &self.failed {
            return Err(Error::Blowup(format!("the run already failed: {msg}")));
        }
        let p = self.st.params;
        let (dt, h, rate) = (p.dt, 0.5 * p.dt, p.rate);
        let cell = self.st.sys.cell;
        let l = cell.side();
        // 1–2. Half kick, drift, wrap (remap v); the drift's largest peculiar speed.
        let (max_c2, bad) = {
            let st = &mut self.st;
            let (pos, vel) = (st.sys.pos.as_mut_slice(), st.sys.vel.as_mut_slice());
            kick_drift::<true>(pos, vel, &st.force, &cell, h, dt, rate)
        };
        let next = self.st.step + 1;
        if let Some(i) = bad {
            return Err(self.fail(format!(
                "step {next}: particle id {} has a non-finite position or velocity",
                self.st.id[i] + 1
            )));
        }
        // 3. Neighbour update (the forces are evaluated in the box `cell`).
        self.st.list.advance(max_c2, dt, rate, cell.strain(), l);
        if self.st.list.stale() {
            if let Err(e) = self.rebuild() {
                return Err(self.fail(format!("step {next}: neighbour list rebuild failed: {e}")));
            }
        } else if self.st.list.near_expired() {
            self.st.list.repack(&self.st.sys);
        }
        // 4–6. Forces at x(t+dt) in the old box, dissipation with v(t+dt/2), kick.
        let (pair, kick) = self.evaluate::<true>();
        if needs_packing(&pair) {
            self.st
                .list
                .pack_contacts(&self.masks, pair.live_pairs as usize);
        }
        // 7. Box.
        self.st.step = next;
        let strain = self.st.strain_origin + rate * dt * (next - self.st.step_origin) as f64;
        self.st.sys.cell.set_strain(strain);
        self.st.sample = self.make_sample(&pair, &kick, cell.strain());
        self.check(&pair, &kick)?;
        self.st.ledger.record(&self.st.sample, dt);
        let every = p.guard.snapshot_every;
        if every > 0 && next.is_multiple_of(every) {
            match &mut self.last_good {
                Some(b) => (**b).clone_from(&self.st),
                None => self.last_good = Some(Box::new(self.st.clone())),
            }
        }
        Ok(())
    }

    /// Runs `steps` steps, calling `each` after every one.
    pub fn run(&mut self, steps: u64, mut each: impl FnMut(&Md) -> Result<()>) -> Result<()> {
        for _ in 0..steps {
            self.step()?;
            each(self)?;
        }
        Ok(())
    }

    fn fail(&mut self, msg: String) -> Error {
        self.failed = Some(msg.clone());
        Error::Blowup(msg)
    }

    /// The guard rails on the state just computed (cheap sums first; the culprit
    /// is searched only when a limit is exceeded).
    fn check(&mut self, pair: &PairSums, kick: &KickSums) -> Result<()> {
        let g = self.st.params.guard;
        let s = self.st.sample;
        let step = s.step;
        let finite = s.energy.is_finite()
            && s.kinetic.is_finite()
            && s.virial.iter().all(|x| x.is_finite())
            && s.dissipation.is_finite()
            && kick.max_c2.is_finite();
        if !finite {
            let st = &self.st;
            let slot = (0..st.sys.len())
                .find(|&k| {
                    let (r, v, f) = (st.sys.pos[k], st.sys.vel[k], st.force[k]);
                    !(r.x.is_finite()
                        && r.y.is_finite()
                        && v.x.is_finite()
                        && v.y.is_finite()
                        && f.x.is_finite()
                        && f.y.is_finite())
                })
                .unwrap_or(0);
            return Err(self.fail(format!(
                "step {step}: non-finite state (U = {}, K = {}) at particle id {}",
                s.energy,
                s.kinetic,
                st.id[slot] + 1
            )));
        }
        if pair.max_overlap > g.max_overlap {
            let (i, j, x) = self.worst_overlap();
            return Err(self.fail(format!(
                "step {step}: particles id {i} and id {j} overlap by 1 − r/σ = {x:.4} > {} (guard.max_overlap)",
                g.max_overlap
            )));
        }
        let dt = self.st.params.dt;
        if kick.max_c2.sqrt() * dt > g.max_step_displacement {
            let (k, c) = self.fastest();
            return Err(self.fail(format!(
                "step {step}: particle id {} moves |c| dt = {:.4} per step > {} (guard.max_step_displacement)",
                self.st.id[k] + 1,
                c * dt,
                g.max_step_displacement
            )));
        }
        let e = s.total_energy() / s.n as f64;
        if e > g.max_energy_per_particle {
            let (k, _) = self.fastest();
            return Err(self.fail(format!(
                "step {step}: runaway energy (K_pec + U)/N = {e:.4} > {} (guard.max_energy_per_particle); fastest particle id {}",
                g.max_energy_per_particle,
                self.st.id[k] + 1
            )));
        }
        Ok(())
    }

    /// `(id_i, id_j, 1 − r/σ)` of the most overlapping pair.
    fn worst_overlap(&self) -> (u32, u32, f64) {
        let st = &self.st;
        // The forces were evaluated in the box of `force_strain`.
        let tilt = st.sys.cell.side() * crate::geometry::fold_strain(st.sample.force_strain);
        let mut best = (0, 0, f64::NEG_INFINITY);
        let (pi, pj, sigma) = st.list.pairs();
        for k in 0..pi.len() {
            let (i, j) = (pi[k] as usize, pj[k] as usize);
            let (d, _) = st.sys.cell.reduce(st.sys.pos[i] - st.sys.pos[j], tilt);
            let x = 1.0 - d.norm() / sigma[k];
            if x > best.2 {
                best = (st.id[i] + 1, st.id[j] + 1, x);
            }
        }
        best
    }

    /// `(slot, |c|)` of the fastest particle.
    fn fastest(&self) -> (usize, f64) {
        let mut best = (0, 0.0);
        for (k, c) in self.peculiar_velocities().enumerate() {
            if c.norm() > best.1 {
                best = (k, c.norm());
            }
        }
        best
    }
}

/// Whether the contacts are spread over so many chunks of the pair list that
/// packing them ([`PairList::pack_contacts`]) pays: more than `max(8, P/32)`
/// chunks above the `P = ⌈contacts/4⌉` they fill packed. The rule balances the
/// two costs, both ∝ N: a pack reads one mask byte per evaluated chunk, an
/// excess chunk costs a full evaluation every step; with `g` excess chunks
/// appearing per step, a threshold `s` costs `≈ (s/2)·c_chunk + (g/s)·c_pack`
/// per step, least at `s ≈ √(2 g c_pack/c_chunk)`, which came out at `P/40`
/// for N = 1024 and 16384 (φ = 0.836, LF, γ̇ = 10⁻⁴: ≈ 3 and 50 new excess
/// chunks per step). A function of the state alone (the kernel's counts agree
/// on every path), so runs and restarts pack at the same steps.
fn needs_packing(pair: &PairSums) -> bool {
    let packed = pair.live_pairs.div_ceil(4);
    pair.live_chunks > packed + (packed / 32).max(8)
}

/// The configuration of a state in id order.
pub(crate) fn state_system(st: &MdState) -> System {
    let n = st.sys.len();
    let mut out = st.sys.clone();
    for (k, &i) in st.id.iter().enumerate() {
        let i = i as usize;
        out.pos[i] = st.sys.pos[k];
        out.vel[i] = st.sys.vel[k];
        out.radius[i] = st.sys.radius[k];
        out.kind[i] = st.sys.kind[k];
    }
    debug_assert_eq!(out.len(), n);
    out
}

impl MdState {
    /// The configuration in id order.
    pub fn system(&self) -> System {
        state_system(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::set_streaming_velocities;
    use crate::minimize::Fire;
    use crate::potential::{evaluate, Pairs};

    #[test]
    fn a_box_too_small_for_the_pair_list_is_refused_clearly() {
        let sys = System::bidisperse(4, 0.5, 1).unwrap();
        let p = MdParams::new(0.05, 1e-4, Dissipation::Drag { zeta: 0.1, nu: 1.0 });
        let e = Md::new(sys, p).unwrap_err().to_string();
        assert!(e.contains("too small") && e.contains("larger N"), "{e}");
    }

    fn quenched(n: usize, phi: f64, seed: u64) -> System {
        let mut sys = System::bidisperse(n, phi, seed).unwrap();
        crate::quench::quench(&mut sys, &Fire::default()).unwrap();
        sys
    }

    #[test]
    fn forces_and_sample_match_the_reference_pair_sum() {
        let mut sys = quenched(128, 0.9, 4);
        sys.shear_affinely(0.21);
        let md = Md::new(sys.clone(), MdParams::new(0.05, 0.0, Dissipation::None)).unwrap();
        let ev = evaluate(&sys, Pairs::AllImages, Harmonic::default(), false);
        for (a, b) in md.forces().iter().zip(&ev.forces) {
            assert!((a - b).norm() < 1e-13);
        }
        let s = md.sample();
        assert!((s.energy - ev.energy).abs() < 1e-13);
        assert!((s.sigma_el() - ev.shear_stress(sys.cell.area())).abs() < 1e-15);
        assert_eq!(s.contacts as usize, ev.contacts);
        assert_eq!(md.system(), sys, "slot order is invisible from outside");
    }

    #[test]
    fn free_particle_drag_decays_as_the_leapfrog_predicts() {
        // One isolated disk, ν = 1, no shear: v_{n+½} = (1 − ζ dt) v_{n−½}, hence
        // v_{n+1} = (1 − ζ dt) v_n exactly after the first step (module doc).
        let cell = crate::ShearBox::new(20.0, 0.0).unwrap();
        let sys = System::new(
            cell,
            vec![Vec2::new(10.0, 10.0)],
            vec![Vec2::new(0.3, -0.2)],
            vec![0.5],
            vec![1],
        )
        .unwrap();
        let (zeta, dt) = (0.4, 0.05);
        let mut md = Md::new(
            sys,
            MdParams::new(dt, 0.0, Dissipation::Drag { zeta, nu: 1.0 }),
        )
        .unwrap();
        md.step().unwrap();
        let v1 = md.system().vel[0];
        for _ in 0..10 {
            md.step().unwrap();
        }
        let v11 = md.system().vel[0];
        let want = v1 * (1.0 - zeta * dt).powi(10);
        assert!((v11 - want).norm() < 1e-15, "{v11:?} vs {want:?}");
    }

    #[test]
    fn streaming_start_has_zero_peculiar_velocity_and_stays_sheared() {
        let mut sys = quenched(64, 0.8, 2);
        let rate = 1e-2;
        set_streaming_velocities(&mut sys, rate, None);
        let mut md = Md::new(
            sys,
            MdParams::new(0.05, rate, Dissipation::Drag { zeta: 1.0, nu: 1.0 }),
        )
        .unwrap();
        assert!(md.sample().kinetic < 1e-28);
        md.run(2000, |_| Ok(())).unwrap();
        assert!((md.strain() - rate * 0.05 * 2000.0).abs() < 1e-14);
        let s = md.sample();
        assert!(s.sigma() > 0.0, "positive stress under positive shear");
        // Positions in the box, velocities lab-frame.
        let sys = md.system();
        let l = sys.cell.side();
        assert!(sys
            .pos
            .iter()
            .all(|r| (0.0..l).contains(&r.x) && (0.0..l).contains(&r.y)));
    }

    /// Counts of what the pair list did in a run checked at every step.
    struct ListCounts {
        /// Steps with a build or a full repack (the partition bound changed).
        repacks: u64,
        /// Other steps that changed the order of the evaluated pairs: contact
        /// packs ([`PairList::pack_contacts`]).
        packs: u64,
        /// Largest bound `B` reached.
        bound_max: f64,
    }

    /// The all-images pair sum (brute force, any box).
    fn all_images(sys: &System) -> crate::potential::Evaluation {
        evaluate(sys, Pairs::AllImages, Harmonic::default(), false)
    }

    /// The pair sum over a fresh cell list of the general neighbour module
    /// (independent of the MD list; itself checked against brute force).
    fn cell_list_sum(sys: &System) -> crate::potential::Evaluation {
        let list =
            crate::neighbors::NeighborList::new(sys, crate::neighbors::Method::Cells).unwrap();
        evaluate(sys, list.pairs(), Harmonic::default(), false)
    }

    /// Runs `steps` steps asserting at each that the kernel's contact count and
    /// energy are those of `oracle`'s pair sum in the box of the evaluation.
    fn run_checking_contacts(
        md: &mut Md,
        steps: usize,
        label: &str,
        oracle: fn(&System) -> crate::potential::Evaluation,
    ) -> ListCounts {
        let mut c = ListCounts {
            repacks: 0,
            packs: 0,
            bound_max: 0.0,
        };
        let mut order = md.st.list.pairs().0.to_vec();
        let mut at_partition = (md.list_builds(), md.st.list.bound_at_partition());
        for step in 0..steps {
            md.step().unwrap();
            let s = *md.sample();
            let mut sys = md.system();
            sys.cell.set_strain(s.force_strain);
            let ev = oracle(&sys);
            assert_eq!(s.contacts as usize, ev.contacts, "{label}, step {step}");
            if let Dissipation::Lf { gap, .. } = md.params().dissipation {
                let want = crate::fuzzing::pairs_within_gap(&sys, gap);
                assert_eq!(s.damped_pairs, want, "{label}, step {step}: damped pairs");
            }
            assert!((s.energy - ev.energy).abs() <= 1e-12 * ev.energy.max(1e-300));
            let pi = md.st.list.pairs().0;
            let now = (md.list_builds(), md.st.list.bound_at_partition());
            c.repacks += (now != at_partition) as u64;
            c.packs += (now == at_partition && pi != order) as u64;
            assert!(pi.len() < md.list_len(), "far pairs are left out");
            (order, at_partition) = (pi.to_vec(), now);
            c.bound_max = c.bound_max.max(md.st.list.bound());
        }
        c
    }

    /// The pair list's bound, rebuild and near/far partition never lose a
    /// contact: at every step of fast sheared runs (both signs of γ̇, through a
    /// tilt flip, with drag, LF in contacts and across a gap of 0.2, and no
    /// dissipation) the kernel's energy and contact count are those of the
    /// all-images pair sum in the box of the evaluation, and with LF its damped
    /// pairs those within the gap.
    #[test]
    fn the_evaluated_pairs_hold_every_contact_at_every_step() {
        for (k, (rate, dis)) in [
            (2e-2, Dissipation::Drag { zeta: 1.0, nu: 1.0 }),
            (-1e-2, Dissipation::lf(1.0)),
            (1e-2, Dissipation::None),
            (
                1.5e-2,
                Dissipation::Lf {
                    zeta: 1.0,
                    gap: 0.2,
                },
            ),
        ]
        .into_iter()
        .enumerate()
        {
            let mut sys = quenched(128, 0.86, 7 + k as u64);
            set_streaming_velocities(&mut sys, rate, None);
            let mut md = Md::new(sys, MdParams::new(0.05, rate, dis)).unwrap();
            let c = run_checking_contacts(&mut md, 1200, &format!("model {k}"), all_images);
            assert!(
                md.list_builds() >= 3,
                "model {k}: {} builds",
                md.list_builds()
            );
            assert!(c.repacks >= 10, "model {k}: {} repacks", c.repacks);
            assert!(c.bound_max > 0.25, "model {k}: B up to {}", c.bound_max);
            assert!(
                md.strain().abs() > 0.5,
                "through the tilt flip at |γ| = 1/2"
            );
        }
    }

    /// The same at a small rate, where the list lives long and the contacts
    /// spread over its chunks (the side-by-side benchmark's state: N = 1024,
    /// φ = 0.836, LF, γ̇ = 10⁻⁴): the contact packs of the contact-spread
    /// trigger ([`PairList::pack_contacts`]) and the full near-expiry repacks
    /// both happen, and no contact is lost.
    #[test]
    fn contact_packs_of_a_slow_lf_run_keep_every_contact() {
        let rate = 1e-4;
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("golden/qs/n1024_phi0.836_seed1.data");
        let (start, _) = crate::io::data::read_data(&path).unwrap();
        // Contact damping, and damping across gaps below 0.1: its damped set is
        // broad and turns over slowly, so the near-expiry repacks keep it
        // together and no contact pack was needed (0 packs, 13 repacks).
        // Packs by damped pairs use the same masks and count as the contacts'.
        for gap in [0.1, 0.0] {
            let mut sys = start.clone();
            set_streaming_velocities(&mut sys, rate, None);
            let params = MdParams::new(0.05, rate, Dissipation::Lf { zeta: 0.1, gap });
            let mut md = Md::new(sys, params).unwrap();
            md.run(3000, |_| Ok(())).unwrap(); // past the start, into steady contact turnover
            let label = format!("slow LF, gap {gap}");
            let c = run_checking_contacts(&mut md, 2000, &label, cell_list_sum);
            eprintln!(
                "{label}: {} packs, {} repacks or builds",
                c.packs, c.repacks
            );
            if gap == 0.0 {
                assert!(c.packs >= 100, "{label}: {} contact packs", c.packs);
            }
            assert!(
                c.repacks >= 2,
                "{label}: {} full repacks or builds",
                c.repacks
            );
        }
    }

    #[test]
    fn blowup_names_the_step_and_the_particle() {
        // An absurd time step: the overlap or displacement guard trips.
        let mut sys = quenched(64, 0.9, 3);
        for (k, v) in sys.vel.iter_mut().enumerate() {
            *v = Vec2::new(if k % 2 == 0 { 2.4 } else { -2.4 }, 0.0);
        }
        let mut md = Md::new(sys, MdParams::new(0.2, 0.0, Dissipation::None)).unwrap();
        let err = (0..100)
            .find_map(|_| md.step().err())
            .expect("must blow up");
        let msg = err.to_string();
        assert!(matches!(err, Error::Blowup(_)));
        assert!(
            msg.contains("step ") && msg.contains("particle") && msg.contains("id "),
            "{msg}"
        );
        assert!(md.step().is_err(), "a failed run stays failed");
        assert!(md.last_good().is_some());
    }

    #[test]
    fn nan_velocity_is_caught_with_its_id() {
        let sys = quenched(64, 0.8, 5);
        let mut md = Md::new(sys, MdParams::new(0.05, 0.0, Dissipation::None)).unwrap();
        let k = md.st.id.iter().position(|&i| i == 17).unwrap();
        md.st.sys.vel[k].x = f64::NAN;
        let msg = md.step().unwrap_err().to_string();
        assert!(msg.contains("step 1") && msg.contains("id 18"), "{msg}");
    }
}
