//! The figures of an analysis (docs/MODEL.md section 8), each written as SVG and PNG (bundled font, see
//! [`crate::io::plot`]), atomically:
//! - [`ForceNetwork`]: a configuration with its contact forces, like Figs. 1 and 2 of the paper: the
//!   disks as grey outlines, each contact a segment between the two centres (minimum image, drawn at both
//!   ends where it crosses the cell's edge), red when compressive, green when tensile, with a width growing
//!   linearly with `|F_N|` (1 to 8 pixels at the largest `|F_N|` of the state), blue and thin when the
//!   force vanishes (`|F_N| <= f_v`, the threshold of [`crate::analysis::structure`]);
//! - [`Plot`]: curves with markers, lines or dashed lines and optional error bars, each axis linear or
//!   logarithmic: the consolidation curve `1/Phi` against `P*` (log scale, i.e. `ln P*`) with the fits
//!   (Fig. 3), and `I(k)` in log-log for several pressures (Fig. 4).

use crate::analysis::structure::InteractingPair;
use crate::io::plot::{register_font, PlotError};
use crate::io::snapshot::write_atomic;
use crate::model::Packing;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// How a curve is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Style {
    Markers,
    Line,
    Dashed,
    LineMarkers,
}

/// One curve of a [`Plot`]; `errors` (if any) are symmetric error bars on `y`, one per point.
#[derive(Clone, Debug)]
pub struct Curve {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub errors: Option<Vec<f64>>,
    pub style: Style,
    /// Index into the palette.
    pub color: usize,
}

/// A chart of curves with linear or logarithmic axes.
pub struct Plot<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub log_x: bool,
    pub log_y: bool,
    pub curves: &'a [Curve],
}

/// Colours of curves; the last (light grey) is for the individual samples behind a mean.
pub const PALETTE: [RGBColor; 9] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
    RGBColor(140, 86, 75),
    RGBColor(0, 0, 0),
    RGBColor(175, 175, 175),
];

/// Draws a figure into an SVG drawing area.
type SvgDrawer<'a> = &'a dyn for<'b> Fn(DrawingArea<SVGBackend<'b>, Shift>) -> Result<(), String>;
/// Draws a figure into a bitmap drawing area.
type PngDrawer<'a> =
    &'a dyn for<'b> Fn(DrawingArea<BitMapBackend<'b>, Shift>) -> Result<(), String>;

/// Draw with `draw` into `stem.svg` and `stem.png` (`size` in pixels), each written atomically.
fn save_both(
    stem: &Path,
    size: (u32, u32),
    draw: SvgDrawer,
    draw_png: PngDrawer,
) -> Result<(), PlotError> {
    register_font();
    // Append the extension (a stem such as `forces-0.0100` has a dot of its own).
    let with_ext = |ext: &str| {
        let mut name = stem.as_os_str().to_owned();
        name.push(ext);
        std::path::PathBuf::from(name)
    };
    let (svg, png) = (with_ext(".svg"), with_ext(".png"));
    let err = |path: &Path, message: String| PlotError {
        path: path.display().to_string(),
        message,
    };
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        draw(root).map_err(|e| err(&svg, e))?;
    }
    write_atomic(&svg, text.as_bytes()).map_err(|e| err(&svg, e.to_string()))?;
    let name = png
        .file_stem()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp = png.with_file_name(format!(".{name}.tmp-{}.png", std::process::id()));
    {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        draw_png(root).map_err(|e| err(&png, e))?;
    }
    std::fs::rename(&tmp, &png).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        err(&png, e.to_string())
    })
}

/// Tick label of a log axis drawn in `log10` units: the value itself.
fn power_label(v: f64) -> String {
    let x = 10f64.powf(v);
    if (1e-3..1e4).contains(&x) {
        let digits = (2.0 - x.log10().floor()).max(0.0) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.1e}")
    }
}

impl Plot<'_> {
    /// Write `stem.svg` and `stem.png`.
    pub fn save(&self, stem: &Path) -> Result<(), PlotError> {
        save_both(stem, (900, 650), &|r| self.draw(r), &|r| self.draw(r))
    }

    fn tx(&self, x: f64) -> f64 {
        if self.log_x {
            x.log10()
        } else {
            x
        }
    }

    fn ty(&self, y: f64) -> f64 {
        if self.log_y {
            y.log10()
        } else {
            y
        }
    }

    fn draw<B: DrawingBackend>(&self, root: DrawingArea<B, Shift>) -> Result<(), String> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let usable = |&(x, y): &(f64, f64)| {
            x.is_finite() && y.is_finite() && (!self.log_x || x > 0.0) && (!self.log_y || y > 0.0)
        };
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for c in self.curves {
            for (i, p) in c.points.iter().enumerate().filter(|(_, p)| usable(p)) {
                let (x, y) = (self.tx(p.0), self.ty(p.1));
                let dy = c.errors.as_ref().map_or(0.0, |e| e[i]);
                let (lo, hi) = if dy.is_finite() && dy > 0.0 {
                    (self.ty((p.1 - dy).max(p.1 * 0.5)), self.ty(p.1 + dy))
                } else {
                    (y, y)
                };
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(lo);
                y1 = y1.max(hi);
            }
        }
        if !(x0.is_finite() && y0.is_finite()) {
            return Err("no finite point to plot".into());
        }
        let (px, py) = (
            0.04 * (x1 - x0).max(1e-9),
            0.06 * (y1 - y0).max(1e-9 * y0.abs().max(1e-9)),
        );
        let mut chart = ChartBuilder::on(&root)
            .caption(self.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(80)
            .build_cartesian_2d((x0 - px)..(x1 + px), (y0 - py)..(y1 + py))
            .map_err(|x| e(&x))?;
        let (log_x, log_y) = (self.log_x, self.log_y);
        let fx = move |v: &f64| {
            if log_x {
                power_label(*v)
            } else {
                format!("{v}")
            }
        };
        let fy = move |v: &f64| {
            if log_y {
                power_label(*v)
            } else {
                format!("{v:.3}")
            }
        };
        chart
            .configure_mesh()
            .x_desc(self.x_label)
            .y_desc(self.y_label)
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .draw()
            .map_err(|x| e(&x))?;
        for c in self.curves {
            let color = PALETTE[c.color % PALETTE.len()];
            let pts: Vec<(f64, f64)> = c
                .points
                .iter()
                .filter(|p| usable(p))
                .map(|p| (self.tx(p.0), self.ty(p.1)))
                .collect();
            let legend_style = color.stroke_width(2);
            let anno = match c.style {
                Style::Line | Style::LineMarkers => chart
                    .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                    .map_err(|x| e(&x))?,
                Style::Dashed => chart
                    .draw_series(DashedLineSeries::new(
                        pts.clone(),
                        8,
                        5,
                        color.stroke_width(2),
                    ))
                    .map_err(|x| e(&x))?,
                Style::Markers => chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                    .map_err(|x| e(&x))?,
            };
            // The legend draws each curve as the chart does: a dot, a line, or a broken line.
            if !c.label.is_empty() {
                let anno = anno.label(c.label.clone());
                match c.style {
                    Style::Markers => {
                        anno.legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
                    }
                    Style::Dashed => {
                        anno.legend(move |(x, y)| {
                            EmptyElement::at((x, y))
                                + PathElement::new(vec![(0, 0), (8, 0)], legend_style)
                                + PathElement::new(vec![(12, 0), (20, 0)], legend_style)
                        });
                    }
                    Style::Line | Style::LineMarkers => {
                        anno.legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], legend_style)
                        });
                    }
                }
            }
            if c.style == Style::LineMarkers {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                    .map_err(|x| e(&x))?;
            }
            if let Some(errors) = &c.errors {
                let bars: Vec<_> = c
                    .points
                    .iter()
                    .zip(errors)
                    .filter(|(p, d)| usable(p) && d.is_finite() && **d > 0.0)
                    .map(|(p, d)| {
                        let x = self.tx(p.0);
                        let lo = self.ty((p.1 - d).max(p.1 * 0.5));
                        PathElement::new(
                            vec![(x, lo), (x, self.ty(p.1 + d))],
                            color.stroke_width(1),
                        )
                    })
                    .collect();
                chart.draw_series(bars).map_err(|x| e(&x))?;
            }
        }
        if self.curves.iter().any(|c| !c.label.is_empty()) {
            chart
                .configure_series_labels()
                .label_font(("sans-serif", 15))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|x| e(&x))?;
        }
        root.present().map_err(|x| e(&x))?;
        Ok(())
    }
}

/// A packing with its contact forces (module docs).
pub struct ForceNetwork<'a> {
    pub title: &'a str,
    pub packing: &'a Packing,
    /// The interacting pairs of the state; only closed contacts are drawn.
    pub pairs: &'a [InteractingPair],
    /// `f_v`: forces with `|F_N| <= f_v` are drawn as vanishing.
    pub vanishing_threshold: f64,
}

impl ForceNetwork<'_> {
    /// Write `stem.svg` and `stem.png`.
    pub fn save(&self, stem: &Path) -> Result<(), PlotError> {
        let [l1, l2] = self.packing.cell.lengths;
        let width = 900u32;
        let height = ((width - 110) as f64 * l2 / l1) as u32 + 110;
        save_both(
            stem,
            (width, height.clamp(300, 2000)),
            &|r| self.draw(r),
            &|r| self.draw(r),
        )
    }

    fn draw<B: DrawingBackend>(&self, root: DrawingArea<B, Shift>) -> Result<(), String> {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let [l1, l2] = self.packing.cell.lengths;
        let mut chart = ChartBuilder::on(&root)
            .caption(self.title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..l1, 0.0..l2)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x / a")
            .y_desc("y / a")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|x| e(&x))?;
        let (w_px, _) = chart.plotting_area().dim_in_pixel();
        let scale = w_px as f64 / l1;
        let grey = RGBColor(150, 150, 150);
        let n = self.packing.len();
        let mut disks = Vec::with_capacity(n);
        for i in 0..n {
            let r = self.packing.real_position(i);
            let radius = ((self.packing.grains.radius[i] * scale).round() as i32).max(1);
            disks.push(Circle::new((r[0], r[1]), radius, grey.stroke_width(1)));
        }
        chart.draw_series(disks).map_err(|x| e(&x))?;
        let contacts: Vec<&InteractingPair> =
            self.pairs.iter().filter(|p| p.in_contact()).collect();
        let largest = contacts
            .iter()
            .map(|p| p.normal_force.abs())
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        let blue = RGBColor(30, 60, 220);
        let red = RGBColor(220, 20, 20);
        let green = RGBColor(0, 160, 0);
        // Vanishing forces first, then the others by increasing |F_N| (the strong ones on top).
        let mut order: Vec<&&InteractingPair> = contacts.iter().collect();
        order.sort_by(|a, b| a.normal_force.abs().total_cmp(&b.normal_force.abs()));
        let mut segments = Vec::with_capacity(2 * order.len());
        for p in order {
            let f = p.normal_force;
            let style = if f.abs() <= self.vanishing_threshold {
                blue.stroke_width(1)
            } else {
                let width = 1 + (7.0 * f.abs() / largest).round() as u32;
                if f > 0.0 {
                    red.stroke_width(width)
                } else {
                    green.stroke_width(width)
                }
            };
            let ri = self.packing.real_position(p.i as usize);
            let rj = self.packing.real_position(p.j as usize);
            let end = [ri[0] + p.branch[0], ri[1] + p.branch[1]];
            segments.push(PathElement::new(
                vec![(ri[0], ri[1]), (end[0], end[1])],
                style,
            ));
            if !(0.0..=l1).contains(&end[0]) || !(0.0..=l2).contains(&end[1]) {
                let start = [rj[0] - p.branch[0], rj[1] - p.branch[1]];
                segments.push(PathElement::new(
                    vec![(start[0], start[1]), (rj[0], rj[1])],
                    style,
                ));
            }
        }
        chart.draw_series(segments).map_err(|x| e(&x))?;
        // The colour legend: one entry per kind of contact force.
        for (label, color) in [
            ("compressive F_N (width ~ |F_N|)", red),
            ("tensile F_N", green),
            ("vanishing |F_N|", blue),
        ] {
            chart
                .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                .map_err(|x| e(&x))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
        Ok(())
    }
}
