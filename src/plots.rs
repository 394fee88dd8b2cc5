//! The figures of `contingency sim`, each written as PNG and as SVG: an infant's peak
//! histogram with its fitted density and k-means clusters, and a Q-table heatmap; and those
//! of `contingency study` ([`study`]).
//!
//! Text is drawn with a TrueType font read at run time (`CONTINGENCY_FONT`, or DejaVu Sans
//! where Debian's `fonts-dejavu-core` puts it), so no system font library is needed.

use crate::adaptation::agent::{Action, QTable, STATES, State};
use contingency_model::groups::Peaks;
use contingency_model::kmeans::Clustering;
use contingency_model::{LEVEL_NAMES, LEVELS};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

pub mod plan;
pub mod study;

/// The environment variable naming a TrueType font for the figures.
pub const FONT_VARIABLE: &str = "CONTINGENCY_FONT";

/// Where the font is looked for when `CONTINGENCY_FONT` is not set.
const FONT_CANDIDATES: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// The family name the figures ask for.
pub(crate) const FAMILY: &str = "sans-serif";

/// Why a figure was not written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotError {
    /// No usable font.
    #[error(
        "no font for the figures: set {FONT_VARIABLE} to a .ttf file or install fonts-dejavu-core ({0})"
    )]
    Font(String),
    /// Drawing or encoding failed.
    #[error("cannot draw {path}: {source}")]
    Draw {
        /// The figure's file.
        path: PathBuf,
        /// What the backend said.
        source: DrawFailed,
    },
}

/// What a plotting backend said when a figure could not be drawn: plotters' errors are
/// generic over the backend, so their text is what a figure keeps.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct DrawFailed(String);

impl DrawFailed {
    /// The backend's error `e`.
    pub(crate) fn of(e: impl std::fmt::Display) -> DrawFailed {
        DrawFailed(e.to_string())
    }
}

/// Registers the font once per process (the bytes are kept for the life of the process, as
/// the font registry requires); an error when there is none. A command calls it before it
/// writes anything, so a missing font leaves no partial output.
pub fn font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<Result<(), PlotError>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let candidates: Vec<PathBuf> = match std::env::var_os(FONT_VARIABLE) {
                Some(path) => vec![PathBuf::from(path)],
                None => FONT_CANDIDATES.iter().map(PathBuf::from).collect(),
            };
            let (path, bytes) = candidates
                .iter()
                .find_map(|p| std::fs::read(p).ok().map(|b| (p, b)))
                .ok_or_else(|| {
                    PlotError::Font(format!(
                        "none of {} readable",
                        candidates
                            .iter()
                            .map(|p| p.display().to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                })?;
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font(FAMILY, FontStyle::Normal, bytes)
                .map_err(|_| PlotError::Font(format!("{} is not a TrueType font", path.display())))
        })
        .clone()
}

/// A figure that can be drawn on any backend.
pub(crate) trait Figure {
    /// Size in pixels.
    const SIZE: (u32, u32);
    /// Draws the figure on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawFailed>;
}

/// Draws `figure` into `stem.png` and `stem.svg`; returns both paths.
pub(crate) fn both_formats<F: Figure>(stem: &Path, figure: &F) -> Result<[PathBuf; 2], PlotError> {
    fn one<DB: DrawingBackend, F: Figure>(
        root: DrawingArea<DB, Shift>,
        figure: &F,
        path: &Path,
    ) -> Result<(), PlotError> {
        let failed = |source: DrawFailed| PlotError::Draw {
            path: path.to_owned(),
            source,
        };
        figure.draw(&root).map_err(failed)?;
        root.present().map_err(|e| failed(DrawFailed::of(e)))
    }
    font()?;
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    one(
        BitMapBackend::new(&png, F::SIZE).into_drawing_area(),
        figure,
        &png,
    )?;
    one(
        SVGBackend::new(&svg, F::SIZE).into_drawing_area(),
        figure,
        &svg,
    )?;
    Ok([png, svg])
}

/// Draws the series' legend in the upper right corner, as most figures do.
pub(crate) fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
) -> Result<(), DrawFailed> {
    legend_at(chart, SeriesLabelPosition::UpperRight)
}

/// Draws the series' legend at `position`.
pub(crate) fn legend_at<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    position: SeriesLabelPosition,
) -> Result<(), DrawFailed> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FAMILY, 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(DrawFailed::of)
}

/// Colour of k-means cluster `i` (low to high).
pub(crate) fn cluster_colour(i: usize) -> RGBColor {
    const COLOURS: [RGBColor; LEVELS] = [
        RGBColor(0x4c, 0x72, 0xb0),
        RGBColor(0x55, 0xa8, 0x68),
        RGBColor(0xdd, 0x84, 0x52),
        RGBColor(0xc4, 0x4e, 0x52),
        RGBColor(0x81, 0x72, 0xb3),
    ];
    COLOURS[i % LEVELS]
}

/// What the peak figure shows.
pub struct PeakFigure<'a> {
    /// Infant id, for the title.
    pub infant: &'a str,
    /// The peaks drawn from the profile (the histogram).
    pub sample: &'a [f64],
    /// The profile's distribution (the density curve).
    pub peaks: &'a Peaks,
    /// Exact k-means of the sample (bar colours).
    pub clusters: &'a Clustering,
    /// The profile's thresholds Γ (vertical lines).
    pub thresholds: &'a [f64; LEVELS],
}

/// Bins of the peak histogram.
const BINS: usize = 60;

impl PeakFigure<'_> {
    /// The histogram's range: from the floor to past the highest threshold and nearly all
    /// of the distribution.
    fn range(&self) -> (f64, f64) {
        let floor = self.peaks.floor();
        let top = self
            .peaks
            .quantile(0.995)
            .max(self.thresholds[LEVELS - 1] * 1.1)
            .max(floor + 1.0);
        (floor, top)
    }

    /// The k-means cluster holding `x`.
    fn cluster_of(&self, x: f64) -> usize {
        self.clusters
            .upper
            .iter()
            .position(|&u| x <= u)
            .unwrap_or(LEVELS - 1)
    }
}

impl Figure for PeakFigure<'_> {
    const SIZE: (u32, u32) = (960, 540);

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawFailed> {
        let (floor, top) = self.range();
        let width = (top - floor) / BINS as f64;
        let mut counts = [0u32; BINS];
        for &p in self.sample {
            if p >= floor && p < top {
                counts[(((p - floor) / width) as usize).min(BINS - 1)] += 1;
            }
        }
        let scale = self.sample.len() as f64 * width;
        let curve: Vec<(f64, f64)> = (0..=400)
            .map(|i| {
                let x = floor + (top - floor) * f64::from(i) / 400.0;
                (x, self.peaks.density(x) * scale)
            })
            .collect();
        let y_top = counts
            .iter()
            .map(|&c| f64::from(c))
            .chain(curve.iter().skip(1).map(|p| p.1))
            .fold(1.0, f64::max)
            * 1.1;
        let e = |x: &dyn std::fmt::Display| DrawFailed::of(x);
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let title = format!(
            "{}: {} simulated peaks, fitted density, k-means clusters",
            self.infant,
            self.sample.len()
        );
        let mut chart = ChartBuilder::on(root)
            .caption(title, (FAMILY, 22))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(floor..top, 0.0..y_top)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc("peak acceleration, m/s²")
            .y_desc("peaks per bin")
            .label_style((FAMILY, 14))
            .draw()
            .map_err(|x| e(&x))?;
        for (cluster, name) in LEVEL_NAMES.iter().enumerate() {
            let bars = counts.iter().enumerate().filter_map(|(i, &c)| {
                let lo = floor + width * i as f64;
                (self.cluster_of(lo + width / 2.0) == cluster).then(|| {
                    Rectangle::new(
                        [(lo, 0.0), (lo + width, f64::from(c))],
                        cluster_colour(cluster).mix(0.75).filled(),
                    )
                })
            });
            chart
                .draw_series(bars)
                .map_err(|x| e(&x))?
                .label(format!(
                    "cluster {name}: centre {:.2}",
                    self.clusters.centers[cluster]
                ))
                .legend(move |(x, y)| {
                    Rectangle::new(
                        [(x, y - 5), (x + 12, y + 5)],
                        cluster_colour(cluster).filled(),
                    )
                });
        }
        chart
            .draw_series(LineSeries::new(curve, BLACK.stroke_width(2)))
            .map_err(|x| e(&x))?
            .label("fitted density × N × bin width")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 12, y)], BLACK.stroke_width(2)));
        for (level, &theta) in self.thresholds.iter().enumerate() {
            chart
                .draw_series([PathElement::new(
                    [(theta, 0.0), (theta, y_top * 0.8)],
                    BLACK.mix(0.6).stroke_width(1),
                )])
                .map_err(|x| e(&x))?;
            chart
                .draw_series([Text::new(
                    format!("θ{} {:.2}", level + 1, theta),
                    (theta, y_top * (0.83 + 0.03 * level as f64)),
                    (FAMILY, 13),
                )])
                .map_err(|x| e(&x))?;
        }
        legend(&mut chart)
    }
}

/// The peak histogram: bars coloured by k-means cluster, the fitted density scaled to counts,
/// and the profile's thresholds. Writes `stem.png` and `stem.svg`.
pub fn peak_histogram(stem: &Path, figure: &PeakFigure<'_>) -> Result<[PathBuf; 2], PlotError> {
    both_formats(stem, figure)
}

/// A colour from pale to deep blue for a share 0..1 of the way from the table's smallest to
/// its largest Q.
fn heat(share: f64) -> RGBColor {
    let s = share.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * s).round() as u8;
    RGBColor(lerp(247.0, 8.0), lerp(251.0, 48.0), lerp(255.0, 107.0))
}

/// What the Q-table figure shows.
pub struct QFigure<'a> {
    /// Infant id, for the title.
    pub infant: &'a str,
    /// The learned table.
    pub table: &'a QTable,
    /// Γ, for the row labels.
    pub thresholds: &'a [f64; LEVELS],
}

impl Figure for QFigure<'_> {
    const SIZE: (u32, u32) = (800, 500);

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawFailed> {
        // Colours span the available moves' values: Q of neighbouring moves differ by a few
        // percent, which a scale from 0 would hide.
        let available = (0..STATES).flat_map(|i| {
            let state = State::from_index(i);
            state.actions().map(move |a| self.table.q[i][a.index()])
        });
        let (lowest, largest) = available
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                (lo.min(q), hi.max(q))
            });
        let span = (largest - lowest).max(f64::EPSILON);
        let (left, top, cell_w, cell_h) = (290i32, 60i32, 150i32, 40i32);
        let e = |x: &dyn std::fmt::Display| DrawFailed::of(x);
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let text = |s: String, x: i32, y: i32, size: i32, colour: &RGBColor| {
            root.draw(&Text::new(
                s,
                (x, y),
                (FAMILY, size).into_font().color(colour),
            ))
            .map_err(|x| e(&x))
        };
        let title = format!("{}: Q-table (greedy move outlined)", self.infant);
        text(title, 20, 16, 22, &BLACK)?;
        for (c, action) in Action::ALL.iter().enumerate() {
            let x = left + cell_w * c as i32 + cell_w / 2 - 24;
            text(action.name().to_uppercase(), x, top - 24, 16, &BLACK)?;
        }
        for i in 0..STATES {
            let state = State::from_index(i);
            let y = top + cell_h * i as i32;
            let label = format!(
                "S{i} {} {} ({:.2}), {} visits",
                if state.disengaged {
                    "diseng."
                } else {
                    "engaged"
                },
                LEVEL_NAMES[state.level],
                self.thresholds[state.level],
                self.table.visits[i]
            );
            text(label, 12, y + cell_h / 2 - 8, 14, &BLACK)?;
            let greedy = self.table.greedy(state);
            for (c, action) in Action::ALL.iter().enumerate() {
                let x = left + cell_w * c as i32;
                let corners = [(x, y), (x + cell_w - 2, y + cell_h - 2)];
                let possible = action.apply(state.level).is_some();
                let q = self.table.q[i][action.index()];
                let share = (q - lowest) / span;
                let fill = if possible {
                    heat(share)
                } else {
                    RGBColor(200, 200, 200)
                };
                root.draw(&Rectangle::new(corners, fill.filled()))
                    .map_err(|x| e(&x))?;
                if possible && *action == greedy {
                    root.draw(&Rectangle::new(corners, RED.stroke_width(3)))
                        .map_err(|x| e(&x))?;
                }
                let ink = if share > 0.55 { WHITE } else { BLACK };
                let value = if possible {
                    format!("{q:.1}")
                } else {
                    "–".to_owned()
                };
                text(value, x + cell_w / 2 - 22, y + cell_h / 2 - 8, 15, &ink)?;
            }
        }
        Ok(())
    }
}

/// The Q-table as a heatmap in the paper's layout (rows S0–S9, columns UP STAY DOWN), each
/// cell labelled with its value, impossible moves grey and the greedy move outlined. Writes
/// `stem.png` and `stem.svg`.
pub fn qtable_heatmap(stem: &Path, figure: &QFigure<'_>) -> Result<[PathBuf; 2], PlotError> {
    both_formats(stem, figure)
}
