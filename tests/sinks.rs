//! Where samples go: the sinks against the in-memory trajectory, `t_eval`
//! and the kept interpolants against closed forms, events without states,
//! and a streamed run of 10⁷ samples in bounded memory.

use crate::common;

use common::options;
use hybridsim::model::{ModelError, Transition};
use hybridsim::options::{EventStates, Method};
use hybridsim::sink::{Components, Discard, Every, Sink, Tee};
use hybridsim::trace::SampleKind;
use hybridsim::{simulate, Problem, SimOptions, Simulation, Trajectory};
use hybridsim_io::csv::{write_trajectory, CsvSink};
use hybridsim_io::report::mode_label;
use hybridsim_models::bouncing_ball::BallMode;
use hybridsim_models::BouncingBall;

const BALL: BouncingBall = BouncingBall {
    gravity: 9.81,
    restitution: 0.5,
};

/// `o` with nothing kept in the trace: every sample goes to the sink.
fn streamed(o: &SimOptions) -> SimOptions {
    let mut o = o.clone();
    o.output.in_memory = false;
    o
}

fn ball_options() -> SimOptions {
    let mut o = options(1e-10, 1e-12);
    o.output.refine = 3;
    o
}

/// Impact `k` (from 0) of the ball dropped from `h0` at rest.
fn impact(h0: f64, k: usize) -> f64 {
    let (g, e) = (BALL.gravity, BALL.restitution);
    let t1 = (2.0 * h0 / g).sqrt();
    t1 + 2.0 * e * t1 * (1.0 - e.powi(k as i32)) / (1.0 - e)
}

#[test]
fn a_streamed_csv_is_the_csv_of_the_kept_trajectory() {
    let opts = ball_options();
    let kept = simulate(&BALL, Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 3.0), &opts).unwrap();
    let names = vec!["h".to_string(), "v".to_string()];
    let mut expected = Vec::new();
    write_trajectory(&mut expected, &kept.trajectory, &names, |j| {
        mode_label(&serde_json::to_value(kept.mode_at(&BallMode::Flight, j)).unwrap())
    })
    .unwrap();
    let mut sink = CsvSink::new(Vec::new(), &names, 2).unwrap();
    let streamed = Simulation::new(
        &BALL,
        Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 3.0),
        &streamed(&opts),
    )
    .map(|s| s.with_sink(&mut sink).finish())
    .unwrap();
    assert!(streamed.trajectory.is_empty());
    assert_eq!(sink.rows(), kept.trajectory.len() as u64);
    assert_eq!(
        String::from_utf8(sink.into_inner()).unwrap(),
        String::from_utf8(expected).unwrap()
    );
    // The run itself is the same.
    assert_eq!(streamed.events.len(), kept.events.len());
    assert_eq!(streamed.t_final, kept.t_final);
}

#[test]
fn decimating_components_and_discarding_sinks_pass_on_what_they_say() {
    let opts = ball_options();
    let kept = simulate(&BALL, Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 3.0), &opts).unwrap();
    let tr = &kept.trajectory;
    let steps = (0..tr.len())
        .filter(|&k| matches!(tr.kind[k], SampleKind::Step | SampleKind::Refine))
        .count();
    let others = tr.len() - steps;

    let mut discard = Discard::default();
    Simulation::new(
        &BALL,
        Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 3.0),
        &streamed(&opts),
    )
    .map(|s| s.with_sink(&mut discard).finish())
    .unwrap();
    assert_eq!(discard.samples, tr.len() as u64);

    let mut every = Every::new(4, Trajectory::new(2));
    Simulation::new(
        &BALL,
        Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 3.0),
        &streamed(&opts),
    )
    .map(|s| s.with_sink(&mut every).finish())
    .unwrap();
    assert_eq!(every.inner.len(), steps / 4 + others);
    // Every jump's two limits are kept.
    let limits = |t: &Trajectory| {
        (0..t.len())
            .filter(|&k| matches!(t.kind[k], SampleKind::PreJump | SampleKind::PostJump))
            .map(|k| (t.t[k], t.j[k], t.y_at(k).to_vec()))
            .collect::<Vec<_>>()
    };
    assert_eq!(limits(&every.inner), limits(tr));

    let mut both = Tee(
        Components::new(vec![1], 2, Trajectory::new(1)).unwrap(),
        Trajectory::new(2),
    );
    Simulation::new(
        &BALL,
        Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 3.0),
        &streamed(&opts),
    )
    .map(|s| s.with_sink(&mut both).finish())
    .unwrap();
    let (velocity, all) = (&both.0.inner, &both.1);
    assert_eq!(all.y, tr.y);
    assert_eq!(velocity.len(), tr.len());
    for k in 0..tr.len() {
        assert_eq!(velocity.y_at(k), &tr.y_at(k)[1..]);
    }
    assert_eq!(<Tee<_, _> as Sink<BallMode>>::held(&both), 2 * tr.len() as u64);
}

#[test]
fn t_eval_samples_the_dense_output_at_exactly_those_times() {
    // Free fall between impacts: h = h0 − g t²/2 until the first impact.
    let mut opts = options(1e-10, 1e-12);
    opts.output.steps = false;
    let t1 = impact(10.0, 0);
    opts.output.t_eval = vec![0.0, 0.1, 0.5, 1.0, t1 * 0.99];
    for method in [Method::Dopri5, Method::Dop853] {
        opts.step.method = method;
        let trace = simulate(
            &BALL,
            Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], t1 * 0.995),
            &opts,
        )
        .unwrap();
        let tr = &trace.trajectory;
        let grid: Vec<usize> = (0..tr.len()).filter(|&k| tr.kind[k] == SampleKind::Grid).collect();
        let times: Vec<f64> = grid.iter().map(|&k| tr.t[k]).collect();
        assert_eq!(times, opts.output.t_eval, "{method:?}");
        for &k in &grid {
            let t = tr.t[k];
            let (h, v) = (10.0 - 0.5 * BALL.gravity * t * t, -BALL.gravity * t);
            assert!(
                (tr.y_at(k)[0] - h).abs() < 1e-8 && (tr.y_at(k)[1] - v).abs() < 1e-8,
                "{method:?} at {t}"
            );
        }
    }
}

#[test]
fn t_eval_outside_the_run_or_out_of_order_is_an_error() {
    for bad in [vec![0.5, 0.2], vec![-1.0], vec![4.0], vec![f64::NAN]] {
        let mut opts = options(1e-8, 1e-10);
        opts.output.t_eval = bad.clone();
        let r = simulate(&BALL, Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 3.0), &opts);
        assert!(r.is_err(), "{bad:?} was accepted");
    }
}

#[test]
fn kept_interpolants_answer_y_at_any_time_and_both_limits_at_a_jump() {
    let (h0, e, g) = (10.0, BALL.restitution, BALL.gravity);
    for method in [Method::Dopri5, Method::Dop853] {
        let mut opts = options(1e-10, 1e-12);
        opts.step.method = method;
        opts.output.dense = true;
        let trace = simulate(&BALL, Problem::new(BallMode::Flight, 0.0, &[h0, 0.0], 3.0), &opts).unwrap();
        assert!(trace.events.len() >= 2);
        let (ta, tb) = (impact(h0, 0), impact(h0, 1));
        // On the flight after the first impact: a parabola with v(ta⁺) = e·g·ta.
        let v_up = e * g * ta;
        for k in 1..50 {
            let t = ta + (tb - ta) * k as f64 / 50.0;
            let y = trace.at(t).unwrap();
            let s = t - ta;
            assert!((y[0] - (v_up * s - 0.5 * g * s * s)).abs() < 1e-8, "{method:?}: h({t})");
            assert!((y[1] - (v_up - g * s)).abs() < 1e-8, "{method:?}: v({t})");
        }
        // At the impact instant: left limit falling, right limit rising.
        let t = trace.events.get(0).unwrap().t;
        let (left, right) = (trace.at_left(t).unwrap(), trace.at(t).unwrap());
        assert!((left[1] + g * ta).abs() < 1e-7, "{method:?}: v(t⁻) = {}", left[1]);
        assert!((right[1] - v_up).abs() < 1e-7, "{method:?}: v(t⁺) = {}", right[1]);
        assert_eq!(trace.at_hybrid(t, 0).unwrap(), left);
        assert_eq!(trace.at_hybrid(t, 1).unwrap(), right);
        assert!(trace.at(-1.0).is_none() && trace.at(3.5).is_none());
    }
    // Without output.dense nothing is kept.
    let trace = simulate(
        &BALL,
        Problem::new(BallMode::Flight, 0.0, &[h0, 0.0], 1.0),
        &options(1e-8, 1e-10),
    )
    .unwrap();
    assert!(trace.dense.is_empty() && trace.at(0.5).is_none());
}

#[test]
fn events_without_states_keep_times_and_modes() {
    let mut opts = ball_options();
    let all = simulate(&BALL, Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 3.0), &opts).unwrap();
    opts.output.event_states = EventStates::None;
    let none = simulate(&BALL, Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 3.0), &opts).unwrap();
    assert_eq!(all.events.len(), none.events.len());
    for (a, b) in all.events.iter().zip(&none.events) {
        assert_eq!((a.t, a.j), (b.t, b.j));
        assert!(!a.y_minus.is_empty() && b.y_minus.is_empty() && b.y_plus.is_empty());
    }
}

/// A child of [`a_streamed_run_of_ten_million_samples_runs_in_bounded_memory`]:
/// streams 10⁷ samples of `y' = −y` (a sample every 1e-6 on the grid) into
/// a CSV writer that discards its bytes.
#[test]
#[ignore = "run by the memory test in a child process"]
fn child_streams_ten_million_samples() {
    struct Decay;
    impl hybridsim::HybridModel for Decay {
        type Mode = u8;
        fn dim(&self) -> usize {
            1
        }
        fn flow(&self, _: &u8, _: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = -y[0];
        }
        fn eval_guards(&self, _: &u8, _: f64, _: &[f64], _: &mut [f64]) {}
        fn jump(&self, m: &u8, _: hybridsim::Cause<'_>, _: f64, _: &mut [f64]) -> Result<Transition<u8>, ModelError> {
            Ok(Transition::to(*m))
        }
    }
    let mut opts = options(1e-8, 1e-10);
    opts.output.steps = false;
    opts.output.dt = Some(1e-6);
    let mut sink = CsvSink::new(std::io::BufWriter::new(std::io::sink()), &["y".into()], 1).unwrap();
    let trace = Simulation::new(&Decay, Problem::new(0, 0.0, &[1.0], 10.0), &streamed(&opts))
        .map(|s| s.with_sink(&mut sink).finish())
        .unwrap();
    assert!(trace.outcome.status() == "completed", "{:?}", trace.outcome);
    assert!(sink.rows() >= 10_000_000, "{} rows", sink.rows());
}

#[test]
#[cfg(target_os = "linux")]
fn a_streamed_run_of_ten_million_samples_runs_in_bounded_memory() {
    use std::os::unix::process::CommandExt;
    // Kept in memory the samples alone would take 10⁷ × 33 bytes (and twice
    // that while the vectors grow); the child's whole address space is
    // capped at 160 MB.
    let mut cmd = std::process::Command::new(std::env::current_exe().unwrap());
    cmd.args([
        "--exact",
        "sinks::child_streams_ten_million_samples",
        "--ignored",
        "--test-threads=1",
    ]);
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let limit = libc::rlimit {
                rlim_cur: 160 << 20,
                rlim_max: 160 << 20,
            };
            libc::setrlimit(libc::RLIMIT_AS, &limit);
            Ok(())
        });
    }
    let out = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("1 passed"), "{stdout}");
}

#[test]
fn a_component_the_state_does_not_have_is_refused_where_it_is_named() {
    // A sink of component 2 of a 2-component state: refused when built.
    let e = Components::new(vec![0, 2], 2, Trajectory::new(2)).unwrap_err();
    assert_eq!((e.index, e.dim), (2, 2));
    // Event states of a component the state does not have: refused before
    // the run, not left out of every event.
    let mut opts = options(1e-10, 1e-12);
    opts.output.event_states = EventStates::Components(vec![1, 5]);
    let err = hybridsim::simulate(&BALL, Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 3.0), &opts).unwrap_err();
    assert!(err.to_string().contains("event_states"), "{err}");
}

/// A mode whose serialization fails, as a model's own `Serialize` can.
#[derive(Debug, Clone, PartialEq)]
struct Unwritable;

impl serde::Serialize for Unwritable {
    fn serialize<S: serde::Serializer>(&self, _: S) -> Result<S::Ok, S::Error> {
        Err(serde::ser::Error::custom("this mode has no JSON form"))
    }
}

struct Still;

impl hybridsim::HybridModel for Still {
    type Mode = Unwritable;
    fn dim(&self) -> usize {
        1
    }
    fn flow(&self, _: &Unwritable, _: f64, _: &[f64], dy: &mut [f64]) {
        dy[0] = 1.0;
    }
    fn eval_guards(&self, _: &Unwritable, _: f64, _: &[f64], _: &mut [f64]) {}
    fn jump(
        &self,
        m: &Unwritable,
        _: hybridsim::model::Cause<'_>,
        _: f64,
        _: &mut [f64],
    ) -> Result<Transition<Unwritable>, ModelError> {
        Ok(Transition::to(m.clone()))
    }
}

#[derive(Debug)]
struct StillSetup;

impl hybridsim_io::registry::Setup for StillSetup {
    type Model = Still;
    fn model(&self) -> &Still {
        &Still
    }
    fn problem(&self, t0: f64, t_end: f64) -> Problem<Unwritable> {
        Problem::new(Unwritable, t0, &[0.0], t_end)
    }
    fn state_names(&self) -> Vec<String> {
        vec!["y".into()]
    }
}

#[test]
fn a_mode_that_cannot_be_serialized_is_an_error_not_a_null() {
    use hybridsim_io::registry::{LoadedModel, RunRequest};
    let opts = options(1e-8, 1e-10);
    let request = RunRequest {
        t0: 0.0,
        t_end: 1.0,
        options: &opts,
        charts: false,
    };
    let trace = StillSetup.run(&request, &mut Discard::default()).unwrap().trace;
    let message = match &trace.outcome {
        hybridsim::trace::Outcome::Error { .. } => trace.outcome.to_string(),
        other => panic!("expected an error, found {other:?}"),
    };
    assert!(message.contains("this mode has no JSON form"), "{message}");
}

/// A sink that keeps what `Sink::event` streams to it.
#[derive(Default)]
struct EventTimes {
    seen: Vec<(f64, u64, Vec<String>, f64)>,
}

impl Sink<BallMode> for EventTimes {
    fn sample(&mut self, _: f64, _: u64, _: SampleKind, _: &[f64]) -> std::io::Result<()> {
        Ok(())
    }
    fn event(&mut self, e: &hybridsim::Event<'_, BallMode>) -> std::io::Result<()> {
        self.seen.push((e.t, e.j, e.guards.to_vec(), e.y_plus[1]));
        Ok(())
    }
}

#[test]
fn events_stream_to_the_sink_as_the_log_records_them() {
    let h0 = 10.0;
    let t_end = 0.5 * (impact(h0, 5) + impact(h0, 6));
    let mut sink = EventTimes::default();
    let o = streamed(&ball_options());
    let trace = Simulation::new(&BALL, Problem::new(BallMode::Flight, 0.0, &[h0, 0.0], t_end), &o)
        .unwrap()
        .with_sink(&mut sink)
        .finish();
    assert_eq!(trace.events.len(), 6);
    let logged: Vec<_> = trace
        .events
        .iter()
        .map(|e| (e.t, e.j, e.guards.to_vec(), e.y_plus[1]))
        .collect();
    assert_eq!(sink.seen, logged);
    for (k, (t, j, guards, v_plus)) in sink.seen.iter().enumerate() {
        assert!((t - impact(h0, k)).abs() < 1e-9, "impact {k} at {t}");
        assert_eq!(*j, k as u64);
        assert_eq!(guards, &["impact".to_string()]);
        assert!(*v_plus > 0.0, "the ball leaves the floor upward");
    }
}
