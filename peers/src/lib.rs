//! The shipped stiff models (`models/stiff-*.json`) written for diffsol —
//! the same equations, guards, resets and timers — and a hybrid driver on
//! diffsol's stepping API (`step()` with `RootFound`, `state_mut_back`, the
//! state changed in place at a jump, `set_stop_time` for time events), so
//! that `benches/diffsol.rs` compares diffsol's BDF and ESDIRK34 with
//! hybridsim's methods on the same problems and tolerances.

use diffsol::{NalgebraLU, NalgebraMat, OdeBuilder, OdeEquations, OdeSolverMethod, OdeSolverStopReason, Vector};
use std::cell::Cell;

/// One hybrid model for the diffsol driver. Guards are numbered across all
/// modes; a guard that does not belong to the current mode returns 1.
pub trait Hybrid: Sync {
    /// State dimension.
    fn dim(&self) -> usize;
    /// Number of guards over all modes.
    fn guards(&self) -> usize;
    /// Initial state and mode.
    fn start(&self) -> (Vec<f64>, usize);
    /// `t_end`, rtol, atol (the scenario file's).
    fn span(&self) -> (f64, f64, f64);
    /// The flow of mode `m`.
    fn flow(&self, m: usize, t: f64, x: &[f64], dy: &mut [f64]);
    /// `y = J·v` for the flow of mode `m`.
    fn jac_v(&self, m: usize, t: f64, x: &[f64], v: &[f64], y: &mut [f64]);
    /// Guard values in mode `m`.
    fn eval_guards(&self, m: usize, t: f64, x: &[f64], g: &mut [f64]);
    /// The direction in which guard `i` fires: 1 rising, −1 falling.
    fn direction(&self, i: usize) -> f64;
    /// The jump of guard `i` from mode `m`: the new mode, resetting `x`.
    fn jump(&self, m: usize, i: usize, x: &mut [f64]) -> usize;
    /// The next time event of mode `m` entered at `entered` after `ticks`
    /// periods, and its jump (which may reset `x`): the new mode and
    /// whether it is a self-loop that keeps counting periods.
    fn timer(&self, m: usize, entered: f64, ticks: u64) -> Option<f64>;
    /// Applies the time event of mode `m`.
    fn tick(&self, m: usize, x: &mut [f64]) -> (usize, bool);
}

/// What one diffsol run did.
#[derive(Debug, Clone, Default)]
pub struct Run {
    /// Event times, in order.
    pub events: Vec<f64>,
    /// Right-hand-side evaluations (counted around the flow).
    pub rhs_evals: u64,
    /// Steps.
    pub steps: usize,
    /// Jacobian/LU setups.
    pub setups: usize,
}

/// Which diffsol method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    /// Variable-order BDF (diffsol's CVODE-like method).
    Bdf,
    /// ESDIRK34.
    Esdirk34,
}

type M = NalgebraMat<f64>;
type LS = NalgebraLU<f64>;

/// Runs `model` with diffsol's `peer`.
pub fn run<H: Hybrid>(model: &H, peer: Peer) -> Result<Run, diffsol::DiffsolError> {
    let (y0, m0) = model.start();
    let (t_end, rtol, atol) = model.span();
    let n = model.dim();
    let mode = Cell::new(m0);
    let evals = Cell::new(0u64);
    let problem = OdeBuilder::<M>::new()
        .rtol(rtol)
        .atol(vec![atol; n])
        .rhs_implicit(
            |x, _p, t, y| {
                evals.set(evals.get() + 1);
                model.flow(mode.get(), t, x, y)
            },
            |x, _p, t, v, y| model.jac_v(mode.get(), t, x, v, y),
        )
        .init(|_p, _t, y| y.copy_from_slice(&y0), n)
        .root(|x, _p, t, g| model.eval_guards(mode.get(), t, x, g), model.guards())
        .build()?;
    let mut out = Run::default();
    // diffsol stops after 5000 steps by default; hybridsim's limit is 10⁶.
    match peer {
        Peer::Bdf => {
            let mut solver = problem.bdf::<LS>()?;
            solver.config_mut().maximum_number_timesteps = 1_000_000;
            drive(model, &mut solver, &mode, t_end, &mut out)?
        }
        Peer::Esdirk34 => {
            let mut solver = problem.esdirk34::<LS>()?;
            solver.config_mut().maximum_number_timesteps = 1_000_000;
            drive(model, &mut solver, &mode, t_end, &mut out)?
        }
    }
    out.rhs_evals = evals.get();
    Ok(out)
}

fn drive<'a, H, Eqn, S>(
    model: &H,
    solver: &mut S,
    mode: &Cell<usize>,
    t_end: f64,
    out: &mut Run,
) -> Result<(), diffsol::DiffsolError>
where
    H: Hybrid,
    Eqn: OdeEquations<T = f64> + 'a,
    S: OdeSolverMethod<'a, Eqn>,
{
    let n = model.dim();
    let mut entered = 0.0;
    let mut ticks = 0u64;
    let mut g = vec![0.0; model.guards()];
    let mut x = vec![0.0; n];
    let mut f = vec![0.0; n];
    let stop_of = |m: usize, entered: f64, ticks: u64| model.timer(m, entered, ticks).map_or(t_end, |t| t.min(t_end));
    let mut t_stop = stop_of(mode.get(), entered, ticks);
    solver.set_stop_time(t_stop)?;
    loop {
        match solver.step()? {
            OdeSolverStopReason::InternalTimestep => {}
            OdeSolverStopReason::RootFound(t, i) => {
                // diffsol reports any change of sign; the direction is the
                // guard's sign at the end of the step. The wrong one: go on.
                read(solver.state().y, &mut x);
                let t_now = solver.state().t;
                model.eval_guards(mode.get(), t_now, &x, &mut g);
                if g[i] * model.direction(i) <= 0.0 {
                    continue;
                }
                solver.state_mut_back(t)?;
                read(solver.state().y, &mut x);
                let to = model.jump(mode.get(), i, &mut x);
                out.events.push(t);
                mode.set(to);
                entered = t;
                ticks = 0;
                restart(model, solver, to, t, &x, &mut f);
                t_stop = stop_of(to, entered, ticks);
                solver.set_stop_time(t_stop)?;
            }
            OdeSolverStopReason::TstopReached => {
                let t = solver.state().t;
                if t >= t_end {
                    break;
                }
                read(solver.state().y, &mut x);
                let (to, self_loop) = model.tick(mode.get(), &mut x);
                out.events.push(t);
                if self_loop {
                    ticks += 1;
                } else {
                    entered = t;
                    ticks = 0;
                }
                mode.set(to);
                restart(model, solver, to, t, &x, &mut f);
                t_stop = stop_of(to, entered, ticks);
                solver.set_stop_time(t_stop)?;
            }
        }
    }
    let st = solver.get_statistics();
    out.steps = st.number_of_steps;
    out.setups = st.number_of_linear_solver_setups;
    Ok(())
}

/// Writes `(t, x)` and `f(t, x)` in mode `m` into the solver's state
/// (diffsol then restarts at first order with a fresh root finder).
fn restart<'a, H, Eqn, S>(model: &H, solver: &mut S, m: usize, t: f64, x: &[f64], f: &mut [f64])
where
    H: Hybrid,
    Eqn: OdeEquations<T = f64> + 'a,
    S: OdeSolverMethod<'a, Eqn>,
{
    model.flow(m, t, x, f);
    let state = solver.state_mut();
    for (i, (&xi, &fi)) in x.iter().zip(f.iter()).enumerate() {
        state.y.set_index(i, xi);
        state.dy.set_index(i, fi);
    }
    *state.t = t;
}

fn read<V: Vector<T = f64>>(v: &V, out: &mut [f64]) {
    for (i, o) in out.iter_mut().enumerate() {
        *o = v.get_index(i);
    }
}

pub mod models;
