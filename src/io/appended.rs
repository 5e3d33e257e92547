//! A file of step-stamped records appended while a run goes, which a resumed run
//! continues byte for byte: the one mechanism behind MD's `timeseries.csv`, QS's
//! `steps.csv` and the `traj.dump` of MD and QS ([`crate::io::trajectory`]).
//!
//! Contract:
//! - The file is an optional one-line header ([`Layout::header`]) followed by
//!   records of [`Layout::lines`] lines each, one for each of the steps that are
//!   multiples of `every` and at least [`Layout::first`] (`0, every, 2·every, …`
//!   for a file that records the starting state, `1, 2, 3, …` for QS's one row
//!   per step done), in order ([`Appended::due`] tells those steps apart;
//!   [`Layout::check`] recognises the lines of the record of a given step;
//!   [`Layout::csv`] is the layout of a CSV table whose rows start with their
//!   step).
//! - Records are appended through a buffer, so memory does not grow with the run.
//!   [`Appended::sync`] flushes and fsyncs the file; a run syncs every appended
//!   file *before* it writes a checkpoint, so a checkpoint never refers to
//!   records that are not on disk (a kill between the two leaves records past
//!   the checkpoint, which the resume cuts, never a checkpoint past the records).
//! - [`Appended::resume`] reopens the file of a run resumed at `step`: it checks
//!   the header and that the records of the due steps `≤ step` are exactly
//!   these, in order, each complete (`lines` lines, each ending in `\n`), and cuts
//!   everything after them (records, or a torn partial record, that the stopped
//!   run wrote after its last checkpoint). A missing file, a wrong header or a
//!   missing or wrong record is an error naming the file, line and record: the
//!   records cannot be regenerated. The resumed file is then byte-identical to
//!   that of an uninterrupted run.
//! - A CSV table ([`Layout::csv`]) declares what each of its columns holds
//!   ([`Column`]), and every kept row is checked whole ([`Layout::check_row`]):
//!   as many fields as the header, each in the exact form its writer prints (an
//!   integer in decimal, an f64 in its shortest round-trip form, a name the
//!   writer knows); a damaged row (an edited or inserted field, a torn one) is an
//!   error naming the file, line and column, since the resumed run would keep it.
//!   Values are not judged: a float column accepts whatever an f64 prints as,
//!   `NaN` and `±inf` included (the writers print what the step computed; the
//!   MD guard and QS's divergence check refuse non-finite states before a row
//!   is written), but only in that form (`nan`, `1.50` or `+1` are not the
//!   writer's). Of the other records (the dump's frames) only the lines a
//!   layout's `check` names are checked.

use crate::error::{Error, Result};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The shape of an appended file (module doc).
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    /// What the file holds, for messages ("trajectory", "time series").
    pub what: &'static str,
    /// What one record is, for messages ("frame", "row").
    pub record: &'static str,
    /// The header line (without its `\n`), if the file has one.
    pub header: Option<&'static str>,
    /// Lines per record (≥ 1).
    pub lines: u64,
    /// Whether line `j` (0-based, without its `\n`) is right for the record of
    /// `step` (lines a layout does not check return `true`).
    pub check: fn(j: u64, text: &str, step: u64) -> bool,
    /// The first step that may have a record: 0 (the starting state is
    /// recorded) or later (e.g. 1: a record per step done).
    pub first: u64,
    /// A CSV table's columns, one per header field, each checked on every kept
    /// row ([`Layout::check_row`]); empty: rows are not parsed (the dump).
    pub columns: &'static [Column],
}

/// What a CSV column holds, in the form its writer prints it (module doc).
#[derive(Clone, Copy, Debug)]
pub enum Column {
    /// An unsigned integer, `u64`'s `Display` (the step, counts).
    Count,
    /// An f64 in its shortest round-trip form, `f64`'s `Debug` (`0.5`, `-0.0`,
    /// `1e-7`, `NaN`, `inf`): any value, in exactly that form.
    Float,
    /// A name the writer knows (e.g. a stop reason): the predicate says which.
    Name(fn(&str) -> bool),
}

impl Column {
    /// Whether `text` is a value of this column as its writer prints it.
    fn holds(self, text: &str) -> bool {
        match self {
            Column::Count => text.parse::<u64>().is_ok_and(|v| v.to_string() == text),
            Column::Float => text.parse::<f64>().is_ok_and(|v| format!("{v:?}") == text),
            Column::Name(known) => known(text),
        }
    }

    /// What the column holds, for messages.
    fn describe(self) -> &'static str {
        match self {
            Column::Count => "an unsigned integer in decimal",
            Column::Float => "a number in the writer's shortest round-trip form",
            Column::Name(_) => "one of the names the writer uses",
        }
    }
}

impl Layout {
    /// A CSV table under `header` with one single-line row per record whose first
    /// field is its step, the first at step `first`; `columns` says what each of
    /// the header's fields holds (the first one [`Column::Count`], the step).
    pub const fn csv(
        what: &'static str,
        header: &'static str,
        first: u64,
        columns: &'static [Column],
    ) -> Self {
        Self {
            what,
            record: "row",
            header: Some(header),
            lines: 1,
            check: csv_row_has_step,
            first,
            columns,
        }
    }

    /// Checks a CSV row (without its `\n`) against [`Layout::columns`]: as many
    /// fields as the header, each in its column's form. The error is the
    /// offending column's name (or `None` for a wrong field count) and why.
    /// Always `Ok` for a layout without columns.
    pub fn check_row(&self, text: &str) -> std::result::Result<(), (Option<&'static str>, String)> {
        if self.columns.is_empty() {
            return Ok(());
        }
        let names: Vec<&'static str> = self.header.unwrap_or("").split(',').collect();
        let fields: Vec<&str> = text.split(',').collect();
        if fields.len() != names.len() {
            return Err((
                None,
                format!("{} fields, the header has {}", fields.len(), names.len()),
            ));
        }
        for ((field, name), column) in fields.iter().zip(&names).zip(self.columns) {
            if !column.holds(field) {
                return Err((
                    Some(name),
                    format!("`{field}` is not {}", column.describe()),
                ));
            }
        }
        Ok(())
    }
}

/// Whether the CSV row `text` starts with the field `step` ([`Layout::csv`]).
fn csv_row_has_step(_: u64, text: &str, step: u64) -> bool {
    text.split(',').next().and_then(|f| f.parse::<u64>().ok()) == Some(step)
}

/// An open appended file (module doc).
pub struct Appended {
    out: BufWriter<File>,
    path: PathBuf,
    every: u64,
    first: u64,
}

impl Appended {
    /// A new file at `path` (an existing one is replaced) with `layout`'s header
    /// and a record every `every ≥ 1` steps.
    pub fn create(path: &Path, every: u64, layout: &Layout) -> Result<Self> {
        check_interval(path, every)?;
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        let mut a = Self::open(file, path, every, layout);
        if let Some(h) = layout.header {
            a.append(h.as_bytes())?;
            a.append(b"\n")?;
        }
        Ok(a)
    }

    fn open(file: File, path: &Path, every: u64, layout: &Layout) -> Self {
        Self {
            out: BufWriter::new(file),
            path: path.to_path_buf(),
            every,
            first: layout.first,
        }
    }

    /// The file at `path` of a run resumed at `step`, checked and cut back to the
    /// records of the due steps `≤ step` (module doc).
    pub fn resume(path: &Path, every: u64, layout: &Layout, step: u64) -> Result<Self> {
        check_interval(path, every)?;
        let cut = kept_length(path, every, layout, step)?;
        let mut file = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        file.set_len(cut).map_err(|e| Error::io(path, e))?;
        file.seek(SeekFrom::End(0))
            .map_err(|e| Error::io(path, e))?;
        Ok(Self::open(file, path, every, layout))
    }

    /// Whether `step` gets a record (a multiple of the interval, at least
    /// [`Layout::first`]).
    pub fn due(&self, step: u64) -> bool {
        step >= self.first && step.is_multiple_of(self.every)
    }

    /// Appends `bytes` (a whole record, of a [`Appended::due`] step, in order).
    pub fn append(&mut self, bytes: &[u8]) -> Result<()> {
        self.out
            .write_all(bytes)
            .map_err(|e| Error::io(&self.path, e))
    }

    /// Flushes the buffer and fsyncs the file.
    pub fn sync(&mut self) -> Result<()> {
        self.out.flush().map_err(|e| Error::io(&self.path, e))?;
        self.out
            .get_ref()
            .sync_data()
            .map_err(|e| Error::io(&self.path, e))
    }
}

fn check_interval(path: &Path, every: u64) -> Result<()> {
    if every == 0 {
        return Err(Error::param(
            "every",
            0,
            format!("{}: an appended file needs an interval ≥ 1", path.display()),
        ));
    }
    Ok(())
}

/// Byte length of the header and the records of the due steps `≤ step` (module
/// doc) at the start of the file at `path`, checked to be exactly these, complete.
fn kept_length(path: &Path, every: u64, layout: &Layout, step: u64) -> Result<u64> {
    let (what, record) = (layout.what, layout.record);
    let file = File::open(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => Error::param(
            what,
            path.display(),
            format!(
                "is missing: the run writes a {record} every {every} steps, and its \
                 {record}s up to step {step} cannot be regenerated (resume elsewhere from a \
                 copy that has it, or start a new run)"
            ),
        ),
        _ => Error::io(path, e),
    })?;
    let mut input = BufReader::new(file);
    let bad = |line: u64, field: String, reason: String| Error::Parse {
        file: path.to_path_buf(),
        line: line as usize,
        field,
        reason: format!(
            "{reason}; cannot resume the {what} (its {record}s up to step {step} are needed \
             and cannot be regenerated)"
        ),
    };
    let (mut offset, mut line, mut buf) = (0u64, 0u64, String::new());
    // Reads the next line into `buf`: its length, or `None` at a missing or
    // unterminated line.
    let mut next = |buf: &mut String, line: &mut u64| -> Result<Option<u64>> {
        buf.clear();
        let len = input.read_line(buf).map_err(|e| Error::io(path, e))?;
        *line += 1;
        Ok((len > 0 && buf.ends_with('\n')).then_some(len as u64))
    };
    if let Some(header) = layout.header {
        let Some(len) = next(&mut buf, &mut line)? else {
            return Err(bad(
                line,
                "header".into(),
                "the file ends before its header".into(),
            ));
        };
        let text = buf.trim_end_matches(['\n', '\r']);
        if text != header {
            return Err(bad(
                line,
                "header".into(),
                format!("expected `{header}`, found `{text}`"),
            ));
        }
        offset += len;
    }
    // The due steps are `k·every` for `k0 ≤ k ≤ step/every`.
    let k0 = layout.first.div_ceil(every);
    for k in k0..=step / every {
        let expected = k * every;
        for j in 0..layout.lines {
            let field = || format!("{record} {}", k - k0 + 1);
            let Some(len) = next(&mut buf, &mut line)? else {
                return Err(bad(
                    line,
                    field(),
                    format!("the file ends inside or before the {record} of step {expected}"),
                ));
            };
            let text = buf.trim_end_matches(['\n', '\r']);
            if !(layout.check)(j, text, expected) {
                return Err(bad(
                    line,
                    field(),
                    format!("expected the {record} of step {expected}, found `{text}`"),
                ));
            }
            if let Err((column, why)) = layout.check_row(text) {
                let what = format!("the {record} of step {expected} is damaged: {why}");
                return Err(match column {
                    Some(name) => bad(line, name.into(), format!("{} ({what})", field())),
                    None => bad(line, field(), what),
                });
            }
            offset += len;
        }
    }
    Ok(offset)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One-line rows `step,value` under a header.
    const ROWS: Layout = Layout::csv("time series", "step,x", 0, &[Column::Count, Column::Count]);

    fn write(a: &mut Appended, steps: impl IntoIterator<Item = u64>) {
        for s in steps {
            if a.due(s) {
                a.append(format!("{s},{}\n", s * s).as_bytes()).unwrap();
            }
        }
        a.sync().unwrap();
    }

    fn rows(steps: &[u64]) -> String {
        let mut s = String::from("step,x\n");
        for k in steps {
            s += &format!("{k},{}\n", k * k);
        }
        s
    }

    #[test]
    fn resume_cuts_back_rows_and_a_torn_row() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ts.csv");
        let mut a = Appended::create(&path, 3, &ROWS).unwrap();
        write(&mut a, 0..=10);
        drop(a);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), rows(&[0, 3, 6, 9]));
        // A row cut mid-line by a kill, after the checkpoint at step 7.
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(b"12,1").unwrap();
        drop(f);
        let mut a = Appended::resume(&path, 3, &ROWS, 7).unwrap();
        write(&mut a, 8..=12);
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            rows(&[0, 3, 6, 9, 12])
        );
    }

    #[test]
    fn rows_from_step_1_resume_and_are_checked_from_step_1() {
        // One row per step done, none for the starting state (QS's steps.csv).
        const DONE: Layout = Layout::csv(
            "per-step table",
            "step,x",
            1,
            &[Column::Count, Column::Count],
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("steps.csv");
        let mut a = Appended::create(&path, 1, &DONE).unwrap();
        assert!(!a.due(0) && a.due(1));
        write(&mut a, 0..=4);
        drop(a);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), rows(&[1, 2, 3, 4]));
        // A checkpoint at step 0 keeps the header only.
        let mut a = Appended::resume(&path, 1, &DONE, 0).unwrap();
        write(&mut a, 0..=2);
        drop(a);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), rows(&[1, 2]));
        let mut a = Appended::resume(&path, 1, &DONE, 1).unwrap();
        write(&mut a, 2..=3);
        drop(a);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), rows(&[1, 2, 3]));
        // The rows are numbered from the first one, at step 1.
        std::fs::write(&path, rows(&[1, 3])).unwrap();
        let e = Appended::resume(&path, 1, &DONE, 3)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("steps.csv:3") && e.contains("row 2") && e.contains("step 2"),
            "{e}"
        );
    }

    #[test]
    fn a_damaged_kept_row_is_refused_naming_its_line_and_column() {
        // Rows `step,x,stop` with x a float, as the writers print them.
        const COLUMNS: [Column; 3] = [
            Column::Count,
            Column::Float,
            Column::Name(|t| t == "done" || t == "failed"),
        ];
        const TABLE: Layout = Layout::csv("time series", "step,x,stop", 0, &COLUMNS);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ts.csv");
        let xs = [0.5, -0.0, 1e-7, f64::NAN, f64::INFINITY, 2.5e300];
        let good: String = std::iter::once("step,x,stop\n".to_string())
            .chain(
                xs.iter()
                    .enumerate()
                    .map(|(k, x)| format!("{k},{x:?},done\n")),
            )
            .collect();
        // The writer's own rows, NaN and inf included, resume.
        std::fs::write(&path, &good).unwrap();
        assert!(Appended::resume(&path, 1, &TABLE, 5).is_ok());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), good);
        for (row, text, needles) in [
            (
                2,
                "2,X,done",
                &["ts.csv:4: field `x`", "row 3", "`X`", "step 2"][..],
            ),
            (2, "2,nan,done", &["field `x`", "`nan`"]),
            (2, "2,1.50,done", &["field `x`", "`1.50`"]),
            (
                1,
                "1,-0.0,nan,done",
                &["ts.csv:3", "row 2", "4 fields, the header has 3"],
            ),
            (3, "3,NaN", &["ts.csv:5", "2 fields, the header has 3"]),
            (3, "3,NaN,finished", &["field `stop`", "`finished`"]),
            (4, "4,inf,done,", &["ts.csv:6", "4 fields"]),
        ] {
            let mut lines: Vec<String> = good.lines().map(str::to_string).collect();
            lines[row + 1] = text.to_string();
            let damaged = lines.join("\n") + "\n";
            std::fs::write(&path, &damaged).unwrap();
            let e = Appended::resume(&path, 1, &TABLE, 5)
                .err()
                .unwrap()
                .to_string();
            for n in needles {
                assert!(e.contains(n), "{text}: {n:?} not in {e}");
            }
            assert!(e.contains("cannot resume"), "{e}");
            // Refused: the file is left as it was.
            assert_eq!(std::fs::read_to_string(&path).unwrap(), damaged);
            // A damaged row past the checkpoint's step is cut, not refused.
            if row > 2 {
                assert!(Appended::resume(&path, 1, &TABLE, 2).is_ok());
            }
        }
        // A count in its writer's form only.
        for t in ["+1", "01", "1.0", "-1"] {
            assert!(!Column::Count.holds(t), "{t}");
        }
        assert!(Column::Count.holds("18446744073709551615"));
    }

    #[test]
    fn resume_refuses_a_file_without_the_kept_rows() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ts.csv");
        let e = Appended::resume(&path, 3, &ROWS, 7)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("ts.csv") && e.contains("is missing"), "{e}");
        // Rows up to step 3 only: the checkpoint at 7 needs the row of 6.
        std::fs::write(&path, rows(&[0, 3])).unwrap();
        let e = Appended::resume(&path, 3, &ROWS, 7)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("ts.csv:4") && e.contains("row 3") && e.contains("step 6"),
            "{e}"
        );
        // A gap: the row of step 3 is missing.
        std::fs::write(&path, rows(&[0, 6])).unwrap();
        let e = Appended::resume(&path, 3, &ROWS, 7)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("step 3") && e.contains("`6,36`"), "{e}");
        // Another header.
        std::fs::write(&path, "step,y\n0,0\n").unwrap();
        let e = Appended::resume(&path, 3, &ROWS, 0)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("header") && e.contains("`step,y`"), "{e}");
        assert!(Appended::create(&path, 0, &ROWS).is_err());
        // A file refused is left as it was.
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "step,y\n0,0\n");
    }
}
