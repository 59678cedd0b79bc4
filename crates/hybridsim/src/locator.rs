//! The event locator: finds the earliest change of domain of any guard
//! inside one step, given only an interpolant of the guard vector.
//!
//! Contract (after SUNDIALS' `cvRcheck*` and DifferentialEquations.jl):
//! - a step whose guards all stay far from their boundaries, judged from
//!   their values at its ends and on its end tangents (the Bézier control
//!   points of their cubic Hermite interpolants), passes without sampling;
//! - other steps' guards are sampled at `interp_points` evenly spaced points of the step,
//!   the end included; between two samples on one side of the boundary, a
//!   parabola through three consecutive samples flags a pair of crossings
//!   hidden between them, and one extra evaluation at its vertex confirms it;
//! - the earliest triggering interval of each guard is refined by
//!   [`root::refine`] until the bracket is no wider than
//!   [`root::time_tolerance`] `= 100·ε·|t|`, and the reported time is
//!   the *far* end of the bracket, where the guard is already in its new domain — so it cannot fire
//!   again right after the jump and no nudging is needed;
//! - every guard whose refined time lies within that tolerance of the
//!   earliest fires with it; the event time is the latest of their far ends.

use crate::interval::Interval;
use crate::model::{Direction, GuardKind};
use crate::root::{self, Probe};

/// Which side of its boundary a guard is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Side {
    /// Jump set: `g < 0`; crossing: `g < 0`.
    Low,
    /// Jump set: `g ≥ 0` (inside); crossing: `g > 0`.
    High,
    /// Crossing guard that has been exactly zero since the segment began.
    Unknown,
}

/// The side of `g` for a guard of kind `kind` whose last side was `last`. A
/// crossing guard within `atol` of zero (`|g| ≤ atol`) counts as zero and
/// keeps its last side; a jump set is the closed set `g ≥ 0`, exactly.
#[inline]
pub fn side_of(kind: GuardKind, g: f64, last: Side, atol: f64) -> Side {
    match kind {
        GuardKind::JumpSet => {
            if g >= 0.0 {
                Side::High
            } else {
                Side::Low
            }
        }
        GuardKind::Crossing(_) => {
            if g > atol {
                Side::High
            } else if g < -atol {
                Side::Low
            } else {
                last
            }
        }
    }
}

/// The side opposite `s` (`Unknown` stays).
fn other_side(s: Side) -> Side {
    match s {
        Side::High => Side::Low,
        Side::Low => Side::High,
        Side::Unknown => Side::Unknown,
    }
}

/// Whether the move `from → to` is an event for a guard of kind `kind`.
#[inline]
pub fn triggers(kind: GuardKind, from: Side, to: Side) -> bool {
    use Side::*;
    matches!(
        (kind, from, to),
        (GuardKind::JumpSet, Low, High)
            | (GuardKind::Crossing(Direction::Rising | Direction::Either), Low, High)
            | (GuardKind::Crossing(Direction::Falling | Direction::Either), High, Low)
    )
}

/// The guards of the current mode with their values and sides at the
/// current time.
#[derive(Debug, Clone, Default)]
pub struct GuardSet {
    /// Kinds, in the model's order.
    pub kinds: Vec<GuardKind>,
    /// Each guard's zero band: crossing values with `|g| ≤ atol` count as 0.
    pub atol: Vec<f64>,
    /// Values at the current time.
    pub value: Vec<f64>,
    /// Sides at the current time.
    pub side: Vec<Side>,
}

impl GuardSet {
    /// Number of guards.
    pub fn len(&self) -> usize {
        self.kinds.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.kinds.is_empty()
    }

    /// Starts a flow segment: `value` has been filled; sides are set from it
    /// (a crossing guard within its band of zero gets `Unknown` until
    /// [`GuardSet::orient`] looks where it goes).
    pub fn start_segment(&mut self) {
        self.side.clear();
        for i in 0..self.kinds.len() {
            self.side
                .push(side_of(self.kinds[i], self.value[i], Side::Unknown, self.atol[i]));
        }
    }

    /// Decides the side of crossing guards that start a segment on their
    /// surface, from where they go next (SUNDIALS' `cvRcheck1` looks a small
    /// step ahead the same way). `slope[i]` is `dg_i/dt` at the segment's
    /// start and `resolution` the event-time resolution there. A guard with
    /// `|g| ≤ atol + 2·|dg/dt|·resolution` — or `200·|dg/dt|·resolution`
    /// for one that fired in the jumps just made (`just_fired(i)`) — is on
    /// the surface, zero to within what event location can tell, and its
    /// side is that of its slope (`Unknown` for a zero slope, so that
    /// the first value off the surface sets it without an event). Other
    /// guards keep the side of their value.
    pub fn orient(&mut self, slope: &[f64], resolution: f64, just_fired: impl Fn(usize) -> bool) {
        for (i, &d) in slope.iter().enumerate().take(self.kinds.len()) {
            if let GuardKind::Crossing(_) = self.kinds[i] {
                let g = self.value[i];
                // A guard that just fired may sit a little farther past zero
                // (its bracket's far end, and the reset's rounding): allow it
                // a hundred resolutions; a guard of the same name that now
                // watches another surface is far from zero and not affected.
                let reach = if just_fired(i) { 200.0 } else { 2.0 };
                if g.abs() <= self.atol[i] + reach * d.abs() * resolution {
                    self.side[i] = if d > 0.0 {
                        Side::High
                    } else if d < 0.0 {
                        Side::Low
                    } else {
                        Side::Unknown
                    };
                    // A value just past the band on the side it leaves (a
                    // reset's rounding, a band narrower than what location
                    // resolves, a reset that leaves the state where the
                    // event found it) must not read as a crossing back on
                    // the next sample, nor hide one: the guard's band is
                    // widened to hold it, for this flow segment (the next
                    // mode entry sets the band again), so it takes the side
                    // it moves to and fires when it comes back through.
                    if (d > 0.0 && g < -self.atol[i]) || (d < 0.0 && g > self.atol[i]) {
                        self.atol[i] = 2.0 * g.abs();
                    }
                }
            }
        }
    }

    /// Whether any guard is a crossing (only crossings need
    /// [`GuardSet::orient`]).
    pub fn any_crossing(&self) -> bool {
        self.kinds.iter().any(|k| matches!(k, GuardKind::Crossing(_)))
    }

    /// Indices of the jump sets that hold now.
    pub fn holding_jump_sets(&self, out: &mut Vec<usize>) {
        out.clear();
        for (i, k) in self.kinds.iter().enumerate() {
            if *k == GuardKind::JumpSet && self.value[i] >= 0.0 {
                out.push(i);
            }
        }
    }
}

/// A non-finite guard value met while searching.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonFiniteGuard {
    /// Time.
    pub t: f64,
    /// Index of the guard.
    pub guard: usize,
    /// The value.
    pub value: f64,
}

/// Counters of the locator.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LocatorStats {
    /// Evaluations of the guard vector.
    pub guard_evals: u64,
    /// Root-refinement iterations.
    pub root_iterations: u64,
    /// Interval enclosures of the guard vector (on a step or a piece of it).
    pub guard_enclosures: u64,
    /// Steps whose interval search ran out of budget and were sampled.
    pub enclosure_fallbacks: u64,
    /// Sampled candidates that the interval search disproved (a crossing
    /// the samples missed).
    pub candidates_disproved: u64,
}

/// Result of searching one step.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Search {
    /// No guard triggered; the set now holds the values at the step end.
    None,
    /// Guards triggered.
    Event {
        /// The event time: far end of the brackets.
        t: f64,
        /// The guards that fire together, ascending.
        guards: Vec<usize>,
    },
    /// No guard triggered, but a crossing guard ends the step inside its
    /// zero band past zero, where it may yet leave the band on the far side
    /// (an event) or return (a touch). The caller moves the current point
    /// back to `t`, just past that zero, and steps on from there: if the
    /// guard then leaves the band, its event is located at this zero, not
    /// at the band's edge where a step happened to end.
    Pause {
        /// The far end of the zero's bracket.
        t: f64,
    },
}

/// Evaluates the guard vector on one step. Any `FnMut(t, g)` closure is
/// one (reading, say, a dense output); an evaluator that knows the step's
/// end tangents also offers [`GuardEval::tangent_controls`], which lets
/// the locator pass a step whose guards stay far from their boundaries
/// without interpolating.
pub trait GuardEval {
    /// Writes the guard vector at `t` (in the step) into `g`.
    fn eval(&mut self, t: f64, g: &mut [f64]);

    /// Writes three rows of guard values into `rows`: on the step's start
    /// tangent a third of the way in, on its end tangent a third of the way
    /// back ([`crate::stepper::Stepper::end_tangents`]), and at its
    /// end; `false` if not available.
    fn tangent_controls(&mut self, _rows: &mut [f64]) -> bool {
        false
    }

    /// Writes into `g` an enclosure of each guard's values over
    /// `[t_lo, t_hi]` (inside the step), for the state anywhere in an
    /// enclosure of the step's interpolant there and `t` anywhere in the
    /// interval; `false` if the model offers no interval evaluation (then
    /// the locator samples).
    fn enclose(&mut self, _t_lo: f64, _t_hi: f64, _g: &mut [Interval]) -> bool {
        false
    }

    /// A cheaper, wider [`GuardEval::enclose`] (the interpolant's nested
    /// form in interval arithmetic rather than its Bernstein hull): what the
    /// root of a step tries first. Default: the tight one.
    fn enclose_coarse(&mut self, t_lo: f64, t_hi: f64, g: &mut [Interval]) -> bool {
        self.enclose(t_lo, t_hi, g)
    }

    /// As [`GuardEval::enclose`], with enclosures of the guards' time
    /// derivatives along the interpolant into `dg`; `false` if not offered.
    fn enclose_slopes(&mut self, _t_lo: f64, _t_hi: f64, _g: &mut [Interval], _dg: &mut [Interval]) -> bool {
        false
    }
}

impl<F: FnMut(f64, &mut [f64])> GuardEval for F {
    fn eval(&mut self, t: f64, g: &mut [f64]) {
        self(t, g)
    }
}

/// Searches steps for guard events. Holds its scratch buffers, so a search
/// does not allocate once the buffers have grown to the guard count.
#[derive(Debug, Clone)]
pub struct Locator {
    interp_points: usize,
    max_iterations: usize,
    /// Sample times `τ_0..τ_m` of the current step.
    taus: Vec<f64>,
    /// Guard values, `(m + 1) × n_g`, row per sample.
    samples: Vec<f64>,
    scratch: Vec<f64>,
    /// Guard values at the step's tangent control points and its end.
    controls: Vec<f64>,
    /// Whether to try the tangent screen on the next step: after a step
    /// that passed it or whose samples all stayed clear.
    screen_hopeful: bool,
    brackets: Vec<Bracket>,
    /// Guards that end the step past zero inside their band.
    pauses: Vec<Bracket>,
    /// The sides at the step's end, committed only if nothing fires.
    end_side: Vec<Side>,
    /// Guard enclosures of the current piece.
    boxes: Vec<Interval>,
    /// Scratch of the proved search: guards the root leaves undecided, and
    /// the set's values and sides at the step's start.
    undecided: Vec<usize>,
    start_value: Vec<f64>,
    start_side: Vec<Side>,
    /// Enclosures of the guards' time derivatives on the current piece.
    slopes: Vec<Interval>,
    /// Guard enclosures of the whole step, for the full interval search.
    root_boxes: Vec<Interval>,
    /// Pieces of the step still to search, latest first.
    pieces: Vec<(f64, f64)>,
    /// The list of guards of the last event, lent to the caller with it
    /// and given back by [`Locator::recycle`], so that an event costs no
    /// allocation.
    fired: Vec<usize>,
    stats: LocatorStats,
}

impl Locator {
    /// A locator sampling `interp_points` points per step, refining with at
    /// most `max_iterations` iterations per guard.
    pub fn new(interp_points: usize, max_iterations: usize) -> Self {
        Locator {
            interp_points: interp_points.max(1),
            max_iterations,
            taus: Vec::new(),
            samples: Vec::new(),
            scratch: Vec::new(),
            controls: Vec::new(),
            screen_hopeful: true,
            brackets: Vec::new(),
            pauses: Vec::new(),
            end_side: Vec::new(),
            boxes: Vec::new(),
            undecided: Vec::new(),
            start_value: Vec::new(),
            start_side: Vec::new(),
            slopes: Vec::new(),
            root_boxes: Vec::new(),
            pieces: Vec::new(),
            fired: Vec::new(),
            stats: LocatorStats::default(),
        }
    }

    /// Takes back the guard list of a [`Search::Event`], for the next one.
    pub fn recycle(&mut self, guards: Vec<usize>) {
        self.fired = guards;
    }

    /// Counters so far.
    pub fn stats(&self) -> LocatorStats {
        self.stats
    }

    /// Searches `(t_a, t_b]`, where `set` holds the values and sides at `t_a`
    /// and `eval(t, g)` writes the guard vector at `t` (from the step's dense
    /// output).
    pub fn search<G>(&mut self, set: &mut GuardSet, t_a: f64, t_b: f64, mut eval: G) -> Result<Search, NonFiniteGuard>
    where
        G: GuardEval,
    {
        let ng = set.len();
        if ng == 0 {
            return Ok(Search::None);
        }
        self.scratch.resize(ng, 0.0);
        // A model with interval guards: the proof, or the search down to
        // the resolution (guards at rest with no side yet are sampled).
        if !set.side.contains(&Side::Unknown) {
            self.boxes.resize(ng, Interval::ENTIRE);
            let mut boxes = std::mem::take(&mut self.boxes);
            let available = eval.enclose_coarse(t_a, t_b, &mut boxes);
            self.boxes = boxes;
            if available {
                self.stats.guard_enclosures += 1;
                let clear = (0..ng).all(|i| !may_leave(set.kinds[i], set.side[i], set.atol[i], self.boxes[i]));
                if !clear {
                    // The tight enclosure decides.
                    let mut boxes = std::mem::take(&mut self.boxes);
                    eval.enclose(t_a, t_b, &mut boxes);
                    self.boxes = boxes;
                    self.stats.guard_enclosures += 1;
                }
                return self.search_proved(set, t_a, t_b, &mut eval);
            }
        }
        self.search_sampled(set, t_a, t_b, &mut eval, true)
    }

    /// The search of a step whose guards have enclosures. Most steps are
    /// proved clear by the root enclosure alone. Otherwise the samples give
    /// a candidate (an event, a pause or nothing), which the interval search
    /// then proves first: no guard leaves its band before the candidate's
    /// bracket (down to the resolution). A candidate that this disproves —
    /// a crossing the samples missed — sends the step to the full interval
    /// search ([`Locator::search_enclosed`]).
    fn search_proved<G: GuardEval>(
        &mut self,
        set: &mut GuardSet,
        t_a: f64,
        t_b: f64,
        eval: &mut G,
    ) -> Result<Search, NonFiniteGuard> {
        let ng = set.len();
        let mut undecided = std::mem::take(&mut self.undecided);
        undecided.clear();
        undecided.extend((0..ng).filter(|&i| may_leave(set.kinds[i], set.side[i], set.atol[i], self.boxes[i])));
        let result = self.prove(set, t_a, t_b, eval, &undecided);
        self.undecided = undecided;
        result
    }

    /// [`Locator::search_proved`] for the guards `undecided` by the root.
    fn prove<G: GuardEval>(
        &mut self,
        set: &mut GuardSet,
        t_a: f64,
        t_b: f64,
        eval: &mut G,
        undecided: &[usize],
    ) -> Result<Search, NonFiniteGuard> {
        if undecided.is_empty() {
            // Clear: only the end values are read (and the pauses of guards
            // that end inside their band past zero).
            self.root_boxes.clone_from(&self.boxes);
            return match self.search_enclosed(set, t_a, t_b, eval, false)? {
                Some(found) => Ok(found),
                None => {
                    self.stats.enclosure_fallbacks += 1;
                    self.search_sampled(set, t_a, t_b, eval, false)
                }
            };
        }
        let mut start_value = std::mem::take(&mut self.start_value);
        let mut start_side = std::mem::take(&mut self.start_side);
        start_value.clone_from(&set.value);
        start_side.clone_from(&set.side);
        let result = self.prove_candidate(set, t_a, t_b, eval, undecided, &start_value, &start_side);
        self.start_value = start_value;
        self.start_side = start_side;
        result
    }

    /// Samples a candidate and proves it (see [`Locator::search_proved`]).
    #[allow(clippy::too_many_arguments)]
    fn prove_candidate<G: GuardEval>(
        &mut self,
        set: &mut GuardSet,
        t_a: f64,
        t_b: f64,
        eval: &mut G,
        undecided: &[usize],
        start_value: &[f64],
        start_side: &[Side],
    ) -> Result<Search, NonFiniteGuard> {
        let candidate = self.search_sampled(set, t_a, t_b, eval, false)?;
        let t_limit = match &candidate {
            Search::None => t_b,
            // The candidate's earliest bracket begins before its event
            // time; no guard may leave its band before that.
            Search::Event { t, .. } | Search::Pause { t } => (t - root::time_tolerance(*t, *t)).max(t_a),
        };
        let mut budget = ENCLOSURE_BUDGET;
        let mut proved = true;
        for &i in undecided {
            let mut last_old = None;
            let (kind, side, atol) = (set.kinds[i], start_side[i], set.atol[i]);
            let exit = self.first_exit(
                i,
                kind,
                side,
                atol,
                t_a,
                t_limit,
                &mut last_old,
                &mut budget,
                eval,
                false,
            )?;
            if exit.is_some() || budget == 0 {
                proved = false;
                break;
            }
        }
        if proved {
            return Ok(candidate);
        }
        self.stats.candidates_disproved += 1;
        set.value.copy_from_slice(start_value);
        set.side.copy_from_slice(start_side);
        match self.search_enclosed(set, t_a, t_b, eval, true)? {
            Some(found) => Ok(found),
            None => {
                self.stats.enclosure_fallbacks += 1;
                Ok(candidate)
            }
        }
    }

    /// The search by sampling: the end-tangent screen (when `screen`), then
    /// `interp_points` samples with the parabola test between them.
    fn search_sampled<G: GuardEval>(
        &mut self,
        set: &mut GuardSet,
        t_a: f64,
        t_b: f64,
        eval: &mut G,
        screen: bool,
    ) -> Result<Search, NonFiniteGuard> {
        let ng = set.len();
        // The end row of a screen that did not pass is the step end's sample.
        let mut end_known = false;
        if screen && self.screen_hopeful {
            match self.screen(set, eval) {
                Screen::Clear => return Ok(Search::None),
                Screen::NotClear => end_known = true,
                Screen::Unavailable => {}
            }
            // A screen that failed is likely to fail on the next step too
            // (a guard near its boundary): sample until all guards are clear.
            self.screen_hopeful = false;
        }
        let m = self.interp_points;
        let h = t_b - t_a;
        self.taus.clear();
        self.taus.push(t_a);
        for k in 1..m {
            self.taus.push(t_a + h * (k as f64 / m as f64));
        }
        self.taus.push(t_b);
        self.samples.resize((m + 1) * ng, 0.0);
        self.samples[..ng].copy_from_slice(&set.value);
        if end_known {
            self.samples[m * ng..].copy_from_slice(&self.controls[2 * ng..3 * ng]);
        }
        for k in 1..=m {
            let row = &mut self.samples[k * ng..(k + 1) * ng];
            if !(end_known && k == m) {
                eval.eval(self.taus[k], row);
                self.stats.guard_evals += 1;
            }
            if let Some(i) = row.iter().position(|g| !g.is_finite()) {
                return Err(NonFiniteGuard {
                    t: self.taus[k],
                    guard: i,
                    value: row[i],
                });
            }
        }

        // Earliest triggering bracket of each guard, and the guards that
        // end the step inside their band just past zero.
        self.brackets.clear();
        self.pauses.clear();
        self.end_side.clear();
        self.end_side.extend_from_slice(&set.side);
        let mut all_clear = true;
        for i in 0..ng {
            let (kind, atol) = (set.kinds[i], set.atol[i]);
            let mut side = set.side[i];
            if side != Side::Unknown && stays_clear(&self.samples, ng, m, i, side, atol) {
                continue;
            }
            all_clear = false;
            let mut found = None;
            // The last sample on the old side of zero itself: a crossing that
            // leaves the band at sample k crossed zero after it, so the
            // bracket starts there and the event is located at the zero.
            let mut last_old = 0;
            for k in 1..=m {
                let g_k = self.samples[k * ng + i];
                // A guard at rest on its surface (side unknown) takes a side
                // only outside a wider band: no event hangs on it, and the
                // dense output of a state at rest overshoots by tens of
                // times atol inside a step across a kink of the flow.
                let band = if side == Side::Unknown { REST_BAND * atol } else { atol };
                let side_k = side_of(kind, g_k, side, band);
                if triggers(kind, side, side_k) {
                    let j = if matches!(kind, GuardKind::Crossing(_)) {
                        last_old
                    } else {
                        k - 1
                    };
                    found = Some(Bracket {
                        guard: i,
                        lo: (self.taus[j], self.samples[j * ng + i]),
                        hi: (self.taus[k], g_k),
                        target: side_k,
                        root: None,
                    });
                    break;
                }
                if side_of(kind, g_k, Side::Unknown, 0.0) == side {
                    last_old = k;
                }
                if side_k == side && side != Side::Unknown {
                    if let Some(t_v) = self.hidden_excursion(i, ng, k, kind, side, atol) {
                        found = self.search_bump(i, kind, side, atol, k, t_v, eval)?;
                        if found.is_some() {
                            break;
                        }
                    }
                }
                side = side_k;
            }
            match found {
                Some(b) => self.brackets.push(b),
                None => {
                    self.end_side[i] = side;
                    let start_old = side_of(kind, self.samples[i], Side::Unknown, 0.0) != other_side(side);
                    if start_old {
                        let lo = (self.taus[last_old], self.samples[last_old * ng + i]);
                        self.pause_candidate(kind, i, side, lo, (t_b, self.samples[m * ng + i]));
                    }
                }
            }
        }
        self.screen_hopeful = all_clear;
        let end_row = m * ng;
        self.conclude(set, t_b, end_row, eval)
    }

    /// The end of a search that has found its brackets: the event, or a
    /// pause, or nothing (then the set takes the end values
    /// `self.samples[end_row..]` and the sides at the step's end).
    fn conclude<G: GuardEval>(
        &mut self,
        set: &mut GuardSet,
        t_b: f64,
        end_row: usize,
        eval: &mut G,
    ) -> Result<Search, NonFiniteGuard> {
        let ng = set.len();
        if self.brackets.is_empty() {
            if !self.pauses.is_empty() {
                // The earliest zero a guard crossed into its band.
                let mut pauses = std::mem::take(&mut self.pauses);
                let mut t_pause = f64::INFINITY;
                for b in pauses.iter() {
                    if b.lo.0 < t_pause {
                        let t_z = self.refine(set.kinds[b.guard], b, root::time_tolerance(b.lo.0, b.hi.0), eval)?;
                        t_pause = t_pause.min(t_z);
                    }
                }
                pauses.clear();
                self.pauses = pauses;
                if t_pause < t_b {
                    return Ok(Search::Pause { t: t_pause });
                }
            }
            set.value.copy_from_slice(&self.samples[end_row..end_row + ng]);
            set.side.copy_from_slice(&self.end_side);
            return Ok(Search::None);
        }

        // Refine in order of bracket start; later brackets cannot be earlier
        // than a refined root once they start past it.
        self.brackets
            .sort_by(|a, b| a.lo.0.total_cmp(&b.lo.0).then(a.guard.cmp(&b.guard)));
        let mut earliest = f64::INFINITY;
        // Taken out for the duration so that `refine` can borrow `self`.
        let mut brackets = std::mem::take(&mut self.brackets);
        // Brackets are refined to the resolution at their own time, not at
        // the step's end (a long step from near 0 would otherwise locate
        // its events to the resolution at its far end).
        let within = |earliest: f64| earliest + root::time_tolerance(earliest, earliest);
        for b in brackets.iter_mut() {
            if b.lo.0 > within(earliest) {
                break;
            }
            let t_i = self.refine(set.kinds[b.guard], b, root::time_tolerance(b.lo.0, b.hi.0), eval)?;
            earliest = earliest.min(t_i);
            b.root = Some(t_i);
        }
        let mut t_event = earliest;
        let mut fired = std::mem::take(&mut self.fired);
        fired.clear();
        for b in &brackets {
            if let Some(t_i) = b.root.filter(|&t_i| t_i <= within(earliest)) {
                fired.push(b.guard);
                t_event = t_event.max(t_i);
            }
        }
        self.brackets = brackets;
        fired.sort_unstable();
        Ok(Search::Event {
            t: t_event,
            guards: fired,
        })
    }

    /// Records guard `i` as a pause candidate if it ends the step strictly
    /// past zero (inside its band, since it did not trigger) on its way to
    /// the side where it would fire: `lo` is the last point seen on the old
    /// side of zero, `end` the step's end.
    fn pause_candidate(&mut self, kind: GuardKind, i: usize, side: Side, lo: (f64, f64), end: (f64, f64)) {
        if !matches!(kind, GuardKind::Crossing(_)) || side == Side::Unknown {
            return;
        }
        let target = other_side(side);
        if !triggers(kind, side, target) || side_of(kind, end.1, Side::Unknown, 0.0) != target {
            return;
        }
        self.pauses.push(Bracket {
            guard: i,
            lo,
            hi: end,
            target,
            root: None,
        });
    }

    /// The search of a step on interval enclosures of the guards (the
    /// root's are in `self.boxes`): for each guard, the earliest point
    /// where it leaves its band toward its other side, found by bisecting
    /// the step wherever the enclosure does not exclude that, down to the
    /// event-time resolution; where the change of side is an event, its
    /// zero is bracketed from the last point known on the old side. `None`
    /// when the subdivision exceeds its budget (pathological guards): the
    /// caller then samples.
    fn search_enclosed<G: GuardEval>(
        &mut self,
        set: &mut GuardSet,
        t_a: f64,
        t_b: f64,
        eval: &mut G,
        enclose_root: bool,
    ) -> Result<Option<Search>, NonFiniteGuard> {
        let ng = set.len();
        self.brackets.clear();
        self.pauses.clear();
        self.end_side.clear();
        self.end_side.extend_from_slice(&set.side);
        // The root enclosure, unless the caller has it in `root_boxes` (the
        // pieces of an earlier search leave theirs in `boxes`).
        if enclose_root {
            let mut root_boxes = std::mem::take(&mut self.root_boxes);
            root_boxes.resize(ng, Interval::ENTIRE);
            let available = eval.enclose(t_a, t_b, &mut root_boxes);
            self.root_boxes = root_boxes;
            if !available {
                return Ok(None);
            }
        }
        self.samples.resize(ng, 0.0);
        let mut end = std::mem::take(&mut self.samples);
        eval.eval(t_b, &mut end[..ng]);
        self.stats.guard_evals += 1;
        let bad = end[..ng].iter().position(|g| !g.is_finite());
        self.samples = end;
        if let Some(i) = bad {
            return Err(NonFiniteGuard {
                t: t_b,
                guard: i,
                value: self.samples[i],
            });
        }
        let mut budget = ENCLOSURE_BUDGET;
        for i in 0..ng {
            let kind = set.kinds[i];
            let atol = set.atol[i];
            let mut side = set.side[i];
            let mut from = (t_a, set.value[i]);
            let start_old = side_of(kind, from.1, Side::Unknown, 0.0) != other_side(side);
            let mut last_old = start_old.then_some(from);
            let mut found = None;
            // The root enclosure proves most guards clear of their band on
            // most steps: then only their end values are read.
            if may_leave(kind, side, atol, self.root_boxes[i]) {
                loop {
                    let exit =
                        self.first_exit(i, kind, side, atol, from.0, t_b, &mut last_old, &mut budget, eval, true)?;
                    let Some(exit) = exit else {
                        if budget == 0 {
                            return Ok(None);
                        }
                        break;
                    };
                    let target = other_side(side);
                    if triggers(kind, side, target) {
                        let lo = match last_old {
                            Some((t, g)) if g.is_nan() => (t, self.eval_one(i, t, eval)?),
                            Some(p) => p,
                            None => from,
                        };
                        found = Some(Bracket {
                            guard: i,
                            lo,
                            hi: exit,
                            target,
                            root: None,
                        });
                        break;
                    }
                    // A change of side that is no event (a rising guard
                    // falling back): go on from there on the new side.
                    side = target;
                    from = exit;
                    last_old = Some(exit);
                }
            }
            match found {
                Some(b) => self.brackets.push(b),
                None => {
                    let g_end = self.samples[i];
                    self.end_side[i] = side_of(kind, g_end, side, atol);
                    if start_old && side == set.side[i] {
                        let lo = match last_old {
                            Some((t, g)) if g.is_nan() => (t, self.eval_one(i, t, eval)?),
                            Some(p) => p,
                            None => from,
                        };
                        self.pause_candidate(kind, i, side, lo, (t_b, g_end));
                    }
                }
            }
        }
        self.conclude(set, t_b, 0, eval).map(Some)
    }

    /// Guard `i` alone at `t`.
    fn eval_one<G: GuardEval>(&mut self, i: usize, t: f64, eval: &mut G) -> Result<f64, NonFiniteGuard> {
        eval.eval(t, &mut self.scratch);
        self.stats.guard_evals += 1;
        let g = self.scratch[i];
        if g.is_finite() {
            Ok(g)
        } else {
            Err(NonFiniteGuard { t, guard: i, value: g })
        }
    }

    /// The earliest point in `(t_from, t_to]` where guard `i`, on `side`,
    /// is beyond its band on the other side, with its value; `None` if the
    /// enclosures exclude one (or the budget ran out: `budget` is then 0).
    /// Depth first, earliest piece first: a piece whose enclosure cannot
    /// reach the other side is passed; one that can is halved, down to the
    /// resolution `tol`, where the value at its end decides. `last_old`
    /// follows the latest point known on the old side of zero itself (its
    /// value NaN when known only from an enclosure).
    #[allow(clippy::too_many_arguments)]
    fn first_exit<G: GuardEval>(
        &mut self,
        i: usize,
        kind: GuardKind,
        side: Side,
        atol: f64,
        t_from: f64,
        t_to: f64,
        last_old: &mut Option<(f64, f64)>,
        budget: &mut usize,
        eval: &mut G,
        track_zero: bool,
    ) -> Result<Option<(f64, f64)>, NonFiniteGuard> {
        self.pieces.clear();
        self.pieces.push((t_from, t_to));
        while let Some((lo, hi)) = self.pieces.pop() {
            if *budget == 0 {
                return Ok(None);
            }
            *budget -= 1;
            let mut boxes = std::mem::take(&mut self.boxes);
            let mut slopes = std::mem::take(&mut self.slopes);
            slopes.resize(boxes.len(), Interval::ENTIRE);
            // With slopes, a monotone piece is decided at its ends.
            let with_slopes = eval.enclose_slopes(lo, hi, &mut boxes, &mut slopes);
            let ok = with_slopes || eval.enclose(lo, hi, &mut boxes);
            let b = if ok { boxes[i] } else { Interval::ENTIRE };
            let slope = if with_slopes { slopes[i] } else { Interval::ENTIRE };
            self.boxes = boxes;
            self.slopes = slopes;
            self.stats.guard_enclosures += 1;
            if may_leave(kind, side, atol, b) && (slope.lo > 0.0 || slope.hi < 0.0) {
                // Monotone on the piece: it leaves its band here exactly
                // when its value at the end where it is farthest toward the
                // other side does. That end is `hi` if it moves toward the
                // other side (`lo` was passed already, and is no exit).
                let toward = match side {
                    Side::Low => slope.lo > 0.0,
                    _ => slope.hi < 0.0,
                };
                if !toward {
                    if track_zero {
                        let g = self.eval_one(i, hi, eval)?;
                        if side_of(kind, g, Side::Unknown, 0.0) == side {
                            *last_old = Some((hi, g));
                        }
                    }
                    continue;
                }
                let g = self.eval_one(i, hi, eval)?;
                if beyond(kind, side, atol, g) {
                    // The zero is on this piece if the guard is on the old
                    // side at its start: the bracket's near end, for a
                    // unique zero.
                    if track_zero {
                        let g_lo = self.eval_one(i, lo, eval)?;
                        if side_of(kind, g_lo, Side::Unknown, 0.0) == side || g_lo == 0.0 {
                            *last_old = Some((lo, g_lo));
                        }
                    }
                    return Ok(Some((hi, g)));
                }
                if side_of(kind, g, Side::Unknown, 0.0) == side {
                    *last_old = Some((hi, g));
                }
                continue;
            }
            if !may_leave(kind, side, atol, b) {
                if old_of_zero(kind, side, b) {
                    *last_old = Some((hi, f64::NAN));
                } else if track_zero {
                    // Within the band and maybe past zero: the value at the
                    // piece's end tells whether the guard is still on the
                    // old side of zero there.
                    let g = self.eval_one(i, hi, eval)?;
                    if side_of(kind, g, Side::Unknown, 0.0) == side {
                        *last_old = Some((hi, g));
                    }
                }
                continue;
            }
            let mid = lo + 0.5 * (hi - lo);
            // A piece is a leaf at the resolution of its own time, or at
            // what the interpolant itself resolves (θ to a few ε; near
            // t = 0 the resolution alone would never be reached).
            let leaf = root::time_tolerance(lo, hi).max(4.0 * f64::EPSILON * (t_to - t_from));
            if hi - lo <= leaf || mid <= lo || mid >= hi {
                let g = self.eval_one(i, hi, eval)?;
                if beyond(kind, side, atol, g) {
                    return Ok(Some((hi, g)));
                }
                if side_of(kind, g, Side::Unknown, 0.0) == side {
                    *last_old = Some((hi, g));
                }
                continue;
            }
            self.pieces.push((mid, hi));
            self.pieces.push((lo, mid));
        }
        Ok(None)
    }

    /// The cheap test of a step that most guards pass: from the guard values
    /// at the step's start, at its end and on its end tangents
    /// ([`GuardEval::tangent_controls`]) — to first order the Bézier
    /// control points of the guard's cubic Hermite interpolant, whose curve
    /// lies in their range — every guard stays clear of its boundary by the
    /// same margin [`stays_clear`] asks of the samples. Then nothing can
    /// happen in the step, the set takes the end values, and the dense
    /// output is neither built nor read. Guards with an unknown side, or
    /// non-finite control values (a tangent point need not be a state the
    /// flow reaches), fall back to sampling.
    fn screen<G: GuardEval>(&mut self, set: &mut GuardSet, eval: &mut G) -> Screen {
        let ng = set.len();
        self.controls.resize(3 * ng, 0.0);
        if set.side.contains(&Side::Unknown) || !eval.tangent_controls(&mut self.controls) {
            return Screen::Unavailable;
        }
        self.stats.guard_evals += 3;
        let (b1, rest) = self.controls.split_at(ng);
        let (b2, g1) = rest.split_at(ng);
        let (b1, b2, g1) = (&b1[..ng], &b2[..ng], &g1[..ng]);
        let (g0, side, atol) = (&set.value[..ng], &set.side[..ng], &set.atol[..ng]);
        for i in 0..ng {
            // Non-finite values (or a sum that overflows) go to sampling,
            // which reports a non-finite guard where the flow reaches one.
            if !(g0[i] + b1[i] + b2[i] + g1[i]).is_finite() {
                return Screen::NotClear;
            }
            let (lo, hi) = range4(g0[i], b1[i], b2[i], g1[i]);
            if !clear_of(lo, hi, side[i], atol[i]) {
                return Screen::NotClear;
            }
        }
        set.value.copy_from_slice(g1);
        Screen::Clear
    }

    /// For guard `i` on the interval `[τ_{k−1}, τ_k]` where it stays on
    /// `side`: the vertex of the parabola through three consecutive samples,
    /// if it lies inside the interval, bends toward the boundary and comes
    /// within [`NEAR`] of the samples' variation of it (or across it). The
    /// samples are evenly spaced, so in units `u = (t − τ_a)/Δτ` the parabola
    /// is `p(u) = y0 + d1·u + (d2/2)·u(u − 1)` with first and second
    /// differences `d1`, `d2`; the cheap tests come before any division.
    #[inline]
    fn hidden_excursion(&self, i: usize, ng: usize, k: usize, kind: GuardKind, side: Side, atol: f64) -> Option<f64> {
        let m = self.taus.len() - 1;
        let a = if k >= 2 {
            k - 2
        } else if m >= 2 {
            k - 1
        } else {
            return None;
        };
        let (y0, y1, y2) = (
            self.samples[a * ng + i],
            self.samples[(a + 1) * ng + i],
            self.samples[(a + 2) * ng + i],
        );
        let d1 = y1 - y0;
        let d2 = y2 - 2.0 * y1 + y0;
        // On u ∈ [0, 2], |p(u) − y1| ≤ (|y2 − y0| + |d2|)/2 =: spread/2. A
        // guard farther from its boundary than (1/2 + NEAR)·spread can
        // neither reach it nor come near (the common case, no division).
        let spread = (y2 - y0).abs() + d2.abs();
        let boundary = match (kind, side) {
            (GuardKind::Crossing(_), Side::Low) => atol,
            (GuardKind::Crossing(_), Side::High) => -atol,
            _ => 0.0,
        };
        if (y1 - boundary).abs() > (0.5 + NEAR) * spread {
            return None;
        }
        // Only a parabola bending toward the boundary can cross it.
        let bends_toward = match (kind, side) {
            (_, Side::Low) => d2 < 0.0,
            (GuardKind::Crossing(_), Side::High) => d2 > 0.0,
            _ => false,
        };
        if !bends_toward {
            return None;
        }
        let u_v = 0.5 - d1 / d2;
        // The interval [τ_{k−1}, τ_k] in units of u.
        let (u_lo, u_hi) = if k >= 2 { (1.0, 2.0) } else { (0.0, 1.0) };
        if !(u_v > u_lo && u_v < u_hi) {
            return None;
        }
        let p = y0 + d1 * u_v + 0.5 * d2 * u_v * (u_v - 1.0);
        // How far the vertex stays short of the boundary (≤ 0: across it).
        let short = match side {
            Side::Low => boundary - p,
            _ => p - boundary,
        };
        let dt = self.taus[a + 1] - self.taus[a];
        (short <= NEAR * spread).then_some(self.taus[a] + u_v * dt)
    }

    /// Looks for a pair of crossings of guard `i` inside `[τ_{k−1}, τ_k]`,
    /// where its samples stay on `side` but a local extremum comes near the
    /// boundary, starting at the sample parabola's vertex `t_v`: successive
    /// parabolic interpolation on the extremum (each step one guard
    /// evaluation) until a value crosses — the bracket of the first
    /// crossing is returned — or the extremum is located to [`BUMP_WIDTH`]
    /// of the interval on the old side (no crossing), at most
    /// [`BUMP_EVALUATIONS`] evaluations.
    #[allow(clippy::too_many_arguments)]
    fn search_bump<G>(
        &mut self,
        i: usize,
        kind: GuardKind,
        side: Side,
        atol: f64,
        k: usize,
        t_v: f64,
        eval: &mut G,
    ) -> Result<Option<Bracket>, NonFiniteGuard>
    where
        G: GuardEval,
    {
        let ng = self.scratch.len(); // one slot per guard, sized by `search`
        let start = (self.taus[k - 1], self.samples[(k - 1) * ng + i]);
        let end = (self.taus[k], self.samples[k * ng + i]);
        // Toward the boundary is "up" for Low, "down" for High.
        let up = if side == Side::Low { 1.0 } else { -1.0 };
        let (mut a, mut b) = (start, end);
        let mut v: Option<(f64, f64)> = None;
        let mut t = t_v;
        let width = BUMP_WIDTH * (end.0 - start.0);
        for _ in 0..BUMP_EVALUATIONS {
            eval.eval(t, &mut self.scratch);
            self.stats.guard_evals += 1;
            let g = self.scratch[i];
            if !g.is_finite() {
                return Err(NonFiniteGuard { t, guard: i, value: g });
            }
            let side_t = side_of(kind, g, side, atol);
            if triggers(kind, side, side_t) {
                // The first crossing lies between the last point before t
                // on the old side of zero itself and t.
                let lo = [Some(start), Some(a), v]
                    .into_iter()
                    .flatten()
                    .filter(|p| p.0 < t && side_of(kind, p.1, Side::Unknown, 0.0) == side)
                    .fold(start, |x, p| if p.0 > x.0 { p } else { x });
                return Ok(Some(Bracket {
                    guard: i,
                    lo,
                    hi: (t, g),
                    target: side_t,
                    root: None,
                }));
            }
            // Keep the extremum bracketed: (a, v, b) with v the point nearest
            // the boundary.
            match v {
                None => v = Some((t, g)),
                Some(vv) => {
                    if up * g > up * vv.1 {
                        if t < vv.0 {
                            b = vv;
                        } else {
                            a = vv;
                        }
                        v = Some((t, g));
                    } else if t < vv.0 {
                        a = (t, g);
                    } else {
                        b = (t, g);
                    }
                }
            }
            let vv = v.unwrap_or((t, g));
            // The extremum must lie between a and b for the parabola to
            // point at it.
            if !(up * vv.1 >= up * a.1 && up * vv.1 >= up * b.1) || b.0 - a.0 <= width {
                return Ok(None);
            }
            let (x1, f1, x2, f2, x3, f3) = (a.0, a.1, vv.0, vv.1, b.0, b.1);
            let num = (x2 - x1).powi(2) * (f2 - f3) - (x2 - x3).powi(2) * (f2 - f1);
            let den = (x2 - x1) * (f2 - f3) - (x2 - x3) * (f2 - f1);
            if den == 0.0 {
                return Ok(None);
            }
            let u = x2 - 0.5 * num / den;
            if !(u > a.0 && u < b.0) || (u - x2).abs() <= width {
                return Ok(None);
            }
            t = u;
        }
        Ok(None)
    }

    /// Refines the bracket of `b` with [`root::refine`]; returns the far
    /// end, where the guard is on its target side.
    fn refine<G>(&mut self, kind: GuardKind, b: &Bracket, tol: f64, eval: &mut G) -> Result<f64, NonFiniteGuard>
    where
        G: GuardEval,
    {
        let (i, target) = (b.guard, b.target);
        // A crossing is located at the zero of g itself, from a near end on
        // the old side of zero (the usual case: the band only decides
        // *whether* the guard crossed, and biases no event time).
        let old_of_zero = |g: f64| match target {
            Side::High => g <= 0.0,
            Side::Low => g >= 0.0,
            Side::Unknown => true,
        };
        let mut lo = b.lo;
        if matches!(kind, GuardKind::Crossing(_)) && !old_of_zero(lo.1) {
            // The near end sits just past zero inside the band — typically a
            // guard that started the step on its surface and left it and came
            // back between two samples (a ball that bounces and lands within
            // one sample interval). The excursion starts at the near end, so
            // halving toward it finds a point inside (at most 52 halvings,
            // and only in this rare case).
            let width = b.hi.0 - lo.0;
            for halvings in 1..=52 {
                let t = lo.0 + width * 0.5f64.powi(halvings);
                if t <= lo.0 {
                    break;
                }
                eval.eval(t, &mut self.scratch);
                self.stats.guard_evals += 1;
                let g = self.scratch[i];
                if !g.is_finite() {
                    return Err(NonFiniteGuard { t, guard: i, value: g });
                }
                if side_of(kind, g, Side::Unknown, 0.0) == other_side(target) {
                    lo = (t, g);
                    break;
                }
            }
        }
        if !old_of_zero(lo.1) {
            // The guard crossed zero before this step began and lingered
            // inside its band since: the crossing is as close as the band
            // tells to the near end, where the guard is already past zero
            // (and within the band, so that the next segment starts on the
            // surface).
            return Ok(lo.0);
        }
        let scratch = &mut self.scratch;
        let probe = |t: f64| {
            eval.eval(t, scratch);
            let g = scratch[i];
            if !g.is_finite() {
                return Err(NonFiniteGuard { t, guard: i, value: g });
            }
            Ok(Probe {
                on_target: side_of(kind, g, Side::Unknown, 0.0) == target,
                magnitude: g.abs(),
            })
        };
        let r = root::refine(probe, lo, b.hi, tol, self.max_iterations)?;
        self.stats.guard_evals += r.evaluations;
        self.stats.root_iterations += r.iterations;
        Ok(r.far)
    }
}

/// Whether guard `i`'s samples all lie on `side` farther from its boundary
/// than any parabola through three of them can come near it: then no
/// interval of the step can hold an event or a hidden excursion. (Each
/// parabola stays within `(|y2 − y0| + |d2|)/2 ≤ 1.5·range` of its middle
/// sample.)
#[inline]
fn stays_clear(samples: &[f64], ng: usize, m: usize, i: usize, side: Side, atol: f64) -> bool {
    // The samples are finite (checked when taken): plain comparisons, not
    // the NaN-aware min/max, on the hot path of every step.
    let (mut lo, mut hi) = (samples[i], samples[i]);
    for k in 1..=m {
        let g = samples[k * ng + i];
        if g < lo {
            lo = g;
        }
        if g > hi {
            hi = g;
        }
    }
    clear_of(lo, hi, side, atol)
}

/// The least and greatest of four finite values, by plain comparisons.
#[inline]
fn range4(a: f64, b: f64, c: f64, d: f64) -> (f64, f64) {
    let (l1, h1) = if a < b { (a, b) } else { (b, a) };
    let (l2, h2) = if c < d { (c, d) } else { (d, c) };
    (if l1 < l2 { l1 } else { l2 }, if h1 > h2 { h1 } else { h2 })
}

/// Whether values ranging over `[lo, hi]` on `side` stay farther from the
/// boundary than a parabola through three of them can reach: within
/// `(1/2 + NEAR)·spread` of its middle value, with spread `≤ 3·(hi − lo)`.
#[inline]
fn clear_of(lo: f64, hi: f64, side: Side, atol: f64) -> bool {
    let reach = (1.5 + 3.0 * NEAR) * (hi - lo);
    match side {
        Side::Low => hi + reach < -atol,
        Side::High => lo - reach > atol,
        Side::Unknown => false,
    }
}

/// Whether a guard on `side` may be beyond its band on the other side
/// somewhere in the enclosure `b` (for a jump set, the band is empty and
/// its set closed).
#[inline]
fn may_leave(kind: GuardKind, side: Side, atol: f64, b: Interval) -> bool {
    match (kind, side) {
        (GuardKind::Crossing(_), Side::Low) => b.hi > atol,
        (GuardKind::Crossing(_), Side::High) => b.lo < -atol,
        (GuardKind::JumpSet, Side::Low) => b.hi >= 0.0,
        (GuardKind::JumpSet, Side::High) => b.lo < 0.0,
        (_, Side::Unknown) => true,
    }
}

/// Whether the value `g` of a guard on `side` is beyond its band on the
/// other side.
#[inline]
fn beyond(kind: GuardKind, side: Side, atol: f64, g: f64) -> bool {
    may_leave(kind, side, atol, Interval::point(g))
}

/// Whether a whole enclosure `b` lies on the old side of zero itself.
#[inline]
fn old_of_zero(kind: GuardKind, side: Side, b: Interval) -> bool {
    match (kind, side) {
        (_, Side::Low) => b.hi < 0.0,
        (GuardKind::Crossing(_), Side::High) => b.lo > 0.0,
        (GuardKind::JumpSet, Side::High) => b.lo >= 0.0,
        (_, Side::Unknown) => false,
    }
}

/// Most enclosures one step's interval search may compute before it gives
/// up and samples instead (a guard whose enclosure stays wide, such as one
/// that overflows): about forty guards each located to the resolution.
const ENCLOSURE_BUDGET: usize = 4096;

/// The band, in units of a guard's own, outside which a crossing guard at
/// rest on its surface (side unknown) takes a side: 50·atol of overshoot
/// were measured on a state at rest under `x' = max(0, t − 1)·(t − 3)`.
pub const REST_BAND: f64 = 100.0;

/// A local extremum of a guard between samples is searched for when the
/// sample parabola's vertex comes within this fraction of the samples'
/// variation (`|y2 − y0| + |d2|`) of the boundary.
pub const NEAR: f64 = 0.25;

/// The bump search stops once the extremum is bracketed to this fraction of
/// the sample interval.
const BUMP_WIDTH: f64 = 1e-6;

/// At most this many guard evaluations per bump search.
const BUMP_EVALUATIONS: usize = 12;

/// What the tangent screen found.
enum Screen {
    /// Every guard stays clear: the step holds no event.
    Clear,
    /// Some guard may come near its boundary; the end row of the controls
    /// holds the guards at the step's end.
    NotClear,
    /// No tangents (or a guard with an unknown side): nothing evaluated.
    Unavailable,
}

/// A guard's earliest interval of change: `(t, g)` at both ends, the old
/// side at `lo`, `target` at `hi`.
#[derive(Debug, Clone, Copy)]
struct Bracket {
    guard: usize,
    lo: (f64, f64),
    hi: (f64, f64),
    target: Side,
    /// The refined far end, once refined.
    root: Option<f64>,
}
