//! Runs the bare stepper on the 39-state ring many times, for profilers:
//! `cargo run --release --example profile_stepper`.
use hybridsim::problems::{Ode, SmoothRing};
use hybridsim::stepper::Dopri5;
use hybridsim::{StepControl, Tolerance};

fn main() {
    let c = StepControl {
        rtol: Tolerance::Scalar(1e-9),
        atol: Tolerance::Scalar(1e-9),
        ..StepControl::default()
    };
    let y0 = SmoothRing::y0();
    let mut total = 0.0;
    for _ in 0..20_000 {
        let mut s = Dopri5::new(SmoothRing::DIM, &c, 10.0).expect("valid options");
        let mut rhs = |t: f64, y: &[f64], dy: &mut [f64]| SmoothRing.rhs(t, y, dy);
        s.restart(&mut rhs, 0.0, &y0).expect("finite start");
        while s.t() < 10.0 {
            s.step(&mut rhs, 10.0).expect("smooth problem");
        }
        total += s.y()[0];
    }
    println!("{total}");
}
