//! The week figure: outdoor temperature, zone temperatures with the bands, each zone's comfort
//! policy, HVAC energy and the reward, in stacked panels sharing the time axis.

use std::ops::Range;
use std::path::Path;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use vavswarm_proto::paper::{COMFORT_BAND_F, SAFE_BAND_F, c_to_f};

use super::{WeekSeries, date_label};
use crate::canvas::{
    self, COMFORT_SHADE, DrawError, Figure, GRID, GRID_BOLD, Mark, WORKING_SHADE, bad_input,
    finite_bounds, finite_runs, padded, series_color, text, text_at, tick,
};
use crate::{Result, Written};

const SIZE: (u32, u32) = (1600, 1000);
const LEGEND_W: u32 = 300;
const Y_LABEL_W: u32 = 90;
const X_LABEL_H: u32 = 60;
const OUTDOOR_COLOR: RGBColor = RGBColor(60, 60, 60);
const ENERGY_COLOR: RGBColor = RGBColor(70, 110, 170);
const REWARD_COLOR: RGBColor = RGBColor(148, 103, 189);
const OFF_COLOR: RGBColor = RGBColor(215, 215, 215);
const SAFE_COLOR: RGBColor = RGBColor(170, 30, 30);

/// Draws `<dir>/<stem>.png` and `.svg`: outdoor temperature, the zone temperatures with the
/// comfort band (71–74 °F) and the safe band (60–90 °F), each zone's comfort policy, HVAC
/// energy per step (kWh) and, if recorded, the reward per step, with working hours shaded.
/// Time runs in days of the year. Non-finite values leave gaps; series of different lengths,
/// a non-finite or decreasing time axis and zero zones are errors.
pub fn draw(dir: impl AsRef<Path>, stem: &str, series: &WeekSeries) -> Result<Written> {
    let dir = dir.as_ref();
    series
        .validate()
        .map_err(|message| bad_input(dir, stem, message))?;
    canvas::write_figure(dir, stem, &Week::new(series))
}

struct Week<'a> {
    s: &'a WeekSeries,
    /// Step length, hours.
    dt: f64,
    /// The time axis, days of the year (day 1 starts at 0 h).
    x_range: Range<f64>,
}

/// Hours since 1 January to the x axis (day of year, fractional).
fn day(hours: f64) -> f64 {
    hours / 24.0 + 1.0
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

impl<'a> Week<'a> {
    fn new(s: &'a WeekSeries) -> Self {
        let dt = s.step_hours();
        let first = s.hours[0];
        let last = s.hours[s.hours.len() - 1];
        let x0 = day(first).floor();
        let x1 = day(last - 1e-9).ceil().max(x0 + 1.0);
        Week {
            s,
            dt,
            x_range: x0..x1,
        }
    }

    /// The runs of consecutive steps where `pred` holds, as x intervals.
    fn runs(&self, pred: impl Fn(usize) -> bool) -> Vec<(f64, f64)> {
        let mut out: Vec<(f64, f64)> = Vec::new();
        let mut open: Option<(f64, f64)> = None;
        for (i, &h) in self.s.hours.iter().enumerate() {
            if pred(i) {
                let (a, b) = (day(h), day(h + self.dt));
                open = match open {
                    Some((s, e)) if a <= e + 1e-9 => Some((s, b)),
                    Some(run) => {
                        out.push(run);
                        Some((a, b))
                    }
                    None => Some((a, b)),
                };
            } else if let Some(run) = open.take() {
                out.push(run);
            }
        }
        out.extend(open);
        out
    }

    /// A panel's chart with the shared x axis; tick labels only on the `bottom` panel.
    fn chart<'b, DB: DrawingBackend>(
        &self,
        area: &'b DrawingArea<DB, Shift>,
        y: Range<f64>,
        y_desc: &str,
        bottom: bool,
        y_labels: bool,
    ) -> Result<Chart<'b, DB>, DrawError> {
        let mut chart = ChartBuilder::on(area)
            .margin_top(8)
            .margin_left(12)
            .margin_right(12)
            .x_label_area_size(if bottom { X_LABEL_H } else { 0 })
            .y_label_area_size(Y_LABEL_W)
            .build_cartesian_2d(self.x_range.clone(), y.clone())?;
        // Working hours under everything else.
        chart.draw_series(
            self.runs(|i| self.s.working[i])
                .into_iter()
                .map(|(a, b)| Rectangle::new([(a, y.start), (b, y.end)], WORKING_SHADE.filled())),
        )?;
        let x_fmt = |x: &f64| {
            if !bottom {
                String::new()
            } else if (x - x.round()).abs() < 1e-6 {
                date_label(x.round() as u32)
            } else {
                let h = (x - x.floor()) * 24.0;
                format!(
                    "{:02}:{:02}",
                    h as u32,
                    ((h - h.floor()) * 60.0).round() as u32
                )
            }
        };
        let y_fmt = |v: &f64| if y_labels { tick(v) } else { String::new() };
        let mut mesh = chart.configure_mesh();
        mesh.light_line_style(GRID)
            .bold_line_style(GRID_BOLD)
            .x_labels(16)
            .y_labels(if y.end - y.start > 0.0 && area.dim_in_pixel().1 < 200 {
                4
            } else {
                6
            })
            .max_light_lines(1)
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .y_desc(y_desc)
            .label_style(text(17.0))
            .axis_desc_style(text(18.0));
        if bottom {
            mesh.x_desc("Day of the simulated year (ticks at 00:00)");
        }
        mesh.draw()?;
        Ok(chart)
    }

    fn line<DB: DrawingBackend>(
        &self,
        chart: &mut Chart<'_, DB>,
        values: impl Iterator<Item = f64>,
        style: ShapeStyle,
    ) -> Result<(), DrawError> {
        let pts = self.s.hours.iter().map(|h| day(*h)).zip(values);
        for run in finite_runs(pts) {
            chart.draw_series(LineSeries::new(run, style))?;
        }
        Ok(())
    }
}

impl Figure for Week<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn plot<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let s = self.s;
        let title = format!("One week of the run: {}", s.start_label);
        let body = root.titled(&title, text(24.0))?;
        let (w, h) = body.dim_in_pixel();
        let (plots, legend_col) = body.split_horizontally(w - LEGEND_W);
        let zones = s.zone_names.len();
        let has_reward = s.reward.is_some();

        // Panel heights, in shares of what is left after the x labels.
        let mut shares = vec![1.3, 3.4, 0.32 * zones as f64 + 0.25, 1.3];
        if has_reward {
            shares.push(1.2);
        }
        let total: f64 = shares.iter().sum();
        let usable = f64::from(h - X_LABEL_H);
        let mut heights: Vec<u32> = shares
            .iter()
            .map(|sh| (usable * sh / total) as u32)
            .collect();
        if let Some(last) = heights.last_mut() {
            *last += X_LABEL_H;
        }
        let mut tops = Vec::with_capacity(heights.len());
        let mut panels = Vec::with_capacity(heights.len());
        let mut rest = plots;
        let mut y = 0;
        for (k, &ph) in heights.iter().enumerate() {
            tops.push(y);
            if k + 1 == heights.len() {
                panels.push(rest.clone());
            } else {
                let (p, r) = rest.split_vertically(ph);
                panels.push(p);
                rest = r;
            }
            y += ph as i32;
        }
        let last = panels.len() - 1;
        let legend_font = 16.0;
        let lh = 24;

        // Outdoor temperature.
        let outdoor_f: Vec<f64> = s.outdoor_c.iter().map(|c| c_to_f(*c)).collect();
        let y_range = padded(
            finite_bounds(outdoor_f.iter().copied()),
            0.08,
            10.0,
            30.0..90.0,
        );
        let mut chart = self.chart(&panels[0], y_range, "Outdoor (°F)", last == 0, true)?;
        self.line(
            &mut chart,
            outdoor_f.iter().copied(),
            OUTDOOR_COLOR.stroke_width(2),
        )?;
        canvas::legend(
            &legend_col,
            (10, tops[0] + 10),
            lh,
            legend_font,
            &[
                (Mark::Line(OUTDOOR_COLOR, 3), "outdoor dry-bulb".into()),
                (Mark::OutlinedFill(WORKING_SHADE), "working hours".into()),
            ],
        )?;

        // Zone temperatures with the bands.
        let temps_f: Vec<Vec<f64>> = s
            .zone_temp_c
            .iter()
            .map(|z| z.iter().map(|c| c_to_f(*c)).collect())
            .collect();
        let (lo, hi) = finite_bounds(temps_f.iter().flatten().copied())
            .unwrap_or(SAFE_BAND_F)
            .min_max_with(SAFE_BAND_F);
        let y_range = (lo - 2.0).floor()..(hi + 2.0).ceil();
        let mut chart = self.chart(&panels[1], y_range, "Zone air (°F)", last == 1, true)?;
        let (x0, x1) = (self.x_range.start, self.x_range.end);
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x0, COMFORT_BAND_F.0), (x1, COMFORT_BAND_F.1)],
            COMFORT_SHADE.mix(0.8).filled(),
        )))?;
        for limit in [SAFE_BAND_F.0, SAFE_BAND_F.1] {
            chart.draw_series(std::iter::once(DashedPathElement::new(
                vec![(x0, limit), (x1, limit)],
                10,
                6,
                SAFE_COLOR.stroke_width(2),
            )))?;
        }
        for (z, t) in temps_f.iter().enumerate() {
            self.line(
                &mut chart,
                t.iter().copied(),
                series_color(z).stroke_width(2),
            )?;
        }
        let mut entries: Vec<(Mark, String)> = s
            .zone_names
            .iter()
            .enumerate()
            .map(|(z, name)| (Mark::Line(series_color(z), 3), name.clone()))
            .collect();
        entries.push((Mark::Fill(COMFORT_SHADE), "comfort band 71–74 °F".into()));
        entries.push((Mark::Dashed(SAFE_COLOR), "safe band 60–90 °F".into()));
        canvas::legend(&legend_col, (10, tops[1] + 10), lh, legend_font, &entries)?;

        // Comfort policy strips, zone 0 on top.
        let mut chart = self.chart(&panels[2], 0.0..zones as f64, "", last == 2, false)?;
        for z in 0..zones {
            let row = (zones - 1 - z) as f64;
            let on = &s.zone_policy_on[z];
            let (y0, y1) = (row + 0.12, row + 0.88);
            chart.draw_series(
                self.runs(|i| on[i] == Some(true))
                    .into_iter()
                    .map(|(a, b)| Rectangle::new([(a, y0), (b, y1)], series_color(z).filled())),
            )?;
            chart.draw_series(
                self.runs(|i| on[i] == Some(false))
                    .into_iter()
                    .map(|(a, b)| Rectangle::new([(a, y0), (b, y1)], OFF_COLOR.filled())),
            )?;
            let (px, py) = chart.backend_coord(&(x0, row + 0.5));
            root.draw(&Text::new(
                s.zone_names[z].clone(),
                (px - 8, py),
                text_at(15.0, HPos::Right, VPos::Center),
            ))?;
        }
        canvas::legend(
            &legend_col,
            (10, tops[2] + 10),
            lh,
            legend_font,
            &[
                (Mark::Fill(series_color(0)), "policy ON: 71–74 °F".into()),
                (Mark::Fill(OFF_COLOR), "policy OFF: 60–90 °F".into()),
                (Mark::OutlinedFill(WHITE), "unspecified".into()),
            ],
        )?;

        // HVAC energy per step.
        let kwh: Vec<f64> = s.hvac_j.iter().map(|j| j / 3.6e6).collect();
        let (_, top) = finite_bounds(kwh.iter().copied().chain([0.0])).unwrap_or((0.0, 1.0));
        let y_range = 0.0..if top > 0.0 { top * 1.1 } else { 1.0 };
        let mut chart = self.chart(&panels[3], y_range, "kWh per step", last == 3, true)?;
        let step_days = self.dt / 24.0;
        chart.draw_series(s.hours.iter().zip(&kwh).filter(|(_, e)| e.is_finite()).map(
            |(h, e)| {
                Rectangle::new(
                    [(day(*h), 0.0), (day(*h) + step_days, *e)],
                    ENERGY_COLOR.filled(),
                )
            },
        ))?;
        let minutes = (self.dt * 60.0).round();
        canvas::legend(
            &legend_col,
            (10, tops[3] + 10),
            lh,
            legend_font,
            &[(
                Mark::Fill(ENERGY_COLOR),
                format!("HVAC electricity, kWh per {minutes} min"),
            )],
        )?;

        // Reward.
        if let Some(reward) = &s.reward {
            let y_range = padded(finite_bounds(reward.iter().copied()), 0.08, 1e-3, -1.0..0.0);
            let mut chart = self.chart(&panels[4], y_range, "Reward", true, true)?;
            self.line(
                &mut chart,
                reward.iter().copied(),
                REWARD_COLOR.stroke_width(2),
            )?;
            canvas::legend(
                &legend_col,
                (10, tops[4] + 10),
                lh,
                legend_font,
                &[(Mark::Line(REWARD_COLOR, 3), "reward per step".into())],
            )?;
        }
        Ok(())
    }
}

/// `(lo, hi)` widened to cover another interval.
trait MinMaxWith {
    fn min_max_with(self, other: (f64, f64)) -> (f64, f64);
}

impl MinMaxWith for (f64, f64) {
    fn min_max_with(self, other: (f64, f64)) -> (f64, f64) {
        (self.0.min(other.0), self.1.max(other.1))
    }
}
