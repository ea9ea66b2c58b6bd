//! What every figure shares: the font, writing PNG + SVG, colours, ranges, legends.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::{ReportError, Result, Written};

/// DejaVu Sans, compiled in: plotters' `ab_glyph` text needs a registered font and we use
/// no system font library.
const DEJAVU_SANS: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// The family every text style names; registered to [`DEJAVU_SANS`].
pub(crate) const FAMILY: &str = "sans-serif";

/// Registers the font once per process; `false` if the font did not parse.
fn font_registered() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, DEJAVU_SANS).is_ok()
    })
}

/// A figure that can be drawn on any plotters backend.
pub(crate) trait Figure {
    /// Width and height in pixels (the SVG gets the same size).
    fn size(&self) -> (u32, u32);
    /// Draws on `root`, which is already filled white.
    fn plot<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), DrawError>;
}

/// A backend failure while drawing, as text (the backends' error types differ).
#[derive(Debug)]
pub(crate) struct DrawError(pub String);

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for DrawError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        DrawError(e.to_string())
    }
}

/// `<dir>/<stem>.{png,svg}`, the name input errors carry.
pub(crate) fn figure_path(dir: &Path, stem: &str) -> PathBuf {
    dir.join(format!("{stem}.{{png,svg}}"))
}

/// An [`ReportError::Input`] for the figure `<dir>/<stem>`.
pub(crate) fn bad_input(dir: &Path, stem: &str, message: impl Into<String>) -> ReportError {
    ReportError::Input {
        path: figure_path(dir, stem),
        message: message.into(),
    }
}

/// Checks the stem names a file inside `dir`.
pub(crate) fn check_stem(dir: &Path, stem: &str) -> Result<()> {
    if stem.is_empty() || stem.contains(['/', '\\']) || stem == "." || stem == ".." {
        return Err(bad_input(
            dir,
            stem,
            format!("the file stem {stem:?} must be a plain, non-empty file name"),
        ));
    }
    Ok(())
}

/// Writes `fig` as `<dir>/<stem>.png` and `<dir>/<stem>.svg`, making `dir` if needed.
pub(crate) fn write_figure(dir: &Path, stem: &str, fig: &impl Figure) -> Result<Written> {
    check_stem(dir, stem)?;
    std::fs::create_dir_all(dir).map_err(|source| ReportError::CreateDir {
        path: dir.to_path_buf(),
        source,
    })?;
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    if !font_registered() {
        return Err(ReportError::Draw {
            path: png,
            message: "the compiled-in DejaVu Sans font did not parse".into(),
        });
    }
    let size = fig.size();
    let drawn = {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        draw_and_present(&root, fig)
    };
    finish(&png, drawn)?;
    let drawn = {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        draw_and_present(&root, fig)
    };
    finish(&svg, drawn)?;
    Ok(Written { png, svg })
}

fn draw_and_present<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &impl Figure,
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    fig.plot(root)?;
    root.present()?;
    Ok(())
}

/// Turns a drawing failure into an error naming `path`, removing the partial file that the
/// backend writes when it is dropped unsaved.
fn finish(path: &Path, drawn: Result<(), DrawError>) -> Result<()> {
    drawn.map_err(|DrawError(message)| {
        let _ = std::fs::remove_file(path);
        ReportError::Draw {
            path: path.to_path_buf(),
            message,
        }
    })
}

// ---- text ----------------------------------------------------------------------------------

/// Plain text of `size` px, black, anchored at its top left.
pub(crate) fn text(size: f64) -> TextStyle<'static> {
    TextStyle::from((FAMILY, size).into_font()).color(&BLACK)
}

/// Text anchored as given.
pub(crate) fn text_at(size: f64, h: HPos, v: VPos) -> TextStyle<'static> {
    text(size).pos(Pos::new(h, v))
}

// ---- colours -------------------------------------------------------------------------------

/// Ten distinguishable colours (Tableau 10), used for zones and series.
pub(crate) const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),  // blue
    RGBColor(255, 127, 14),  // orange
    RGBColor(44, 160, 44),   // green
    RGBColor(214, 39, 40),   // red
    RGBColor(148, 103, 189), // purple
    RGBColor(140, 86, 75),   // brown
    RGBColor(227, 119, 194), // pink
    RGBColor(127, 127, 127), // grey
    RGBColor(188, 189, 34),  // olive
    RGBColor(23, 190, 207),  // cyan
];

/// The colour of series `i` (wraps after ten).
pub(crate) fn series_color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Working hours, shaded behind every panel of the week figure.
pub(crate) const WORKING_SHADE: RGBColor = RGBColor(255, 243, 205);
/// The comfort band's fill.
pub(crate) const COMFORT_SHADE: RGBColor = RGBColor(200, 235, 200);
/// Grid lines.
pub(crate) const GRID: RGBColor = RGBColor(225, 225, 225);
/// Coarse grid lines.
pub(crate) const GRID_BOLD: RGBColor = RGBColor(195, 195, 195);

// ---- numbers -------------------------------------------------------------------------------

/// The smallest and largest finite values, if any.
pub(crate) fn finite_bounds(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// `[lo, hi]` widened by `pad` of its span on each side and to at least `min_span`; the
/// `fallback` range when there are no bounds.
pub(crate) fn padded(
    bounds: Option<(f64, f64)>,
    pad: f64,
    min_span: f64,
    fallback: Range<f64>,
) -> Range<f64> {
    let Some((lo, hi)) = bounds else {
        return fallback;
    };
    let mid = (lo + hi) / 2.0;
    let half = ((hi - lo) / 2.0).max(min_span / 2.0);
    let half = half * (1.0 + 2.0 * pad);
    (mid - half)..(mid + half)
}

/// Splits a line into runs of finite points, so a NaN leaves a gap instead of a spike.
pub(crate) fn finite_runs(points: impl IntoIterator<Item = (f64, f64)>) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut run = Vec::new();
    for (x, y) in points {
        if x.is_finite() && y.is_finite() {
            run.push((x, y));
        } else if !run.is_empty() {
            runs.push(std::mem::take(&mut run));
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

/// A tick label with no needless decimals: `45`, `2.5`, `-0.25`.
pub(crate) fn tick(v: &f64) -> String {
    let v = if v.abs() < 1e-12 { 0.0 } else { *v };
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

// ---- legends -------------------------------------------------------------------------------

/// How one legend entry is drawn.
#[derive(Clone, Copy)]
pub(crate) enum Mark {
    /// A solid line of this width.
    Line(RGBColor, u32),
    /// A dashed line.
    Dashed(RGBColor),
    /// A filled box.
    Fill(RGBColor),
    /// A filled box with a dark outline.
    OutlinedFill(RGBColor),
    /// A filled circle.
    Dot(RGBColor),
    /// A filled diamond with a black outline.
    Diamond(RGBColor),
}

/// Draws `entries` one per line from `(x, y)` (pixels of `area`), `line_h` apart.
pub(crate) fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, y): (i32, i32),
    line_h: i32,
    font: f64,
    entries: &[(Mark, String)],
) -> Result<(), DrawError> {
    for (k, (mark, label)) in entries.iter().enumerate() {
        let cy = y + k as i32 * line_h + line_h / 2;
        draw_mark(area, (x, cy), *mark)?;
        area.draw(&Text::new(
            label.clone(),
            (x + 34, cy),
            text_at(font, HPos::Left, VPos::Center),
        ))?;
    }
    Ok(())
}

/// Draws a legend mark 26 px wide whose left middle is at `(x, cy)`.
pub(crate) fn draw_mark<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    (x, cy): (i32, i32),
    mark: Mark,
) -> Result<(), DrawError> {
    match mark {
        Mark::Line(c, w) => {
            area.draw(&PathElement::new(
                vec![(x, cy), (x + 26, cy)],
                c.stroke_width(w),
            ))?;
        }
        Mark::Dashed(c) => {
            for k in 0..3 {
                let x0 = x + k * 10;
                area.draw(&PathElement::new(
                    vec![(x0, cy), (x0 + 6, cy)],
                    c.stroke_width(2),
                ))?;
            }
        }
        Mark::Fill(c) => {
            area.draw(&Rectangle::new([(x, cy - 7), (x + 26, cy + 7)], c.filled()))?;
        }
        Mark::OutlinedFill(c) => {
            area.draw(&Rectangle::new([(x, cy - 7), (x + 26, cy + 7)], c.filled()))?;
            area.draw(&Rectangle::new(
                [(x, cy - 7), (x + 26, cy + 7)],
                RGBColor(90, 90, 90).stroke_width(1),
            ))?;
        }
        Mark::Dot(c) => {
            area.draw(&Circle::new((x + 13, cy), 5, c.filled()))?;
        }
        Mark::Diamond(c) => {
            let pts = diamond((x + 13, cy), 8);
            area.draw(&Polygon::new(pts.clone(), c.filled()))?;
            let mut outline = pts;
            outline.push(outline[0]);
            area.draw(&PathElement::new(outline, BLACK.stroke_width(1)))?;
        }
    }
    Ok(())
}

/// The corners of a diamond of half-size `r` around `(x, y)`.
pub(crate) fn diamond((x, y): (i32, i32), r: i32) -> Vec<(i32, i32)> {
    vec![(x, y - r), (x + r, y), (x, y + r), (x - r, y)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_split_at_nan() {
        let pts = [
            (0.0, 1.0),
            (1.0, f64::NAN),
            (2.0, 2.0),
            (3.0, 3.0),
            (4.0, f64::INFINITY),
        ];
        assert_eq!(
            finite_runs(pts),
            vec![vec![(0.0, 1.0)], vec![(2.0, 2.0), (3.0, 3.0)]]
        );
        assert!(finite_runs([(0.0, f64::NAN)]).is_empty());
    }

    #[test]
    fn padded_ranges_are_never_empty() {
        let r = padded(Some((5.0, 5.0)), 0.05, 2.0, 0.0..1.0);
        assert!(r.start < 5.0 && r.end > 5.0 && r.end - r.start >= 2.0);
        assert_eq!(padded(None, 0.05, 2.0, 0.0..1.0), 0.0..1.0);
        assert_eq!(finite_bounds([f64::NAN, 3.0, -1.0]), Some((-1.0, 3.0)));
        assert_eq!(finite_bounds([f64::NAN]), None);
    }

    #[test]
    fn ticks_drop_needless_decimals() {
        assert_eq!(tick(&45.0), "45");
        assert_eq!(tick(&2.5), "2.5");
        assert_eq!(tick(&-0.25), "-0.25");
        assert_eq!(tick(&-1e-15), "0");
        assert_eq!(tick(&-0.0), "0");
    }
}
