//! Where a run's samples go. The simulator hands every sample to a
//! [`Sink`] chosen by the caller, so that a run's memory is what the sink
//! keeps: all of it ([`Trajectory`], the default of
//! [`crate::simulate`]), every n-th step ([`Every`]), some components
//! ([`Components`]), nothing ([`Discard`]), or a stream to a writer (the
//! CSV sink of `io::csv`).

use crate::event_log::Event;
use crate::trace::{SampleKind, Trajectory};
use std::io;

/// Receives the samples of a run, in order of hybrid time `(t, j)`.
///
/// `M` is the model's mode type: [`Sink::mode`] is told the mode in force
/// at the start and after every jump, for sinks that record it (a CSV's
/// `mode` column). An error from a sink stops the run with
/// [`crate::SimError::Output`].
pub trait Sink<M> {
    /// One sample: time, jump count, origin and the whole state.
    fn sample(&mut self, t: f64, j: u64, kind: SampleKind, y: &[f64]) -> io::Result<()>;

    /// The mode in force from jump count `j` on (`j = 0`: the initial mode).
    fn mode(&mut self, _j: u64, _mode: &M) -> io::Result<()> {
        Ok(())
    }

    /// A jump, as the event log records it, right after its `PostJump`
    /// sample: events stream to a sink as samples do (the trace's log
    /// holds them too).
    fn event(&mut self, _event: &Event<'_, M>) -> io::Result<()> {
        Ok(())
    }

    /// The run has ended (flush buffers here).
    fn finish(&mut self) -> io::Result<()> {
        Ok(())
    }

    /// Samples held in memory, which `output.max_samples` caps (a sink that
    /// streams or drops its samples holds none).
    fn held(&self) -> u64 {
        0
    }
}

impl<M> Sink<M> for Trajectory {
    fn sample(&mut self, t: f64, j: u64, kind: SampleKind, y: &[f64]) -> io::Result<()> {
        self.push(t, j, kind, y);
        Ok(())
    }

    fn held(&self) -> u64 {
        self.len() as u64
    }
}

/// A sink lent to a wrapper ([`Tee`], [`Every`], …) stays the caller's.
impl<M, S: Sink<M> + ?Sized> Sink<M> for &mut S {
    fn sample(&mut self, t: f64, j: u64, kind: SampleKind, y: &[f64]) -> io::Result<()> {
        (**self).sample(t, j, kind, y)
    }
    fn mode(&mut self, j: u64, mode: &M) -> io::Result<()> {
        (**self).mode(j, mode)
    }
    fn event(&mut self, event: &Event<'_, M>) -> io::Result<()> {
        (**self).event(event)
    }
    fn finish(&mut self) -> io::Result<()> {
        (**self).finish()
    }
    fn held(&self) -> u64 {
        (**self).held()
    }
}

/// The methods of a wrapping sink other than `sample`: passed to `inner`.
macro_rules! forward_to_inner {
    () => {
        fn mode(&mut self, j: u64, mode: &M) -> io::Result<()> {
            self.inner.mode(j, mode)
        }
        fn event(&mut self, event: &Event<'_, M>) -> io::Result<()> {
            self.inner.event(event)
        }
        fn finish(&mut self) -> io::Result<()> {
            self.inner.finish()
        }
        fn held(&self) -> u64 {
            self.inner.held()
        }
    };
}

/// Drops every sample, counting them.
#[derive(Debug, Clone, Copy, Default)]
pub struct Discard {
    /// Samples seen.
    pub samples: u64,
}

impl<M> Sink<M> for Discard {
    fn sample(&mut self, _: f64, _: u64, _: SampleKind, _: &[f64]) -> io::Result<()> {
        self.samples += 1;
        Ok(())
    }
}

/// Passes on every `n`-th step sample and every other sample (the start,
/// grid points and both limits of each jump), so that a decimated arc keeps
/// its jumps exactly.
#[derive(Debug, Clone)]
pub struct Every<S> {
    n: u64,
    seen: u64,
    /// The sink that receives the kept samples.
    pub inner: S,
}

impl<S> Every<S> {
    /// Keeps one step sample in `n` (`n ≥ 1`).
    pub fn new(n: u64, inner: S) -> Self {
        Every {
            n: n.max(1),
            seen: 0,
            inner,
        }
    }
}

impl<M, S: Sink<M>> Sink<M> for Every<S> {
    fn sample(&mut self, t: f64, j: u64, kind: SampleKind, y: &[f64]) -> io::Result<()> {
        if matches!(kind, SampleKind::Step | SampleKind::Refine) {
            self.seen += 1;
            if !self.seen.is_multiple_of(self.n) {
                return Ok(());
            }
        }
        self.inner.sample(t, j, kind, y)
    }
    forward_to_inner!();
}

/// Passes on the components `indices` of each state only (in that order).
#[derive(Debug, Clone)]
pub struct Components<S> {
    indices: Vec<usize>,
    buf: Vec<f64>,
    /// The sink that receives the selected components.
    pub inner: S,
}

/// A component index that the state does not have.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("component {index} does not exist: the state has {dim} components")]
pub struct NoSuchComponent {
    /// The index asked for.
    pub index: usize,
    /// The state's dimension.
    pub dim: usize,
}

impl<S> Components<S> {
    /// Selects `indices` of a state of dimension `dim`; an index the state
    /// does not have is an error here, not a NaN in every sample.
    pub fn new(indices: Vec<usize>, dim: usize, inner: S) -> Result<Self, NoSuchComponent> {
        if let Some(&index) = indices.iter().find(|&&i| i >= dim) {
            return Err(NoSuchComponent { index, dim });
        }
        Ok(Components {
            buf: vec![0.0; indices.len()],
            indices,
            inner,
        })
    }
}

impl<M, S: Sink<M>> Sink<M> for Components<S> {
    fn sample(&mut self, t: f64, j: u64, kind: SampleKind, y: &[f64]) -> io::Result<()> {
        for (b, &i) in self.buf.iter_mut().zip(&self.indices) {
            // Checked against the dimension when built; a sample of another
            // length is the caller's error, reported as one.
            *b = *y.get(i).ok_or_else(|| {
                io::Error::new(io::ErrorKind::InvalidInput, NoSuchComponent { index: i, dim: y.len() })
            })?;
        }
        self.inner.sample(t, j, kind, &self.buf)
    }
    forward_to_inner!();
}

/// Both sinks receive every sample.
#[derive(Debug, Clone)]
pub struct Tee<A, B>(pub A, pub B);

impl<M, A: Sink<M>, B: Sink<M>> Sink<M> for Tee<A, B> {
    fn sample(&mut self, t: f64, j: u64, kind: SampleKind, y: &[f64]) -> io::Result<()> {
        self.0.sample(t, j, kind, y)?;
        self.1.sample(t, j, kind, y)
    }
    fn mode(&mut self, j: u64, mode: &M) -> io::Result<()> {
        self.0.mode(j, mode)?;
        self.1.mode(j, mode)
    }
    fn event(&mut self, event: &Event<'_, M>) -> io::Result<()> {
        self.0.event(event)?;
        self.1.event(event)
    }
    fn finish(&mut self) -> io::Result<()> {
        self.0.finish()?;
        self.1.finish()
    }
    fn held(&self) -> u64 {
        self.0.held() + self.1.held()
    }
}
