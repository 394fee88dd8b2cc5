//! The figure of `contingency study`: one outcome, every infant and policy, as grouped bars
//! with their 95 % intervals.

use super::{FAMILY, Figure, PlotError, both_formats, legend};
use crate::plots::DrawFailed;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// One bar: a mean and its 95 % interval.
pub type Bar = (f64, [f64; 2]);

/// What the figure shows.
pub struct StudyFigure<'a> {
    /// The title.
    pub title: String,
    /// The outcome, for the value axis.
    pub axis: &'a str,
    /// The infants, one group of bars each.
    pub infants: &'a [String],
    /// The policies, one bar (and colour) each within a group.
    pub policies: &'a [&'a str],
    /// `bars[infant][policy]`; none where the outcome is not defined.
    pub bars: &'a [Vec<Option<Bar>>],
}

/// A colour per policy, told apart in print and by most colour-blind readers.
const COLOURS: [RGBColor; 6] = [
    RGBColor(0x99, 0x99, 0x99),
    RGBColor(0x4c, 0x72, 0xb0),
    RGBColor(0x55, 0xa8, 0x68),
    RGBColor(0xdd, 0x84, 0x52),
    RGBColor(0xc4, 0x4e, 0x52),
    RGBColor(0x81, 0x72, 0xb3),
];

impl StudyFigure<'_> {
    /// The value axis: from 0 (or the lowest interval end) to above the highest.
    fn range(&self) -> (f64, f64) {
        let ends = self.bars.iter().flatten().flatten().flat_map(|(_, ci)| *ci);
        let (lo, hi) = ends.fold((0.0f64, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
        let span = (hi - lo).max(1e-9);
        (
            lo - if lo < 0.0 { 0.05 * span } else { 0.0 },
            hi + 0.25 * span,
        )
    }

    /// Where the bar of `policy` in the group of `infant` is centred, and its width.
    fn slot(&self, infant: usize, policy: usize) -> (f64, f64) {
        let n = self.policies.len().max(1) as f64;
        let width = 0.8 / n;
        (infant as f64 - 0.4 + width * (policy as f64 + 0.5), width)
    }
}

impl Figure for StudyFigure<'_> {
    const SIZE: (u32, u32) = (1200, 560);

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawFailed> {
        let e = |x: &dyn std::fmt::Display| DrawFailed::of(x);
        let (lo, hi) = self.range();
        let groups = self.infants.len();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FAMILY, 22))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(-0.5..groups as f64 - 0.5, lo..hi)
            .map_err(|x| e(&x))?;
        let names = |x: &f64| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                self.infants.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(groups)
            .x_label_formatter(&names)
            .y_desc(self.axis)
            .label_style((FAMILY, 14))
            .draw()
            .map_err(|x| e(&x))?;
        for (p, name) in self.policies.iter().enumerate() {
            let colour = COLOURS[p % COLOURS.len()];
            let mut shapes: Vec<PathElement<(f64, f64)>> = Vec::new();
            let mut boxes = Vec::new();
            for (i, bars) in self.bars.iter().enumerate() {
                let Some(Some((mean, [ci_lo, ci_hi]))) = bars.get(p) else {
                    continue;
                };
                let (x, w) = self.slot(i, p);
                boxes.push(Rectangle::new(
                    [(x - 0.45 * w, 0.0), (x + 0.45 * w, *mean)],
                    colour.mix(0.85).filled(),
                ));
                let cap = 0.2 * w;
                shapes.push(PathElement::new([(x, *ci_lo), (x, *ci_hi)], BLACK));
                for end in [*ci_lo, *ci_hi] {
                    shapes.push(PathElement::new([(x - cap, end), (x + cap, end)], BLACK));
                }
            }
            chart
                .draw_series(boxes)
                .map_err(|x| e(&x))?
                .label(*name)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
                });
            chart.draw_series(shapes).map_err(|x| e(&x))?;
        }
        legend(&mut chart)
    }
}

/// Draws `figure` into `stem.png` and `stem.svg`; returns both paths.
pub fn study_bars(stem: &Path, figure: &StudyFigure<'_>) -> Result<[PathBuf; 2], PlotError> {
    both_formats(stem, figure)
}
