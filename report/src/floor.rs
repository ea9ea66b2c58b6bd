//! The floor plan, each zone coloured by its mean temperature.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use vavswarm_plant::model::FloorPlan;
use vavswarm_proto::paper::{COMFORT_BAND_F, c_to_f};

use crate::canvas::{self, DrawError, Figure, GRID, bad_input, finite_bounds, text, text_at, tick};
use crate::{Result, Written};

const SIZE: (u32, u32) = (1200, 700);
/// The right-hand column: colour bar and north arrow.
const SIDE_W: u32 = 250;
const NO_DATA: RGBColor = RGBColor(200, 200, 200);

/// Draws `<dir>/<stem>.png` and `.svg`: the plan's zones as rectangles (axes in metres) with
/// each zone's name and mean temperature in °F, coloured on a scale shown as a colour bar, and
/// an arrow to true north from the plan's `north_axis`. `mean_temp_c` has one value per zone,
/// °C, in the plan's order; a non-finite value is drawn grey as "no data". It is an error if
/// the counts differ or no value is finite.
pub fn draw(
    dir: impl AsRef<Path>,
    stem: &str,
    plan: &FloorPlan,
    mean_temp_c: &[f64],
    title: &str,
) -> Result<Written> {
    let dir = dir.as_ref();
    if plan.zones.is_empty() {
        return Err(bad_input(dir, stem, "the floor plan has no zones"));
    }
    if mean_temp_c.len() != plan.zones.len() {
        return Err(bad_input(
            dir,
            stem,
            format!(
                "the plan {:?} has {} zones but {} mean temperatures were given",
                plan.name,
                plan.zones.len(),
                mean_temp_c.len()
            ),
        ));
    }
    let temps_f: Vec<f64> = mean_temp_c.iter().map(|c| c_to_f(*c)).collect();
    let Some((lo, hi)) = finite_bounds(temps_f.iter().copied()) else {
        return Err(bad_input(
            dir,
            stem,
            "none of the mean temperatures is a finite number",
        ));
    };
    let rects: Vec<_> = plan
        .zones
        .iter()
        .map(|z| (z.x0, z.x1, z.y0, z.y1))
        .collect();
    if rects
        .iter()
        .any(|r| ![r.0, r.1, r.2, r.3].iter().all(|v| v.is_finite()))
    {
        return Err(bad_input(dir, stem, "a zone has a non-finite corner"));
    }
    // The colour scale: whole °F, at least 2 °F wide.
    let mid = (lo + hi) / 2.0;
    let half = ((hi - lo) / 2.0).max(1.0);
    let scale = ((mid - half).floor(), (mid + half).ceil());
    canvas::write_figure(
        dir,
        stem,
        &Floor {
            plan,
            temps_f,
            scale,
            title,
        },
    )
}

struct Floor<'a> {
    plan: &'a FloorPlan,
    temps_f: Vec<f64>,
    /// The colour bar's range, °F.
    scale: (f64, f64),
    title: &'a str,
}

/// Blue (cool) through pale grey to red (warm), `t` in 0..=1.
fn cool_warm(t: f64) -> RGBColor {
    const STOPS: [(f64, (f64, f64, f64)); 5] = [
        (0.0, (49.0, 54.0, 149.0)),
        (0.25, (116.0, 173.0, 209.0)),
        (0.5, (238.0, 238.0, 228.0)),
        (0.75, (244.0, 109.0, 67.0)),
        (1.0, (165.0, 0.0, 38.0)),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.5
    };
    let k = STOPS
        .windows(2)
        .position(|w| t <= w[1].0)
        .unwrap_or(STOPS.len() - 2);
    let ((t0, a), (t1, b)) = (STOPS[k], STOPS[k + 1]);
    let u = (t - t0) / (t1 - t0);
    let mix = |p: f64, q: f64| (p + (q - p) * u).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Black or white, whichever reads better on `c`.
fn ink_on(c: RGBColor) -> RGBColor {
    let lum = 0.299 * f64::from(c.0) + 0.587 * f64::from(c.1) + 0.114 * f64::from(c.2);
    if lum < 120.0 { WHITE } else { BLACK }
}

impl Floor<'_> {
    fn color(&self, f: f64) -> RGBColor {
        if !f.is_finite() {
            return NO_DATA;
        }
        cool_warm((f - self.scale.0) / (self.scale.1 - self.scale.0))
    }
}

impl Figure for Floor<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn plot<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError> {
        let body = root.titled(self.title, text(24.0))?;
        let (w, h) = body.dim_in_pixel();
        let (main, side) = body.split_horizontally(w - SIDE_W);

        // Equal metres per pixel on both axes.
        let zones = &self.plan.zones;
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for z in zones {
            x0 = x0.min(z.x0.min(z.x1));
            x1 = x1.max(z.x0.max(z.x1));
            y0 = y0.min(z.y0.min(z.y1));
            y1 = y1.max(z.y0.max(z.y1));
        }
        let pad = 0.04 * (x1 - x0).max(y1 - y0).max(1.0);
        let (margin, x_label, y_label) = (15u32, 55u32, 65u32);
        let pw = f64::from((w - SIDE_W).saturating_sub(2 * margin + y_label).max(10));
        let ph = f64::from(h.saturating_sub(2 * margin + x_label).max(10));
        let (dx, dy) = (x1 - x0 + 2.0 * pad, y1 - y0 + 2.0 * pad);
        let m_per_px = (dx / pw).max(dy / ph);
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let (hx, hy) = (pw * m_per_px / 2.0, ph * m_per_px / 2.0);

        let mut chart = ChartBuilder::on(&main)
            .margin(margin)
            .x_label_area_size(x_label)
            .y_label_area_size(y_label)
            .build_cartesian_2d((cx - hx)..(cx + hx), (cy - hy)..(cy + hy))?;
        chart
            .configure_mesh()
            .light_line_style(GRID)
            .bold_line_style(RGBColor(210, 210, 210))
            .max_light_lines(1)
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .x_desc("x (m, east of the drawing)")
            .y_desc("y (m, north of the drawing)")
            .label_style(text(15.0))
            .axis_desc_style(text(17.0))
            .draw()?;

        for (z, t) in zones.iter().zip(&self.temps_f) {
            let fill = self.color(*t);
            let corners = [(z.x0, z.y0), (z.x1, z.y1)];
            chart.draw_series([
                Rectangle::new(corners, fill.filled()),
                Rectangle::new(corners, BLACK.stroke_width(2)),
            ])?;
            let ink = ink_on(fill);
            let value = if t.is_finite() {
                format!("{t:.1} °F")
            } else {
                "no data".to_string()
            };
            let center = ((z.x0 + z.x1) / 2.0, (z.y0 + z.y1) / 2.0);
            let (px, py) = chart.backend_coord(&center);
            let tall = ((z.y1 - z.y0).abs() / m_per_px) as i32;
            let style = |size| text_at(size, HPos::Center, VPos::Center).color(&ink);
            if tall >= 54 {
                root.draw(&Text::new(z.name.clone(), (px, py - 12), style(17.0)))?;
                root.draw(&Text::new(value, (px, py + 12), style(17.0)))?;
            } else {
                root.draw(&Text::new(
                    format!("{}: {value}", z.name),
                    (px, py),
                    style(15.0),
                ))?;
            }
        }

        self.colour_bar(&side)?;
        self.north_arrow(&side)?;
        Ok(())
    }
}

impl Floor<'_> {
    fn colour_bar<DB: DrawingBackend>(
        &self,
        side: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawError> {
        let (bx, top, bottom, bw) = (40, 50, 380, 34);
        side.draw(&Text::new("Mean zone air (°F)", (16, 14), text(17.0)))?;
        let (lo, hi) = self.scale;
        let steps = 120;
        for k in 0..steps {
            let t = (f64::from(k) + 0.5) / f64::from(steps);
            let y_a = bottom - ((bottom - top) * k) / steps;
            let y_b = bottom - ((bottom - top) * (k + 1)) / steps;
            side.draw(&Rectangle::new(
                [(bx, y_b), (bx + bw, y_a)],
                cool_warm(t).filled(),
            ))?;
        }
        side.draw(&Rectangle::new(
            [(bx, top), (bx + bw, bottom)],
            BLACK.stroke_width(1),
        ))?;
        let to_y = |f: f64| bottom - (((f - lo) / (hi - lo)) * f64::from(bottom - top)) as i32;
        let span = hi - lo;
        let step = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0]
            .into_iter()
            .find(|s| span / s <= 10.0)
            .unwrap_or(50.0);
        let mut f = (lo / step).ceil() * step;
        while f <= hi + 1e-9 {
            let y = to_y(f);
            side.draw(&PathElement::new(
                vec![(bx + bw, y), (bx + bw + 6, y)],
                BLACK.stroke_width(1),
            ))?;
            side.draw(&Text::new(
                if step < 1.0 {
                    format!("{f:.1}")
                } else {
                    format!("{f:.0}")
                },
                (bx + bw + 10, y),
                text_at(15.0, HPos::Left, VPos::Center),
            ))?;
            f += step;
        }
        // The comfort band, where it falls on the bar.
        let (c0, c1) = (COMFORT_BAND_F.0.max(lo), COMFORT_BAND_F.1.min(hi));
        if c0 < c1 {
            let (ya, yb) = (to_y(c1), to_y(c0));
            let x = bx - 8;
            side.draw(&PathElement::new(
                vec![(x + 5, ya), (x, ya), (x, yb), (x + 5, yb)],
                RGBColor(0, 120, 0).stroke_width(3),
            ))?;
            side.draw(&Text::new(
                "comfort",
                (x - 4, (ya + yb) / 2),
                text_at(13.0, HPos::Center, VPos::Bottom)
                    .color(&RGBColor(0, 120, 0))
                    .transform(FontTransform::Rotate270),
            ))?;
        }
        if self.temps_f.iter().any(|t| !t.is_finite()) {
            side.draw(&Rectangle::new(
                [(bx, bottom + 16), (bx + bw, bottom + 34)],
                NO_DATA.filled(),
            ))?;
            side.draw(&Text::new(
                "no data",
                (bx + bw + 10, bottom + 25),
                text_at(15.0, HPos::Left, VPos::Center),
            ))?;
        }
        Ok(())
    }

    fn north_arrow<DB: DrawingBackend>(
        &self,
        side: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawError> {
        let (cx, cy, r) = (110, 530, 55);
        side.draw(&Circle::new(
            (cx, cy),
            r,
            RGBColor(150, 150, 150).stroke_width(1),
        ))?;
        // North is `north_axis` degrees counter-clockwise from the drawing's +y (screen up).
        let a = self.plan.north_axis.to_radians();
        let (ux, uy) = (-a.sin(), -a.cos()); // screen coordinates, y down
        let at = |d: f64, side_off: f64| {
            (
                cx + (ux * d - uy * side_off).round() as i32,
                cy + (uy * d + ux * side_off).round() as i32,
            )
        };
        let tip = at(f64::from(r) - 6.0, 0.0);
        side.draw(&PathElement::new(
            vec![at(-(f64::from(r) - 12.0), 0.0), tip],
            BLACK.stroke_width(2),
        ))?;
        side.draw(&Polygon::new(
            vec![
                tip,
                at(f64::from(r) - 24.0, 8.0),
                at(f64::from(r) - 24.0, -8.0),
            ],
            BLACK.filled(),
        ))?;
        side.draw(&Text::new(
            "N",
            at(f64::from(r) + 12.0, 0.0),
            text_at(18.0, HPos::Center, VPos::Center),
        ))?;
        side.draw(&Text::new(
            format!("true north ({:.1}° from +y)", self.plan.north_axis),
            (cx, cy + r + 24),
            text_at(14.0, HPos::Center, VPos::Center),
        ))?;
        Ok(())
    }
}
