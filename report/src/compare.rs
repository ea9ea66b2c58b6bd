//! Controllers side by side: energy saving, and time outside the comfort bands.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

use crate::canvas::{
    self, DrawError, Figure, GRID, GRID_BOLD, Mark, bad_input, finite_bounds, text, text_at, tick,
};
use crate::{Result, Written};

/// One controller's figures.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareRow {
    /// Controller name, shown under its bars.
    pub name: String,
    /// HVAC energy saved against the baseline, %.
    pub energy_saving_pct: f64,
    /// Spread of the saving (e.g. one standard deviation over runs), percentage points;
    /// drawn as an error bar of ± this.
    pub saving_spread: Option<f64>,
    /// Occupied time outside the comfort band 71–74 °F, %.
    pub temperature_violation_pct: f64,
    /// Occupied time outside the relaxed band 68–77 °F, %.
    pub temperature_violation_relaxed_pct: f64,
}

const SIZE: (u32, u32) = (1200, 700);
const LEGEND_W: u32 = 290;
const SAVING_COLOR: RGBColor = RGBColor(44, 160, 44);
const COMFORT_COLOR: RGBColor = RGBColor(214, 39, 40);
const RELAXED_COLOR: RGBColor = RGBColor(255, 127, 14);

/// Draws `<dir>/<stem>.png` and `.svg`: above, each controller's energy saving with an error
/// bar where a spread is given; below, its share of occupied time outside 71–74 °F and
/// outside 68–77 °F. It is an error if there are no rows, a value is not finite or a spread
/// is negative.
pub fn draw(dir: impl AsRef<Path>, stem: &str, rows: &[CompareRow]) -> Result<Written> {
    let dir = dir.as_ref();
    if rows.is_empty() {
        return Err(bad_input(dir, stem, "no controllers to compare"));
    }
    for r in rows {
        let fields = [
            ("energy_saving_pct", r.energy_saving_pct),
            ("temperature_violation_pct", r.temperature_violation_pct),
            (
                "temperature_violation_relaxed_pct",
                r.temperature_violation_relaxed_pct,
            ),
        ];
        for (field, v) in fields {
            if !v.is_finite() {
                return Err(bad_input(
                    dir,
                    stem,
                    format!("controller {:?}: {field} is {v}", r.name),
                ));
            }
        }
        if let Some(s) = r.saving_spread
            && !(s.is_finite() && s >= 0.0)
        {
            return Err(bad_input(
                dir,
                stem,
                format!(
                    "controller {:?}: saving_spread is {s}, not a finite number ≥ 0",
                    r.name
                ),
            ));
        }
    }
    canvas::write_figure(dir, stem, &Compare { rows })
}

struct Compare<'a> {
    rows: &'a [CompareRow],
}

/// Splits `name` at spaces into lines of about `width` characters.
fn wrap(name: &str, width: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in name.split_whitespace() {
        match lines.last_mut() {
            Some(line) if line.chars().count() + 1 + word.chars().count() <= width => {
                line.push(' ');
                line.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

impl Figure for Compare<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn plot<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let body = root.titled("Controllers compared", text(24.0))?;
        let (w, h) = body.dim_in_pixel();
        let (plots, legend_col) = body.split_horizontally(w - LEGEND_W);
        let top_h = (h - 70) / 2;
        let (top, bottom) = plots.split_vertically(top_h);
        let n = self.rows.len();
        let x_range = -0.5..(n as f64 - 0.5);
        let no_x = |_: &f64| String::new();

        // Energy saving.
        let ends = self.rows.iter().flat_map(|r| {
            let s = r.saving_spread.unwrap_or(0.0);
            [r.energy_saving_pct - s, r.energy_saving_pct + s]
        });
        let (lo, hi) = finite_bounds(ends.chain([0.0])).unwrap_or((0.0, 10.0));
        let room = 0.15 * (hi - lo).max(2.0);
        let y = (if lo < 0.0 { lo - room } else { 0.0 })..(if hi > 0.0 { hi + room } else { 1.0 });
        let mut chart = ChartBuilder::on(&top)
            .margin(10)
            .x_label_area_size(0)
            .y_label_area_size(75)
            .build_cartesian_2d(x_range.clone(), y)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .light_line_style(GRID)
            .bold_line_style(GRID_BOLD)
            .max_light_lines(1)
            .x_label_formatter(&no_x)
            .y_label_formatter(&tick)
            .y_desc("Energy saving (%)")
            .label_style(text(16.0))
            .axis_desc_style(text(18.0))
            .draw()?;
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(-0.5, 0.0), (n as f64 - 0.5, 0.0)],
            BLACK.stroke_width(1),
        )))?;
        for (i, r) in self.rows.iter().enumerate() {
            let x = i as f64;
            let v = r.energy_saving_pct;
            chart.draw_series([Rectangle::new(
                [(x - 0.25, 0.0), (x + 0.25, v)],
                SAVING_COLOR.filled(),
            )])?;
            let mut label_at = v;
            if let Some(s) = r.saving_spread.filter(|s| *s > 0.0) {
                let style = BLACK.stroke_width(2);
                chart.draw_series([
                    PathElement::new(vec![(x, v - s), (x, v + s)], style),
                    PathElement::new(vec![(x - 0.06, v - s), (x + 0.06, v - s)], style),
                    PathElement::new(vec![(x - 0.06, v + s), (x + 0.06, v + s)], style),
                ])?;
                label_at = if v >= 0.0 { v + s } else { v - s };
            }
            let (px, py) = chart.backend_coord(&(x, label_at));
            let label = match r.saving_spread {
                Some(s) => format!("{v:.1} ± {s:.1}"),
                None => format!("{v:.1}"),
            };
            let (vpos, dy) = if label_at >= 0.0 {
                (VPos::Bottom, -4)
            } else {
                (VPos::Top, 4)
            };
            root.draw(&Text::new(
                label,
                (px, py + dy),
                text_at(15.0, HPos::Center, vpos),
            ))?;
        }

        // Violations.
        let tops = self.rows.iter().flat_map(|r| {
            [
                r.temperature_violation_pct,
                r.temperature_violation_relaxed_pct,
            ]
        });
        let (_, max) = finite_bounds(tops.chain([0.0])).unwrap_or((0.0, 1.0));
        let y = 0.0..(max * 1.15).max(1.0);
        let mut chart = ChartBuilder::on(&bottom)
            .margin(10)
            .x_label_area_size(70)
            .y_label_area_size(75)
            .build_cartesian_2d(x_range, y)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .light_line_style(GRID)
            .bold_line_style(GRID_BOLD)
            .max_light_lines(1)
            .x_label_formatter(&no_x)
            .y_label_formatter(&tick)
            .y_desc("Outside band (%)")
            .label_style(text(16.0))
            .axis_desc_style(text(18.0))
            .draw()?;
        for (i, r) in self.rows.iter().enumerate() {
            let x = i as f64;
            for (off, v, color) in [
                (-0.16, r.temperature_violation_pct, COMFORT_COLOR),
                (0.16, r.temperature_violation_relaxed_pct, RELAXED_COLOR),
            ] {
                chart.draw_series([Rectangle::new(
                    [(x + off - 0.14, 0.0), (x + off + 0.14, v)],
                    color.filled(),
                )])?;
                let (px, py) = chart.backend_coord(&(x + off, v));
                root.draw(&Text::new(
                    format!("{v:.1}"),
                    (px, py - 2),
                    text_at(14.0, HPos::Center, VPos::Bottom),
                ))?;
            }
            // The controller's name under the lower panel.
            let (px, py) = chart.backend_coord(&(x, 0.0));
            let per_bar = (w - LEGEND_W) as usize / n.max(1);
            let width = (per_bar / 9).max(6);
            for (k, line) in wrap(&r.name, width).into_iter().enumerate() {
                root.draw(&Text::new(
                    line,
                    (px, py + 10 + 19 * k as i32),
                    text_at(16.0, HPos::Center, VPos::Top),
                ))?;
            }
        }

        canvas::legend(
            &legend_col,
            (10, 14),
            26,
            16.0,
            &[
                (Mark::Fill(SAVING_COLOR), "HVAC energy saving".into()),
                (Mark::Line(BLACK, 2), "± spread over runs".into()),
            ],
        )?;
        canvas::legend(
            &legend_col,
            (10, top_h as i32 + 14),
            26,
            16.0,
            &[
                (
                    Mark::Fill(COMFORT_COLOR),
                    "occupied, outside 71–74 °F".into(),
                ),
                (
                    Mark::Fill(RELAXED_COLOR),
                    "occupied, outside 68–77 °F".into(),
                ),
            ],
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::wrap;

    #[test]
    fn names_wrap_at_spaces() {
        assert_eq!(wrap("MARL swarm (ours)", 10), ["MARL swarm", "(ours)"]);
        assert_eq!(wrap("baseline", 3), ["baseline"]);
    }
}
