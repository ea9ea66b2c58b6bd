//! A trade-off: one point per run (or per study point), two figures against each other, with
//! each series' Pareto front marked.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use crate::canvas::{
    self, DrawError, Figure, GRID, GRID_BOLD, Mark, bad_input, finite_bounds, padded, series_color,
    text, text_at, tick,
};
use crate::{Result, Written};

/// Which way an axis is better.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Goal {
    /// Smaller is better (a violation, energy).
    Min,
    /// Larger is better (a saving).
    Max,
}

/// One point of a series.
#[derive(Debug, Clone, PartialEq)]
pub struct ScatterPoint {
    /// Written beside the point, e.g. the study point's id.
    pub label: String,
    pub x: f64,
    pub y: f64,
    /// Half-width of a horizontal error bar (e.g. half the range over seeds).
    pub x_spread: Option<f64>,
    /// Half-height of a vertical error bar.
    pub y_spread: Option<f64>,
}

/// Points drawn in one colour, with their own front.
#[derive(Debug, Clone, PartialEq)]
pub struct ScatterSeries {
    pub name: String,
    pub points: Vec<ScatterPoint>,
}

/// The whole figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Scatter {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_goal: Goal,
    pub y_goal: Goal,
    pub series: Vec<ScatterSeries>,
}

const SIZE: (u32, u32) = (1200, 800);
const LEGEND_W: u32 = 300;

/// `true` for each point no other point beats: as good on both axes and better on one.
/// Points with a non-finite coordinate are never on the front.
pub fn pareto_front(points: &[(f64, f64)], x_goal: Goal, y_goal: Goal) -> Vec<bool> {
    let points: Vec<[f64; 2]> = points.iter().map(|&(x, y)| [x, y]).collect();
    front(&points, &[x_goal, y_goal])
}

/// [`pareto_front`] over any number of measures: `true` for each point no other point beats
/// (as good on every measure, by its goal, and better on one). Points with a non-finite
/// figure are never on the front.
pub fn front<P: AsRef<[f64]>>(points: &[P], goals: &[Goal]) -> Vec<bool> {
    let better = |goal: Goal, a: f64, b: f64| match goal {
        Goal::Min => a < b,
        Goal::Max => a > b,
    };
    let finite = |p: &P| p.as_ref().iter().all(|v| v.is_finite());
    let beats = |q: &P, p: &P| {
        let pairs = || goals.iter().zip(q.as_ref().iter().zip(p.as_ref()));
        pairs().all(|(&g, (&q, &p))| !better(g, p, q))
            && pairs().any(|(&g, (&q, &p))| better(g, q, p))
    };
    points
        .iter()
        .map(|p| finite(p) && !points.iter().any(|q| finite(q) && beats(q, p)))
        .collect()
}

/// Draws `<dir>/<stem>.png` and `.svg`: every series' points with their error bars and
/// labels, the points on each series' Pareto front ringed and joined by a dashed line. Points
/// with a non-finite coordinate are left out; it is an error if no point is finite or a
/// spread is negative.
pub fn draw(dir: impl AsRef<Path>, stem: &str, figure: &Scatter) -> Result<Written> {
    let dir = dir.as_ref();
    let all = figure.series.iter().flat_map(|s| &s.points);
    if !all.clone().any(|p| p.x.is_finite() && p.y.is_finite()) {
        return Err(bad_input(dir, stem, "no point with finite coordinates"));
    }
    for s in &figure.series {
        for p in &s.points {
            for (axis, spread) in [("x_spread", p.x_spread), ("y_spread", p.y_spread)] {
                if let Some(v) = spread
                    && !(v.is_finite() && v >= 0.0)
                {
                    return Err(bad_input(
                        dir,
                        stem,
                        format!(
                            "series {:?}, point {:?}: {axis} is {v}, not a finite number ≥ 0",
                            s.name, p.label
                        ),
                    ));
                }
            }
        }
    }
    canvas::write_figure(dir, stem, &Plot { figure })
}

struct Plot<'a> {
    figure: &'a Scatter,
}

impl Figure for Plot<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn plot<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let f = self.figure;
        let body = root.titled(&f.title, text(24.0))?;
        let (w, _) = body.dim_in_pixel();
        let (plot, legend_col) = body.split_horizontally(w - LEGEND_W);
        let points = || f.series.iter().flat_map(|s| &s.points);
        let xs = points().flat_map(|p| {
            let s = p.x_spread.unwrap_or(0.0);
            [p.x - s, p.x + s]
        });
        let ys = points().flat_map(|p| {
            let s = p.y_spread.unwrap_or(0.0);
            [p.y - s, p.y + s]
        });
        let x_range = padded(finite_bounds(xs), 0.08, 1.0, 0.0..1.0);
        let y_range = padded(finite_bounds(ys), 0.08, 1.0, 0.0..1.0);
        let mut chart = ChartBuilder::on(&plot)
            .margin(15)
            .x_label_area_size(55)
            .y_label_area_size(80)
            .build_cartesian_2d(x_range, y_range)?;
        chart
            .configure_mesh()
            .light_line_style(GRID)
            .bold_line_style(GRID_BOLD)
            .max_light_lines(1)
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .x_desc(f.x_label.as_str())
            .y_desc(f.y_label.as_str())
            .label_style(text(16.0))
            .axis_desc_style(text(18.0))
            .draw()?;

        for (i, s) in f.series.iter().enumerate() {
            let color = series_color(i);
            let coords: Vec<(f64, f64)> = s.points.iter().map(|p| (p.x, p.y)).collect();
            let front = pareto_front(&coords, f.x_goal, f.y_goal);
            let mut line: Vec<(f64, f64)> = coords
                .iter()
                .zip(&front)
                .filter(|(_, on)| **on)
                .map(|(c, _)| *c)
                .collect();
            line.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart.draw_series(DashedLineSeries::new(line, 8, 5, color.stroke_width(2)))?;
            for (p, on) in s.points.iter().zip(&front) {
                if !(p.x.is_finite() && p.y.is_finite()) {
                    continue;
                }
                let bar = color.mix(0.6).stroke_width(1);
                if let Some(d) = p.x_spread.filter(|d| *d > 0.0) {
                    chart.draw_series([PathElement::new(
                        vec![(p.x - d, p.y), (p.x + d, p.y)],
                        bar,
                    )])?;
                }
                if let Some(d) = p.y_spread.filter(|d| *d > 0.0) {
                    chart.draw_series([PathElement::new(
                        vec![(p.x, p.y - d), (p.x, p.y + d)],
                        bar,
                    )])?;
                }
                chart.draw_series([Circle::new((p.x, p.y), 5, color.filled())])?;
                if *on {
                    chart.draw_series([Circle::new((p.x, p.y), 9, BLACK.stroke_width(2))])?;
                }
                let (px, py) = chart.backend_coord(&(p.x, p.y));
                root.draw(&Text::new(
                    p.label.clone(),
                    (px + 12, py - 6),
                    text_at(13.0, HPos::Left, VPos::Bottom),
                ))?;
            }
        }

        let mut entries: Vec<(Mark, String)> = f
            .series
            .iter()
            .enumerate()
            .map(|(i, s)| (Mark::Dot(series_color(i)), s.name.clone()))
            .collect();
        entries.push((Mark::Dashed(RGBColor(60, 60, 60)), "Pareto front".into()));
        let better = match (f.x_goal, f.y_goal) {
            (Goal::Min, Goal::Max) => "better: up and left",
            (Goal::Max, Goal::Max) => "better: up and right",
            (Goal::Min, Goal::Min) => "better: down and left",
            (Goal::Max, Goal::Min) => "better: down and right",
        };
        canvas::legend(&legend_col, (10, 14), 28, 16.0, &entries)?;
        legend_col.draw(&Text::new(
            format!("ringed: on the front; {better}"),
            (10, 14 + 28 * entries.len() as i32 + 10),
            text_at(14.0, HPos::Left, VPos::Top),
        ))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_front_holds_the_points_none_beats() {
        // (violation, saving): less violation and more saving are better.
        let pts = [
            (1.0, 10.0),
            (2.0, 20.0),
            (3.0, 15.0), // beaten by (2, 20)
            (2.0, 20.0), // a tie is not beaten
            (0.5, 5.0),
            (f64::NAN, 99.0),
        ];
        assert_eq!(
            pareto_front(&pts, Goal::Min, Goal::Max),
            [true, true, false, true, true, false]
        );
        assert_eq!(
            pareto_front(&pts, Goal::Max, Goal::Max),
            [false, true, true, true, false, false]
        );
    }
}
