//! Figures over one parameter: a panel per figure (saving, violation, signal changes, ...),
//! a line per series (e.g. per value of the study's other parameters), the spread over seeds
//! as error bars at each value or, over many close values such as epochs, as a shaded band.

use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::prelude::*;

use crate::canvas::{
    self, DrawError, Figure, GRID, GRID_BOLD, Mark, bad_input, finite_bounds, padded, series_color,
    text, tick,
};
use crate::{Result, Written};

/// One value of the parameter and the figure there.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPoint {
    pub x: f64,
    pub y: f64,
    /// Half-height of the error bar or band (e.g. half the range over seeds).
    pub spread: Option<f64>,
}

/// How the points' spread is drawn.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum SpreadStyle {
    /// An error bar at each point: for a few values of a parameter.
    #[default]
    Bars,
    /// A shaded band between the lines y − spread and y + spread: for many close values
    /// (epochs), where forty bars would hide the line.
    Band,
}

/// One line of a panel. Series of the same name share a colour across panels.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSeries {
    pub name: String,
    pub points: Vec<SweepPoint>,
}

/// One figure against the parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPanel {
    pub y_label: String,
    pub series: Vec<SweepSeries>,
}

/// The whole figure: panels stacked, sharing the parameter's axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub title: String,
    pub x_label: String,
    pub panels: Vec<SweepPanel>,
    pub spread: SpreadStyle,
}

const WIDTH: u32 = 1200;
const PANEL_H: u32 = 230;
const LEGEND_W: u32 = 300;

/// Draws `<dir>/<stem>.png` and `.svg`. Points are joined in order of the parameter;
/// non-finite values leave gaps. It is an error if there is no panel, a panel has no finite
/// point, or a spread is negative.
pub fn draw(dir: impl AsRef<Path>, stem: &str, figure: &Sweep) -> Result<Written> {
    let dir = dir.as_ref();
    if figure.panels.is_empty() {
        return Err(bad_input(dir, stem, "no panels to draw"));
    }
    for panel in &figure.panels {
        let finite = panel
            .series
            .iter()
            .flat_map(|s| &s.points)
            .any(|p| p.x.is_finite() && p.y.is_finite());
        if !finite {
            return Err(bad_input(
                dir,
                stem,
                format!("panel {:?} has no point with finite values", panel.y_label),
            ));
        }
        for s in &panel.series {
            for p in &s.points {
                if let Some(v) = p.spread
                    && !(v.is_finite() && v >= 0.0)
                {
                    return Err(bad_input(
                        dir,
                        stem,
                        format!(
                            "panel {:?}, series {:?}, x = {}: spread is {v}, not a finite number ≥ 0",
                            panel.y_label, s.name, p.x
                        ),
                    ));
                }
            }
        }
    }
    let mut names: Vec<&str> = Vec::new();
    for s in figure.panels.iter().flat_map(|p| &p.series) {
        if !names.contains(&s.name.as_str()) {
            names.push(&s.name);
        }
    }
    canvas::write_figure(dir, stem, &Plot { figure, names })
}

struct Plot<'a> {
    figure: &'a Sweep,
    /// Series names in order of first appearance: their colours.
    names: Vec<&'a str>,
}

impl Plot<'_> {
    fn color(&self, name: &str) -> RGBColor {
        series_color(self.names.iter().position(|n| *n == name).unwrap_or(0))
    }

    /// One panel on `area`, its x axis `x` (linear or logarithmic).
    fn panel<DB, X>(
        &self,
        area: &DrawingArea<DB, Shift>,
        x: X,
        panel: &SweepPanel,
        last: bool,
        whole: bool,
    ) -> Result<(), DrawError>
    where
        DB: DrawingBackend,
        X: AsRangedCoord<Value = f64>,
        X::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let x_tick = |x: &f64| {
            if whole && (x - x.round()).abs() > 1e-9 {
                String::new()
            } else {
                tick(x)
            }
        };
        let ys = panel.series.iter().flat_map(|s| &s.points).flat_map(|p| {
            let s = p.spread.unwrap_or(0.0);
            [p.y - s, p.y + s]
        });
        let y_range = padded(finite_bounds(ys), 0.1, 1e-3, 0.0..1.0);
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(if last { 55 } else { 25 })
            .y_label_area_size(80)
            .build_cartesian_2d(x, y_range)?;
        let mut mesh = chart.configure_mesh();
        mesh.light_line_style(GRID)
            .bold_line_style(GRID_BOLD)
            .max_light_lines(1)
            .x_label_formatter(&x_tick)
            .y_label_formatter(&tick)
            .y_desc(panel.y_label.as_str())
            .label_style(text(16.0))
            .axis_desc_style(text(17.0));
        if last {
            mesh.x_desc(self.figure.x_label.as_str());
        }
        mesh.draw()?;
        for s in &panel.series {
            let color = self.color(&s.name);
            let mut pts = s.points.clone();
            pts.sort_by(|a, b| a.x.total_cmp(&b.x));
            let spread = |p: &SweepPoint| p.spread.unwrap_or(0.0);
            let finite = |p: &SweepPoint| p.x.is_finite() && p.y.is_finite();
            // Each run of finite points: its band (along the tops, back along the bottoms;
            // a point without a spread, one seed there, pinches it to the line), then its
            // line and dots on top.
            for run in pts.split(|p| !finite(p)).filter(|r| !r.is_empty()) {
                let banded = self.figure.spread == SpreadStyle::Band
                    && run.len() >= 2
                    && run.iter().any(|p| spread(p) > 0.0);
                if banded {
                    let outline = run
                        .iter()
                        .map(|p| (p.x, p.y + spread(p)))
                        .chain(run.iter().rev().map(|p| (p.x, p.y - spread(p))))
                        .collect::<Vec<_>>();
                    chart.draw_series([Polygon::new(outline, color.mix(0.22).filled())])?;
                }
                let line: Vec<(f64, f64)> = run.iter().map(|p| (p.x, p.y)).collect();
                chart.draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))?;
                chart.draw_series(line.into_iter().map(|p| Circle::new(p, 4, color.filled())))?;
            }
            if self.figure.spread == SpreadStyle::Bars {
                for p in pts.iter().filter(|p| finite(p) && spread(p) > 0.0) {
                    let d = spread(p);
                    chart.draw_series([PathElement::new(
                        vec![(p.x, p.y - d), (p.x, p.y + d)],
                        color.mix(0.7).stroke_width(2),
                    )])?;
                }
            }
        }
        Ok(())
    }
}

/// A log axis's ticks over `range`: labelled at 1, 2 and 5 times a power of ten, a light
/// grid line at the other multiples.
fn log_ticks(range: &std::ops::Range<f64>) -> (Vec<f64>, Vec<f64>) {
    let (mut labelled, mut light) = (Vec::new(), Vec::new());
    let mut decade = 10f64.powf(range.start.log10().floor());
    while decade <= range.end {
        for m in 1..10 {
            let x = decade * f64::from(m);
            if range.contains(&x) {
                if [1, 2, 5].contains(&m) {
                    labelled.push(x);
                } else {
                    light.push(x);
                }
            }
        }
        decade *= 10.0;
    }
    (labelled, light)
}

/// Whether the distinct finite values are three or more at one step from each other.
fn evenly_spaced(xs: impl Iterator<Item = f64>) -> bool {
    let mut v: Vec<f64> = xs.filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v.dedup();
    let gaps: Vec<f64> = v.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.len() >= 2
        && gaps
            .iter()
            .all(|g| (g - gaps[0]).abs() <= 1e-9 * gaps[0].abs().max(1.0))
}

/// A parameter whose largest value is at least this many times its smallest (all above 0),
/// and whose values are not evenly spaced, is drawn on a logarithmic axis.
const LOG_SPAN: f64 = 20.0;
/// The log axis's margin beyond the first and last value, as a factor.
const LOG_PAD: f64 = 1.15;

impl Figure for Plot<'_> {
    fn size(&self) -> (u32, u32) {
        (WIDTH, 60 + PANEL_H * self.figure.panels.len() as u32 + 40)
    }

    fn plot<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let f = self.figure;
        let body = root.titled(&f.title, text(24.0))?;
        let (w, _) = body.dim_in_pixel();
        let (plots, legend_col) = body.split_horizontally(w - LEGEND_W);
        let xs = f
            .panels
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| &s.points)
            .map(|p| p.x);
        let bounds = finite_bounds(xs.clone());
        // Whole-number parameters (epochs, seeds, η = 1, 2, 5) get no ticks between them.
        let whole = xs
            .clone()
            .filter(|x| x.is_finite())
            .all(|x| x.fract() == 0.0);
        // A parameter whose values span 20 times or more (η_T = 1 ... 100) on a log axis, so
        // that its small values do not crowd one edge: its range and ticks, for every panel.
        // Evenly spaced values (epochs 1 ... 40) crowd no edge and stay linear.
        let log = bounds
            .filter(|(lo, hi)| *lo > 0.0 && hi / lo >= LOG_SPAN && !evenly_spaced(xs))
            .map(|(lo, hi)| {
                let range = (lo / LOG_PAD)..(hi * LOG_PAD);
                let ticks = log_ticks(&range);
                (range, ticks)
            });
        let n = f.panels.len();
        let mut rest = plots;
        for (k, panel) in f.panels.iter().enumerate() {
            let last = k + 1 == n;
            let (area, below) = if last {
                (rest.clone(), None)
            } else {
                let (a, b) = rest.split_vertically(PANEL_H);
                (a, Some(b))
            };
            match &log {
                Some((range, (labelled, light))) => {
                    let axis = range
                        .clone()
                        .log_scale()
                        .with_key_points(labelled.clone())
                        .with_light_points(light.clone());
                    self.panel(&area, axis, panel, last, whole)?;
                }
                None => {
                    let range = padded(bounds, 0.05, 1e-6, 0.0..1.0);
                    self.panel(&area, range, panel, last, whole)?;
                }
            }
            match below {
                Some(b) => rest = b,
                None => break,
            }
        }
        let entries: Vec<(Mark, String)> = self
            .names
            .iter()
            .map(|n| (Mark::Line(self.color(n), 3), (*n).to_string()))
            .collect();
        canvas::legend(&legend_col, (10, 14), 28, 16.0, &entries)?;
        Ok(())
    }
}
