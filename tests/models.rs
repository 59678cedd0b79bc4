//! The built-in models against their closed forms.

use crate::common;

use common::{options, ROOM};
use hybridsim::{simulate, Outcome, Problem, Stop};
use hybridsim_models::bouncing_ball::BallMode;
use hybridsim_models::{BouncingBall, Heater};

const BALL: BouncingBall = BouncingBall {
    gravity: 9.81,
    restitution: 0.8,
};

#[test]
fn bouncing_ball_first_20_impacts_match_the_closed_form() {
    let trace = simulate(
        &BALL,
        Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 20.0),
        &options(1e-10, 1e-12),
    )
    .unwrap();
    let want = BALL.impact_times(10.0, 0.0, 20);
    assert!(trace.events.len() >= 20, "only {} impacts", trace.events.len());
    for (k, (e, w)) in trace.events.iter().zip(&want).enumerate() {
        assert!((e.t - w).abs() < 1e-9, "impact {k}: {} vs {w}", e.t);
    }
}

#[test]
fn bouncing_ball_stops_with_zeno_near_the_closed_form_accumulation_time() {
    let trace = simulate(
        &BALL,
        Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 20.0),
        &options(1e-10, 1e-12),
    )
    .unwrap();
    let t1 = (2.0 * 10.0 / 9.81_f64).sqrt();
    let e = BALL.restitution;
    let closed = t1 * (1.0 + e) / (1.0 - e);
    assert!((closed - BALL.accumulation_time(10.0, 0.0)).abs() < 1e-12);
    match trace.outcome {
        Outcome::Stop(Stop::Zeno { t_accumulation, t, .. }) => {
            assert!(
                (t_accumulation - closed).abs() < 1e-3,
                "estimated {t_accumulation}, closed form {closed}"
            );
            assert!(t < closed);
        }
        other => panic!("expected Zeno, got {other:?}"),
    }
}

#[test]
fn bouncing_ball_thrown_upward_matches_the_closed_form() {
    let ball = BouncingBall {
        gravity: 3.7,
        restitution: 0.6,
    };
    let trace = simulate(
        &ball,
        Problem::new(BallMode::Flight, 0.0, &[2.0, 4.0], 8.0),
        &options(1e-10, 1e-12),
    )
    .unwrap();
    let want = ball.impact_times(2.0, 4.0, 15);
    for (k, w) in want.iter().enumerate() {
        assert!(
            (trace.events.get(k).unwrap().t - w).abs() < 1e-9,
            "impact {k}: {} vs {w}",
            trace.events.get(k).unwrap().t
        );
    }
}

#[test]
fn bouncing_ball_rebounds_with_the_restitution() {
    let trace = simulate(
        &BALL,
        Problem::new(BallMode::Flight, 0.0, &[10.0, 0.0], 5.0),
        &options(1e-10, 1e-12),
    )
    .unwrap();
    // Every impact before t = 5 (closed form), so that the loop below
    // checks something.
    let impacts = BALL.impact_times(10.0, 0.0, 10).iter().filter(|&&t| t < 5.0).count();
    assert!(impacts >= 2);
    assert_eq!(trace.events.len(), impacts);
    for e in &trace.events {
        assert!(e.y_minus[1] < 0.0);
        assert_eq!(e.y_plus[1], -0.8 * e.y_minus[1]);
        assert_eq!(e.y_plus[0], e.y_minus[0]);
    }
}

#[test]
fn thermostat_switching_times_match_the_closed_form() {
    let trace = simulate(
        &ROOM,
        Problem::new(Heater::On, 0.0, &[20.0], 20.0),
        &options(1e-10, 1e-12),
    )
    .unwrap();
    let want: Vec<f64> = ROOM
        .switching_times(20.0, Heater::On, 100)
        .into_iter()
        .take_while(|&t| t < 20.0)
        .collect();
    assert_eq!(trace.events.len(), want.len());
    for (k, (e, w)) in trace.events.iter().zip(&want).enumerate() {
        assert!((e.t - w).abs() < 1e-9, "switch {k}: {} vs {w}", e.t);
    }
}

#[test]
fn thermostat_alternates_modes_and_switches_at_the_thresholds() {
    let trace = simulate(
        &ROOM,
        Problem::new(Heater::Off, 0.0, &[19.0], 15.0),
        &options(1e-10, 1e-12),
    )
    .unwrap();
    let mut mode = Heater::Off;
    for e in &trace.events {
        assert_eq!(*e.from, mode);
        let threshold = if mode == Heater::On { ROOM.high } else { ROOM.low };
        assert!(
            (e.y_minus[0] - threshold).abs() < 1e-9,
            "switched at T = {}",
            e.y_minus[0]
        );
        mode = *e.to;
    }
    assert!(matches!(trace.outcome, Outcome::Stop(Stop::Completed { .. })));
}
