//! An animated SVG (SMIL) of parking manoeuvres: each robot's body and
//! heading move along its path, with the paths drawn behind and a time bar.
//! SMIL animations play in any browser without scripts.

use hybridsim::trace::Trajectory;
use std::fmt::Write as _;

/// One robot to animate.
pub struct Robot<'a> {
    /// Legend text.
    pub name: &'a str,
    /// Its samples (`y[0..3] = (x1, x2, θ)`).
    pub trajectory: &'a Trajectory,
    /// CSS colour.
    pub color: &'a str,
}

/// `(x1, x2, θ)` at time `t`, interpolated linearly between samples.
fn pose_at(tr: &Trajectory, t: f64) -> [f64; 3] {
    let k = tr.t.partition_point(|&s| s < t);
    if k == 0 {
        let y = tr.y_at(0);
        return [y[0], y[1], y[2]];
    }
    if k >= tr.len() {
        let y = tr.y_at(tr.len() - 1);
        return [y[0], y[1], y[2]];
    }
    let (t0, t1) = (tr.t[k - 1], tr.t[k]);
    let (a, b) = (tr.y_at(k - 1), tr.y_at(k));
    let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
    [
        a[0] + w * (b[0] - a[0]),
        a[1] + w * (b[1] - a[1]),
        a[2] + w * (b[2] - a[2]),
    ]
}

/// The animation over `[0, t_end]` in `seconds` of play time, with `frames`
/// key frames; `circle` draws a circle of that radius about the origin
/// (the practical law's target `r*`).
pub fn svg(robots: &[Robot<'_>], t_end: f64, seconds: f64, frames: usize, title: &str, circle: Option<f64>) -> String {
    let (w, h, pad) = (900.0, 700.0, 60.0);
    let (mut x0, mut x1, mut y0, mut y1) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for r in robots {
        for k in 0..r.trajectory.len() {
            let y = r.trajectory.y_at(k);
            x0 = x0.min(y[0]);
            x1 = x1.max(y[0]);
            y0 = y0.min(y[1]);
            y1 = y1.max(y[1]);
        }
    }
    let span = (x1 - x0).max(y1 - y0).max(1e-9) * 1.15;
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let scale = ((w - 2.0 * pad) / span).min((h - 2.0 * pad) / span);
    let px = |x: f64| w / 2.0 + (x - cx) * scale;
    let py = |y: f64| h / 2.0 - (y - cy) * scale;
    let body = 0.06 * span * scale;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}">"#
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="30" font-family="sans-serif" font-size="20" text-anchor="middle">{title}</text>"#,
        w / 2.0
    );
    // Axes through the origin, the target.
    let _ = writeln!(
        s,
        "<line x1=\"{pad}\" y1=\"{oy}\" x2=\"{}\" y2=\"{oy}\" stroke=\"#ccc\"/><line x1=\"{ox}\" y1=\"{pad}\" x2=\"{ox}\" y2=\"{}\" stroke=\"#ccc\"/>",
        w - pad,
        h - pad,
        ox = px(0.0),
        oy = py(0.0)
    );
    if let Some(r) = circle {
        let _ = writeln!(
            s,
            "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"none\" stroke=\"#999\" stroke-dasharray=\"4 3\"/>",
            px(0.0),
            py(0.0),
            r * scale
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" font-family="sans-serif" font-size="13" fill="grey">x1 →</text>"#,
        w - pad - 40.0,
        py(0.0) - 6.0
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" font-family="sans-serif" font-size="13" fill="grey">x2 ↑</text>"#,
        px(0.0) + 6.0,
        pad + 12.0
    );
    let times: Vec<f64> = (0..frames)
        .map(|k| t_end * k as f64 / (frames - 1).max(1) as f64)
        .collect();
    for (i, r) in robots.iter().enumerate() {
        let tr = r.trajectory;
        let mut path = String::new();
        for k in 0..tr.len() {
            let y = tr.y_at(k);
            let _ = write!(
                path,
                "{}{:.2},{:.2}",
                if k == 0 { "M" } else { " L" },
                px(y[0]),
                py(y[1])
            );
        }
        let _ = writeln!(
            s,
            r#"<path d="{path}" fill="none" stroke="{}" stroke-width="1.5" stroke-opacity="0.45"/>"#,
            r.color
        );
        let poses: Vec<[f64; 3]> = times.iter().map(|&t| pose_at(tr, t)).collect();
        let translate: Vec<String> = poses
            .iter()
            .map(|p| format!("{:.2},{:.2}", px(p[0]), py(p[1])))
            .collect();
        // Screen y points down: a heading θ turns clockwise on screen.
        let rotate: Vec<String> = poses.iter().map(|p| format!("{:.2}", -p[2].to_degrees())).collect();
        let dur = format!("{seconds}s");
        // Static transforms hold the start pose for renderers without SMIL.
        let _ = writeln!(s, r#"<g transform="translate({})">"#, translate[0]);
        let _ = writeln!(
            s,
            r#"<animateTransform attributeName="transform" type="translate" values="{}" dur="{dur}" repeatCount="indefinite"/>"#,
            translate.join(";")
        );
        let _ = writeln!(s, r#"<g transform="rotate({})">"#, rotate[0]);
        let _ = writeln!(
            s,
            r#"<animateTransform attributeName="transform" type="rotate" values="{}" dur="{dur}" repeatCount="indefinite"/>"#,
            rotate.join(";")
        );
        // The body: a rounded chassis with two rear wheels and a heading arrow.
        let (l, b) = (body, 0.6 * body);
        let _ = writeln!(
            s,
            r#"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" rx="{:.2}" fill="{}" fill-opacity="0.85" stroke="black"/>"#,
            -0.3 * l,
            -b / 2.0,
            l,
            b,
            0.15 * b,
            r.color
        );
        for side in [-1.0, 1.0] {
            let _ = writeln!(
                s,
                r#"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="black"/>"#,
                -0.2 * l,
                side * b / 2.0 - 0.1 * b,
                0.35 * l,
                0.2 * b
            );
        }
        let _ = writeln!(
            s,
            r#"<line x1="0" y1="0" x2="{:.2}" y2="0" stroke="black" stroke-width="2"/><circle cx="{:.2}" cy="0" r="{:.2}" fill="black"/>"#,
            1.1 * l,
            1.1 * l,
            0.08 * l
        );
        let _ = writeln!(s, "</g></g>");
        let _ = writeln!(
            s,
            r#"<rect x="{}" y="{}" width="14" height="14" fill="{}"/><text x="{}" y="{}" font-family="sans-serif" font-size="15">{}</text>"#,
            pad,
            h - 40.0 + 20.0 * i as f64 - 20.0 * (robots.len() as f64 - 1.0),
            r.color,
            pad + 20.0,
            h - 28.0 + 20.0 * i as f64 - 20.0 * (robots.len() as f64 - 1.0),
            r.name
        );
    }
    // Time bar.
    let bar = w - 2.0 * pad - 380.0;
    let _ = writeln!(
        s,
        "<rect x=\"{x}\" y=\"{y}\" width=\"{bar}\" height=\"8\" fill=\"#eee\"/><rect x=\"{x}\" y=\"{y}\" width=\"0\" height=\"8\" fill=\"#555\"><animate attributeName=\"width\" values=\"0;{bar}\" dur=\"{seconds}s\" repeatCount=\"indefinite\"/></rect>",
        x = pad + 200.0,
        y = 48.0
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" font-family="sans-serif" font-size="13">t = 0</text><text x="{}" y="{}" font-family="sans-serif" font-size="13">t = {t_end} (the bar runs as √t)</text>"#,
        pad + 150.0,
        56.0,
        pad + 210.0 + bar,
        56.0
    );
    s.push_str("</svg>\n");
    s
}
