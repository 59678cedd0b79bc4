//! `hybridsim fig4`: the reproduction of Fig. 4 of the paper — the state
//! under the exact and the practical law over the box of candidates, side
//! by side, both paths on one plot, and an animation of both manoeuvres.

use crate::config::{BoxSetup, Validated};
use crate::control::Regulation;
use crate::figures::{law_name, path_series, states_chart, switch_times};
use crate::scenario::{ParkingEntry, ParkingScenario};
use crate::shared::BoxMode;
use crate::{animation, neighbourhood_entry};
use hybridsim::trace::Trace;
use hybridsim_io::figures::{Chart, PALETTE};
use hybridsim_io::registry::{erase_modes, run_typed, ModelRun};
use hybridsim_io::report::{build, files as report_files, Content, Report};
use hybridsim_io::scenario::{self, Scenario, ScenarioError, ScenarioErrorKind};
use serde_json::{json, Value};
use std::io;
use std::path::{Path, PathBuf};

/// The shipped scenario of the exact law (`models/fig4-exact.json`).
pub const EXACT: &str = include_str!("../../../models/fig4-exact.json");
/// The shipped scenario of the practical law (`models/fig4-practical.json`).
pub const PRACTICAL: &str = include_str!("../../../models/fig4-practical.json");

/// One of the two runs.
pub struct Run {
    /// The scenario.
    pub scenario: Scenario,
    /// Its setup.
    pub setup: BoxSetup,
    /// The trace.
    pub trace: Trace<BoxMode>,
    /// The per-run report (summary, events, trajectory, figures).
    pub report: Report,
    /// First time `r ≤ radius`.
    pub entry_first: Option<f64>,
    /// From when on `r ≤ radius` holds until the end.
    pub entry_for_good: Option<f64>,
}

/// Both runs of Fig. 4.
pub struct Fig4 {
    /// The exact law.
    pub exact: Run,
    /// The practical law.
    pub practical: Run,
    /// The neighbourhood `r ≤ 2 r*` whose entry times are compared.
    pub radius: f64,
}

/// Reads a scenario given as a file, or the shipped text under `label`;
/// its model must be this crate's (`parking`).
pub fn load(file: Option<&Path>, shipped: &str, label: &str) -> Result<ParkingScenario, ScenarioError> {
    match file {
        Some(f) => scenario::load_typed(&ParkingEntry, f, &[]),
        None => scenario::parse_typed(&ParkingEntry, &PathBuf::from(label), shipped.as_bytes(), &[]),
    }
}

fn box_setup(s: &ParkingScenario, want: &str) -> Result<BoxSetup, ScenarioError> {
    let Validated::Box(b) = &*s.model else {
        return Err(ScenarioError::new(
            &s.file,
            Some("candidates".into()),
            ScenarioErrorKind::Invalid(
                "fig4 needs a parking scenario with a box of candidates ({\"box\": [[a1, b1], [a2, b2]]})".into(),
            ),
        ));
    };
    let is_practical = matches!(b.model.params.law, Regulation::Practical { .. });
    if (want == "practical") != is_practical {
        return Err(ScenarioError::new(
            &s.file,
            Some("regulation".into()),
            ScenarioErrorKind::Invalid(format!("fig4 needs \"{want}\" regulation in this file")),
        ));
    }
    Ok(b.clone())
}

/// Runs both scenarios.
pub fn run(exact: ParkingScenario, practical: ParkingScenario) -> Result<Fig4, ScenarioError> {
    let one = |s: ParkingScenario, want: &str, radius: Option<f64>| -> Result<(Run, f64), ScenarioError> {
        let setup = box_setup(&s, want)?;
        // The typed trace is kept for the figures and the animation.
        let (trace, report) = run_typed(&setup, &s.request(true), &mut hybridsim::sink::Discard::default())
            .map_err(|e| ScenarioError::new(&s.file, None, ScenarioErrorKind::Setup(Box::new(e))))?;
        let run = ModelRun {
            trace: erase_modes(trace.clone()),
            report,
        };
        let s = s.erase();
        let report = build(&s, run);
        let r_star = match setup.model.params.law {
            Regulation::Practical { r_star } => r_star,
            Regulation::Exact => f64::NAN,
        };
        let radius = radius.unwrap_or(2.0 * r_star);
        let (entry_first, entry_for_good) = neighbourhood_entry(&trace.trajectory, radius);
        Ok((
            Run {
                scenario: s,
                setup,
                trace,
                report,
                entry_first,
                entry_for_good,
            },
            radius,
        ))
    };
    let (practical, radius) = one(practical, "practical", None)?;
    let (exact, _) = one(exact, "exact", Some(radius))?;
    Ok(Fig4 {
        exact,
        practical,
        radius,
    })
}

fn run_summary(r: &Run) -> Value {
    let y = &r.trace.y_final;
    let switches = switch_times(&r.trace);
    json!({
        "scenario": r.scenario.file.display().to_string(),
        "law": law_name(r.setup.model.params.law),
        "outcome": r.trace.outcome.status(),
        "switches": switches.len(),
        "last_switch_t": switches.last(),
        "final_sigma": r.trace.mode_final.sigma,
        "norm_x_u_t_end": (y[0] * y[0] + y[1] * y[1] + y[2] * y[2]).sqrt(),
        "entry_first": r.entry_first,
        "entry_for_good": r.entry_for_good,
    })
}

impl Fig4 {
    /// The comparison as JSON.
    pub fn summary(&self) -> Value {
        json!({
            "neighbourhood": {"r_at_most": self.radius, "r": "sqrt(x^2 + y^2) in Brockett coordinates"},
            "exact": run_summary(&self.exact),
            "practical": run_summary(&self.practical),
        })
    }

    /// A few lines for a person.
    pub fn human(&self) -> String {
        let mut s = String::from("Fig. 4: exact and practical regulation over the box, state sharing\n");
        for (name, r) in [("exact", &self.exact), ("practical", &self.practical)] {
            let v = run_summary(r);
            s += &format!(
                "  {name:<9}: {} switches, last at {}; final σ = ({:.6}, {:.6}); |x_u(t_end)| = {:.3e}; r ≤ {} first at {}, for good from {}\n",
                v["switches"],
                v["last_switch_t"],
                r.trace.mode_final.sigma[0],
                r.trace.mode_final.sigma[1],
                v["norm_x_u_t_end"].as_f64().unwrap_or(f64::NAN),
                self.radius,
                v["entry_first"],
                v["entry_for_good"],
            );
        }
        s
    }

    /// The side-by-side state figure, the two paths, and the animation.
    pub fn charts(&self) -> (Vec<Chart>, Chart) {
        let title = |r: &Run| format!("x1, x2, θ under {}", law_name(r.setup.model.params.law));
        let panels = vec![
            states_chart(&self.exact.trace, title(&self.exact)),
            states_chart(&self.practical.trace, title(&self.practical)),
        ];
        let (exact, mut arrows) = path_series(&self.exact.trace, "exact regulation", PALETTE[0]);
        let (practical, more) = path_series(&self.practical.trace, "practical regulation", PALETTE[1]);
        arrows.extend(more);
        let y0 = self.exact.trace.trajectory.y_at(0);
        let paths = Chart {
            title: "Paths of the robot in the plane (x1, x2), with headings".into(),
            x_label: "x1".into(),
            y_label: "x2".into(),
            series: vec![exact, practical],
            dots: vec![("start".into(), (y0[0], y0[1]), hybridsim_io::figures::BLACK)],
            arrows,
            equal_aspect: true,
            ..Chart::default()
        };
        (panels, paths)
    }

    /// The animation of both manoeuvres as SVG with SMIL.
    pub fn animation(&self) -> String {
        let r_star = match self.practical.setup.model.params.law {
            Regulation::Practical { r_star } => Some(r_star),
            Regulation::Exact => None,
        };
        let robots = [
            animation::Robot {
                name: "exact regulation",
                trajectory: &self.exact.trace.trajectory,
                color: "#1f77b4",
            },
            animation::Robot {
                name: "practical regulation (dashed circle: r*)",
                trajectory: &self.practical.trace.trajectory,
                color: "#ff7f0e",
            },
        ];
        let t_end = self.exact.trace.t_final.max(self.practical.trace.t_final);
        animation::svg(
            &robots,
            t_end,
            12.0,
            400,
            "Parking with unknown wheel parameters (Fig. 4 setting)",
            r_star,
        )
    }

    /// Writes `fig4.svg/png`, `paths.svg/png`, `animation.svg`, `fig4.json`
    /// and each run's own outputs in `exact/` and `practical/`.
    pub fn write(&self, dir: &Path) -> io::Result<()> {
        let mut files = Vec::new();
        for (sub, run) in [("exact", &self.exact), ("practical", &self.practical)] {
            files.extend(
                report_files(&run.report)?
                    .into_iter()
                    .map(|(n, b)| (format!("{sub}/{n}"), b)),
            );
        }
        let (panels, paths) = self.charts();
        let (fig_svg, fig_png) = Chart::render_panels(&panels, 2).map_err(io::Error::other)?;
        let (path_svg, path_png) = paths.render().map_err(io::Error::other)?;
        let summary = serde_json::to_string_pretty(&self.summary()).map_err(io::Error::other)? + "\n";
        files.extend(
            [
                ("fig4.svg", fig_svg.into_bytes()),
                ("fig4.png", fig_png),
                ("paths.svg", path_svg.into_bytes()),
                ("paths.png", path_png),
                ("animation.svg", self.animation().into_bytes()),
                ("fig4.json", summary.into_bytes()),
            ]
            .map(|(n, b)| (n.to_string(), Content::Bytes(b))),
        );
        // Both runs and the figures appear together, or none of them.
        hybridsim_io::publish::publish(dir, &files)
    }
}
