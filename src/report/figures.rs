//! The report's figures, PNG and SVG in `sim`'s look ([`crate::plots`]): the session's
//! timeline, movement rates per minute by phase, peak distributions per phase against the
//! profile, and the level of each segment.

use super::outcome::{PHASES, SessionReport, peaks_of};
use super::record::Record;
use super::timeline::{RowFile, Timeline};
use crate::pipeline::Outcome;
use crate::plots::{DrawFailed, FAMILY, Figure, PlotError, both_formats, cluster_colour};
use contingency_model::groups::Peaks;
use contingency_model::{LEVEL_NAMES, LEVELS};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The shading of a phase.
fn phase_colour(phase: &str) -> RGBColor {
    match phase {
        "baseline" => RGBColor(0xdc, 0xe6, 0xf2),
        "demonstration" => RGBColor(0xf6, 0xe7, 0xc1),
        "contingency" => RGBColor(0xdd, 0xf0, 0xdd),
        _ => RGBColor(0xe8, 0xe8, 0xe8),
    }
}

/// The colour of a phase's bars.
fn phase_bar_colour(phase: &str) -> RGBColor {
    match phase {
        "baseline" => RGBColor(0x4c, 0x72, 0xb0),
        "contingency" => RGBColor(0x2c, 0xa0, 0x2c),
        _ => RGBColor(0x80, 0x80, 0x80),
    }
}

/// The colour of a movement's outcome.
fn outcome_colour(outcome: Outcome) -> RGBColor {
    match outcome {
        Outcome::Rewarded => RGBColor(0x2c, 0xa0, 0x2c),
        Outcome::BelowThreshold => RGBColor(0x1f, 0x77, 0xb4),
        Outcome::RobotBusy => RGBColor(0xff, 0x7f, 0x0e),
        Outcome::Paused => RGBColor(0x30, 0x30, 0x30),
        _ => RGBColor(0x80, 0x80, 0x80),
    }
}

fn err(x: impl std::fmt::Display) -> DrawFailed {
    DrawFailed::of(x)
}

/// The session's timeline: phases shaded, pauses darker, movement peaks coloured by
/// outcome, θ as steps, reward kicks as ticks, marks as lines.
struct TimelineFigure<'a> {
    record: &'a Record,
    timeline: &'a Timeline,
}

impl Figure for TimelineFigure<'_> {
    const SIZE: (u32, u32) = (1200, 480);

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawFailed> {
        let (r, t) = (self.record, self.timeline);
        let top_peak = r
            .movements
            .iter()
            .map(|m| f64::from(m.peak_mps2))
            .fold(0.0, f64::max);
        let top_theta = r
            .segments
            .iter()
            .map(|s| f64::from(s.threshold))
            .fold(0.0, f64::max);
        let y_top = top_peak.max(top_theta).max(5.0) * 1.3;
        let x_end = t.end_s.max(1.0);
        root.fill(&WHITE).map_err(err)?;
        let infant = crate::text::printable(&r.info.infant);
        let title = format!("{infant}: session timeline ({})", r.info.ended);
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FAMILY, 22))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..x_end, 0.0..y_top)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc("session time, s")
            .y_desc("movement peak, m/s²")
            .label_style((FAMILY, 14))
            .draw()
            .map_err(err)?;
        for (i, (phase, span)) in t.phases.iter().enumerate() {
            let shade = Rectangle::new(
                [(span.from_s, 0.0), (span.to_s, y_top)],
                phase_colour(phase).filled(),
            );
            chart.draw_series([shade]).map_err(err)?;
            let y = y_top * if i % 2 == 0 { 0.97 } else { 0.93 };
            let label = Text::new(phase.clone(), (span.from_s + 2.0, y), (FAMILY, 13));
            chart.draw_series([label]).map_err(err)?;
        }
        let pauses = t
            .pauses
            .iter()
            .map(|p| Rectangle::new([(p.from_s, 0.0), (p.to_s, y_top)], BLACK.mix(0.18).filled()));
        chart.draw_series(pauses).map_err(err)?;
        self.draw_points(&mut chart, y_top)?;
        legend(&mut chart)
    }
}

impl TimelineFigure<'_> {
    /// Movements, θ steps, kicks and marks over the shading.
    fn draw_points<'a, DB: DrawingBackend + 'a>(
        &self,
        chart: &mut Chart<'a, DB>,
        y_top: f64,
    ) -> Result<(), DrawFailed> {
        let (r, t) = (self.record, self.timeline);
        let theta = r.segments.iter().enumerate().map(|(i, s)| {
            let from = t.row_s(RowFile::Segments, i, s.start_us);
            let to = t.row_s(RowFile::Segments, i, s.end_us);
            let th = f64::from(s.threshold);
            PathElement::new([(from, th), (to, th)], BLACK.stroke_width(2))
        });
        chart.draw_series(theta).map_err(err)?;
        let kicks = r.rewards.iter().enumerate().map(|(i, k)| {
            let x = t.row_s(RowFile::Rewards, i, k.trigger_us);
            PathElement::new(
                [(x, 0.0), (x, y_top * 0.04)],
                RGBColor(0xd6, 0x27, 0x28).stroke_width(1),
            )
        });
        chart.draw_series(kicks).map_err(err)?;
        let points = r.movements.iter().enumerate().map(|(i, m)| {
            let x = t.row_s(RowFile::Movements, i, m.t_peak_us);
            Circle::new(
                (x, f64::from(m.peak_mps2)),
                3,
                outcome_colour(m.outcome).filled(),
            )
        });
        chart.draw_series(points).map_err(err)?;
        for (x, text) in &t.marks {
            let line = PathElement::new([(*x, 0.0), (*x, y_top * 0.9)], BLACK.stroke_width(1));
            chart.draw_series([line]).map_err(err)?;
            let text = crate::text::printable(text);
            let note = Text::new(format!("▸ {text}"), (*x + 1.0, y_top * 0.9), (FAMILY, 13));
            chart.draw_series([note]).map_err(err)?;
        }
        Ok(())
    }
}

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The outcome colours' legend, and θ's and the kicks'.
fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>) -> Result<(), DrawFailed> {
    let entries = [
        (Outcome::Rewarded, "rewarded"),
        (Outcome::BelowThreshold, "below θ"),
        (Outcome::RobotBusy, "robot busy"),
        (Outcome::OutsideContingency, "baseline / extinction"),
        (Outcome::Paused, "paused"),
    ];
    for (outcome, name) in entries {
        chart
            .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| Circle::new((x + 6, y), 4, outcome_colour(outcome).filled()));
    }
    chart
        .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
        .map_err(err)?
        .label("θ of the segment; red ticks: kicks")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 12, y)], BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::Coordinate(660, 36))
        .label_font((FAMILY, 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

/// Movements per minute through the session, bars coloured by phase, each phase's mean rate
/// as a line.
struct RatesFigure<'a> {
    report: &'a SessionReport,
}

impl Figure for RatesFigure<'_> {
    const SIZE: (u32, u32) = (960, 400);

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawFailed> {
        let p = &self.report.phases;
        let phases = [
            ("baseline", &p.baseline),
            ("contingency", &p.contingency),
            ("extinction", &p.extinction),
        ];
        let n: usize = phases.iter().map(|(_, o)| o.per_minute.len()).sum();
        let y_top = phases
            .iter()
            .flat_map(|(_, o)| o.per_minute.iter().copied().chain([o.per_min]))
            .fold(1.0, f64::max)
            * 1.15;
        root.fill(&WHITE).map_err(err)?;
        let ratio = self
            .report
            .learning_ratio
            .map_or("-".into(), |r| format!("{r:.2}"));
        let title = format!("movements per minute by phase (learning ratio {ratio})");
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FAMILY, 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..(n.max(1) as f64), 0.0..y_top)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc("minute of unpaused phase time")
            .y_desc("movements / min")
            .label_style((FAMILY, 14))
            .draw()
            .map_err(err)?;
        let mut x = 0.0;
        for (name, outcome) in phases {
            let start = x;
            let colour = phase_bar_colour(name);
            let bars = outcome.per_minute.iter().enumerate().map(|(i, &v)| {
                let lo = start + i as f64;
                Rectangle::new([(lo + 0.1, 0.0), (lo + 0.9, v)], colour.mix(0.6).filled())
            });
            chart.draw_series(bars).map_err(err)?;
            x += outcome.per_minute.len() as f64;
            let mean = PathElement::new(
                [(start, outcome.per_min), (x, outcome.per_min)],
                BLACK.stroke_width(2),
            );
            chart.draw_series([mean]).map_err(err)?;
            let label = format!("{name} {:.1}/min", outcome.per_min);
            chart
                .draw_series([Text::new(
                    label,
                    (start + 0.1, outcome.per_min + y_top * 0.03),
                    (FAMILY, 13),
                )])
                .map_err(err)?;
        }
        Ok(())
    }
}

/// Histograms of the peaks of each phase against the profile's fitted density and levels.
struct PeaksFigure<'a> {
    record: &'a Record,
}

impl Figure for PeaksFigure<'_> {
    const SIZE: (u32, u32) = (1200, 380);

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawFailed> {
        root.fill(&WHITE).map_err(err)?;
        let profile = &self.record.info.profile;
        let peaks = profile.peaks();
        let thresholds = profile.thresholds.values;
        let all: Vec<Vec<f64>> = PHASES.iter().map(|p| peaks_of(self.record, p)).collect();
        let top = all
            .iter()
            .flatten()
            .copied()
            .fold(thresholds[LEVELS - 1] * 1.15, f64::max);
        let panels = root.split_evenly((1, PHASES.len()));
        for ((panel, name), sample) in panels.iter().zip(PHASES).zip(&all) {
            draw_histogram(panel, name, sample, &peaks, &thresholds, top)?;
        }
        Ok(())
    }
}

/// Bins of a phase's histogram.
const BINS: usize = 30;

fn draw_histogram<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    name: &str,
    sample: &[f64],
    peaks: &Peaks,
    thresholds: &[f64; LEVELS],
    top: f64,
) -> Result<(), DrawFailed> {
    let floor = peaks.floor();
    let width = (top - floor).max(1.0) / BINS as f64;
    let mut counts = [0u32; BINS];
    for &p in sample.iter().filter(|p| **p >= floor) {
        counts[(((p - floor) / width) as usize).min(BINS - 1)] += 1;
    }
    let scale = sample.len() as f64 * width;
    let curve: Vec<(f64, f64)> = (0..=200)
        .map(|i| floor + (top - floor) * f64::from(i) / 200.0)
        .map(|x| (x, peaks.density(x) * scale))
        .collect();
    let y_top = counts
        .iter()
        .map(|c| f64::from(*c))
        .chain(curve.iter().skip(1).map(|p| p.1))
        .fold(1.0, f64::max)
        * 1.15;
    let mut chart = ChartBuilder::on(root)
        .caption(format!("{name}: {} movements", sample.len()), (FAMILY, 17))
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(44)
        .build_cartesian_2d(floor..top, 0.0..y_top)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_desc("peak, m/s²")
        .label_style((FAMILY, 12))
        .draw()
        .map_err(err)?;
    let level_of = |x: f64| thresholds.iter().rposition(|t| x >= *t).unwrap_or(0);
    let bars = counts.iter().enumerate().map(|(i, &c)| {
        let lo = floor + width * i as f64;
        Rectangle::new(
            [(lo, 0.0), (lo + width, f64::from(c))],
            cluster_colour(level_of(lo + width / 2.0))
                .mix(0.75)
                .filled(),
        )
    });
    chart.draw_series(bars).map_err(err)?;
    chart
        .draw_series(LineSeries::new(curve, BLACK.stroke_width(2)))
        .map_err(err)?;
    let lines = thresholds
        .iter()
        .map(|&t| PathElement::new([(t, 0.0), (t, y_top * 0.9)], BLACK.mix(0.6).stroke_width(1)));
    chart.draw_series(lines).map_err(err)?;
    Ok(())
}

/// The level of each segment (interrupted ones hollow), with θ.
struct LevelsFigure<'a> {
    record: &'a Record,
}

impl Figure for LevelsFigure<'_> {
    const SIZE: (u32, u32) = (960, 360);

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawFailed> {
        let segments = &self.record.segments;
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(root)
            .caption("level of each contingency segment", (FAMILY, 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(
                -0.5..(segments.len().max(1) as f64 - 0.5),
                -0.5..(LEVELS as f64 - 0.5),
            )
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc("segment")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_labels(LEVELS)
            .y_label_formatter(&|y| {
                LEVEL_NAMES
                    .get(y.round() as usize)
                    .copied()
                    .unwrap_or("")
                    .to_owned()
            })
            .label_style((FAMILY, 14))
            .draw()
            .map_err(err)?;
        let steps: Vec<(f64, f64)> = segments
            .iter()
            .map(|s| (f64::from(s.segment), s.level as f64))
            .collect();
        chart
            .draw_series(LineSeries::new(steps, BLACK.mix(0.5).stroke_width(1)))
            .map_err(err)?;
        for s in segments {
            let at = (f64::from(s.segment), s.level as f64);
            let colour = cluster_colour(s.level);
            let dot = if s.interrupted {
                Circle::new(at, 7, colour.stroke_width(2))
            } else {
                Circle::new(at, 7, colour.filled())
            };
            chart.draw_series([dot]).map_err(err)?;
            let label = Text::new(
                format!("{:.2}", s.threshold),
                (at.0 - 0.2, at.1 + 0.25),
                (FAMILY, 12),
            );
            chart.draw_series([label]).map_err(err)?;
        }
        Ok(())
    }
}

/// The four figures of a session, as `stem-timeline`, `stem-rates`, `stem-peaks` and
/// `stem-levels` (each `.png` and `.svg`); returns the SVG paths in that order.
pub fn draw_all(
    stem: &Path,
    record: &Record,
    timeline: &Timeline,
    report: &SessionReport,
) -> Result<Vec<PathBuf>, PlotError> {
    let named = |what: &str| {
        let mut name = stem.as_os_str().to_owned();
        name.push(format!("-{what}"));
        PathBuf::from(name)
    };
    let unverified = !report.verified;
    let svg = |files: [PathBuf; 2]| files[1].clone();
    Ok(vec![
        svg(marked(
            &named("timeline"),
            &TimelineFigure { record, timeline },
            unverified,
        )?),
        svg(marked(
            &named("rates"),
            &RatesFigure { report },
            unverified,
        )?),
        svg(marked(
            &named("peaks"),
            &PeaksFigure { record },
            unverified,
        )?),
        svg(marked(
            &named("levels"),
            &LevelsFigure { record },
            unverified,
        )?),
    ])
}

/// Draws `figure` in both formats, marked as drawn from a record that did not verify when
/// `unverified`.
fn marked<F: Figure>(stem: &Path, figure: &F, unverified: bool) -> Result<[PathBuf; 2], PlotError> {
    if unverified {
        both_formats(stem, &Unverified(figure))
    } else {
        both_formats(stem, figure)
    }
}

/// A figure of a damaged record (`report --accept-damaged`): a red note across its top.
struct Unverified<'a, F>(&'a F);

impl<F: Figure> Figure for Unverified<'_, F> {
    const SIZE: (u32, u32) = F::SIZE;

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawFailed> {
        self.0.draw(root)?;
        let style = TextStyle::from((FAMILY, 15).into_font()).color(&RED);
        let note = "UNVERIFIED RECORD: drawn from damaged data (see the findings)";
        root.draw(&Text::new(note, (6, 2), style))
            .map_err(DrawFailed::of)
    }
}
