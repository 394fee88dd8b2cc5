//! The figure of `contingency plan`: power against the number of infants, each point with
//! its Wilson 95 % interval, the power sought and α as dashed lines.

use super::{FAMILY, Figure, PlotError, both_formats, legend_at};
use crate::plots::DrawFailed;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// What the figure shows.
pub struct PowerFigure<'a> {
    /// The title.
    pub title: String,
    /// (N, power, its interval) per N.
    pub points: &'a [(u32, f64, [f64; 2])],
    /// The power sought.
    pub target: f64,
    /// The significance level.
    pub alpha: f64,
}

impl Figure for PowerFigure<'_> {
    const SIZE: (u32, u32) = (800, 520);

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawFailed> {
        let e = |x: &dyn std::fmt::Display| DrawFailed::of(x);
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let max_n = self.points.iter().map(|p| p.0).max().unwrap_or(1) as f64;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FAMILY, 20))
            .margin(14)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..max_n * 1.08, 0.0..1.0)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_label_formatter(&|x| format!("{x:.0}"))
            .x_desc("infants (per arm, between)")
            .y_desc("power")
            .label_style((FAMILY, 14))
            .draw()
            .map_err(|x| e(&x))?;
        let blue = RGBColor(0x4c, 0x72, 0xb0);
        let line = |y: f64| [(0.0, y), (max_n * 1.08, y)];
        for (y, label, colour) in [
            (
                self.target,
                format!("power sought {}", self.target),
                RGBColor(0x55, 0xa8, 0x68),
            ),
            (
                self.alpha,
                format!("α = {}", self.alpha),
                RGBColor(0xc4, 0x4e, 0x52),
            ),
        ] {
            chart
                .draw_series(DashedLineSeries::new(line(y), 6, 4, colour.stroke_width(2)))
                .map_err(|x| e(&x))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 14, y)], colour.stroke_width(2))
                });
        }
        let points: Vec<(f64, f64)> = self
            .points
            .iter()
            .map(|(n, p, _)| (f64::from(*n), *p))
            .collect();
        chart
            .draw_series(LineSeries::new(points.clone(), blue.stroke_width(2)))
            .map_err(|x| e(&x))?
            .label("power (Wilson 95 %)")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 14, y)], blue.stroke_width(2)));
        chart
            .draw_series(self.points.iter().map(|(n, _, [lo, hi])| {
                PathElement::new(
                    [(f64::from(*n), *lo), (f64::from(*n), *hi)],
                    BLACK.stroke_width(1),
                )
            }))
            .map_err(|x| e(&x))?;
        chart
            .draw_series(points.iter().map(|p| Circle::new(*p, 4, blue.filled())))
            .map_err(|x| e(&x))?;
        // Middle right: a power curve runs along the top or, under the null, the bottom.
        legend_at(&mut chart, SeriesLabelPosition::MiddleRight)
    }
}

/// Draws `figure` into `stem.png` and `stem.svg`; returns both paths.
pub fn power_curve(stem: &Path, figure: &PowerFigure<'_>) -> Result<[PathBuf; 2], PlotError> {
    both_formats(stem, figure)
}
