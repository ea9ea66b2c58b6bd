//! The study's result from its task folders: per point and evaluation location, the mean
//! and half range over seeds of each figure, the paper's beside them; written as
//! `study.md`, `study.csv`, `study.json` and figures (`figures/pareto`, `figures/sweep-*`).

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use vavswarm_report::pareto::{self, Goal, Scatter, ScatterPoint, ScatterSeries};
use vavswarm_report::sweep::{self, SpreadStyle, Sweep, SweepPanel, SweepPoint, SweepSeries};

use super::beside::{self, Beside};
use super::epochs::{self, EpochRow, Settling};
use super::file::{OperatingPoint, PaperRow, Study, labels, show_value};
use super::task;
use crate::compare::Spread;
use vavswarm_run::{thousands, write_json, write_whole};

/// A figure over seeds.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub(super) struct Stat {
    pub mean: f64,
    /// Half the range over seeds (0 with one seed).
    pub half_range: f64,
    /// Each seed's value, in the order of [`Row::seeds`].
    pub values: Vec<f64>,
}

impl Stat {
    /// The mean and half range of the finite values (`compare`'s [`Spread`]), all kept.
    pub(super) fn of(values: Vec<f64>) -> Stat {
        let s = Spread::of(values.iter().copied());
        Stat {
            mean: s.mean,
            half_range: s.half_range,
            values,
        }
    }

    fn as_spread(&self) -> Spread {
        Spread {
            mean: self.mean,
            half_range: self.half_range,
        }
    }

    fn show(&self, digits: usize) -> String {
        self.as_spread().show(digits)
    }

    fn show_count(&self) -> String {
        self.as_spread().show_count()
    }

    pub(super) fn spread(&self) -> Option<f64> {
        self.half_range.is_finite().then_some(self.half_range)
    }
}

/// One point in one location.
#[derive(Debug, Clone, Serialize)]
pub(super) struct Row {
    pub point: String,
    /// The fields the point sets, by path.
    pub values: serde_json::Map<String, serde_json::Value>,
    /// The same values as the point's id writes them.
    #[serde(skip)]
    pub shown: std::collections::BTreeMap<String, String>,
    pub location: String,
    /// Whether this is the training location.
    pub trained: bool,
    /// The seeds whose evaluation is in.
    pub seeds: Vec<u64>,
    pub saving_pct: Stat,
    /// Occupied time outside 71–74 °F, %.
    pub violation_pct: Stat,
    /// Occupied time outside 68–77 °F, %.
    pub violation_relaxed_pct: Stat,
    pub humidity_violation_pct: Stat,
    pub signal_changes: Stat,
    /// K·h per zone.
    pub discomfort_kh: Stat,
    pub hvac_mj: Stat,
    /// Mean distance of the violating steps from 71–74 °F, °F.
    pub offset_f: Stat,
    /// Mean variance of the zone temperatures, °F².
    pub variance_f2: Stat,
    /// The weather of the run: outdoor dry-bulb mean, maximum, minimum (°F), mean RH (%).
    pub outdoor_mean_f: Stat,
    pub outdoor_max_f: Stat,
    pub outdoor_min_f: Stat,
    pub outdoor_rh_pct: Stat,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paper: Option<PaperRow>,
}

/// A point x seed without its evaluation.
#[derive(Debug, Clone, Serialize, PartialEq, Eq)]
pub(super) struct Missing {
    pub point: String,
    pub seed: u64,
}

/// The whole result.
#[derive(Debug, Clone, Serialize)]
pub(super) struct Table {
    pub name: String,
    pub epochs: u32,
    pub seeds: Vec<u64>,
    pub paths: Vec<String>,
    pub rows: Vec<Row>,
    pub missing: Vec<Missing>,
    /// Each point's training over epochs (its training location), over seeds.
    pub over_epochs: Vec<EpochRow>,
    /// How each point's training settled, for studies of [`epochs::SETTLING_EPOCHS`] or more.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub settling: Vec<Settling>,
    /// The study's operating points, each with the point chosen for it.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub operating_points: Vec<Chosen>,
    /// A comparison's controllers shown with the points (`--beside`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beside: Option<Beside>,
}

/// The text a `csv::Writer` into memory wrote.
pub(super) fn csv_text(w: csv::Writer<Vec<u8>>) -> Result<String> {
    let bytes = w.into_inner().context("cannot finish a CSV table")?;
    String::from_utf8(bytes).context("a CSV table is not UTF-8")
}

/// An operating point and the row chosen for it: the point whose mean CCR at its training
/// location is nearest the one aimed at (`None` while no point is evaluated).
#[derive(Debug, Clone, Serialize)]
pub(super) struct Chosen {
    pub wanted: OperatingPoint,
    /// Index into [`Table::rows`].
    pub row: Option<usize>,
    /// The chosen row's CCR, %.
    pub ccr_pct: f64,
}

/// For each operating point, the trained-location row nearest its CCR (the first on a tie).
fn choose(points: &[OperatingPoint], rows: &[Row]) -> Vec<Chosen> {
    points
        .iter()
        .map(|op| {
            let best = rows
                .iter()
                .enumerate()
                .filter(|(_, r)| r.trained && r.violation_pct.mean.is_finite())
                .map(|(i, r)| (i, 100.0 - r.violation_pct.mean))
                .min_by(|a, b| {
                    (a.1 - op.ccr_pct)
                        .abs()
                        .total_cmp(&(b.1 - op.ccr_pct).abs())
                });
            Chosen {
                wanted: op.clone(),
                row: best.map(|b| b.0),
                ccr_pct: best.map_or(f64::NAN, |b| b.1),
            }
        })
        .collect()
}

/// The operating points' table: each beside the paper's row of the same CCR.
fn operating_markdown(table: &Table) -> String {
    let mut t = String::from(
        "| operating point | chosen point | CCR % | saving % | outside 71-74 F % | outside 68-77 F % | humidity % | signal changes | saving % (paper) | outside 71-74 F % (paper) | humidity % (paper) | signal changes (paper) |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for c in &table.operating_points {
        let w = &c.wanted;
        let name = w
            .label
            .clone()
            .unwrap_or_else(|| format!("@ {} % CCR", w.ccr_pct));
        let ours = match c.row.map(|i| &table.rows[i]) {
            Some(r) => format!(
                "{} | {:.2} | {} | {} | {} | {} | {}",
                r.point,
                c.ccr_pct,
                r.saving_pct.show(2),
                r.violation_pct.show(2),
                r.violation_relaxed_pct.show(2),
                r.humidity_violation_pct.show(2),
                r.signal_changes.show_count()
            ),
            None => "- | - | - | - | - | - | -".into(),
        };
        t.push_str(&format!(
            "| {name} | {ours} | {} | {} | {} | {} |\n",
            show_paper("saving_pct", w.saving_pct),
            show_paper("violation_pct", w.violation_pct),
            show_paper("humidity_violation_pct", w.humidity_violation_pct),
            show_paper("signal_changes", w.signal_changes)
        ));
    }
    let far: Vec<String> = table
        .operating_points
        .iter()
        .filter(|c| (c.ccr_pct - c.wanted.ccr_pct).abs() > FAR_CCR_POINTS)
        .filter_map(|c| {
            let r = &table.rows[c.row?];
            Some(format!(
                "{} % (nearest: {}, {:.2} %)",
                c.wanted.ccr_pct, r.point, c.ccr_pct
            ))
        })
        .collect();
    if !far.is_empty() {
        t.push_str(&format!(
            "\nNo point is within {FAR_CCR_POINTS} points of CCR {}: its row is the nearest the scan reached, not the CCR. A wider scan may reach it.\n",
            far.join("; ")
        ));
    }
    t
}

/// How far (points of CCR) a chosen row may lie from its operating point before the table
/// says that the scan did not reach it.
const FAR_CCR_POINTS: f64 = 0.5;

/// The frozen run's figures in a task's `evaluation/evaluation.json` (written by
/// `vavswarm evaluate`); NaN is written as null.
#[derive(Debug, Deserialize)]
struct EvaluationRow {
    location: String,
    frozen: Figures,
}

#[derive(Debug, Deserialize)]
struct Figures {
    run_folder: std::path::PathBuf,
    hvac_mj: Option<f64>,
    saving_pct: Option<f64>,
    temperature_violation_pct: Option<f64>,
    temperature_violation_relaxed_pct: Option<f64>,
    humidity_violation_pct: Option<f64>,
    signal_changes: Option<f64>,
    discomfort_kh: Option<f64>,
}

/// What a frozen run's own files say beyond its evaluation row: the offset and variance
/// from its `summary.json`, the weather from its `steps.csv`. NaN where a file lacks it.
#[derive(Debug, Clone, Copy)]
struct RunExtras {
    offset_f: f64,
    variance_f2: f64,
    outdoor_mean_f: f64,
    outdoor_max_f: f64,
    outdoor_min_f: f64,
    outdoor_rh_pct: f64,
}

impl RunExtras {
    /// The run in `dir`.
    fn read(dir: &Path) -> RunExtras {
        let summary = vavswarm_run::Summary::read(&dir.join("summary.json")).ok();
        let episode = summary.as_ref().and_then(|s| s.episode());
        let (mut n, mut sum_f, mut max_f, mut min_f, mut sum_rh) =
            (0u64, 0.0, f64::NEG_INFINITY, f64::INFINITY, 0.0);
        // Only the two weather columns, found by name. A row whose weather is missing, does
        // not parse or is not finite is left out of the means rather than failing the table.
        use vavswarm_run::steps::column;
        let weather = |reader: &mut csv::Reader<std::fs::File>| {
            let headers = reader.headers().ok()?;
            let at = |name| headers.iter().position(|h| h == name);
            Some((at(column::OUTDOOR_C)?, at(column::OUTDOOR_RH)?))
        };
        if let Ok(mut reader) = csv::Reader::from_path(dir.join("steps.csv"))
            && let Some((c_at, rh_at)) = weather(&mut reader)
        {
            let number = |row: &csv::StringRecord, at: usize| {
                row.get(at).and_then(|cell| cell.trim().parse::<f64>().ok())
            };
            for row in reader.records().flatten() {
                if let (Some(c), Some(h)) = (number(&row, c_at), number(&row, rh_at))
                    && c.is_finite()
                    && h.is_finite()
                {
                    let t_f = c * 9.0 / 5.0 + 32.0;
                    n += 1;
                    sum_f += t_f;
                    max_f = max_f.max(t_f);
                    min_f = min_f.min(t_f);
                    sum_rh += h;
                }
            }
        }
        let mean = |sum: f64| if n == 0 { f64::NAN } else { sum / n as f64 };
        RunExtras {
            offset_f: episode.map_or(f64::NAN, |e| e.comfort.mean_offset_f),
            variance_f2: episode.map_or(f64::NAN, |e| e.heat_transfer.variance_f2),
            outdoor_mean_f: mean(sum_f),
            outdoor_max_f: if n == 0 { f64::NAN } else { max_f },
            outdoor_min_f: if n == 0 { f64::NAN } else { min_f },
            outdoor_rh_pct: mean(sum_rh),
        }
    }
}

/// The figures of one metric: name in the tables, its key, getter of ours, getter of the
/// paper's, and whether the Markdown table always shows it (the others show only where the
/// paper gives them; the CSV and JSON hold every one).
type Metric = (
    &'static str,
    &'static str,
    fn(&Row) -> &Stat,
    fn(&PaperRow) -> Option<f64>,
    bool,
);

const METRICS: [Metric; 13] = [
    (
        "saving %",
        "saving_pct",
        |r| &r.saving_pct,
        |p| p.saving_pct,
        true,
    ),
    (
        "outside 71-74 F %",
        "violation_pct",
        |r| &r.violation_pct,
        |p| p.violation_pct,
        true,
    ),
    (
        "outside 68-77 F %",
        "violation_relaxed_pct",
        |r| &r.violation_relaxed_pct,
        |p| p.violation_relaxed_pct,
        true,
    ),
    (
        "humidity %",
        "humidity_violation_pct",
        |r| &r.humidity_violation_pct,
        |p| p.humidity_violation_pct,
        true,
    ),
    (
        "signal changes",
        "signal_changes",
        |r| &r.signal_changes,
        |p| p.signal_changes,
        true,
    ),
    (
        "K.h per zone",
        "discomfort_kh",
        |r| &r.discomfort_kh,
        |p| p.discomfort_kh,
        true,
    ),
    ("HVAC MJ", "hvac_mj", |r| &r.hvac_mj, |p| p.hvac_mj, false),
    (
        "offset F",
        "offset_f",
        |r| &r.offset_f,
        |p| p.offset_f,
        false,
    ),
    (
        "variance F2",
        "variance_f2",
        |r| &r.variance_f2,
        |p| p.variance_f2,
        false,
    ),
    (
        "outdoor mean F",
        "outdoor_mean_f",
        |r| &r.outdoor_mean_f,
        |p| p.outdoor_mean_f,
        false,
    ),
    (
        "outdoor max F",
        "outdoor_max_f",
        |r| &r.outdoor_max_f,
        |p| p.outdoor_max_f,
        false,
    ),
    (
        "outdoor min F",
        "outdoor_min_f",
        |r| &r.outdoor_min_f,
        |p| p.outdoor_min_f,
        false,
    ),
    (
        "outdoor RH %",
        "outdoor_rh_pct",
        |r| &r.outdoor_rh_pct,
        |p| p.outdoor_rh_pct,
        false,
    ),
];

/// Reads every finished task of the study in `out`, and the comparison in `beside` if given.
pub(super) fn collect(study: &Study, out: &Path, beside: Option<&beside::Wanted>) -> Result<Table> {
    let beside = beside.map(|w| beside::load(w, study)).transpose()?;
    let mut rows = Vec::new();
    let mut missing = Vec::new();
    for (p, point) in study.points.iter().enumerate() {
        // Per seed: its evaluation rows.
        let mut evaluated: Vec<(u64, Vec<(EvaluationRow, RunExtras)>)> = Vec::new();
        for t in study.tasks.iter().filter(|t| t.point == p) {
            let dir = study.task_dir(out, t);
            if task::finished(study, t, &dir).is_none() {
                missing.push(Missing {
                    point: point.id.clone(),
                    seed: t.seed,
                });
                continue;
            }
            let path = dir.join("evaluation").join("evaluation.json");
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            let rows: Vec<EvaluationRow> = serde_json::from_str(&text)
                .with_context(|| format!("{} is not an evaluation table", path.display()))?;
            // Each frozen run's folder, as it lies under this task's evaluation folder now
            // (the study folder may have moved since it ran).
            let rows = rows
                .into_iter()
                .map(|r| {
                    let names: Vec<_> = r.frozen.run_folder.iter().collect();
                    let tail = names[names.len().saturating_sub(2)..]
                        .iter()
                        .collect::<std::path::PathBuf>();
                    let extras = RunExtras::read(&dir.join("evaluation").join(tail));
                    (r, extras)
                })
                .collect();
            evaluated.push((t.seed, rows));
        }
        for location in &study.locations_of(point) {
            let mut seeds = Vec::new();
            let mut figures = Vec::new();
            let mut more = Vec::new();
            for (seed, rows) in &evaluated {
                if let Some((r, x)) = rows.iter().find(|(r, _)| &r.location == location) {
                    seeds.push(*seed);
                    figures.push(&r.frozen);
                    more.push(*x);
                }
            }
            let stat = |f: fn(&Figures) -> Option<f64>| {
                Stat::of(figures.iter().map(|x| f(x).unwrap_or(f64::NAN)).collect())
            };
            let extra = |f: fn(&RunExtras) -> f64| Stat::of(more.iter().map(f).collect());
            rows.push(Row {
                point: point.id.clone(),
                values: point
                    .values
                    .iter()
                    .map(|(path, v)| {
                        (
                            path.clone(),
                            serde_json::to_value(v).unwrap_or(serde_json::Value::Null),
                        )
                    })
                    .collect(),
                shown: point
                    .values
                    .iter()
                    .map(|(path, v)| (path.clone(), show_value(v)))
                    .collect(),
                location: location.clone(),
                trained: *location == point.trained_in,
                seeds,
                saving_pct: stat(|f| f.saving_pct),
                violation_pct: stat(|f| f.temperature_violation_pct),
                violation_relaxed_pct: stat(|f| f.temperature_violation_relaxed_pct),
                humidity_violation_pct: stat(|f| f.humidity_violation_pct),
                signal_changes: stat(|f| f.signal_changes),
                discomfort_kh: stat(|f| f.discomfort_kh),
                hvac_mj: stat(|f| f.hvac_mj),
                offset_f: extra(|x| x.offset_f),
                variance_f2: extra(|x| x.variance_f2),
                outdoor_mean_f: extra(|x| x.outdoor_mean_f),
                outdoor_max_f: extra(|x| x.outdoor_max_f),
                outdoor_min_f: extra(|x| x.outdoor_min_f),
                outdoor_rh_pct: extra(|x| x.outdoor_rh_pct),
                paper: study.paper_row(point, location).cloned(),
            });
        }
    }
    let over_epochs = epochs::over_epochs(study, out);
    Ok(Table {
        name: study.name.clone(),
        epochs: study.epochs,
        seeds: study.seeds.clone(),
        paths: study.paths.clone(),
        settling: epochs::settling(&over_epochs, &study.points),
        over_epochs,
        operating_points: choose(&study.operating_points, &rows),
        rows,
        missing,
        beside,
    })
}

/// The rows drawn on the trade-off figure (evaluated where they trained), each with its
/// label: the paper's row name where the study gives one, else the point's id.
fn trained_rows(table: &Table) -> Vec<(&str, &Row)> {
    table
        .rows
        .iter()
        .filter(|r| r.trained && r.saving_pct.mean.is_finite())
        .map(|r| {
            let label = r.paper.as_ref().and_then(|p| p.label.as_deref());
            (label.unwrap_or(&r.point), r)
        })
        .collect()
}

/// The metrics the paper gives for some row of the study.
fn paper_metrics(table: &Table) -> Vec<usize> {
    (0..METRICS.len())
        .filter(|&m| {
            table
                .rows
                .iter()
                .any(|r| r.paper.as_ref().and_then(METRICS[m].3).is_some())
        })
        .collect()
}

fn has_paper_labels(table: &Table) -> bool {
    table
        .rows
        .iter()
        .any(|r| r.paper.as_ref().is_some_and(|p| p.label.is_some()))
}

/// Ours of the metric `key`: counts whole, K·h to a tenth, the rest to hundredths.
fn show_metric(key: &str, stat: &Stat) -> String {
    match key {
        "signal_changes" | "hvac_mj" => stat.show_count(),
        "discomfort_kh" => stat.show(1),
        _ => stat.show(2),
    }
}

/// The paper's figure of the metric `key`, as [`show_metric`] shows ours.
fn show_paper(key: &str, v: Option<f64>) -> String {
    match (key, v) {
        (_, None) => "-".into(),
        ("signal_changes" | "hvac_mj", Some(v)) => thousands(v),
        ("discomfort_kh", Some(v)) => format!("{v:.1}"),
        (_, Some(v)) => format!("{v:.2}"),
    }
}

/// The Markdown table: a row per point and location, the paper's figures right of ours.
pub(super) fn markdown(table: &Table) -> String {
    let paper = paper_metrics(table);
    let labels = has_paper_labels(table);
    let mut head = vec!["point".to_string()];
    if labels {
        head.push("paper row".into());
    }
    head.extend(["location".into(), "seeds".into()]);
    let shown: Vec<usize> = (0..METRICS.len())
        .filter(|m| METRICS[*m].4 || paper.contains(m))
        .collect();
    for &m in &shown {
        head.push(METRICS[m].0.to_string());
        if paper.contains(&m) {
            head.push(format!("{} (paper)", METRICS[m].0));
        }
    }
    let mut t = format!("| {} |\n", head.join(" | "));
    t.push('|');
    for (i, _) in head.iter().enumerate() {
        t.push_str(if i < 2 + usize::from(labels) {
            "---|"
        } else {
            "---:|"
        });
    }
    t.push('\n');
    let all_seeds = table.seeds.len();
    for r in &table.rows {
        let mut cells = vec![r.point.clone()];
        if labels {
            cells.push(
                r.paper
                    .as_ref()
                    .and_then(|p| p.label.clone())
                    .unwrap_or_else(|| "-".into()),
            );
        }
        cells.push(if r.trained {
            format!("{} (trained)", r.location)
        } else {
            r.location.clone()
        });
        cells.push(if r.seeds.len() == all_seeds {
            r.seeds.len().to_string()
        } else {
            format!("{} of {all_seeds}", r.seeds.len())
        });
        for &m in &shown {
            let metric = &METRICS[m];
            cells.push(show_metric(metric.1, (metric.2)(r)));
            if paper.contains(&m) {
                cells.push(show_paper(metric.1, r.paper.as_ref().and_then(metric.3)));
            }
        }
        t.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    t.push_str(&epochs::settling_markdown(&table.settling));
    if !table.operating_points.is_empty() {
        t.push_str("\nOperating points: the point nearest each comfort compliance ratio (CCR, 100 minus the time outside 71-74 F) where it trained.\n\n");
        t.push_str(&operating_markdown(table));
    }
    if let Some(b) = &table.beside {
        t.push_str(&beside::markdown(b, &trained_rows(table)));
    }
    t
}

/// A number's CSV cell; empty when it is not a number.
pub(super) fn csv_number(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// The CSV table: a column per field the points set, then mean and half range of each
/// figure, then the paper's.
pub(super) fn csv(table: &Table) -> Result<String> {
    let paper = paper_metrics(table);
    let labels = has_paper_labels(table);
    let mut head: Vec<String> = vec!["point".into()];
    head.extend(table.paths.iter().cloned());
    head.extend(["location".into(), "trained".into(), "seeds".into()]);
    for metric in &METRICS {
        head.push(metric.1.to_string());
        head.push(format!("{}_half_range", metric.1));
    }
    if labels {
        head.push("paper_label".into());
    }
    for &m in &paper {
        head.push(format!("paper_{}", METRICS[m].1));
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&head)?;
    for r in &table.rows {
        let mut cells = vec![r.point.clone()];
        for path in &table.paths {
            cells.push(r.shown.get(path).cloned().unwrap_or_default());
        }
        cells.push(r.location.clone());
        cells.push(r.trained.to_string());
        cells.push(r.seeds.len().to_string());
        for metric in &METRICS {
            let s = (metric.2)(r);
            cells.push(csv_number(s.mean));
            cells.push(csv_number(s.half_range));
        }
        if labels {
            cells.push(
                r.paper
                    .as_ref()
                    .and_then(|p| p.label.clone())
                    .unwrap_or_default(),
            );
        }
        for &m in &paper {
            cells.push(
                r.paper
                    .as_ref()
                    .and_then(METRICS[m].3)
                    .map(csv_number)
                    .unwrap_or_default(),
            );
        }
        w.write_record(&cells)?;
    }
    csv_text(w)
}

/// Writes the tables and figures into `out`; returns the Markdown table.
pub(super) fn write(study: &Study, table: &Table, out: &Path) -> Result<String> {
    let write_text = |name: &str, text: &str| write_whole(&out.join(name), text.as_bytes());
    let md = markdown(table);
    write_text("study.md", &md)?;
    write_text("study.csv", &csv(table)?)?;
    write_json(&out.join("study.json"), table)?;
    write_text("epochs.csv", &epochs::csv(&table.over_epochs)?)?;
    draw_figures(study, table, &out.join("figures"));
    Ok(md)
}

/// Where the figures' runs are: the training location, or each point's own.
pub(super) fn where_trained(study: &Study) -> String {
    study
        .common_training_location()
        .map_or_else(|| "each where it trained".into(), str::to_string)
}

/// The trade-off scatter and one sweep per numeric field, of the training location. A figure
/// that cannot be drawn is reported, not fatal: the tables stand without it.
fn draw_figures(study: &Study, table: &Table, dir: &Path) {
    let trained = trained_rows(table);
    if trained.len() >= 2 {
        let series =
            |name: &str, x: fn(&Row) -> &Stat, theirs: fn(&beside::Controller) -> Spread| {
                let ours = trained.iter().map(|(label, r)| ScatterPoint {
                    label: (*label).to_string(),
                    x: x(r).mean,
                    y: r.saving_pct.mean,
                    x_spread: x(r).spread(),
                    y_spread: r.saving_pct.spread(),
                });
                let controllers = table.beside.iter().flat_map(Beside::saving);
                let beside = controllers.map(|c| ScatterPoint {
                    label: c.name.clone(),
                    x: theirs(c).mean,
                    y: c.saving_pct.mean,
                    x_spread: (c.seeds > 1).then_some(theirs(c).half_range),
                    y_spread: (c.seeds > 1).then_some(c.saving_pct.half_range),
                });
                ScatterSeries {
                    name: name.into(),
                    points: ours.chain(beside).collect(),
                }
            };
        let beside = table.beside.as_ref().map_or_else(String::new, |b| {
            let name = b.folder.file_name().unwrap_or_default().to_string_lossy();
            format!(", beside {name}")
        });
        let figure = Scatter {
            title: format!(
                "{}: saving against comfort, {} ({}){beside}",
                study.name,
                where_trained(study),
                super::count(study.epochs as usize, "epoch")
            ),
            x_label: "Occupied time outside the band (%)".into(),
            y_label: "HVAC energy saving (%)".into(),
            x_goal: Goal::Min,
            y_goal: Goal::Max,
            series: vec![
                series(
                    "outside 71–74 °F",
                    |r| &r.violation_pct,
                    |c| c.violation_pct,
                ),
                series(
                    "outside 68–77 °F",
                    |r| &r.violation_relaxed_pct,
                    |c| c.violation_relaxed_pct,
                ),
            ],
        };
        if let Err(e) = pareto::draw(dir, "pareto", &figure) {
            eprintln!("vavswarm: no trade-off figure: {e}");
        }
    }
    if let Some(figure) = epochs::figure(study, &table.over_epochs)
        && let Err(e) = sweep::draw(dir, "epochs", &figure)
    {
        eprintln!("vavswarm: no figure over epochs: {e}");
    }
    let names = labels(&study.paths);
    let rows: Vec<&Row> = trained.iter().map(|(_, r)| *r).collect();
    for (k, path) in study.paths.iter().enumerate() {
        if let Some(figure) = sweep_of(study, &rows, k, &names)
            && let Err(e) = sweep::draw(dir, &format!("sweep-{}", names[k]), &figure)
        {
            eprintln!("vavswarm: no figure over {path}: {e}");
        }
    }
}

/// The figures over the `k`-th path, a line per combination of the other fields; `None`
/// unless the path's values are numbers and some line has two of them.
fn sweep_of(study: &Study, rows: &[&Row], k: usize, names: &[String]) -> Option<Sweep> {
    let path = &study.paths[k];
    let number = |r: &Row| r.values.get(path).and_then(|v| v.as_f64());
    // Series: the other fields' values.
    let mut series: Vec<(String, Vec<&Row>)> = Vec::new();
    for r in rows {
        number(r)?;
        let name = study
            .paths
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != k)
            .filter_map(|(j, p)| Some(format!("{}={}", names[j], r.shown.get(p)?)))
            .collect::<Vec<_>>()
            .join(",");
        match series.iter_mut().find(|(n, _)| *n == name) {
            Some((_, members)) => members.push(r),
            None => series.push((name, vec![r])),
        }
    }
    if !series.iter().any(|(_, members)| members.len() >= 2) {
        return None;
    }
    let panel = |y_label: &str, get: fn(&Row) -> &Stat| SweepPanel {
        y_label: y_label.into(),
        series: series
            .iter()
            .map(|(name, members)| SweepSeries {
                name: if name.is_empty() {
                    study.name.clone()
                } else {
                    name.clone()
                },
                points: members
                    .iter()
                    .filter_map(|r| {
                        Some(SweepPoint {
                            x: number(r)?,
                            y: get(r).mean,
                            spread: get(r).spread(),
                        })
                    })
                    .collect(),
            })
            .collect(),
    };
    Some(Sweep {
        title: format!(
            "{}: figures over {}, {} ({})",
            study.name,
            names[k],
            where_trained(study),
            super::count(study.epochs as usize, "epoch")
        ),
        x_label: path.clone(),
        panels: vec![
            panel("Saving (%)", |r| &r.saving_pct),
            panel("Outside 71–74 °F (%)", |r| &r.violation_pct),
            panel("Outside 68–77 °F (%)", |r| &r.violation_relaxed_pct),
            panel("Signal changes", |r| &r.signal_changes),
            panel("K·h per zone", |r| &r.discomfort_kh),
        ],
        spread: SpreadStyle::Bars,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stat(v: f64) -> Stat {
        Stat::of(vec![v])
    }

    /// A row trained in Greenville with `violation` % outside 71-74 F.
    fn row(point: &str, violation: f64, trained: bool) -> Row {
        Row {
            point: point.into(),
            values: Default::default(),
            shown: Default::default(),
            location: "greenville".into(),
            trained,
            seeds: vec![1],
            saving_pct: stat(20.0),
            violation_pct: stat(violation),
            violation_relaxed_pct: stat(0.1),
            humidity_violation_pct: stat(2.0),
            signal_changes: stat(1000.0),
            discomfort_kh: stat(10.0),
            hvac_mj: stat(100_000.0),
            offset_f: stat(0.5),
            variance_f2: stat(0.1),
            outdoor_mean_f: stat(60.0),
            outdoor_max_f: stat(96.0),
            outdoor_min_f: stat(16.0),
            outdoor_rh_pct: stat(68.0),
            paper: None,
        }
    }

    /// A one-seed, one-epoch study's table of `rows`, with nothing else in it.
    fn table(rows: Vec<Row>) -> Table {
        Table {
            name: "s".into(),
            epochs: 1,
            seeds: vec![1],
            paths: vec![],
            rows,
            missing: vec![],
            over_epochs: vec![],
            settling: vec![],
            operating_points: vec![],
            beside: None,
        }
    }

    fn wanted(ccr_pct: f64) -> OperatingPoint {
        OperatingPoint {
            ccr_pct,
            label: Some(format!("Ours @ {ccr_pct}% CCR")),
            saving_pct: Some(37.48),
            violation_pct: None,
            humidity_violation_pct: None,
            signal_changes: Some(36057.0),
        }
    }

    #[test]
    fn an_operating_point_is_the_trained_row_nearest_its_ccr() {
        let rows = vec![
            row("eta_t=1", 6.0, true),
            row("eta_t=5", 1.6, true),
            row("eta_t=20", 0.8, true),
            // Not where it trained: never chosen, however near.
            row("eta_t=50", 1.0, false),
        ];
        let chosen = choose(&[wanted(99.0), wanted(98.5), wanted(95.0)], &rows);
        let picked: Vec<Option<usize>> = chosen.iter().map(|c| c.row).collect();
        assert_eq!(picked, [Some(2), Some(1), Some(0)]);
        assert!((chosen[0].ccr_pct - 99.2).abs() < 1e-9);
        let table = Table {
            operating_points: chosen,
            ..table(rows)
        };
        let md = markdown(&table);
        assert!(
            md.contains("| Ours @ 99% CCR | eta_t=20 | 99.20 | 20.00 | 0.80 | 0.10 | 2.00 | 1,000 | 37.48 | - | - | 36,057 |"),
            "{md}"
        );
        // 95 % is a point away from the nearest row (94 %): the table says it was not reached,
        // and names only that one.
        assert!(
            md.contains(
                "No point is within 0.5 points of CCR 95 % (nearest: eta_t=1, 94.00 %): its row"
            ),
            "{md}"
        );
        assert!(
            !md.contains("CCR 99 %") && !md.contains("98.5 % (nearest"),
            "{md}"
        );
        // No row evaluated yet: the operating point is listed, chosen from nothing.
        assert_eq!(choose(&[wanted(99.0)], &[])[0].row, None);
    }

    #[test]
    fn a_comparison_beside_the_points_shares_their_front() {
        let spread = |mean: f64| Spread {
            mean,
            half_range: 0.0,
        };
        let controller =
            |name: &str, baseline: bool, saving: f64, violation: f64| beside::Controller {
                name: name.into(),
                baseline,
                seeds: 1,
                saving_pct: spread(saving),
                violation_pct: spread(violation),
                violation_relaxed_pct: spread(0.0),
                discomfort_kh: spread(1.0),
            };
        // The points save 20 % (the test rows) at 1 % and 6 %; the rule saves 22 % at 2 %,
        // the MPC 26 % at 16 %, and the schedule is the baseline at 0.5 %.
        let mut rows = vec![row("eta_s=1", 1.0, true), row("eta_s=2", 6.0, true)];
        rows.push(row("eta_s=3", 0.5, false));
        let table = Table {
            beside: Some(Beside {
                folder: "/runs/cmp".into(),
                controllers: vec![
                    controller("schedule", true, f64::NAN, 0.5),
                    controller("optimal-start", false, 22.0, 2.0),
                    controller("mpc", false, 26.0, 16.0),
                ],
            }),
            ..table(rows)
        };
        let md = markdown(&table);
        assert!(md.contains("| schedule | 1 | - | 0.50 |"), "{md}");
        assert!(
            md.contains("| optimal-start | 1 | 22.00 | 2.00 | 0.00 | 1.0 |"),
            "{md}"
        );
        // eta_s=2 is beaten by the rule; the untrained row and the schedule are not drawn.
        assert!(
            md.contains("71-74 °F, the study's points and these together (the schedule aside, as the baseline): eta_s=1, optimal-start, mpc."),
            "{md}"
        );
        // Against 68-77 °F every one is at 0.1 % or 0 %: the rule and the MPC beat the points.
        assert!(
            md.contains("Against the time outside 68-77 °F: mpc."),
            "{md}"
        );
    }

    #[test]
    fn the_extra_figures_show_only_where_the_paper_gives_them() {
        let mut rows = vec![row("a", 1.0, true)];
        let t = table;
        let md = markdown(&t(rows.clone()));
        assert!(!md.contains("HVAC MJ"), "{md}");
        let csv_text = csv(&t(rows.clone())).unwrap();
        assert!(
            csv_text.contains(",hvac_mj,hvac_mj_half_range,"),
            "{csv_text}"
        );
        rows[0].paper = Some(PaperRow {
            point: "a".into(),
            location: None,
            label: Some("SC_Greenville".into()),
            saving_pct: None,
            violation_pct: None,
            violation_relaxed_pct: None,
            humidity_violation_pct: None,
            signal_changes: None,
            discomfort_kh: None,
            hvac_mj: Some(128_683.0),
            offset_f: None,
            variance_f2: None,
            outdoor_mean_f: None,
            outdoor_max_f: None,
            outdoor_min_f: None,
            outdoor_rh_pct: None,
        });
        let md = markdown(&t(rows));
        assert!(md.contains("| HVAC MJ | HVAC MJ (paper) |"), "{md}");
        assert!(md.contains("| 100,000 | 128,683 |"), "{md}");
    }

    #[test]
    fn the_csv_table_quotes_what_needs_it_and_reads_back() {
        let mut r = row("label=\"a, b\"", 1.0, true);
        r.saving_pct = stat(f64::NAN);
        let text = csv(&table(vec![r])).unwrap();
        let mut reader = csv::Reader::from_reader(text.as_bytes());
        let head = reader.headers().unwrap().clone();
        let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
        assert_eq!(rows.len(), 1, "{text}");
        assert_eq!(rows[0].len(), head.len(), "{text}");
        assert_eq!(&rows[0][0], "label=\"a, b\"", "{text}");
        let saving = head.iter().position(|h| h == "saving_pct").unwrap();
        // Not a number: an empty cell, never "NaN".
        assert_eq!(&rows[0][saving], "", "{text}");
        let violation = head.iter().position(|h| h == "violation_pct").unwrap();
        assert_eq!(rows[0][violation].parse::<f64>().unwrap(), 1.0, "{text}");
    }

    #[test]
    fn the_weather_and_offsets_come_from_the_runs_files() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(
            tmp.path().join("steps.csv"),
            "step,sim_hours,outdoor_c,outdoor_rh,working_hours,hvac_j\n0,0.0833,0.000,60.00,0,1.0\n1,0.1667,10.000,80.00,0,1.0\n",
        )
        .unwrap();
        std::fs::write(
            tmp.path().join("summary.json"),
            // A January week's summary, with the two figures read here set to 0.25 and 0.5.
            include_str!("../../../run/src/testdata/summary.json"),
        )
        .unwrap();
        let x = RunExtras::read(tmp.path());
        assert_eq!(
            (
                x.outdoor_mean_f,
                x.outdoor_max_f,
                x.outdoor_min_f,
                x.outdoor_rh_pct
            ),
            (41.0, 50.0, 32.0, 70.0)
        );
        assert_eq!((x.offset_f, x.variance_f2), (0.25, 0.5));
        // No files: not a number, never a zero.
        let none = RunExtras::read(&tmp.path().join("nowhere"));
        assert!(none.outdoor_mean_f.is_nan() && none.offset_f.is_nan());
    }
}
