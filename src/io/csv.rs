//! The trajectory as CSV: `t,j,kind,mode,<state names>`, one row per
//! sample, written straight into a buffered writer. Floats are the shortest
//! strings that read back to the same `f64` (`ryu`), so the file is exact
//! and deterministic.

use crate::engine::trace::Trajectory;
use std::io::{self, Write};

/// Writes the header and every sample of `trajectory`; `mode_of(j)` is the
/// label of the mode at jump count `j` (asked once per run of equal `j`).
pub fn write_trajectory<W: Write + ?Sized>(
    w: &mut W,
    trajectory: &Trajectory,
    names: &[String],
    mode_of: impl FnMut(u64) -> String,
) -> io::Result<()> {
    let all: Vec<usize> = (0..trajectory.dim).collect();
    write_columns(w, trajectory, names, &all, mode_of)
}

/// As [`write_trajectory`], with the state components `columns` only, in
/// that order.
pub fn write_columns<W: Write + ?Sized>(
    w: &mut W,
    trajectory: &Trajectory,
    names: &[String],
    columns: &[usize],
    mut mode_of: impl FnMut(u64) -> String,
) -> io::Result<()> {
    let mut csv = CsvSink::with_columns(w, names, columns)?;
    let mut label_j = None;
    for k in 0..trajectory.len() {
        let j = trajectory.j[k];
        if label_j != Some(j) {
            label_j = Some(j);
            csv.label = quoted(&mode_of(j));
        }
        let y = trajectory.y_at(k);
        csv.row(trajectory.t[k], j, trajectory.kind[k], columns.iter().map(|&i| y[i]))?;
    }
    Ok(())
}

/// `ryu`'s shortest form; non-finite values as `NaN`, `inf`, `-inf` (which
/// `ryu` leaves to the caller).
fn float(buf: &mut ryu::Buffer, v: f64) -> &str {
    if v.is_finite() {
        buf.format_finite(v)
    } else if v.is_nan() {
        "NaN"
    } else if v > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

/// A CSV field: as it is, or in double quotes (inner quotes doubled) when
/// it holds a comma, a quote or a line break.
pub fn quoted(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Streams a run's samples as CSV (the same bytes as
/// [`write_trajectory`] gives for the kept trajectory), so that a run of any
/// length needs memory for one row. A [`crate::engine::sink::Sink`]: hand
/// it to [`crate::simulate_with`].
pub struct CsvSink<W: Write> {
    w: W,
    floats: ryu::Buffer,
    ints: itoa::Buffer,
    /// The current mode's label, quoted for CSV.
    label: String,
    rows: u64,
}

impl<W: Write> CsvSink<W> {
    /// Writes the header for a state with component `names` (`y<i>` where
    /// a name is missing, for `dim` components).
    pub fn new(w: W, names: &[String], dim: usize) -> io::Result<Self> {
        let all: Vec<usize> = (0..dim).collect();
        Self::with_columns(w, names, &all)
    }

    /// Writes the header of the components `columns` (by index into `names`).
    fn with_columns(mut w: W, names: &[String], columns: &[usize]) -> io::Result<Self> {
        w.write_all(b"t,j,kind,mode")?;
        for &i in columns {
            match names.get(i) {
                Some(n) => write!(w, ",{}", quoted(n))?,
                None => write!(w, ",y{i}")?,
            }
        }
        w.write_all(b"\n")?;
        Ok(CsvSink {
            w,
            floats: ryu::Buffer::new(),
            ints: itoa::Buffer::new(),
            label: String::new(),
            rows: 0,
        })
    }

    /// One row: `t, j, kind`, the current mode's label, then `values`.
    fn row(
        &mut self,
        t: f64,
        j: u64,
        kind: crate::engine::trace::SampleKind,
        values: impl IntoIterator<Item = f64>,
    ) -> io::Result<()> {
        let w = &mut self.w;
        w.write_all(float(&mut self.floats, t).as_bytes())?;
        w.write_all(b",")?;
        w.write_all(self.ints.format(j).as_bytes())?;
        w.write_all(b",")?;
        w.write_all(kind.as_str().as_bytes())?;
        w.write_all(b",")?;
        w.write_all(self.label.as_bytes())?;
        for v in values {
            w.write_all(b",")?;
            w.write_all(float(&mut self.floats, v).as_bytes())?;
        }
        w.write_all(b"\n")?;
        self.rows += 1;
        Ok(())
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The writer back.
    pub fn into_inner(self) -> W {
        self.w
    }
}

impl<M: serde::Serialize, W: Write> crate::engine::sink::Sink<M> for CsvSink<W> {
    fn sample(&mut self, t: f64, j: u64, kind: crate::engine::trace::SampleKind, y: &[f64]) -> io::Result<()> {
        self.row(t, j, kind, y.iter().copied())
    }

    fn mode(&mut self, _j: u64, mode: &M) -> io::Result<()> {
        let value = serde_json::to_value(mode).map_err(io::Error::other)?;
        self.label = quoted(&crate::io::report::mode_label(&value));
        Ok(())
    }

    fn finish(&mut self) -> io::Result<()> {
        self.w.flush()
    }
}
