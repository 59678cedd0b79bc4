//! Drawing [`Chart`]s to SVG and PNG with `plotters`, in memory, so that
//! they are written atomically with the other outputs. PNG text uses the
//! DejaVu Sans font embedded by the `dejavu` crate.

use crate::figures::{Chart, FigureError, Rgb};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::Once;

fn color(c: Rgb) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

const SIZE: (u32, u32) = (960, 600);

/// The height of one panel of a stacked figure, in pixels.
const PANEL_HEIGHT: u32 = 300;

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is valid; a failure would only leave PNG text out.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

impl Chart {
    /// Renders the chart as an SVG document and a PNG image.
    pub fn render(&self) -> Result<(String, Vec<u8>), FigureError> {
        if !self.panels.is_empty() {
            return Chart::render_stack(&self.panels);
        }
        register_font();
        let fail = |message: String| FigureError {
            title: self.title.clone(),
            message,
        };
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
            self.draw(&root).map_err(fail)?;
            root.present().map_err(|e| fail(e.to_string()))?;
        }
        let mut rgb = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
            self.draw(&root).map_err(fail)?;
            root.present().map_err(|e| fail(e.to_string()))?;
        }
        Ok((svg, encode_png(&rgb, SIZE).map_err(fail)?))
    }

    /// Renders charts stacked one above the other, each a panel 300 pixels
    /// high.
    pub fn render_stack(charts: &[Chart]) -> Result<(String, Vec<u8>), FigureError> {
        Chart::render_grid(charts, 1, (SIZE.0, PANEL_HEIGHT))
    }

    /// Renders several charts side by side (`cols` per row) as one figure.
    pub fn render_panels(charts: &[Chart], cols: usize) -> Result<(String, Vec<u8>), FigureError> {
        Chart::render_grid(charts, cols, SIZE)
    }

    fn render_grid(charts: &[Chart], cols: usize, cell: (u32, u32)) -> Result<(String, Vec<u8>), FigureError> {
        register_font();
        let cols = cols.max(1);
        let rows = charts.len().div_ceil(cols).max(1);
        let size = (cell.0 * cols as u32, cell.1 * rows as u32);
        let title = charts.iter().map(|c| c.title.as_str()).collect::<Vec<_>>().join(" | ");
        let fail = |message: String| FigureError {
            title: title.clone(),
            message,
        };
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
            for (area, chart) in root.split_evenly((rows, cols)).iter().zip(charts) {
                chart.draw(area).map_err(fail)?;
            }
            root.present().map_err(|e| fail(e.to_string()))?;
        }
        let mut rgb = vec![0u8; (size.0 * size.1 * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
            for (area, chart) in root.split_evenly((rows, cols)).iter().zip(charts) {
                chart.draw(area).map_err(fail)?;
            }
            root.present().map_err(|e| fail(e.to_string()))?;
        }
        Ok((svg, encode_png(&rgb, size).map_err(fail)?))
    }

    /// The corner of the plot with the fewest data points near it, where
    /// the legend hides the least.
    fn emptiest_corner(&self, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> SeriesLabelPosition {
        let w = x1 - x0;
        // Counts in the four corner boxes, 40 % of each axis, a sample of
        // at most ~10⁴ points per series.
        let mut counts = [0usize; 4];
        for s in &self.series {
            let stride = (s.points.len() / 10_000).max(1);
            for &(x, y) in s.points.iter().step_by(stride) {
                let y = if self.log_y && y > 0.0 { y.ln() } else { y };
                let (lo, hi) = if self.log_y {
                    (y0.max(f64::MIN_POSITIVE).ln(), y1.ln())
                } else {
                    (y0, y1)
                };
                let u = (x - x0) / w;
                let v = (y - lo) / (hi - lo);
                let (left, right, low, high) = (u < 0.4, u > 0.6, v < 0.4, v > 0.6);
                counts[0] += usize::from(high && right);
                counts[1] += usize::from(high && left);
                counts[2] += usize::from(low && right);
                counts[3] += usize::from(low && left);
            }
        }
        let best = (0..4).min_by_key(|&k| counts[k]).unwrap_or(0);
        [
            SeriesLabelPosition::UpperRight,
            SeriesLabelPosition::UpperLeft,
            SeriesLabelPosition::LowerRight,
            SeriesLabelPosition::LowerLeft,
        ][best]
            .clone()
    }

    fn bounds(&self) -> Option<((f64, f64), (f64, f64))> {
        let dots = self.dots.iter().map(|d| &d.1);
        let pts = self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .chain(dots)
            .filter(|(x, y)| x.is_finite() && y.is_finite() && (!self.log_y || *y > 0.0));
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if !(x0.is_finite() && y0.is_finite()) {
            return None;
        }
        let pad = |lo: f64, hi: f64| {
            let d = (hi - lo).abs().max(1e-12 * lo.abs().max(1.0));
            (lo - 0.05 * d, hi + 0.05 * d)
        };
        let (mut xr, mut yr) = (pad(x0, x1), if self.log_y { (y0 / 2.0, y1 * 2.0) } else { pad(y0, y1) });
        if self.equal_aspect {
            // Widen the narrower range so one unit has the same length on both axes.
            let aspect = (SIZE.0 - 120) as f64 / (SIZE.1 - 120) as f64;
            let (w, h) = (xr.1 - xr.0, yr.1 - yr.0);
            if w / h < aspect {
                let c = 0.5 * (xr.0 + xr.1);
                xr = (c - 0.5 * h * aspect, c + 0.5 * h * aspect);
            } else {
                let c = 0.5 * (yr.0 + yr.1);
                yr = (c - 0.5 * w / aspect, c + 0.5 * w / aspect);
            }
        }
        Some((xr, yr))
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(err)?;
        let Some(((x0, x1), (y0, y1))) = self.bounds() else {
            return Err("no finite data to plot".into());
        };
        let mut builder = ChartBuilder::on(root);
        builder
            .caption(&self.title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(80);
        macro_rules! finish {
            ($chart:expr) => {{
                let mut chart = $chart;
                let log_y = self.log_y;
                // A tick that is zero up to rounding (−2.2e-16) reads 0.
                let (x_span, y_span) = (x1 - x0, y1 - y0);
                let y_fmt = move |v: &f64| {
                    if log_y {
                        format!("{v:.0e}")
                    } else {
                        tick(if v.abs() < 1e-9 * y_span { 0.0 } else { *v })
                    }
                };
                let x_fmt = move |v: &f64| tick(if v.abs() < 1e-9 * x_span { 0.0 } else { *v });
                chart
                    .configure_mesh()
                    .x_desc(self.x_label.as_str())
                    .y_desc(self.y_label.as_str())
                    .y_label_formatter(&y_fmt)
                    .x_label_formatter(&x_fmt)
                    .label_style(("sans-serif", 15))
                    .axis_desc_style(("sans-serif", 17))
                    .bold_line_style(RGBColor(225, 225, 225))
                    .light_line_style(WHITE)
                    .draw()
                    .map_err(err)?;
                let (ylo, yhi) = (y0, y1);
                // Thousands of marker lines fill the plot and the file: at
                // most MAX_MARKERS, evenly chosen (the legend keeps the count).
                let stride = self.markers.len().div_ceil(MAX_MARKERS).max(1);
                for (k, &t) in self.markers.iter().enumerate().step_by(stride) {
                    let style = ShapeStyle::from(&RGBColor(148, 0, 211).mix(0.45)).stroke_width(1);
                    let s = chart
                        .draw_series(std::iter::once(PathElement::new(vec![(t, ylo), (t, yhi)], style)))
                        .map_err(err)?;
                    if k == 0 && !self.marker_name.is_empty() {
                        s.label(self.marker_name.as_str())
                            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
                    }
                }
                for (k, s) in self.series.iter().enumerate() {
                    let style = ShapeStyle::from(&color(s.color)).stroke_width(s.width);
                    // A scatter shows every point; a line only its envelope.
                    let points = if self.scatter {
                        std::borrow::Cow::Borrowed(&s.points[..])
                    } else {
                        crate::figures::thin(&s.points, crate::figures::MAX_POINTS)
                    };
                    // A colour an earlier series already has is drawn
                    // dashed, so that more series than colours stay apart.
                    let dashed = self.series[..k].iter().any(|o| o.color == s.color);
                    if self.scatter {
                        let dot = style.filled();
                        chart
                            .draw_series(points.iter().map(|&p| Circle::new(p, 2, dot)))
                            .map_err(err)?
                            .label(s.name.as_str())
                            .legend(move |(x, y)| Circle::new((x + 10, y), 4, dot));
                        continue;
                    }
                    let drawn = if dashed {
                        chart.draw_series(DashedLineSeries::new(points.iter().copied(), 8, 5, style))
                    } else {
                        chart.draw_series(LineSeries::new(points.iter().copied(), style))
                    };
                    let legend = move |(x, y): (i32, i32)| {
                        let end = if dashed { x + 8 } else { x + 20 };
                        PathElement::new(vec![(x, y), (end, y)], style)
                    };
                    drawn.map_err(err)?.label(s.name.as_str()).legend(legend);
                }
                for &(a, b) in &self.arrows {
                    let style = ShapeStyle::from(&RGBColor(200, 30, 30)).stroke_width(2);
                    chart
                        .draw_series(std::iter::once(PathElement::new(vec![a, b], style)))
                        .map_err(err)?;
                    chart
                        .draw_series(std::iter::once(Circle::new(b, 3, style.filled())))
                        .map_err(err)?;
                }
                for (name, at, rgb) in &self.dots {
                    let style = ShapeStyle::from(&color(*rgb)).filled();
                    chart
                        .draw_series(std::iter::once(Circle::new(*at, 6, style)))
                        .map_err(err)?
                        .label(name.as_str())
                        .legend(move |(x, y)| Circle::new((x + 10, y), 5, style));
                }
                chart
                    .configure_series_labels()
                    .position(self.emptiest_corner((x0, x1), (y0, y1)))
                    .background_style(WHITE.mix(0.85))
                    .border_style(RGBColor(180, 180, 180))
                    .label_font(("sans-serif", 14))
                    .draw()
                    .map_err(err)?;
            }};
        }
        if self.log_y {
            finish!(builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale()).map_err(err)?);
        } else {
            finish!(builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?);
        }
        Ok(())
    }
}

/// Most marker lines drawn in one chart.
const MAX_MARKERS: usize = 500;

/// Encodes an RGB buffer as PNG.
fn encode_png(rgb: &[u8], size: (u32, u32)) -> Result<Vec<u8>, String> {
    use image::ImageEncoder;
    let mut png = Vec::new();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(rgb, size.0, size.1, image::ColorType::Rgb8)
        .map_err(|e| e.to_string())?;
    Ok(png)
}

/// A tick label without the noise of binary fractions (`1.7999999999998`).
fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-3..1e6).contains(&a) {
        let s = format!("{v:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.2e}")
    }
}
