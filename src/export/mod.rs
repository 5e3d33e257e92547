//! LAMMPS input decks for jamflow's model: the single source of the decks that the
//! differential tests run (`reference/md/regen_md.py`, `tests/live_md.rs`) and that
//! `jamflow export-lammps` hands to users.
//!
//! # Mapping (DESIGN §4; LAMMPS 29 Sep 2021, read in its sources: `fix_deform.cpp`,
//! `fix_addforce.cpp`, `pair_granular.cpp`, `domain.cpp`, `pair_table.cpp`)
//!
//! Common to every deck: `units lj`, `dimension 2`, `boundary p p p`,
//! `atom_style sphere`, the triclinic box read from the data file jamflow writes
//! (folded tilt `|xy| ≤ L/2`, so MD decks never need `box tilt large`; masses 1
//! through the density column), `fix enforce2d` as the last
//! force fix, neighbour skin 0.3 (`neighbor 0.3 bin`, jamflow's default skin)
//! with `neigh_modify every 1 delay 0 check yes`: a rebuild is considered every
//! step and happens as soon as an atom moved more than half the skin (LAMMPS
//! subtracts the box-corner displacement of the deforming box), so no pair is
//! ever missed and the forces do not depend on the list.
//!
//! MD ([`md_deck`]):
//! - Conservative force, exact: `pair_style granular`,
//!   `pair_coeff I J hooke k_n η_n tangential linear_nohistory 0 0 damping velocity`
//!   with `k_n = 2ε/σ_IJ²` for every type pair (the 1–2 pair set explicitly):
//!   `F_n = k_n(σ_IJ − r) = (2/σ)(1 − r/σ)`, no tabulation. Granular reports no
//!   energy (`pe = 0`); the virial (`compute pressure NULL virial`) is exact.
//! - Shear: `fix deform 1 xy erate γ̇ remap v flip yes units box` (tilt
//!   `t₀ + γ̇L·t` at the end of every step; a flip when `|xy| > L/2`, applied on the
//!   next step before the neighbour rebuild; atoms crossing `y = L` get
//!   `v_x −= γ̇L` when wrapped), `fix nve` (velocity Verlet). LAMMPS behaviour:
//!   the flip itself (`FixDeform::pre_exchange` → `Domain::remap`) also wraps
//!   atoms that left the box since the last rebuild, *without* the velocity shift
//!   (only `Domain::pbc` applies it): such an atom gets a spurious `±γ̇L` in `c_x`
//!   (`golden/md/flip_remap_bug`, reference/md/README.md). No deck-level fix
//!   exists; the README of every MD bundle states it.
//! - Drag `F = −ζ c |c|^(ν−1)`, `c = v − γ̇ (y − y_lo) x̂`: `fix addforce v_fx v_fy 0`
//!   with atom-style variables, evaluated in `post_force`, i.e. with `x(t+dt)` and
//!   `v(t+dt/2)` (the engine's order). ν = 1 without `pow`:
//!   `fx = −ζ c_x`; otherwise `p = (c² + [c² = 0])^((ν−1)/2)·[c² > 0]` (zero drag
//!   at `c = 0` without `0^negative`; this LAMMPS has no `ternary()`) and
//!   `fx = c_x·(−ζ p)`, in the same operation order as [`crate::dynamics`] (so
//!   both codes round alike given equal inputs).
//! - LF: the same granular pair with `η_n = ζ` and `damping velocity`:
//!   `F_damp = −ζ (v_ij·n̂) n̂`, ghost velocities carrying the `γ̇L` shift
//!   (`comm_modify vel yes` with `remap v`); the damping enters the virial. No drag.
//! - LF across gaps below `a > 0` (`--lf-gap`): after `read_data`, `set type I
//!   diameter d_I + a` and `set group all mass 1.0`, so the granular contact
//!   distance is `σ_IJ + a`; `pair_style hybrid/overlay python σ_max granular`
//!   with granular `hooke 0 ζ … damping velocity` (the damping of every pair
//!   with `r < σ_IJ + a`, no elastic force) and `pair python` on
//!   [`PYTHON_PAIR_FILE`] for the harmonic force at `r < σ_IJ` (exact formula,
//!   and the energy; the true diameters are its element names). Verified against
//!   jamflow to 1.2·10⁻¹⁰ over 2000 steps (golden/md/traj_lfgap). Python is
//!   called per pair: slow at large N.
//! - Plain NVE: `η_n = 0`, no drag, no deform when `γ̇ = 0`.
//! - Output: thermo every `thermo_every` steps with the virial pressure
//!   `c_pv[1] c_pv[2] c_pv[4]` (pxx pyy pxy), the total pressure `c_pt[4]` with the
//!   peculiar kinetic part (`compute temp/deform`), and `f_avg[k]`, their means over
//!   the preceding `thermo_every` steps (`fix ave/time 1 K K`), `%.17g`;
//!   `dump custom K ${out}.dump id type x y vx vy` with
//!   `dump_modify sort id format float %.17g time yes` (`ITEM: TIME` in every
//!   frame: `jamflow analyze` takes the time step from it). LAMMPS's `x y` are wrapped only at
//!   neighbour rebuilds (between rebuilds an atom may sit slightly outside the box
//!   with its velocity still unshifted): compare through the minimum image and with
//!   peculiar velocities `v − γ̇ y x̂`, which are continuous.
//!
//! QS ([`qs_deck`], the protocol of `reference/qs/in.qs.lmp`): `pair_style table
//! linear N` on the r²-spaced table of [`table`] (energies and forces approximate,
//! bound in [`table`]), per step `change_box all xy delta (γ0·L) remap units box`,
//! `run 0 post no`, `minimize` with `min_style cg` and `min_modify line … dmax 0.1`,
//! printing `QSPRE s E` and `QSPOST s E fnorm` and dumping `id xu yu` before and
//! after each minimisation. Unlike the hand-written deck the strain step is a
//! 17-digit literal (not `${dxy}`, which LAMMPS prints with `%.15g`), and the tilt
//! is flipped (`change_box all xy delta ∓L units box`, without `remap`: a change
//! of lattice basis, atoms only re-imaged) right after a step took `|xy|` above
//! `L/2` (`box tilt large` lets that intermediate box exist; without it
//! `change_box` stops with "Triclinic box skew is too large", as the hand-written
//! deck does once the accumulated strain reaches ½). With the same strain-step
//! literal the two decks give bit-identical output.
//!
//! Integers in decks: every count or interval a deck passes to LAMMPS is a C `int`
//! there, so [`MdExport::validate`] and [`QsExport::validate`] refuse values above
//! [`LAMMPS_INT_MAX`] = 2³¹ − 1, naming the parameter. Checked against LAMMPS
//! 29 Sep 2021 (Debian `lmp`): `run N` parses a bigint but stops above 2³¹ − 1
//! ("Invalid run command N value", `run.cpp`; read_data starts at step 0, so the
//! bigint step counter, < 2⁶³, never overflows: ≤ 2³¹ − 1 MD steps, ≤ (2³¹ − 1)²
//! QS iterations); `dump … N` ("Invalid dump frequency"), `thermo N` and
//! `fix ave/time 1 N N` ("Illegal fix ave/time command"), `variable s loop N`
//! ("Illegal variable command"), `minimize … maxiter` ("Too many iterations"),
//! and `minimize … maxeval`, which LAMMPS silently wraps to a negative value (every
//! minimisation then stops at once with "max force evaluations"). The MD defaults
//! derived from `steps` (dump every `max(steps/100, 1)`, thermo every
//! `min(10, dump)`) never exceed `steps`, which is checked first. The pair table's
//! size is bounded in [`table`].
//!
//! Parameters: [`MdExport::validate`] applies `jamflow md`'s rules
//! ([`MdParams::validate`], the viscosity scale) and refuses a step strain
//! `|γ̇| dt ≥ ½` ([`crate::dynamics::MAX_STEP_STRAIN`], `jamflow md`'s rule); [`MdExport::check_box`] bounds the LF gap
//! (`σ_max + a < L/2`: one periodic image per damped pair, jamflow's model) and
//! the skin (at most the box side `L`), looser than `jamflow
//! md`'s cell list, which needs a reach below ≈ 0.3 L: a deck may damp across
//! gaps jamflow cannot run in that box (the README says so).
//! [`QsExport::validate`] applies `jamflow qs`'s strain-step rule
//! ([`crate::qs::check_gamma0`]) and jamflow's tolerance rule.
//!
//! Every deck is a plain string; [`write_bundle`] writes it with the data file, the
//! table (QS) and a README into a directory, all or nothing
//! ([`write_atomic_all`]: staged, then renamed into place).

mod md;
mod qs;
mod readme;
pub mod table;

pub use md::md_deck;
pub use qs::qs_deck;
pub use readme::readme_text;

use crate::dynamics::MdParams;
use crate::error::{readable, Error, Result};
use crate::io::atomic::write_atomic_all;
use crate::io::data::write_data_string;
use crate::system::System;
use std::path::{Path, PathBuf};
use table::TableSpec;

/// File name of the deck in a bundle.
pub const DECK_FILE: &str = "in.jamflow";
/// File name of the configuration in a bundle.
pub const DATA_FILE: &str = "config.data";
/// File name of the README in a bundle.
pub const README_FILE: &str = "README.md";
/// File name of the pair table in a QS bundle.
pub const TABLE_FILE: &str = "harmonic.table";
/// File name of the exact harmonic `pair_style python` module in an MD bundle
/// with LF damping across a gap (module name: this without `.py`).
pub const PYTHON_PAIR_FILE: &str = "jamflow_harmonic.py";
/// The text of [`PYTHON_PAIR_FILE`].
pub const PYTHON_PAIR_TEXT: &str = include_str!("jamflow_harmonic.py");

/// Largest value of a LAMMPS `int` argument (`MAXSMALLINT`, 2³¹ − 1): the bound of
/// every count and interval written into a deck.
pub const LAMMPS_INT_MAX: u64 = i32::MAX as u64;

/// Refuses `value > LAMMPS_INT_MAX`: `command` is the deck command that takes
/// it, `above` what LAMMPS does with a larger value.
fn lammps_int(name: &'static str, value: u64, command: &str, above: &str) -> Result<()> {
    if value > LAMMPS_INT_MAX {
        return Err(Error::param(
            name,
            value,
            format!(
                "{command} takes a LAMMPS int, at most {LAMMPS_INT_MAX} (2^31 - 1); above it {above}"
            ),
        ));
    }
    Ok(())
}

/// An MD deck: the engine's parameters plus the run length and output cadence.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MdExport {
    /// Time step, shear rate, dissipation, skin (the guard is jamflow-only).
    pub params: MdParams,
    /// Steps to run (1 ≤ steps ≤ [`LAMMPS_INT_MAX`]).
    pub steps: u64,
    /// Dump every this many steps (1 ..= [`LAMMPS_INT_MAX`]; step 0 is dumped too).
    pub dump_every: u64,
    /// Thermo output (and the averaging window of `f_avg`) every this many steps
    /// (1 ..= [`LAMMPS_INT_MAX`]).
    pub thermo_every: u64,
}

impl MdExport {
    /// Validates the parameters with `jamflow md`'s rules ([`MdParams::validate`],
    /// which bounds the step strain `|γ̇| dt` by
    /// [`crate::dynamics::MAX_STEP_STRAIN`]; at `γ̇ ≠ 0` a normal viscosity scale
    /// `|γ̇|^ν`, [`crate::observe::viscosity_scale`]: `jamflow analyze` divides
    /// the dump's stress by it), the run length and the cadences (each ≥ 1 and a LAMMPS int; `steps` first, so an error
    /// about a cadence derived from it never hides the real cause). What depends
    /// on the box is checked by [`MdExport::check_box`].
    pub fn validate(&self) -> Result<()> {
        let p = &self.params;
        p.validate()?;
        if p.rate != 0.0 {
            crate::observe::viscosity_scale(p.rate, p.dissipation.nu(), "rate")?;
        }
        if self.steps == 0 {
            return Err(Error::param("steps", 0, "the run needs at least one step"));
        }
        lammps_int(
            "steps",
            self.steps,
            "`run N`",
            "LAMMPS 29 Sep 2021 stops with \"Invalid run command N value\"",
        )?;
        if self.dump_every == 0 {
            return Err(Error::param("dump_every", 0, "must be ≥ 1"));
        }
        lammps_int(
            "dump_every",
            self.dump_every,
            "the dump interval (`dump traj all custom N`)",
            "LAMMPS stops with \"Invalid dump frequency\"",
        )?;
        if self.thermo_every == 0 {
            return Err(Error::param("thermo_every", 0, "must be ≥ 1"));
        }
        lammps_int(
            "thermo_every",
            self.thermo_every,
            "the thermo interval (`thermo N`, `fix ave/time 1 N N`)",
            "LAMMPS stops with \"Illegal fix ave/time command\"",
        )?;
        Ok(())
    }

    /// The bounds that depend on the box of `sys` (side `L`, largest contact
    /// distance `σ_max = 2 r_max`), looser than `jamflow md`'s own (its cell list
    /// needs 3 cells of `σ_max + a + skin` across `L/√(5/4)`, i.e. a reach below
    /// ≈ 0.3 L; LAMMPS, which sums over every periodic image, needs no such
    /// thing, so a deck may damp across gaps jamflow cannot run in that box):
    /// - an LF gap `a > 0`: `σ_max + a < L/2`, so that every damped pair is
    ///   damped through one periodic image only, its minimum image, as in
    ///   jamflow's LF model (beyond it LAMMPS would damp a pair through several
    ///   images: another model, which neither `jamflow md` nor `jamflow analyze
    ///   --lf` can compute);
    /// - the skin: at most `L`. The skin only decides when LAMMPS rebuilds its
    ///   list; a skin beyond a box side makes its ghost shell hold several
    ///   images of every atom and its list every pair many times over, growing
    ///   as the cutoff squared (LAMMPS 29 Sep 2021, N = 64, L = 9.4: "Neighbor
    ///   list overflow" at a cutoff of 102, "box size << cutoff" at 402;
    ///   `--skin 1e300` would write `neighbor 1e300 bin`).
    pub fn check_box(&self, sys: &System) -> Result<()> {
        let side = sys.cell.side();
        let sigma_max = 2.0 * sys.max_radius();
        let p = &self.params;
        let gap = p.dissipation.pair_gap();
        if gap > 0.0 && !(sigma_max + gap < 0.5 * side) {
            let advice = if sigma_max < 0.5 * side {
                format!("use a gap below {}", readable(0.5 * side - sigma_max))
            } else {
                "no gap fits this box".to_string()
            };
            return Err(Error::param(
                "lf_gap",
                gap,
                format!(
                    "the LF damping reach σ_max + gap = {} must be below L/2 = {} in this box \
                     (σ_max = {}): beyond it LAMMPS would damp a pair through more than one \
                     periodic image, which is not jamflow's LF model (minimum image); {advice}",
                    readable(sigma_max + gap),
                    readable(0.5 * side),
                    readable(sigma_max),
                ),
            ));
        }
        if !(p.skin <= side) {
            return Err(Error::param(
                "skin",
                p.skin,
                format!(
                    "must not exceed the box side L = {}: the skin only decides when LAMMPS \
                     rebuilds its neighbour list, and a skin beyond a box side makes LAMMPS \
                     hold several images of every atom and list every pair many times over",
                    readable(side),
                ),
            ));
        }
        Ok(())
    }
}

/// LAMMPS's line search for `minimize` (`min_modify line`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum LineSearch {
    /// LAMMPS's default; stalls near zero energy ("linesearch alpha is zero").
    Quadratic,
    /// Converges near zero energy (DESIGN §4).
    Forcezero,
}

impl LineSearch {
    /// The `min_modify line` keyword.
    pub fn keyword(&self) -> &'static str {
        match self {
            LineSearch::Quadratic => "quadratic",
            LineSearch::Forcezero => "forcezero",
        }
    }
}

/// A QS deck.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QsExport {
    /// Strain step γ0 ([`crate::qs::MIN_GAMMA0`] ≤ |γ0| < ½).
    pub gamma0: f64,
    /// Number of QS steps (1 ..= [`LAMMPS_INT_MAX`]).
    pub steps: u64,
    /// Line search.
    pub line: LineSearch,
    /// `minimize etol ftol maxiter maxeval` (jamflow's CG defaults: 0, 1e−12,
    /// 100000, 1000000; ftol on the 2-norm of the force vector; maxiter and
    /// maxeval in 1 ..= [`LAMMPS_INT_MAX`]).
    pub etol: f64,
    pub ftol: f64,
    pub maxiter: u64,
    pub maxeval: u64,
    /// `min_modify dmax` (LAMMPS default 0.1).
    pub dmax: f64,
    /// Pair table resolution.
    pub table: TableSpec,
}

impl Default for QsExport {
    fn default() -> Self {
        Self {
            gamma0: crate::qs::DEFAULT_GAMMA0,
            steps: 1,
            line: LineSearch::Forcezero,
            etol: 0.0,
            ftol: 1e-12,
            maxiter: 100_000,
            maxeval: 1_000_000,
            dmax: 0.1,
            table: TableSpec::default(),
        }
    }
}

impl QsExport {
    /// Validates every parameter: the strain step with `jamflow qs`'s rule
    /// ([`crate::qs::check_gamma0`]: also below ½ in magnitude), the tolerances with jamflow's
    /// minimiser rule ([`crate::minimize::Criteria::validate`]: finite, ≥ 0),
    /// the counts as LAMMPS ints, `dmax` and the table ([`TableSpec::validate`]).
    pub fn validate(&self) -> Result<()> {
        crate::qs::check_gamma0(self.gamma0)?;
        if self.steps == 0 {
            return Err(Error::param(
                "steps",
                0,
                "the run needs at least one QS step",
            ));
        }
        lammps_int(
            "steps",
            self.steps,
            "the QS loop (`variable s loop N`)",
            "LAMMPS stops with \"Illegal variable command\"",
        )?;
        if self.maxiter == 0 || self.maxeval == 0 {
            return Err(Error::param(
                "maxiter/maxeval",
                format!("{}/{}", self.maxiter, self.maxeval),
                "must be ≥ 1",
            ));
        }
        crate::minimize::Criteria {
            zero_energy: false,
            ftol: self.ftol,
            force_norm: crate::minimize::ForceNorm::Two,
            etol: self.etol,
            max_iterations: self.maxiter,
            max_evaluations: self.maxeval,
        }
        .validate()?;
        if self.etol == 0.0 && self.ftol == 0.0 {
            return Err(Error::param(
                "ftol",
                0.0,
                "with etol = 0 too, minimize would never converge",
            ));
        }
        lammps_int(
            "maxiter",
            self.maxiter,
            "`minimize etol ftol maxiter maxeval`",
            "LAMMPS stops with \"Too many iterations\"",
        )?;
        lammps_int(
            "maxeval",
            self.maxeval,
            "`minimize etol ftol maxiter maxeval`",
            "LAMMPS 29 Sep 2021 wraps it to a negative number and silently stops every \
             minimisation at once (\"max force evaluations\")",
        )?;
        if !(self.dmax > 0.0 && self.dmax.is_finite()) {
            return Err(Error::param(
                "dmax",
                self.dmax,
                "must be positive and finite",
            ));
        }
        self.table.validate()
    }
}

/// What to export.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Export {
    Md(MdExport),
    Qs(QsExport),
}

/// Radius of each atom type `1..=T` (`T` the largest type). Every type must have
/// particles, all of one radius (the pair coefficients are per type pair).
pub fn type_radii(sys: &System) -> Result<Vec<f64>> {
    let ntypes = sys.kind.iter().copied().max().unwrap_or(0) as usize;
    let mut radius: Vec<Option<f64>> = vec![None; ntypes];
    for (i, (&t, &r)) in sys.kind.iter().zip(&sys.radius).enumerate() {
        if t == 0 {
            return Err(Error::param(
                "atom type",
                0,
                format!("of particle id {}: LAMMPS types start at 1", i + 1),
            ));
        }
        let slot = &mut radius[t as usize - 1];
        match *slot {
            None => *slot = Some(r),
            Some(r0) if r0 == r => {}
            Some(r0) => {
                return Err(Error::param(
                    "atom type",
                    t,
                    format!(
                        "has radii {r0} and {r} (particle id {}): the per-type-pair coefficients need one radius per type",
                        i + 1
                    ),
                ))
            }
        }
    }
    radius
        .into_iter()
        .enumerate()
        .map(|(k, r)| {
            r.ok_or_else(|| {
                Error::param(
                    "atom type",
                    k + 1,
                    format!("has no particles (types run 1..={ntypes}); its pair coefficients would be undefined"),
                )
            })
        })
        .collect()
}

/// `(I, J, σ_IJ = r_I + r_J)` for every type pair `I ≤ J`.
pub fn type_pairs(sys: &System) -> Result<Vec<(u32, u32, f64)>> {
    let r = type_radii(sys)?;
    let mut out = Vec::new();
    for i in 0..r.len() {
        for j in i..r.len() {
            out.push((i as u32 + 1, j as u32 + 1, r[i] + r[j]));
        }
    }
    Ok(out)
}

/// Largest of a per-σ bound over the type pairs ([`type_pairs`]: `(type i, type j, σ_ij)`).
pub(super) fn max_bound(pairs: &[(u32, u32, f64)], f: impl Fn(f64) -> f64) -> f64 {
    pairs.iter().map(|p| f(p.2)).fold(0.0, f64::max)
}

/// The files of a bundle: deck, data, README and (QS) table, as `(name, text)`.
pub fn bundle_files(
    sys: &System,
    source: &str,
    export: &Export,
) -> Result<Vec<(&'static str, String)>> {
    let title = format!(
        "LAMMPS data file (jamflow {} export-lammps of {source})",
        env!("CARGO_PKG_VERSION")
    );
    let mut files = Vec::new();
    match export {
        Export::Md(e) => {
            files.push((DECK_FILE, md_deck(sys, e, source)?));
            if e.params.dissipation.pair_gap() > 0.0 {
                files.push((PYTHON_PAIR_FILE, PYTHON_PAIR_TEXT.to_string()));
            }
        }
        Export::Qs(e) => {
            files.push((DECK_FILE, qs_deck(sys, e, source)?));
            let pairs = type_pairs(sys)?;
            files.push((
                TABLE_FILE,
                table::table_text(
                    &pairs,
                    &e.table,
                    &format!("jamflow export-lammps of {source}"),
                )?,
            ));
        }
    }
    files.push((DATA_FILE, write_data_string(sys, &title)));
    files.push((README_FILE, readme_text(sys, export, source)?));
    Ok(files)
}

/// Writes the bundle into `dir` (created if missing; other files in an existing
/// `dir` are kept, earlier bundle files of the same names replaced), all or
/// nothing ([`write_atomic_all`]); returns the paths written. Nothing is
/// written unless every file could be built, and a write that fails (a full
/// disk, a directory where a file of the bundle goes) leaves `dir` as it was.
pub fn write_bundle(
    dir: &Path,
    sys: &System,
    source: &str,
    export: &Export,
) -> Result<Vec<PathBuf>> {
    let files = bundle_files(sys, source, export)?;
    let files: Vec<(&str, &[u8])> = files
        .iter()
        .map(|(name, text)| (*name, text.as_bytes()))
        .collect();
    write_atomic_all(dir, &files)
}

/// The first lines of every exported deck: what it is, where the configuration
/// came from, and the system (N, L, strain, tilt, φ).
pub(crate) fn deck_header(w: &mut String, what: &str, sys: &System, source: &str) {
    use std::fmt::Write as _;
    let _ = writeln!(
        w,
        "# jamflow {} export-lammps: {what}",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(w, "# configuration: {}", source.replace(['\n', '\r'], " "));
    let _ = writeln!(
        w,
        "# N = {}, L = {}, strain = {} (tilt {}), phi = {}",
        sys.len(),
        num(sys.cell.side()),
        num(sys.cell.strain()),
        num(sys.cell.tilt()),
        num(sys.packing_fraction())
    );
}

/// The `# Run:` line of every deck's header: serial and MPI command lines.
pub(crate) fn deck_run_hint(w: &mut String) {
    use std::fmt::Write as _;
    let _ = writeln!(
        w,
        "# Run: lmp -in {DECK_FILE}   (or mpirun -np 4 lmp -in {DECK_FILE})"
    );
}

/// The settings block of every deck (module docs, "Common to every deck"): the
/// deck variables `(name, default)` of `variables` as `index` variables (so
/// `-var NAME VALUE` on the command line overrides them), `units lj`,
/// `dimension 2`, `boundary p p p`, `atom_style sphere`, then the deck's own
/// commands that must precede the box (`before_read_data`, one line each), and
/// `read_data ${data}`: the triclinic box, radii, masses (through the density
/// column) and velocities of the data file jamflow writes. Ends with a blank line.
pub(crate) fn deck_settings(w: &mut String, variables: &[(&str, &str)], before_read_data: &[&str]) {
    use std::fmt::Write as _;
    for (name, default) in variables {
        let _ = writeln!(w, "variable        {name} index {default}");
    }
    let _ = writeln!(w, "units           lj");
    let _ = writeln!(w, "dimension       2");
    let _ = writeln!(w, "boundary        p p p");
    let _ = writeln!(w, "atom_style      sphere");
    for line in before_read_data {
        let _ = writeln!(w, "{line}");
    }
    let _ = writeln!(w, "read_data       ${{data}}");
    let _ = writeln!(w);
}

/// The neighbour list of every deck: skin `skin` (`neighbor skin bin`) and a
/// rebuild considered every step, done as soon as an atom moved more than half
/// the skin (`neigh_modify every 1 delay 0 check yes`), so no pair is ever
/// missed and the forces do not depend on the list.
pub(crate) fn deck_neighbor(w: &mut String, skin: f64) {
    use std::fmt::Write as _;
    let _ = writeln!(w, "neighbor        {} bin", num(skin));
    let _ = writeln!(w, "neigh_modify    every 1 delay 0 check yes");
}

/// `fix ID all enforce2d`, the last force fix of every deck (it zeroes the z
/// components after every other fix has added its force), ending the block of
/// forces with a blank line.
pub(crate) fn deck_enforce2d(w: &mut String, id: &str) {
    use std::fmt::Write as _;
    let _ = writeln!(w, "fix             {id} all enforce2d");
    let _ = writeln!(w);
}

/// A float for a deck: shortest round-trip form (what LAMMPS parses back exactly).
pub(crate) fn num(x: f64) -> String {
    crate::io::exact(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::Dissipation;

    #[test]
    fn type_radii_need_one_radius_per_type() {
        let mut s = System::bidisperse(8, 0.8, 1).unwrap();
        assert_eq!(type_radii(&s).unwrap(), vec![0.5, 0.7]);
        assert_eq!(
            type_pairs(&s).unwrap(),
            vec![(1, 1, 1.0), (1, 2, 1.2), (2, 2, 1.4)]
        );
        s.radius[0] = 0.55;
        assert!(type_radii(&s).unwrap_err().to_string().contains("radii"));
        let mut s = System::bidisperse(8, 0.8, 1).unwrap();
        for k in s.kind.iter_mut() {
            if *k == 2 {
                *k = 3;
            }
        }
        assert!(type_radii(&s)
            .unwrap_err()
            .to_string()
            .contains("no particles"));
    }

    #[test]
    fn validation_catches_bad_exports() {
        let p = MdParams::new(0.05, 1e-3, Dissipation::Drag { zeta: 0.1, nu: 1.0 });
        let ok = MdExport {
            params: p,
            steps: 10,
            dump_every: 5,
            thermo_every: 5,
        };
        ok.validate().unwrap();
        assert!(MdExport { steps: 0, ..ok }.validate().is_err());
        assert!(MdExport {
            dump_every: 0,
            ..ok
        }
        .validate()
        .is_err());
        let mut bad = ok;
        bad.params.dt = -1.0;
        assert!(bad.validate().is_err());
        let q = QsExport::default();
        q.validate().unwrap();
        assert!(QsExport { gamma0: 0.0, ..q }.validate().is_err());
        assert!(QsExport {
            gamma0: f64::NAN,
            ..q
        }
        .validate()
        .is_err());
        assert!(QsExport { steps: 0, ..q }.validate().is_err());
        assert!(QsExport { ftol: -1.0, ..q }.validate().is_err());
        assert!(QsExport { etol: -1.0, ..q }.validate().is_err());
        // `jamflow qs`'s strain-step rule: |γ0| ≥ 1e-12.
        let msg = QsExport { gamma0: 1e-13, ..q }
            .validate()
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("`gamma0` = 1e-13") && msg.contains("1e-12"),
            "{msg}"
        );
        QsExport {
            gamma0: -1e-12,
            ..q
        }
        .validate()
        .unwrap();
        assert!(QsExport {
            etol: 0.0,
            ftol: 0.0,
            ..q
        }
        .validate()
        .is_err());
    }

    #[test]
    fn md_decks_bound_the_step_strain_the_lf_gap_and_the_skin() {
        let e = |d: Dissipation, rate: f64, skin: f64| {
            let mut params = MdParams::new(0.05, rate, d);
            params.skin = skin;
            MdExport {
                params,
                steps: 10,
                dump_every: 5,
                thermo_every: 5,
            }
        };
        let drag = Dissipation::Drag { zeta: 0.1, nu: 1.0 };
        let lf = |gap| Dissipation::Lf { zeta: 0.1, gap };
        // |γ̇| dt < ½: 9.99 × 0.05 passes, 10 × 0.05 and 1e300 do not.
        e(drag, -9.99, 0.3).validate().unwrap();
        for rate in [10.0, -10.0, 1e300] {
            let msg = e(drag, rate, 0.3).validate().unwrap_err().to_string();
            assert!(msg.starts_with("invalid parameter `rate`") && msg.contains("below 0.5"));
        }
        let s = System::bidisperse(32, 0.8, 2).unwrap();
        let side = s.cell.side();
        let widest = 0.5 * side - 1.4;
        e(lf(0.99 * widest), 1e-3, 0.3).check_box(&s).unwrap();
        for gap in [widest, 1e300] {
            let msg = e(lf(gap), 1e-3, 0.3).check_box(&s).unwrap_err().to_string();
            assert!(
                msg.contains("`lf_gap`") && msg.contains("below L/2"),
                "{msg}"
            );
        }
        e(drag, 1e-3, side).check_box(&s).unwrap();
        let msg = e(drag, 1e-3, 1.001 * side)
            .check_box(&s)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("`skin`"), "{msg}");
        // A box of side below 2σ_max (2 disks): drag and contact LF are
        // exported as before (LAMMPS sums every image); any gap is refused.
        let tiny = System::bidisperse(2, 0.8, 1).unwrap();
        assert!(1.4 >= 0.5 * tiny.cell.side());
        e(drag, 1e-3, 0.3).check_box(&tiny).unwrap();
        e(lf(0.0), 1e-3, 0.3).check_box(&tiny).unwrap();
        let msg = e(lf(0.01), 1e-3, 0.3)
            .check_box(&tiny)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("no gap fits this box"), "{msg}");
    }

    /// The error of `r`, which must name `name` and LAMMPS's int limit.
    fn int_error(r: Result<()>, name: &str) -> String {
        let msg = r.unwrap_err().to_string();
        assert!(
            msg.starts_with(&format!("invalid parameter `{name}`"))
                && msg.contains("at most 2147483647 (2^31 - 1)"),
            "{msg}"
        );
        msg
    }

    #[test]
    fn counts_and_intervals_are_lammps_ints() {
        let max = LAMMPS_INT_MAX;
        assert_eq!(max, 2_147_483_647);
        let p = MdParams::new(0.05, 1e-3, Dissipation::Drag { zeta: 1.0, nu: 1.0 });
        let md = MdExport {
            params: p,
            steps: max,
            dump_every: max,
            thermo_every: max,
        };
        md.validate().unwrap();
        let msg = int_error(
            MdExport {
                steps: u64::MAX,
                ..md
            }
            .validate(),
            "steps",
        );
        assert!(msg.contains("`run N`") && msg.contains("Invalid run command N value"));
        int_error(
            MdExport {
                steps: max + 1,
                ..md
            }
            .validate(),
            "steps",
        );
        let msg = int_error(
            MdExport {
                dump_every: max + 1,
                ..md
            }
            .validate(),
            "dump_every",
        );
        assert!(msg.contains("Invalid dump frequency"), "{msg}");
        int_error(
            MdExport {
                thermo_every: max + 1,
                ..md
            }
            .validate(),
            "thermo_every",
        );
        // The MD deck refuses them too (it validates), so no deck is ever built.
        let s = System::bidisperse(8, 0.8, 1).unwrap();
        assert!(md_deck(
            &s,
            &MdExport {
                steps: max + 1,
                ..md
            },
            "t"
        )
        .is_err());
        assert!(md_deck(&s, &md, "t")
            .unwrap()
            .contains("\nrun             2147483647\n"));

        let q = QsExport {
            steps: max,
            maxiter: max,
            maxeval: max,
            ..QsExport::default()
        };
        q.validate().unwrap();
        let msg = int_error(
            QsExport {
                steps: max + 1,
                ..q
            }
            .validate(),
            "steps",
        );
        assert!(msg.contains("variable s loop N"), "{msg}");
        int_error(
            QsExport {
                maxiter: max + 1,
                ..q
            }
            .validate(),
            "maxiter",
        );
        let msg = int_error(
            QsExport {
                maxeval: u64::MAX,
                ..q
            }
            .validate(),
            "maxeval",
        );
        assert!(msg.contains("silently"), "{msg}");
    }
}
