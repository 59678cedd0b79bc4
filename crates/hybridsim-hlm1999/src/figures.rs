//! The supervisor's figures: the plant's state with the switching instants,
//! σ as a step plot, the path of the robot with its heading, and the
//! performance signals (every π_p of a grid; for a box, π at σ beside its
//! minimum, and σ's path through the box).

use super::boxlog::Offset;
use super::control::Regulation;
use super::shared::{BoxMode, BoxSupervisor};
use super::{GridSupervisor, SupervisorMode, SupervisorState};
use hybridsim::trace::Trace;
use hybridsim_io::figures::{steps, Arrow, Chart, Rgb, Series, BLACK, PALETTE};

use std::f64::consts::LN_10;

/// The switching instants of a run.
pub fn switch_times<M>(trace: &Trace<M>) -> Vec<f64> {
    trace
        .events
        .iter()
        .filter(|e| e.label == Some("switch"))
        .map(|e| e.t)
        .collect()
}

/// `"exact regulation"` or `"practical regulation, r* = …"`.
pub fn law_name(law: Regulation) -> String {
    match law {
        Regulation::Exact => "exact regulation".to_string(),
        Regulation::Practical { r_star } => format!("practical regulation, r* = {r_star}"),
    }
}

/// The four figures of a grid run, by file stem.
pub fn charts(
    model: &GridSupervisor,
    mode0: &SupervisorMode,
    trace: &Trace<SupervisorMode>,
    t0: f64,
) -> Vec<(String, Chart)> {
    let mut out = common(mode0, trace, t0, &law_name(model.params.law), model.params.p_true);
    if !trace.trajectory.is_empty() {
        out.push(("performance".into(), performance(model, mode0, trace)));
    }
    out
}

/// The figures of a box run: the common three, σ's path through the box,
/// and π at σ beside its minimum over the box.
pub fn box_charts(model: &BoxSupervisor, mode0: &BoxMode, trace: &Trace<BoxMode>, t0: f64) -> Vec<(String, Chart)> {
    let mut out = common(mode0, trace, t0, &law_name(model.params.law), model.params.p_true);
    out.push(("sigma_path".into(), sigma_path(model, mode0, trace)));
    if !trace.trajectory.is_empty() {
        out.push(("performance".into(), box_performance(model, mode0, trace)));
    }
    out
}

/// The plant's state `x1, x2, θ` against `t` with the switching instants.
pub fn states_chart<M>(trace: &Trace<M>, title: String) -> Chart {
    let tr = &trace.trajectory;
    let switches = switch_times(trace);
    let column = |i: usize| -> Vec<(f64, f64)> { (0..tr.len()).map(|k| (tr.t[k], tr.y_at(k)[i])).collect() };
    Chart {
        title,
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
        marker_name: format!("switch of σ ({})", switches.len()),
        markers: switches,
        ..Chart::default()
    }
}

/// The robot's path `(x1, x2)` with headings at about 25 points.
pub fn path_series<M>(trace: &Trace<M>, name: &str, color: Rgb) -> (Series, Vec<Arrow>) {
    let tr = &trace.trajectory;
    let n = tr.len();
    let (xs, ys): (Vec<f64>, Vec<f64>) = (0..n).map(|k| (tr.y_at(k)[0], tr.y_at(k)[1])).unzip();
    let extent = |v: &[f64]| {
        v.iter().cloned().fold(f64::NEG_INFINITY, f64::max) - v.iter().cloned().fold(f64::INFINITY, f64::min)
    };
    let len = 0.04 * extent(&xs).max(extent(&ys)).max(1e-9);
    let arrows = (0..25)
        .map(|q| q * n.saturating_sub(1) / 24)
        .map(|k| {
            let (x, y, th) = (xs[k], ys[k], tr.y_at(k)[2]);
            ((x, y), (x + len * th.cos(), y + len * th.sin()))
        })
        .collect();
    let points = xs.into_iter().zip(ys).collect();
    (
        Series {
            name: name.into(),
            points,
            color,
            width: 2,
        },
        arrows,
    )
}

/// Plant state, σ and path: the figures every supervisor run has.
pub fn common<M: SupervisorState>(
    mode0: &M,
    trace: &Trace<M>,
    t0: f64,
    law: &str,
    p_true: [f64; 2],
) -> Vec<(String, Chart)> {
    let tr = &trace.trajectory;
    let t_end = trace.t_final;
    let switches = switch_times(trace);
    let states = states_chart(
        trace,
        format!("Plant state ({law}; p* = ({}, {}))", p_true[0], p_true[1]),
    );

    // σ after each event, from the initial selection on.
    let mut times = vec![t0];
    let mut p1 = vec![mode0.sigma()[0]];
    let mut p2 = vec![mode0.sigma()[1]];
    let mut s = vec![mode0.s() as f64];
    for e in &trace.events {
        times.push(e.t);
        p1.push(e.to.sigma()[0]);
        p2.push(e.to.sigma()[1]);
        s.push(e.to.s() as f64);
    }
    let sigma = Chart {
        title: "Selected candidate σ = (σ1, σ2)".into(),
        x_label: "t".into(),
        y_label: "σ".into(),
        series: vec![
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
    // The flag on its own axis: 0 and 1 beside σ's values would squash both.
    let flag = Chart {
        title: "Regulation flag s (1: regulate, 0: escape)".into(),
        x_label: "t".into(),
        y_label: "s".into(),
        series: vec![Series {
            name: "s".into(),
            points: steps(&times, &s, t_end),
            color: PALETTE[2],
            width: 2,
        }],
        markers: switches,
        marker_name: "switch".into(),
        ..Chart::default()
    };

    // A run that kept no samples (`output.in_memory: false`) has only the
    // figures drawn from its events.
    if tr.is_empty() {
        return vec![("sigma".into(), sigma), ("flag".into(), flag)];
    }
    let (series, arrows) = path_series(trace, "path", PALETTE[0]);
    let n = tr.len();
    let path = Chart {
        title: "Path of the robot (x1, x2), with its heading θ".into(),
        x_label: "x1".into(),
        y_label: "x2".into(),
        series: vec![series],
        dots: vec![
            ("start".into(), (tr.y_at(0)[0], tr.y_at(0)[1]), BLACK),
            ("end".into(), (tr.y_at(n - 1)[0], tr.y_at(n - 1)[1]), Rgb(214, 39, 40)),
        ],
        arrows,
        equal_aspect: true,
        ..Chart::default()
    };
    vec![
        ("states".into(), states),
        ("sigma".into(), sigma),
        ("flag".into(), flag),
        ("path".into(), path),
    ]
}

/// Every performance signal of a grid as `log10 π_p` (π itself leaves the
/// double range at long horizons).
fn performance(model: &GridSupervisor, mode0: &SupervisorMode, trace: &Trace<SupervisorMode>) -> Chart {
    let tr = &trace.trajectory;
    // Every candidate of a small grid; of a larger one (a figure of
    // thousands of lines shows nothing), those σ took and p*, at most
    // MAX_SERIES.
    let n = model.candidates.len();
    let shown: Vec<usize> = if n <= MAX_SERIES {
        (0..n).collect()
    } else {
        let mut k: Vec<usize> = std::iter::once(mode0.index)
            .chain(trace.events.iter().map(|e| e.to.index))
            .chain(model.candidates.iter().position(|p| *p == model.params.p_true))
            .collect();
        k.sort_unstable();
        k.dedup();
        k.truncate(MAX_SERIES);
        k
    };
    let title = if shown.len() == n {
        "Performance signals, log10 π_p".to_string()
    } else {
        format!(
            "Performance signals, log10 π_p: the {} candidates σ took (and p*) of {n}",
            shown.len()
        )
    };
    Chart {
        title,
        x_label: "t".into(),
        y_label: "log10 π_p".into(),
        series: shown
            .iter()
            .enumerate()
            .map(|(c, &k)| {
                let p = model.candidates[k];
                let star = p == model.params.p_true;
                Series {
                    name: format!("p = ({}, {}){}", p[0], p[1], if star { " = p*" } else { "" }),
                    points: (0..tr.len())
                        .map(|m| {
                            (
                                tr.t[m],
                                model.ln_pi(trace.mode_at(mode0, tr.j[m]).form, tr.t[m], tr.y_at(m), k) / LN_10,
                            )
                        })
                        .collect(),
                    color: PALETTE[c % PALETTE.len()],
                    width: if star { 3 } else { 1 },
                }
            })
            .collect(),
        markers: switch_times(trace),
        marker_name: "switch".into(),
        log_y: false,
        ..Chart::default()
    }
}

/// Most series in one performance figure.
const MAX_SERIES: usize = 12;

/// σ's path through the box, in the p1–p2 plane.
fn sigma_path(model: &BoxSupervisor, mode0: &BoxMode, trace: &Trace<BoxMode>) -> Chart {
    let [[a1, b1], [a2, b2]] = model.bounds;
    let mut points = vec![(mode0.sigma[0], mode0.sigma[1])];
    points.extend(
        trace
            .events
            .iter()
            .filter(|e| e.label == Some("switch"))
            .map(|e| (e.to.sigma[0], e.to.sigma[1])),
    );
    let last = points[points.len() - 1];
    Chart {
        title: format!(
            "σ's path through the box P = [{a1}, {b1}] × [{a2}, {b2}] ({} switches)",
            points.len() - 1
        ),
        x_label: "p1".into(),
        y_label: "p2".into(),
        series: vec![
            Series {
                name: "box P".into(),
                points: vec![(a1, a2), (b1, a2), (b1, b2), (a1, b2), (a1, a2)],
                color: PALETTE[7],
                width: 1,
            },
            Series {
                name: "σ after each switch".into(),
                points,
                color: PALETTE[0],
                width: 2,
            },
        ],
        dots: vec![
            ("σ(0)".into(), (mode0.sigma[0], mode0.sigma[1]), BLACK),
            ("final σ".into(), last, PALETTE[0]),
            (
                "p*".into(),
                (model.params.p_true[0], model.params.p_true[1]),
                Rgb(214, 39, 40),
            ),
        ],
        equal_aspect: true,
        ..Chart::default()
    }
}

/// `log10` of `π_σ`, `min_P π` and `π_{p*}`.
fn box_performance(model: &BoxSupervisor, mode0: &BoxMode, trace: &Trace<BoxMode>) -> Chart {
    let tr = &trace.trajectory;
    let mut at_sigma = Vec::with_capacity(tr.len());
    let mut minimum = Vec::with_capacity(tr.len());
    let mut at_star = Vec::with_capacity(tr.len());
    let scale = |t: f64| model.params.lambda * (t - model.params.t0);
    for k in 0..tr.len() {
        let (t, y, mode) = (tr.t[k], tr.y_at(k), trace.mode_at(mode0, tr.j[k]));
        let r = mode.representation;
        at_sigma.push((t, (model.ln_pi_bar(r, t, y, &mode.offset) - scale(t)) / LN_10));
        minimum.push((t, (model.argmin(r, t, y).2 - scale(t)) / LN_10));
        at_star.push((t, (model.ln_pi_bar(r, t, y, &Offset::ZERO) - scale(t)) / LN_10));
    }
    Chart {
        title: "Performance over the box: log10 of π at σ, its minimum over P, π at p*".into(),
        x_label: "t".into(),
        y_label: "log10 π".into(),
        series: vec![
            Series {
                name: "π_σ".into(),
                points: at_sigma,
                color: PALETTE[0],
                width: 2,
            },
            Series {
                name: "min over P of π_p".into(),
                points: minimum,
                color: PALETTE[1],
                width: 2,
            },
            Series {
                name: "π_p*".into(),
                points: at_star,
                color: PALETTE[3],
                width: 1,
            },
        ],
        markers: switch_times(trace),
        marker_name: "switch".into(),
        log_y: false,
        ..Chart::default()
    }
}
