//! The supervisor's figures: the plant's state with the switching instants,
//! σ as a step plot, every performance signal on a log scale, and the path
//! of the robot in the plane with its heading.

use super::{GridSupervisor, SupervisorMode};
use crate::figures::{steps, Chart, Series, PALETTE};
use crate::trace::Trace;
use plotters::style::RGBColor;

/// The four figures, by file stem.
pub fn charts(
    model: &GridSupervisor,
    mode0: &SupervisorMode,
    trace: &Trace<SupervisorMode>,
    t0: f64,
) -> Vec<(String, Chart)> {
    let tr = &trace.trajectory;
    let t_end = trace.t_final;
    let switches: Vec<f64> = trace
        .events
        .iter()
        .filter(|e| e.label.as_deref() == Some("switch"))
        .map(|e| e.t)
        .collect();
    let law = match model.law {
        super::control::Regulation::Exact => "exact regulation".to_string(),
        super::control::Regulation::Practical { r_star } => format!("practical regulation, r* = {r_star}"),
    };
    let column = |i: usize| -> Vec<(f64, f64)> { (0..tr.len()).map(|k| (tr.t[k], tr.y_at(k)[i])).collect() };

    let states = Chart {
        title: format!("Plant state ({law}; p* = ({}, {}))", model.p_true[0], model.p_true[1]),
        x_label: "t".into(),
        y_label: "state".into(),
        series: ["x1", "x2", "θ"]
            .iter()
            .enumerate()
            .map(|(i, n)| Series {
                name: n.to_string(),
                points: column(i),
                color: PALETTE[i],
                width: 2,
            })
            .collect(),
        markers: switches.clone(),
        marker_name: format!("switch of σ ({})", switches.len()),
        ..Chart::default()
    };

    // σ after each event, from the initial selection on.
    let mut times = vec![t0];
    let mut p1 = vec![mode0.sigma[0]];
    let mut p2 = vec![mode0.sigma[1]];
    let mut s = vec![mode0.s as f64];
    for e in &trace.events {
        times.push(e.t);
        p1.push(e.to.sigma[0]);
        p2.push(e.to.sigma[1]);
        s.push(e.to.s as f64);
    }
    let sigma = Chart {
        title: "Selected candidate σ = (σ1, σ2) and the regulation flag s".into(),
        x_label: "t".into(),
        y_label: "value".into(),
        series: vec![
            Series {
                name: "s (1: regulate, 0: escape)".into(),
                points: steps(&times, &s, t_end),
                color: PALETTE[7],
                width: 5,
            },
            Series {
                name: "σ1 (p1 of σ)".into(),
                points: steps(&times, &p1, t_end),
                color: PALETTE[0],
                width: 2,
            },
            Series {
                name: "σ2 (p2 of σ)".into(),
                points: steps(&times, &p2, t_end),
                color: PALETTE[1],
                width: 2,
            },
        ],
        markers: switches.clone(),
        marker_name: "switch".into(),
        ..Chart::default()
    };

    // π_p = π̄_p e^{−λ(t − t_e)}, with the epoch t_e of each sample's mode.
    let rescales: Vec<u64> = trace
        .events
        .iter()
        .filter(|e| e.label.as_deref() == Some("rescale"))
        .map(|e| e.j)
        .collect();
    let epoch_of = |j: u64| rescales.iter().filter(|&&jr| jr < j).count() as u32;
    let performance = Chart {
        title: "Performance signals π_p (log scale)".into(),
        x_label: "t".into(),
        y_label: "π_p".into(),
        series: model
            .candidates
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let i = model.perf(k);
                let star = *p == model.p_true;
                Series {
                    name: format!("p = ({}, {}){}", p[0], p[1], if star { " = p*" } else { "" }),
                    points: (0..tr.len())
                        .map(|m| (tr.t[m], model.pi(epoch_of(tr.j[m]), tr.t[m], tr.y_at(m)[i])))
                        .collect(),
                    color: PALETTE[k % PALETTE.len()],
                    width: if star { 3 } else { 1 },
                }
            })
            .collect(),
        markers: switches,
        marker_name: "switch".into(),
        log_y: true,
        ..Chart::default()
    };

    // Headings at about 25 evenly spread samples.
    let n = tr.len();
    let (xs, ys): (Vec<f64>, Vec<f64>) = (0..n).map(|k| (tr.y_at(k)[0], tr.y_at(k)[1])).unzip();
    let span = {
        let w = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - xs.iter().cloned().fold(f64::INFINITY, f64::min);
        let h = ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - ys.iter().cloned().fold(f64::INFINITY, f64::min);
        w.max(h).max(1e-9)
    };
    let len = 0.04 * span;
    let arrows = (0..25)
        .map(|q| q * (n.saturating_sub(1)) / 24)
        .map(|k| {
            let (x, y, th) = (xs[k], ys[k], tr.y_at(k)[2]);
            ((x, y), (x + len * th.cos(), y + len * th.sin()))
        })
        .collect();
    let path = Chart {
        title: "Path of the robot (x1, x2), with its heading θ".into(),
        x_label: "x1".into(),
        y_label: "x2".into(),
        series: vec![Series {
            name: "path".into(),
            points: xs.iter().copied().zip(ys.iter().copied()).collect(),
            color: PALETTE[0],
            width: 2,
        }],
        dots: vec![
            ("start".into(), (xs[0], ys[0]), RGBColor(0, 0, 0)),
            ("end".into(), (xs[n - 1], ys[n - 1]), RGBColor(214, 39, 40)),
        ],
        arrows,
        equal_aspect: true,
        ..Chart::default()
    };
    vec![
        ("states".into(), states),
        ("sigma".into(), sigma),
        ("performance".into(), performance),
        ("path".into(), path),
    ]
}
