//! Plots (SVG and PNG, with a bundled font so PNG text renders on any machine).

use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Register the bundled font as `sans-serif` (once).
pub(crate) fn register_font() {
    REGISTER.call_once(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("the bundled font assets/DejaVuSans.ttf is valid"));
    });
}

/// `x` with three significant digits and no trailing float noise (a log axis' tick labels).
fn significant(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = 2 - x.abs().log10().floor() as i32;
    let scale = 10f64.powi(digits);
    let rounded = (x * scale).round() / scale;
    format!("{}", rounded)
}

/// A named series of points.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// A line chart with markers, the x axis logarithmic (pressures).
pub struct Chart<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: &'a [Series],
}

#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {message}")]
pub struct PlotError {
    pub path: String,
    pub message: String,
}

impl Chart<'_> {
    /// Write `stem.svg` and `stem.png`.
    pub fn save(&self, stem: &Path) -> Result<(), PlotError> {
        register_font();
        let svg = stem.with_extension("svg");
        let png = stem.with_extension("png");
        let err = |path: &Path, e: String| PlotError {
            path: path.display().to_string(),
            message: e,
        };
        {
            let root = SVGBackend::new(&svg, (900, 600)).into_drawing_area();
            self.draw(root).map_err(|e| err(&svg, e))?;
        }
        {
            let root = BitMapBackend::new(&png, (900, 600)).into_drawing_area();
            self.draw(root).map_err(|e| err(&png, e))?;
        }
        Ok(())
    }

    fn draw<B: DrawingBackend>(
        &self,
        root: DrawingArea<B, plotters::coord::Shift>,
    ) -> Result<(), String> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let points = self.series.iter().flat_map(|s| s.points.iter());
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for &(x, y) in points {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if !(x0.is_finite() && y0.is_finite()) {
            return Err("no finite point to plot".into());
        }
        let pad = 0.05 * (y1 - y0).max(1e-9);
        let (y0, y1) = (y0 - pad, y1 + pad);
        let mut builder = ChartBuilder::on(&root);
        builder
            .caption(self.title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70);
        let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
        let (x0, x1) = (x0 / 1.2, x1 * 1.2);
        let mut chart = builder
            .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_label_formatter(&|x| significant(*x))
            .x_desc(self.x_label)
            .y_desc(self.y_label)
            .label_style(("sans-serif", 16))
            .draw()
            .map_err(|x| e(&x))?;
        for (k, s) in self.series.iter().enumerate() {
            let c = colors[k % colors.len()];
            chart
                .draw_series(LineSeries::new(s.points.iter().cloned(), c.stroke_width(2)))
                .map_err(|x| e(&x))?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
            chart
                .draw_series(s.points.iter().map(|&p| Circle::new(p, 3, c.filled())))
                .map_err(|x| e(&x))?;
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 16))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
        Ok(())
    }
}

/// Draw two columns of a CSV table (written by [`super::table::write_csv`] or any plain CSV) as a
/// chart with a logarithmic x axis: one series per distinct value of the column `series` (or one series
/// named after `y`), points in the table's order within a series, rows with an empty or non-numeric
/// cell skipped. Writes `out.svg` and `out.png`.
pub fn plot_table(
    csv: &Path,
    x: &str,
    y: &str,
    series: Option<&str>,
    title: &str,
    out: &Path,
) -> Result<(), PlotError> {
    let err = |message: String| PlotError {
        path: csv.display().to_string(),
        message,
    };
    let (header, rows) = super::table::read_csv(csv).map_err(|e| err(e.to_string()))?;
    let column = |name: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| {
            err(format!(
                "no column `{name}` (the columns are {})",
                header.join(", ")
            ))
        })
    };
    let (cx, cy) = (column(x)?, column(y)?);
    let cs = series.map(column).transpose()?;
    let mut all: Vec<Series> = Vec::new();
    for row in &rows {
        let value = |c: usize| row.get(c).and_then(|s| s.trim().parse::<f64>().ok());
        let (Some(px), Some(py)) = (value(cx), value(cy)) else {
            continue;
        };
        if px <= 0.0 || !px.is_finite() || !py.is_finite() {
            continue;
        }
        let label = match cs {
            Some(c) => row.get(c).cloned().unwrap_or_default(),
            None => y.to_string(),
        };
        match all.iter_mut().find(|s| s.label == label) {
            Some(s) => s.points.push((px, py)),
            None => all.push(Series {
                label,
                points: vec![(px, py)],
            }),
        }
    }
    let x_label = format!("{x} (log scale)");
    Chart {
        title,
        x_label: &x_label,
        y_label: y,
        series: &all,
    }
    .save(out)
}
