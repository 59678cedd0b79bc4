//! Lookup tables and inputs of JSON automata: 1-D piecewise-linear (or
//! held) functions given by their breakpoints.
//!
//! A table (`tables`) is called in expressions as a function of one
//! argument, `valve(h)`; an input (`inputs`) is a table of the time, read
//! as a name, `u`. Outside its breakpoints a table holds its end values.
//! `linear` interpolates between breakpoints; `hold` keeps each value up to
//! the next breakpoint (right-continuous: `y_k` from `x_k` on).
//!
//! A held *input* is left-continuous instead: at a breakpoint `t_k` (a time
//! event of the run, see [`Table::breakpoints`]) it still has its old
//! value, and the new one from just after. The step of the input then
//! happens inside the flow that starts at `t_k`, where the event locator
//! sees a guard that it carries across zero — so a crossing guard on a
//! held input fires at `t_k`, as the input's jump would make it.
//!
//! Every evaluation has an enclosure over an interval of arguments and an
//! enclosure of its slope, for the interval event screen.

use hybridsim::interval::Interval;

/// How a table interpolates between its breakpoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    /// Straight lines between breakpoints.
    Linear,
    /// Each value held up to the next breakpoint.
    Hold,
}

/// A validated table: strictly increasing finite `x`, finite `y`, at least
/// one point.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Its name (for messages).
    pub name: String,
    x: Vec<f64>,
    y: Vec<f64>,
    interpolation: Interpolation,
    /// Held values switch just after a breakpoint (inputs), not at it.
    left_continuous: bool,
}

impl Table {
    /// A table from its points; the error says what is wrong with them.
    pub fn new(
        name: &str,
        x: Vec<f64>,
        y: Vec<f64>,
        interpolation: Interpolation,
        left_continuous: bool,
    ) -> Result<Table, String> {
        if x.is_empty() {
            return Err("has no points".into());
        }
        if x.len() != y.len() {
            return Err(format!("has {} breakpoints but {} values", x.len(), y.len()));
        }
        if let Some(k) = x.iter().chain(&y).position(|v| !v.is_finite()) {
            let (what, i) = if k < x.len() {
                ("breakpoint", k)
            } else {
                ("value", k - x.len())
            };
            return Err(format!("its {what} [{i}] is not a finite number"));
        }
        if let Some(k) = x.windows(2).position(|w| w[0] >= w[1]) {
            return Err(format!(
                "its breakpoints must increase strictly, but [{k}] = {} and [{}] = {}",
                x[k],
                k + 1,
                x[k + 1]
            ));
        }
        Ok(Table {
            name: name.to_string(),
            x,
            y,
            interpolation,
            left_continuous,
        })
    }

    /// The breakpoints.
    pub fn breakpoints(&self) -> &[f64] {
        &self.x
    }

    /// The segment `k` with `x_k ≤ v < x_{k+1}` (`x_k < v ≤ x_{k+1}` when
    /// left-continuous), clamped to the table: `None` before the first
    /// breakpoint.
    fn segment(&self, v: f64) -> Option<usize> {
        let n = if self.left_continuous {
            self.x.partition_point(|&xk| xk < v)
        } else {
            self.x.partition_point(|&xk| xk <= v)
        };
        n.checked_sub(1)
    }

    /// The value at `v` (NaN for NaN).
    pub fn eval(&self, v: f64) -> f64 {
        if v.is_nan() {
            return f64::NAN;
        }
        let last = self.x.len() - 1;
        match self.interpolation {
            Interpolation::Hold => match self.segment(v) {
                Some(k) => self.y[k],
                None => self.y[0],
            },
            Interpolation::Linear => {
                if v <= self.x[0] {
                    return self.y[0];
                }
                if v >= self.x[last] {
                    return self.y[last];
                }
                let k = self.x.partition_point(|&xk| xk <= v) - 1;
                let (x0, x1, y0, y1) = (self.x[k], self.x[k + 1], self.y[k], self.y[k + 1]);
                y0 + (y1 - y0) * ((v - x0) / (x1 - x0))
            }
        }
    }

    /// An enclosure of the values over `a`: its ends' values (each with
    /// the interpolation's rounding allowed for) and every breakpoint value
    /// inside, where a piecewise-linear or held function has its extremes.
    pub fn enclose(&self, a: Interval) -> Interval {
        if !(a.lo.is_finite() && a.hi.is_finite()) {
            let (lo, hi) = self
                .y
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &y| (l.min(y), h.max(y)));
            return if a.lo.is_nan() || a.hi.is_nan() {
                Interval::ENTIRE
            } else {
                Interval::new(lo, hi)
            };
        }
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        let mut take = |v: f64| {
            lo = lo.min(v);
            hi = hi.max(v);
        };
        let slack = |v: f64| 4.0 * f64::EPSILON * v.abs() + f64::MIN_POSITIVE;
        for end in [a.lo, a.hi] {
            let v = self.eval(end);
            let s = if self.interpolation == Interpolation::Linear {
                slack(v)
            } else {
                0.0
            };
            take(v - s);
            take(v + s);
        }
        // Breakpoints inside, and for a held table the values it takes on
        // the way (a held value switches at its breakpoint).
        let first = self.x.partition_point(|&xk| xk < a.lo);
        for k in first..self.x.len() {
            if self.x[k] > a.hi {
                break;
            }
            take(self.y[k]);
            if self.interpolation == Interpolation::Hold && k > 0 {
                take(self.y[k - 1]);
            }
        }
        Interval::new(lo, hi)
    }

    /// An enclosure of the derivative `d table / d v` over `a`: the slopes
    /// of the segments it meets (0 outside the table); for a held table, 0
    /// if no breakpoint lies in it, else the whole line (a jump).
    pub fn slope(&self, a: Interval) -> Interval {
        if !(a.lo.is_finite() && a.hi.is_finite()) {
            return Interval::ENTIRE;
        }
        let n = self.x.len();
        let inside = self.x.partition_point(|&xk| xk < a.lo)..self.x.partition_point(|&xk| xk <= a.hi);
        match self.interpolation {
            Interpolation::Hold => {
                if inside.is_empty() {
                    Interval::point(0.0)
                } else {
                    Interval::ENTIRE
                }
            }
            Interpolation::Linear => {
                let mut lo = f64::INFINITY;
                let mut hi = f64::NEG_INFINITY;
                let mut take = |v: f64| {
                    lo = lo.min(v);
                    hi = hi.max(v);
                };
                if a.lo < self.x[0] || a.hi > self.x[n - 1] || n == 1 {
                    take(0.0);
                }
                // Segments k (between x_k and x_{k+1}) that meet [a.lo, a.hi].
                let k_lo = self.x.partition_point(|&xk| xk <= a.lo).saturating_sub(1);
                let k_hi = inside.end.min(n - 1);
                for k in k_lo..k_hi {
                    let s = (self.y[k + 1] - self.y[k]) / (self.x[k + 1] - self.x[k]);
                    take(s - slack_of(s));
                    take(s + slack_of(s));
                }
                if lo > hi {
                    Interval::point(0.0)
                } else {
                    Interval::new(lo, hi)
                }
            }
        }
    }
}

/// The time column (the first) and the column `column` (default: the
/// second of a two-column file) of the CSV file `file`, read relative to
/// `dir`. The first line names the columns; every other non-empty line
/// holds numbers. Errors name the file, the line and what was expected.
pub fn read_csv_column(
    dir: Option<&std::path::Path>,
    file: &str,
    column: Option<&str>,
) -> Result<(Vec<f64>, Vec<f64>), String> {
    let path = dir.map_or_else(|| std::path::PathBuf::from(file), |d| d.join(file));
    let shown = path.display();
    let text = std::fs::read_to_string(&path).map_err(|e| format!("cannot read {shown}: {e}"))?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(format!("{shown} is empty; expected a header line and rows of numbers"));
    };
    let names: Vec<String> = header
        .split(',')
        .map(|s| s.trim().trim_matches('"').to_string())
        .collect();
    let k = match column {
        Some(c) => match names.iter().position(|n| n == c) {
            Some(k) if k > 0 => k,
            Some(_) => {
                return Err(format!(
                    "column `{c}` of {shown} is the time column; name a value column"
                ))
            }
            None => {
                let hint = hybridsim_io::registry::did_you_mean(c, names.iter().skip(1).map(String::as_str));
                return Err(format!(
                    "{shown} has no column `{c}`{hint}; its columns are {}",
                    names.join(", ")
                ));
            }
        },
        None if names.len() == 2 => 1,
        None => {
            return Err(format!(
                "{shown} has {} columns ({}): name the one to read in `column`",
                names.len(),
                names.join(", ")
            ))
        }
    };
    let (mut t, mut v) = (Vec::new(), Vec::new());
    for (line, row) in lines {
        let cells: Vec<&str> = row.split(',').map(str::trim).collect();
        let number = |i: usize| -> Result<f64, String> {
            let cell = cells.get(i).copied().unwrap_or("");
            cell.parse::<f64>().map_err(|_| {
                format!(
                    "{shown}, line {}: column `{}` holds `{cell}`, expected a number",
                    line + 1,
                    names.get(i).map_or("?", |n| n.as_str())
                )
            })
        };
        t.push(number(0)?);
        v.push(number(k)?);
    }
    Ok((t, v))
}

fn slack_of(s: f64) -> f64 {
    4.0 * f64::EPSILON * s.abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn valve() -> Table {
        Table::new(
            "valve",
            vec![0.0, 1.0, 3.0],
            vec![0.0, 2.0, 1.0],
            Interpolation::Linear,
            false,
        )
        .unwrap()
    }

    #[test]
    fn linear_interpolates_and_holds_its_end_values_outside() {
        let t = valve();
        assert_eq!(t.eval(-1.0), 0.0);
        assert_eq!(t.eval(0.5), 1.0);
        assert_eq!(t.eval(2.0), 1.5);
        assert_eq!(t.eval(3.0), 1.0);
        assert_eq!(t.eval(9.0), 1.0);
    }

    #[test]
    fn hold_is_right_continuous_for_tables_and_left_continuous_for_inputs() {
        let x = vec![0.0, 1.0, 2.0];
        let y = vec![5.0, 6.0, 7.0];
        let table = Table::new("t", x.clone(), y.clone(), Interpolation::Hold, false).unwrap();
        let input = Table::new("u", x, y, Interpolation::Hold, true).unwrap();
        assert_eq!((table.eval(1.0), input.eval(1.0)), (6.0, 5.0));
        assert_eq!((table.eval(1.5), input.eval(1.5)), (6.0, 6.0));
        assert_eq!((table.eval(-1.0), input.eval(-1.0)), (5.0, 5.0));
    }

    #[test]
    fn enclosures_hold_every_sampled_value_and_slope() {
        for t in [
            valve(),
            Table::new(
                "h",
                vec![0.0, 1.0, 3.0],
                vec![0.0, 2.0, 1.0],
                Interpolation::Hold,
                false,
            )
            .unwrap(),
        ] {
            for (lo, hi) in [(-1.0, 0.5), (0.2, 0.7), (0.5, 2.5), (2.0, 5.0), (1.0, 1.0)] {
                let a = Interval::new(lo, hi);
                let e = t.enclose(a);
                let d = t.slope(a);
                for k in 0..=100 {
                    let v = lo + (hi - lo) * k as f64 / 100.0;
                    assert!(e.contains(t.eval(v)), "{} {v}: {e:?}", t.name);
                    let h = 1e-7;
                    if k < 100 && hi - lo > 2e-7 {
                        let q = (t.eval(v + h) - t.eval(v)) / h;
                        // Difference quotients inside a segment.
                        if t.interpolation == Interpolation::Linear {
                            assert!(d.lo - 1e-6 <= q && q <= d.hi + 1e-6, "{v}: {q} {d:?}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn bad_points_are_refused() {
        let bad = |x: Vec<f64>, y: Vec<f64>| Table::new("b", x, y, Interpolation::Linear, false).unwrap_err();
        assert!(bad(vec![], vec![]).contains("no points"));
        assert!(bad(vec![0.0, 1.0], vec![1.0]).contains("2 breakpoints but 1 values"));
        assert!(bad(vec![0.0, 0.0], vec![1.0, 2.0]).contains("increase strictly"));
        assert!(bad(vec![0.0, f64::NAN], vec![1.0, 2.0]).contains("breakpoint [1]"));
    }
}
