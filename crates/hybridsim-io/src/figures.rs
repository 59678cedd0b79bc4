//! Figures as data ([`Chart`]): what models and reports build. Drawing
//! them (SVG and PNG, with `plotters`) is in `io::render`, behind
//! the `figures` feature, so that the data needs no drawing crate.

/// A colour, red, green, blue.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

/// Black, for start points.
pub const BLACK: Rgb = Rgb(0, 0, 0);

/// An arrow `(from, to)` in data coordinates.
pub type Arrow = ((f64, f64), (f64, f64));

/// One line of a chart.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Points in data coordinates.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: Rgb,
    /// Stroke width in pixels.
    pub width: u32,
}

/// A chart: lines, vertical markers, optional arrows, axes and a legend.
#[derive(Debug, Clone, Default)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// Label of the horizontal axis.
    pub x_label: String,
    /// Label of the vertical axis.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Vertical lines at these abscissae (e.g. switching instants), with a
    /// legend entry.
    pub markers: Vec<f64>,
    /// Legend entry of the markers.
    pub marker_name: String,
    /// Short arrows in data coordinates (e.g. headings).
    pub arrows: Vec<Arrow>,
    /// Labelled dots (e.g. a start point).
    pub dots: Vec<(String, (f64, f64), Rgb)>,
    /// Logarithmic vertical axis.
    pub log_y: bool,
    /// Same scale on both axes (for paths in the plane).
    pub equal_aspect: bool,
    /// Draw the series' points as dots, not lines (a scatter plot).
    pub scatter: bool,
    /// When not empty, the figure is these charts stacked, one above the
    /// other on a shared abscissa (one panel per state, say), and this
    /// chart's own series are not drawn.
    pub panels: Vec<Chart>,
}

/// A chart that cannot be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cannot draw the figure `{title}`: {message}")]
pub struct FigureError {
    /// The chart's title.
    pub title: String,
    /// What went wrong.
    pub message: String,
}

/// Paul Tol's "muted" qualitative scheme: nine colours that stay distinct
/// for colour-blind readers too. Beyond nine series the renderer dashes a
/// series whose colour an earlier one has, so 18 stay apart.
pub const PALETTE: [Rgb; 9] = [
    Rgb(0x33, 0x22, 0x88), // indigo
    Rgb(0xCC, 0x66, 0x77), // rose
    Rgb(0x11, 0x77, 0x33), // green
    Rgb(0xDD, 0xCC, 0x77), // sand
    Rgb(0x88, 0xCC, 0xEE), // cyan
    Rgb(0x88, 0x22, 0x55), // wine
    Rgb(0x44, 0xAA, 0x99), // teal
    Rgb(0x99, 0x99, 0x33), // olive
    Rgb(0xAA, 0x44, 0x99), // purple
];

/// A step plot's points for a piecewise-constant signal that takes
/// `values[k]` from `times[k]` on, until `t_end`.
pub fn steps(times: &[f64], values: &[f64], t_end: f64) -> Vec<(f64, f64)> {
    let mut pts = Vec::with_capacity(2 * times.len() + 1);
    for k in 0..times.len() {
        if k > 0 {
            pts.push((times[k], values[k - 1]));
        }
        pts.push((times[k], values[k]));
    }
    if let Some(&v) = values.last() {
        pts.push((t_end, v));
    }
    pts
}

/// [`steps`] of the `n` values `value(k)` from `time(k)` on, thinned to at
/// most about `max` points ([`thin_by`]) without building the whole step
/// plot (a run of 10⁵ jumps has 2·10⁵ step points).
pub fn thin_steps(
    n: usize,
    t_end: f64,
    max: usize,
    time: impl Fn(usize) -> f64,
    value: impl Fn(usize) -> f64,
) -> Vec<(f64, f64)> {
    if n == 0 {
        return Vec::new();
    }
    // The step plot's points: (t0, v0), then (t_k, v_{k−1}), (t_k, v_k) for
    // k ≥ 1, then (t_end, v_{n−1}): 2n in all.
    let point = |p: usize| {
        if p == 0 {
            (time(0), value(0))
        } else if p == 2 * n - 1 {
            (t_end, value(n - 1))
        } else {
            let k = p.div_ceil(2);
            (time(k), value(if p % 2 == 1 { k - 1 } else { k }))
        }
    };
    thin_by(2 * n, max, point)
}

/// Most points drawn of one line: about two per pixel column, more than a
/// figure can show.
pub const MAX_POINTS: usize = 4000;

/// At most about `max` points of `points` that keep its envelope
/// ([`thin_by`]); `points` itself when it has no more.
pub fn thin(points: &[(f64, f64)], max: usize) -> std::borrow::Cow<'_, [(f64, f64)]> {
    if points.len() <= max {
        std::borrow::Cow::Borrowed(points)
    } else {
        std::borrow::Cow::Owned(thin_by(points.len(), max, |k| points[k]))
    }
}

/// At most about `max` of the `n` points `point(0)`, …, `point(n − 1)` that
/// keep their envelope: in each of `max / 2` runs of consecutive points,
/// the lowest and the highest, in order, and the last point. The points
/// are read one at a time, so a line of millions of samples is never held
/// whole.
pub fn thin_by(n: usize, max: usize, point: impl Fn(usize) -> (f64, f64)) -> Vec<(f64, f64)> {
    if n <= max {
        return (0..n).map(point).collect();
    }
    let run = n.div_ceil((max / 2).max(1));
    let mut out = Vec::with_capacity(max + 2);
    let mut start = 0;
    while start < n {
        let end = (start + run).min(n);
        let (mut lo, mut hi) = ((start, point(start)), (start, point(start)));
        for k in start + 1..end {
            let p = point(k);
            if p.1.total_cmp(&lo.1 .1).is_lt() {
                lo = (k, p);
            }
            if p.1.total_cmp(&hi.1 .1).is_gt() {
                hi = (k, p);
            }
        }
        match lo.0.cmp(&hi.0) {
            std::cmp::Ordering::Less => out.extend([lo.1, hi.1]),
            std::cmp::Ordering::Greater => out.extend([hi.1, lo.1]),
            std::cmp::Ordering::Equal => out.push(lo.1),
        }
        start = end;
    }
    let last = point(n - 1);
    if out.last() != Some(&last) {
        out.push(last);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thinned_steps_are_the_thinned_step_plot() {
        // Irregular times and values, many sizes around the thinning limit.
        for n in [1usize, 2, 3, 7, 1999, 2000, 2001, 4001, 12_345] {
            let times: Vec<f64> = (0..n)
                .map(|k| k as f64 + 0.3 * ((k * 7919) % 13) as f64 / 13.0)
                .collect();
            let values: Vec<f64> = (0..n).map(|k| ((k * 104_729) % 17) as f64 - 8.0).collect();
            let t_end = times[n - 1] + 2.5;
            for max in [8usize, 100, 4000] {
                let whole = steps(&times, &values, t_end);
                let expected = thin(&whole, max).into_owned();
                let got = thin_steps(n, t_end, max, |k| times[k], |k| values[k]);
                assert_eq!(got, expected, "n = {n}, max = {max}");
            }
        }
    }
}
