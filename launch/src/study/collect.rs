//! The study's result from its task folders: per point and evaluation location, the mean
//! and half range over seeds of each figure, the paper's beside them; written as
//! `study.md`, `study.csv`, `study.json` and figures (`figures/pareto`, `figures/sweep-*`).

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use vavswarm_report::pareto::{self, Goal, Scatter, ScatterPoint, ScatterSeries};
use vavswarm_report::sweep::{self, Sweep, SweepPanel, SweepPoint, SweepSeries};

use super::file::{PaperRow, Study, labels, show_value};
use super::task;
use crate::output::{thousands, write_json};

/// A figure over seeds.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Stat {
    pub mean: f64,
    /// Half the range over seeds (0 with one seed).
    pub half_range: f64,
    /// Each seed's value, in the order of [`Row::seeds`].
    pub values: Vec<f64>,
}

impl Stat {
    fn of(values: Vec<f64>) -> Stat {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        if finite.is_empty() {
            return Stat {
                mean: f64::NAN,
                half_range: f64::NAN,
                values,
            };
        }
        let mean = finite.iter().sum::<f64>() / finite.len() as f64;
        let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Stat {
            mean,
            half_range: (hi - lo) / 2.0,
            values,
        }
    }

    fn show(&self, digits: usize) -> String {
        if !self.mean.is_finite() {
            "-".into()
        } else if self.half_range > 0.0 {
            format!("{:.digits$} ± {:.digits$}", self.mean, self.half_range)
        } else {
            format!("{:.digits$}", self.mean)
        }
    }

    fn show_count(&self) -> String {
        if !self.mean.is_finite() {
            "-".into()
        } else if self.half_range > 0.0 {
            format!("{} ± {}", thousands(self.mean), thousands(self.half_range))
        } else {
            thousands(self.mean)
        }
    }

    fn spread(&self) -> Option<f64> {
        self.half_range.is_finite().then_some(self.half_range)
    }
}

/// One point in one location.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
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
    #[serde(skip_serializing_if = "Option::is_none")]
    pub paper: Option<PaperRow>,
}

/// A point x seed without its evaluation.
#[derive(Debug, Clone, Serialize, PartialEq, Eq)]
pub struct Missing {
    pub point: String,
    pub seed: u64,
}

/// The whole result.
#[derive(Debug, Clone, Serialize)]
pub struct Table {
    pub name: String,
    pub epochs: u32,
    pub seeds: Vec<u64>,
    pub paths: Vec<String>,
    pub rows: Vec<Row>,
    pub missing: Vec<Missing>,
}

/// The frozen run's figures in a task's `evaluation/evaluation.json` (written by
/// `vavswarm evaluate`); NaN is written as null.
#[derive(Debug, Deserialize)]
struct EvaluationRow {
    location: String,
    frozen: Figures,
}

#[derive(Debug, Deserialize)]
struct Figures {
    saving_pct: Option<f64>,
    temperature_violation_pct: Option<f64>,
    temperature_violation_relaxed_pct: Option<f64>,
    humidity_violation_pct: Option<f64>,
    signal_changes: Option<f64>,
    discomfort_kh: Option<f64>,
}

/// The figures of one metric: name in the tables, getter of ours, getter of the paper's.
type Metric = (
    &'static str,
    &'static str,
    fn(&Row) -> &Stat,
    fn(&PaperRow) -> Option<f64>,
);

const METRICS: [Metric; 6] = [
    (
        "saving %",
        "saving_pct",
        |r| &r.saving_pct,
        |p| p.saving_pct,
    ),
    (
        "outside 71-74 F %",
        "violation_pct",
        |r| &r.violation_pct,
        |p| p.violation_pct,
    ),
    (
        "outside 68-77 F %",
        "violation_relaxed_pct",
        |r| &r.violation_relaxed_pct,
        |p| p.violation_relaxed_pct,
    ),
    (
        "humidity %",
        "humidity_violation_pct",
        |r| &r.humidity_violation_pct,
        |p| p.humidity_violation_pct,
    ),
    (
        "signal changes",
        "signal_changes",
        |r| &r.signal_changes,
        |p| p.signal_changes,
    ),
    (
        "K.h per zone",
        "discomfort_kh",
        |r| &r.discomfort_kh,
        |p| p.discomfort_kh,
    ),
];

/// Reads every finished task of the study in `out`.
pub fn collect(study: &Study, out: &Path) -> Result<Table> {
    let mut rows = Vec::new();
    let mut missing = Vec::new();
    for (p, point) in study.points.iter().enumerate() {
        // Per seed: its evaluation rows.
        let mut evaluated: Vec<(u64, Vec<EvaluationRow>)> = Vec::new();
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
            evaluated.push((t.seed, rows));
        }
        for location in &study.locations_of(point) {
            let mut seeds = Vec::new();
            let mut figures = Vec::new();
            for (seed, rows) in &evaluated {
                if let Some(r) = rows.iter().find(|r| &r.location == location) {
                    seeds.push(*seed);
                    figures.push(&r.frozen);
                }
            }
            let stat = |f: fn(&Figures) -> Option<f64>| {
                Stat::of(figures.iter().map(|x| f(x).unwrap_or(f64::NAN)).collect())
            };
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
                paper: study.paper_row(point, location).cloned(),
            });
        }
    }
    Ok(Table {
        name: study.name.clone(),
        epochs: study.epochs,
        seeds: study.seeds.clone(),
        paths: study.paths.clone(),
        rows,
        missing,
    })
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

fn show_metric(m: usize, stat: &Stat) -> String {
    match METRICS[m].1 {
        "signal_changes" => stat.show_count(),
        "discomfort_kh" => stat.show(1),
        _ => stat.show(2),
    }
}

fn show_paper(m: usize, v: Option<f64>) -> String {
    match (METRICS[m].1, v) {
        (_, None) => "-".into(),
        ("signal_changes", Some(v)) => thousands(v),
        ("discomfort_kh", Some(v)) => format!("{v:.1}"),
        (_, Some(v)) => format!("{v:.2}"),
    }
}

/// The Markdown table: a row per point and location, the paper's figures right of ours.
pub fn markdown(table: &Table) -> String {
    let paper = paper_metrics(table);
    let labels = has_paper_labels(table);
    let mut head = vec!["point".to_string()];
    if labels {
        head.push("paper row".into());
    }
    head.extend(["location".into(), "seeds".into()]);
    for (m, metric) in METRICS.iter().enumerate() {
        head.push(metric.0.to_string());
        if paper.contains(&m) {
            head.push(format!("{} (paper)", metric.0));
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
        for (m, metric) in METRICS.iter().enumerate() {
            cells.push(show_metric(m, (metric.2)(r)));
            if paper.contains(&m) {
                cells.push(show_paper(m, r.paper.as_ref().and_then(metric.3)));
            }
        }
        t.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    t
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

fn csv_number(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// The CSV table: a column per field the points set, then mean and half range of each
/// figure, then the paper's.
pub fn csv(table: &Table) -> String {
    let paper = paper_metrics(table);
    let mut head: Vec<String> = vec!["point".into()];
    head.extend(table.paths.iter().cloned());
    head.extend(["location".into(), "trained".into(), "seeds".into()]);
    for metric in &METRICS {
        head.push(metric.1.to_string());
        head.push(format!("{}_half_range", metric.1));
    }
    if has_paper_labels(table) {
        head.push("paper_label".into());
    }
    for &m in &paper {
        head.push(format!("paper_{}", METRICS[m].1));
    }
    let mut out = head
        .iter()
        .map(|h| csv_field(h))
        .collect::<Vec<_>>()
        .join(",");
    out.push('\n');
    for r in &table.rows {
        let mut cells = vec![csv_field(&r.point)];
        for path in &table.paths {
            cells.push(csv_field(r.shown.get(path).map_or("", String::as_str)));
        }
        cells.push(csv_field(&r.location));
        cells.push(r.trained.to_string());
        cells.push(r.seeds.len().to_string());
        for metric in &METRICS {
            let s = (metric.2)(r);
            cells.push(csv_number(s.mean));
            cells.push(csv_number(s.half_range));
        }
        if has_paper_labels(table) {
            cells.push(csv_field(
                r.paper
                    .as_ref()
                    .and_then(|p| p.label.as_deref())
                    .unwrap_or(""),
            ));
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
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

/// Writes the tables and figures into `out`; returns the Markdown table.
pub fn write(study: &Study, table: &Table, out: &Path) -> Result<String> {
    let md = markdown(table);
    std::fs::write(out.join("study.md"), &md)
        .with_context(|| format!("cannot write {}", out.join("study.md").display()))?;
    std::fs::write(out.join("study.csv"), csv(table))
        .with_context(|| format!("cannot write {}", out.join("study.csv").display()))?;
    write_json(&out.join("study.json"), table)?;
    draw_figures(study, table, &out.join("figures"));
    Ok(md)
}

/// Where the figures' runs are: the training location, or each point's own.
fn where_trained(study: &Study) -> String {
    study
        .common_training_location()
        .map_or_else(|| "each where it trained".into(), str::to_string)
}

/// The trade-off scatter and one sweep per numeric field, of the training location. A figure
/// that cannot be drawn is reported, not fatal: the tables stand without it.
fn draw_figures(study: &Study, table: &Table, dir: &Path) {
    let trained: Vec<&Row> = table
        .rows
        .iter()
        .filter(|r| r.trained && r.saving_pct.mean.is_finite())
        .collect();
    if trained.len() >= 2 {
        let series = |name: &str, x: fn(&Row) -> &Stat| ScatterSeries {
            name: name.into(),
            points: trained
                .iter()
                .map(|r| ScatterPoint {
                    label: r
                        .paper
                        .as_ref()
                        .and_then(|p| p.label.clone())
                        .unwrap_or_else(|| r.point.clone()),
                    x: x(r).mean,
                    y: r.saving_pct.mean,
                    x_spread: x(r).spread(),
                    y_spread: r.saving_pct.spread(),
                })
                .collect(),
        };
        let figure = Scatter {
            title: format!(
                "{}: saving against comfort, {} ({})",
                study.name,
                where_trained(study),
                super::count(study.epochs as usize, "epoch")
            ),
            x_label: "Occupied time outside the band (%)".into(),
            y_label: "HVAC energy saving (%)".into(),
            x_goal: Goal::Min,
            y_goal: Goal::Max,
            series: vec![
                series("outside 71–74 °F", |r| &r.violation_pct),
                series("outside 68–77 °F", |r| &r.violation_relaxed_pct),
            ],
        };
        if let Err(e) = pareto::draw(dir, "pareto", &figure) {
            eprintln!("vavswarm: no trade-off figure: {e}");
        }
    }
    let names = labels(&study.paths);
    for (k, path) in study.paths.iter().enumerate() {
        if let Some(figure) = sweep_of(study, &trained, k, &names)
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
    })
}
