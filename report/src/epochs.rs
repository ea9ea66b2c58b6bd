//! Training progress: energy saving and violations over epochs, and the mean reward.

use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::canvas::{
    self, DrawError, Figure, GRID, GRID_BOLD, Mark, bad_input, diamond, finite_bounds, finite_runs,
    padded, text, tick,
};
use crate::{Result, Written};

/// One epoch's figures (a training epoch, or an evaluation of the frozen policy).
#[derive(Debug, Clone, PartialEq)]
pub struct EpochPoint {
    /// Epoch number.
    pub epoch: u32,
    /// HVAC energy saved against the baseline, %.
    pub energy_saving_pct: f64,
    /// Occupied time outside the comfort band 71–74 °F, %.
    pub temperature_violation_pct: f64,
    /// Occupied time outside the relaxed band 68–77 °F, %.
    pub temperature_violation_relaxed_pct: f64,
    /// Occupied time outside the humidity limits, %.
    pub humidity_violation_pct: f64,
    /// Mean reward per step, if known.
    pub mean_reward: Option<f64>,
    /// `true` for an evaluation of the frozen policy, `false` for a training epoch.
    pub evaluation: bool,
}

const SIZE: (u32, u32) = (1200, 700);
const LEGEND_W: u32 = 300;

/// The metrics of the upper panel: label, colour, getter.
type Metric = (&'static str, RGBColor, fn(&EpochPoint) -> f64);
const METRICS: [Metric; 4] = [
    ("HVAC energy saving", RGBColor(44, 160, 44), |p| {
        p.energy_saving_pct
    }),
    ("outside 71–74 °F", RGBColor(214, 39, 40), |p| {
        p.temperature_violation_pct
    }),
    ("outside 68–77 °F", RGBColor(255, 127, 14), |p| {
        p.temperature_violation_relaxed_pct
    }),
    ("outside the RH limits", RGBColor(31, 119, 180), |p| {
        p.humidity_violation_pct
    }),
];
const REWARD_COLOR: RGBColor = RGBColor(148, 103, 189);

/// Draws `<dir>/<stem>.png` and `.svg`: the upper panel has energy saving and the three
/// violation percentages per epoch, the lower one the mean reward. Training epochs are lines
/// with dots, evaluations of the frozen policy outlined diamonds. Non-finite values are left
/// out; it is an error if there are no points or no finite value at all.
pub fn draw(dir: impl AsRef<Path>, stem: &str, points: &[EpochPoint]) -> Result<Written> {
    let dir = dir.as_ref();
    if points.is_empty() {
        return Err(bad_input(dir, stem, "no epochs to draw"));
    }
    let all = points
        .iter()
        .flat_map(|p| METRICS.iter().map(move |m| (m.2)(p)));
    if finite_bounds(all).is_none() {
        return Err(bad_input(
            dir,
            stem,
            format!(
                "none of the {} epochs has a finite energy saving or violation",
                points.len()
            ),
        ));
    }
    let mut sorted = points.to_vec();
    sorted.sort_by_key(|p| (p.evaluation, p.epoch));
    canvas::write_figure(dir, stem, &Epochs { points: sorted })
}

struct Epochs {
    points: Vec<EpochPoint>,
}

impl Epochs {
    fn training(&self) -> impl Iterator<Item = &EpochPoint> {
        self.points.iter().filter(|p| !p.evaluation)
    }
    fn evaluations(&self) -> impl Iterator<Item = &EpochPoint> {
        self.points.iter().filter(|p| p.evaluation)
    }
    fn has_reward(&self) -> bool {
        self.points
            .iter()
            .any(|p| p.mean_reward.is_some_and(f64::is_finite))
    }
}

impl Figure for Epochs {
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn plot<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let root = root.titled("Energy saving and comfort over training epochs", text(24.0))?;
        let (w, h) = root.dim_in_pixel();
        let (plots, legend_col) = root.split_horizontally(w - LEGEND_W);
        let top_h = h * 58 / 100;
        let (top, bottom) = plots.split_vertically(top_h);

        let (e0, e1) = self
            .points
            .iter()
            .fold((u32::MAX, 0), |(a, b), p| (a.min(p.epoch), b.max(p.epoch)));
        let x_range = (f64::from(e0) - 0.5)..(f64::from(e1) + 0.5);
        let epoch_label = |x: &f64| {
            if (x - x.round()).abs() < 1e-6 && *x >= 0.0 {
                format!("{x:.0}")
            } else {
                String::new()
            }
        };

        // Upper panel: percentages.
        let values = self
            .points
            .iter()
            .flat_map(|p| METRICS.iter().map(move |m| (m.2)(p)))
            .chain([0.0]);
        let y_range = padded(finite_bounds(values), 0.05, 5.0, 0.0..100.0);
        let mut chart = ChartBuilder::on(&top)
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(x_range.clone(), y_range)?;
        chart
            .configure_mesh()
            .light_line_style(GRID)
            .bold_line_style(GRID_BOLD)
            .max_light_lines(1)
            .x_label_formatter(&epoch_label)
            .y_label_formatter(&tick)
            .y_desc("Saving, occupied time outside (%)")
            .label_style(text(16.0))
            .axis_desc_style(text(18.0))
            .draw()?;
        for (_, color, get) in METRICS {
            let pts = self.training().map(|p| (f64::from(p.epoch), get(p)));
            for run in finite_runs(pts) {
                chart.draw_series(LineSeries::new(run.clone(), color.stroke_width(2)))?;
                chart.draw_series(run.into_iter().map(|p| Circle::new(p, 3, color.filled())))?;
            }
            let evals = self.evaluations().map(|p| (f64::from(p.epoch), get(p)));
            draw_diamonds(&mut chart, evals, color)?;
        }

        // Lower panel: reward.
        let rewards = self
            .points
            .iter()
            .filter_map(|p| p.mean_reward)
            .collect::<Vec<_>>();
        let y_range = padded(
            finite_bounds(rewards.iter().copied()),
            0.08,
            1e-3,
            -1.0..0.0,
        );
        let mut chart = ChartBuilder::on(&bottom)
            .margin(10)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(x_range, y_range)?;
        chart
            .configure_mesh()
            .light_line_style(GRID)
            .bold_line_style(GRID_BOLD)
            .max_light_lines(1)
            .x_label_formatter(&epoch_label)
            .y_label_formatter(&tick)
            .x_desc("Epoch")
            .y_desc("Mean reward per step")
            .label_style(text(16.0))
            .axis_desc_style(text(18.0))
            .draw()?;
        let pts = self
            .training()
            .filter_map(|p| Some((f64::from(p.epoch), p.mean_reward?)));
        for run in finite_runs(pts) {
            chart.draw_series(LineSeries::new(run.clone(), REWARD_COLOR.stroke_width(2)))?;
            chart.draw_series(
                run.into_iter()
                    .map(|p| Circle::new(p, 3, REWARD_COLOR.filled())),
            )?;
        }
        let evals = self
            .evaluations()
            .filter_map(|p| Some((f64::from(p.epoch), p.mean_reward?)));
        draw_diamonds(&mut chart, evals, REWARD_COLOR)?;
        if !self.has_reward() {
            let (pw, ph) = bottom.dim_in_pixel();
            bottom.draw(&Text::new(
                "no reward recorded",
                (pw as i32 / 2 - 60, ph as i32 / 2 - 20),
                text(18.0).color(&RGBColor(120, 120, 120)),
            ))?;
        }

        // Legends.
        let mut entries: Vec<(Mark, String)> = METRICS
            .iter()
            .map(|(label, color, _)| (Mark::Line(*color, 3), (*label).to_string()))
            .collect();
        entries.push((Mark::Dot(RGBColor(60, 60, 60)), "training epoch".into()));
        entries.push((
            Mark::Diamond(RGBColor(200, 200, 200)),
            "evaluation (frozen policy)".into(),
        ));
        canvas::legend(&legend_col, (10, 14), 28, 16.0, &entries)?;
        canvas::legend(
            &legend_col,
            (10, top_h as i32 + 14),
            28,
            16.0,
            &[(Mark::Line(REWARD_COLOR, 3), "mean reward".into())],
        )?;
        Ok(())
    }
}

/// Outlined diamonds at the finite points.
fn draw_diamonds<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    points: impl Iterator<Item = (f64, f64)>,
    color: RGBColor,
) -> Result<(), DrawError> {
    let pts: Vec<_> = points
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    chart.draw_series(pts.iter().map(|&p| {
        let shape = diamond((0, 0), 8);
        let mut outline = shape.clone();
        outline.push(shape[0]);
        EmptyElement::at(p)
            + Polygon::new(shape, color.filled())
            + PathElement::new(outline, BLACK.stroke_width(1))
    }))?;
    Ok(())
}
