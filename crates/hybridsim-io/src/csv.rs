//! The trajectory as CSV: `t,j,kind,mode,<state names>`, one row per
//! sample, written straight into a buffered writer. Floats are the shortest
//! strings that read back to the same `f64` (`ryu`), so the file is exact
//! and deterministic.

use hybridsim::trace::Trajectory;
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
/// length needs memory for one row. A [`hybridsim::sink::Sink`]: hand
/// it to [`hybridsim::Simulation::with_sink`].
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
        kind: hybridsim::trace::SampleKind,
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

impl<M: serde::Serialize, W: Write> hybridsim::sink::Sink<M> for CsvSink<W> {
    fn sample(&mut self, t: f64, j: u64, kind: hybridsim::trace::SampleKind, y: &[f64]) -> io::Result<()> {
        self.row(t, j, kind, y.iter().copied())
    }

    fn mode(&mut self, _j: u64, mode: &M) -> io::Result<()> {
        let value = serde_json::to_value(mode).map_err(io::Error::other)?;
        self.label = quoted(&mode_label(&value));
        Ok(())
    }

    fn finish(&mut self) -> io::Result<()> {
        self.w.flush()
    }
}

/// State values handed from the run to the CSV thread at a time (128 kB,
/// whatever the dimension; larger batches bought no speed on the 60 × 60
/// grid and cost up to 20 MB more on a 1-state run).
const BATCH_VALUES: usize = 1 << 14;
/// Batches in flight: the run waits when the writer is this far behind, so
/// memory stays bounded by `DEPTH + 2` batches.
const DEPTH: usize = 2;

/// A run of samples on their way to the CSV thread.
#[derive(Default)]
struct Batch {
    t: Vec<f64>,
    j: Vec<u64>,
    kind: Vec<hybridsim::trace::SampleKind>,
    /// The selected components of each sample, one after another.
    values: Vec<f64>,
    /// `(row in this batch, quoted label)`: the mode changes at that row.
    labels: Vec<(usize, String)>,
}

impl Batch {
    fn clear(&mut self) {
        self.t.clear();
        self.j.clear();
        self.kind.clear();
        self.values.clear();
        self.labels.clear();
    }
}

/// Writes the rows of `batch` (`width` values each), following its mode
/// changes.
fn write_batch<W: Write>(sink: &mut CsvSink<W>, batch: &Batch, width: usize) -> io::Result<()> {
    let mut labels = batch.labels.iter().peekable();
    for row in 0..batch.t.len() {
        while let Some((_, label)) = labels.next_if(|(at, _)| *at <= row) {
            sink.label.clone_from(label);
        }
        let values = &batch.values[row * width..(row + 1) * width];
        sink.row(batch.t[row], batch.j[row], batch.kind[row], values.iter().copied())?;
    }
    Ok(())
}

/// A CSV stream whose formatting and writing run on a thread of their own:
/// the run copies each sample into a batch and goes on, so on a machine
/// with a second core the file costs the run little more than that copy
/// (formatting the floats is slower than simulating a large model). Gives
/// the same bytes as [`CsvSink`] and [`write_trajectory`].
///
/// A write error ends the thread; the next hand-over of a batch returns it,
/// which stops the run with [`hybridsim::SimError::Output`]. The thread flushes
/// the writer at the end; call [`CsvThread::into_inner`] after the run to
/// wait for it and learn whether every write succeeded.
pub struct CsvThread<W: Write + Send + 'static> {
    tx: Option<std::sync::mpsc::SyncSender<Batch>>,
    spare: std::sync::mpsc::Receiver<Batch>,
    batch: Batch,
    columns: Vec<usize>,
    worker: Option<std::thread::JoinHandle<io::Result<W>>>,
    done: Option<io::Result<W>>,
    stop: Option<Box<dyn Fn() -> bool + Send>>,
}

impl<W: Write + Send + 'static> CsvThread<W> {
    /// Writes the header of the components `columns` (indices into the
    /// state; `names` their names) and starts the writer thread.
    pub fn new(w: W, names: &[String], columns: &[usize]) -> io::Result<Self> {
        let mut sink = CsvSink::with_columns(w, names, columns)?;
        let (tx, rx) = std::sync::mpsc::sync_channel::<Batch>(DEPTH);
        let (back, spare) = std::sync::mpsc::channel::<Batch>();
        let width = columns.len();
        let worker = std::thread::Builder::new()
            .name("hybridsim-csv".into())
            .spawn(move || {
                for mut batch in rx {
                    write_batch(&mut sink, &batch, width)?;
                    batch.clear();
                    // The run may have finished and dropped its end.
                    let _ = back.send(batch);
                }
                let mut w = sink.into_inner();
                w.flush()?;
                Ok(w)
            })?;
        Ok(CsvThread {
            tx: Some(tx),
            spare,
            batch: Batch::default(),
            columns: columns.to_vec(),
            worker: Some(worker),
            done: None,
            stop: None,
        })
    }

    /// Makes the stream fail (and so the run stop) at the next batch after
    /// `stop` returns true: the command line stops a run on SIGINT this way.
    pub fn stop_when(mut self, stop: impl Fn() -> bool + Send + 'static) -> Self {
        self.stop = Some(Box::new(stop));
        self
    }

    /// Hands the current batch to the thread.
    fn send(&mut self) -> io::Result<()> {
        if let Some(stop) = &self.stop {
            if stop() {
                return Err(io::Error::new(io::ErrorKind::Interrupted, "interrupted"));
            }
        }
        let next = self.spare.try_recv().unwrap_or_default();
        let batch = std::mem::replace(&mut self.batch, next);
        let sent = self.tx.as_ref().map(|tx| tx.send(batch).is_ok());
        if sent == Some(true) {
            Ok(())
        } else {
            // The thread ended early: a write failed.
            Err(self
                .join()
                .err()
                .unwrap_or_else(|| io::Error::other("the CSV writer stopped")))
        }
    }

    /// Ends the thread and keeps its result.
    fn join(&mut self) -> io::Result<()> {
        self.tx = None;
        if let Some(worker) = self.worker.take() {
            self.done = Some(
                worker
                    .join()
                    .unwrap_or_else(|_| Err(io::Error::other("the CSV writer panicked"))),
            );
        }
        match &self.done {
            Some(Err(e)) => Err(io::Error::new(e.kind(), e.to_string())),
            _ => Ok(()),
        }
    }

    /// The writer back, flushed, after [`hybridsim::sink::Sink::finish`]
    /// (or the first write error).
    pub fn into_inner(mut self) -> io::Result<W> {
        self.join()?;
        self.done
            .take()
            .unwrap_or_else(|| Err(io::Error::other("the CSV writer did not finish")))
    }
}

impl<W: Write + Send + 'static> hybridsim::sink::Sink<serde_json::Value> for CsvThread<W> {
    fn sample(&mut self, t: f64, j: u64, kind: hybridsim::trace::SampleKind, y: &[f64]) -> io::Result<()> {
        let b = &mut self.batch;
        b.t.push(t);
        b.j.push(j);
        b.kind.push(kind);
        b.values
            .extend(self.columns.iter().map(|&i| y.get(i).copied().unwrap_or(f64::NAN)));
        if b.values.len() >= BATCH_VALUES || b.t.len() >= BATCH_VALUES {
            self.send()?;
        }
        Ok(())
    }

    fn mode(&mut self, _j: u64, mode: &serde_json::Value) -> io::Result<()> {
        let row = self.batch.t.len();
        self.batch.labels.push((row, quoted(&mode_label(mode))));
        Ok(())
    }

    /// Hands over the last batch and lets the thread finish on its own
    /// (its last writes and flush overlap what the caller does next);
    /// [`CsvThread::into_inner`] waits for it and returns its error, if any.
    fn finish(&mut self) -> io::Result<()> {
        if !self.batch.t.is_empty() || !self.batch.labels.is_empty() {
            self.send()?;
        }
        self.tx = None;
        Ok(())
    }
}

impl<W: Write + Send + 'static> Drop for CsvThread<W> {
    fn drop(&mut self) {
        // A run that ended without `finish` (an error) still ends the thread.
        let _ = self.join();
    }
}

/// A mode as the CSV's `mode` column shows it: a string as it is (an
/// automaton's location), anything else as compact JSON.
pub fn mode_label(mode: &serde_json::Value) -> String {
    match mode {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}
