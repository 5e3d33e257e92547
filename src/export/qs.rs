//! The QS deck (mapping in [`super`]): the protocol of `reference/qs/in.qs.lmp`
//! (same commands, outputs and defaults of the table) with the strain step as an
//! exact literal and a tilt flip that keeps `|xy| ≤ L/2`.

use super::{num, table, type_pairs, QsExport};
use crate::error::{Error, Result};
use crate::potential::for_each_image_pair;
use crate::system::System;
use std::fmt::Write as _;

/// The QS deck for `sys`. Deck variables (overridable with `-var`): `data`
/// (default `config.data`), `table` (default `harmonic.table`), `out` (default
/// `qs`: dumps `${out}.pre.S` and `${out}.post.S`, `id xu yu` sorted by id).
///
/// Errors when a pair of `sys` is closer than the table's inner end `r_lo`
/// (LAMMPS would stop with "Pair distance < table inner cutoff"), and when the
/// table would be too large ([`table::TableSpec::validate_rows`]).
pub fn qs_deck(sys: &System, e: &QsExport, source: &str) -> Result<String> {
    e.validate()?;
    let pairs = type_pairs(sys)?;
    e.table.validate_rows(pairs.len())?;
    pairs_outside_table(sys, e.table.rlo_frac)?;
    let dxy = e.gamma0 * sys.cell.side();
    let mut s = String::new();
    let w = &mut s;
    header(w, sys, e, source, dxy);
    notes_protocol(w);
    notes_table_and_output(w, e, &pairs);
    settings(w);
    pair_block(w, &pairs, e.table.n);
    super::deck_neighbor(w, crate::quench::DEFAULT_SKIN);
    super::deck_enforce2d(w, "e2d");
    minimizer_and_thermo(w, e);
    strain_loop(w, e, dxy);
    Ok(s)
}

/// Refuses a configuration with a pair closer than the table's inner end
/// `rlo_frac·σ` (LAMMPS would stop there with "Pair distance < table inner
/// cutoff"), naming the closest `r/σ`.
fn pairs_outside_table(sys: &System, rlo_frac: f64) -> Result<()> {
    let mut closest = f64::INFINITY;
    for_each_image_pair(sys, 0.0, |i, j, d| {
        let sigma = sys.radius[i] + sys.radius[j];
        closest = closest.min(d.norm() / sigma);
    });
    if closest <= rlo_frac {
        return Err(Error::param(
            "table rlo_frac",
            rlo_frac,
            format!(
                "a pair of the configuration is at r = {closest:.4}σ, inside the table's inner end (LAMMPS stops there); lower rlo_frac"
            ),
        ));
    }
    Ok(())
}

/// The header: what the deck is and the system ([`super::deck_header`]), then the
/// number of steps, the strain step γ0 with its tilt increment `dxy = γ0·L`, the
/// minimiser and its line search.
fn header(w: &mut String, sys: &System, e: &QsExport, source: &str, dxy: f64) {
    super::deck_header(w, "quasistatic shear of harmonic soft disks", sys, source);
    let _ = writeln!(
        w,
        "# {} steps of gamma0 = {} (tilt += {}), min_style cg, line {}",
        e.steps,
        num(e.gamma0),
        num(dxy),
        e.line.keyword()
    );
    let _ = writeln!(w, "#");
}

/// The deck's comments on one QS step (affine `change_box … remap`, `run 0`,
/// `minimize`) and on the tilt flip (without remap, image flags kept, so compare
/// pre and post dumps of one step only): the mapping of [`strain_loop`] for the
/// reader of the deck.
fn notes_protocol(w: &mut String) {
    let _ = writeln!(
        w,
        "# Each step: change_box ... remap (affine: x += gamma0 (y - ylo)), run 0, minimize."
    );
    let _ = writeln!(
        w,
        "# When the step took |xy| above L/2 the tilt is flipped at once (change_box xy delta -+L"
    );
    let _ = writeln!(
        w,
        "#   without remap: the same lattice, atoms only re-imaged; box tilt large lets the"
    );
    let _ = writeln!(
        w,
        "#   intermediate box exist, with a warning). After a flip the unwrapped xu of an atom"
    );
    let _ = writeln!(
        w,
        "#   with a non-zero y image jumps by a lattice vector (change_box keeps image flags):"
    );
    let _ = writeln!(w, "#   compare pre and post dumps of the same step only.");
}

/// The deck's comments on the pair table (nodes in `r²`, unsplined, and the
/// interpolation bounds over the type pairs `pairs`), the `QSPRE`/`QSPOST`
/// output and the dumps, and how to run the deck: the mapping of [`pair_block`]
/// and [`strain_loop`]'s output for the reader of the deck. Ends the header with
/// a blank line.
fn notes_table_and_output(w: &mut String, e: &QsExport, pairs: &[(u32, u32, f64)]) {
    let n = e.table.n;
    let _ = writeln!(
        w,
        "# Pair: pair_style table linear {n}, nodes equally spaced in r^2 from {} sigma to",
        num(e.table.rlo_frac)
    );
    let _ = writeln!(
        w,
        "#   sigma (exact values at the nodes, used unsplined: match = 1). Between nodes E and"
    );
    let _ = writeln!(
        w,
        "#   F/r are linear in r^2: per pair 0 <= E_table - E <= {:.2e}, |dF| <= {:.2e}",
        super::max_bound(pairs, |sg| e.table.energy_bound(sg)),
        super::max_bound(pairs, |sg| e.table.force_bound(sg))
    );
    let _ = writeln!(w, "#   (see README.md).");
    let _ = writeln!(
        w,
        "# Output: QSPRE s E (after the affine step), QSPOST s E fnorm (after minimize), E total"
    );
    let _ = writeln!(
        w,
        "#   (not per atom), %.17g; dumps ${{out}}.pre.s and ${{out}}.post.s: id xu yu."
    );
    super::deck_run_hint(w);
    let _ = writeln!(w);
}

/// The settings block ([`super::deck_settings`]) with the deck variables `data`,
/// `table` and `out`, and before `read_data`: `atom_modify map array` and
/// `box tilt large`, which the intermediate box between an affine step and its
/// flip needs.
fn settings(w: &mut String) {
    super::deck_settings(
        w,
        &[
            ("data", "config.data"),
            ("table", "harmonic.table"),
            ("out", "qs"),
        ],
        &[
            "atom_modify     map array",
            // Needed: between the affine step and the flip the tilt exceeds L/2 for one
            // command (LAMMPS then warns "Triclinic box skew is large" instead of stopping).
            "box             tilt large",
        ],
    );
}

/// The pair, tabulated (energies and forces approximate, bound in [`table`]):
/// `pair_style table linear n` and, for every type pair `(I, J, σ_IJ)` of
/// `pairs`, its section [`table::section_name`] of the `${table}` file with the
/// cutoff σ_IJ, the table's outer end.
fn pair_block(w: &mut String, pairs: &[(u32, u32, f64)], n: usize) {
    let _ = writeln!(w, "pair_style      table linear {n}");
    for &(i, j, sigma) in pairs {
        let _ = writeln!(
            w,
            "pair_coeff      {i} {j} ${{table}} {} {}",
            table::section_name(i, j),
            num(sigma)
        );
    }
}

/// The minimiser, `min_style cg` with `min_modify line … dmax …`, and the
/// energy output: thermo only every 10⁶ steps (the deck prints its own lines)
/// and `etot`, the total energy `c_thermo_pe` unnormalised, which the
/// `QSPRE`/`QSPOST` lines print. Ends with a blank line.
fn minimizer_and_thermo(w: &mut String, e: &QsExport) {
    let _ = writeln!(w, "min_style       cg");
    let _ = writeln!(
        w,
        "min_modify      line {} dmax {}",
        e.line.keyword(),
        num(e.dmax)
    );
    let _ = writeln!(w, "thermo_style    custom step pe fnorm");
    let _ = writeln!(w, "thermo          1000000");
    let _ = writeln!(
        w,
        "# Total (unnormalised) energy: the compute is extensive, the variable does not normalise."
    );
    let _ = writeln!(w, "variable        etot equal c_thermo_pe");
    let _ = writeln!(w);
}

/// The QS loop over `e.steps` steps (`variable s loop`, `label`, `next`,
/// `jump SELF`), each an [`affine_step`] followed by [`relax_and_record`].
fn strain_loop(w: &mut String, e: &QsExport, dxy: f64) {
    let _ = writeln!(w, "variable        s loop {}", e.steps);
    let _ = writeln!(w, "label           qsloop");
    affine_step(w, dxy);
    relax_and_record(w, e);
    let _ = writeln!(w, "next            s");
    let _ = writeln!(w, "jump            SELF qsloop");
}

/// The strain step: `change_box all xy delta dxy remap units box` with `dxy` as an
/// exact literal (shortest round-trip form; not `${dxy}`, which LAMMPS prints
/// with `%.15g`), then
/// the flip `change_box all xy delta ∓L units box` (no remap: a change of
/// lattice basis, atoms only re-imaged) when the step took `|xy|` above `L/2`
/// in the direction of the shear.
fn affine_step(w: &mut String, dxy: f64) {
    let d = num(dxy);
    let _ = writeln!(w, "  change_box    all xy delta {d} remap units box");
    if dxy > 0.0 {
        let _ = writeln!(
            w,
            "  if \"$(xy) > $(0.5*lx)\" then \"change_box all xy delta $(-lx) units box\""
        );
    } else {
        let _ = writeln!(
            w,
            "  if \"$(xy) < $(-0.5*lx)\" then \"change_box all xy delta $(lx) units box\""
        );
    }
}

/// After the affine step: `run 0 post no` (energy of the strained state),
/// `QSPRE s E` and the dump `${out}.pre.s`; then `minimize etol ftol maxiter
/// maxeval`, `QSPOST s E fnorm` and the dump `${out}.post.s` (`id xu yu`,
/// sorted by id, `%.17g`).
fn relax_and_record(w: &mut String, e: &QsExport) {
    let _ = writeln!(w, "  run           0 post no");
    let _ = writeln!(w, "  print         \"QSPRE ${{s}} $(v_etot:%.17g)\"");
    let _ = writeln!(
        w,
        "  write_dump    all custom ${{out}}.pre.${{s}} id xu yu modify sort id format float %.17g"
    );
    let _ = writeln!(
        w,
        "  minimize      {} {} {} {}",
        num(e.etol),
        num(e.ftol),
        e.maxiter,
        e.maxeval
    );
    let _ = writeln!(
        w,
        "  print         \"QSPOST ${{s}} $(v_etot:%.17g) $(fnorm:%.17g)\""
    );
    let _ = writeln!(w, "  write_dump    all custom ${{out}}.post.${{s}} id xu yu modify sort id format float %.17g");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qs_deck_follows_the_hand_written_protocol() {
        let mut s = System::bidisperse(16, 0.6, 3).unwrap();
        crate::quench::quench(&mut s, &crate::minimize::Fire::default()).unwrap();
        let e = QsExport {
            steps: 3,
            ..QsExport::default()
        };
        let d = qs_deck(&s, &e, "t").unwrap();
        let dxy = num(5e-5 * s.cell.side());
        for needle in [
            "pair_style      table linear 131072".to_string(),
            "pair_coeff      1 2 ${table} SIG12 1.2".to_string(),
            format!("change_box    all xy delta {dxy} remap units box"),
            "min_modify      line forcezero dmax 0.1".to_string(),
            "minimize      0.0 1e-12 100000 1000000".to_string(),
            "variable        s loop 3".to_string(),
        ] {
            assert!(d.contains(&needle), "missing `{needle}` in\n{d}");
        }
    }

    #[test]
    fn refuses_pairs_inside_the_table() {
        let mut s = System::bidisperse(16, 0.9, 3).unwrap(); // random, unquenched: deep overlaps
        s.pos[1] = s.pos[0] + crate::Vec2::new(0.3, 0.0);
        let e = QsExport::default();
        let msg = qs_deck(&s, &e, "t").unwrap_err().to_string();
        assert!(msg.contains("inner end"), "{msg}");
    }

    #[test]
    fn refuses_tables_too_large_for_the_type_pairs() {
        let mut s = System::bidisperse(16, 0.6, 3).unwrap();
        crate::quench::quench(&mut s, &crate::minimize::Fire::default()).unwrap();
        let e = QsExport {
            table: table::TableSpec {
                n: table::MAX_N,
                rlo_frac: 0.8,
            },
            ..QsExport::default()
        };
        qs_deck(&s, &e, "t").unwrap(); // 3 pairs × 10⁷ rows: the budget exactly
                                       // A third type (same radius as type 2): 6 pairs.
        let k = s.kind.iter().position(|&t| t == 2).unwrap();
        s.kind[k] = 3;
        let msg = qs_deck(&s, &e, "t").unwrap_err().to_string();
        assert!(
            msg.contains("`table n`") && msg.contains("6 type pairs"),
            "{msg}"
        );
    }
}
