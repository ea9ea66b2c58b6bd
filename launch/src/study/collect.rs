//! The study's result from its task folders: per point and evaluation location, the mean
//! and half range over seeds of each figure, the paper's beside them; written as
//! `study.md`, `study.csv`, `study.json` and figures (`figures/pareto`, `figures/sweep-*`).

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use vavswarm_report::pareto::{self, Goal, Scatter, ScatterPoint, ScatterSeries};
use vavswarm_report::sweep::{self, SpreadStyle, Sweep, SweepPanel, SweepPoint, SweepSeries};

use super::beside::{self, Beside};
use super::file::{OperatingPoint, PaperRow, Point, Study, labels, show_value};
use super::task;
use crate::compare::{CONVERGED_WITHIN, Spread};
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
    /// The mean and half range of the finite values (`compare`'s [`Spread`]), all kept.
    fn of(values: Vec<f64>) -> Stat {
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
    /// Each point's training over epochs (its training location), over seeds.
    pub over_epochs: Vec<EpochRow>,
    /// How each point's training settled, for studies of [`SETTLING_EPOCHS`] or more.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub settling: Vec<Settling>,
    /// The study's operating points, each with the point chosen for it.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub operating_points: Vec<Chosen>,
    /// A comparison's controllers shown with the points (`--beside`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beside: Option<Beside>,
}

/// One training epoch of one point, over the seeds that have it (each task's
/// `train/epochs.json`, written by `vavswarm train`): the run under training, exploring.
#[derive(Debug, Clone, Serialize)]
pub struct EpochRow {
    pub point: String,
    pub epoch: u32,
    /// The seeds that trained this epoch.
    pub seeds: usize,
    /// The seed of each of the figures' values: every seed that has trained, one that has
    /// not trained this far yet with a value that is not a number.
    pub seed_order: Vec<u64>,
    pub mean_reward: Stat,
    pub saving_pct: Stat,
    pub violation_pct: Stat,
    pub violation_relaxed_pct: Stat,
}

/// What `epochs.json` holds of each epoch.
#[derive(Debug, Deserialize)]
struct EpochFigures {
    saving_pct: Option<f64>,
    temperature_violation_pct: Option<f64>,
    temperature_violation_relaxed_pct: Option<f64>,
    mean_reward: Option<f64>,
}

/// The epochs of every point, from whichever of its tasks have trained (finished or not).
fn over_epochs(study: &Study, out: &Path) -> Vec<EpochRow> {
    let mut rows = Vec::new();
    for (p, point) in study.points.iter().enumerate() {
        let (seed_order, histories): (Vec<u64>, Vec<Vec<EpochFigures>>) = study
            .tasks
            .iter()
            .filter(|t| t.point == p)
            .filter_map(|t| {
                let path = study.task_dir(out, t).join("train").join("epochs.json");
                let history = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
                Some((t.seed, history))
            })
            .unzip();
        let longest = histories.iter().map(Vec::len).max().unwrap_or(0);
        for k in 0..longest {
            let at: Vec<Option<&EpochFigures>> = histories.iter().map(|h| h.get(k)).collect();
            let stat = |f: fn(&EpochFigures) -> Option<f64>| {
                Stat::of(
                    at.iter()
                        .map(|e| e.and_then(f).unwrap_or(f64::NAN))
                        .collect(),
                )
            };
            rows.push(EpochRow {
                point: point.id.clone(),
                epoch: k as u32 + 1,
                seeds: at.iter().flatten().count(),
                seed_order: seed_order.clone(),
                mean_reward: stat(|e| e.mean_reward),
                saving_pct: stat(|e| e.saving_pct),
                violation_pct: stat(|e| e.temperature_violation_pct),
                violation_relaxed_pct: stat(|e| e.temperature_violation_relaxed_pct),
            });
        }
    }
    rows
}

/// The fewest epochs a study trains for its table to say how training settled: with fewer,
/// the last half is too short to call settled.
pub const SETTLING_EPOCHS: u32 = 10;

/// How one point's training settled, from its epochs' means over seeds. Settled means the
/// mean over the last half of the epochs; the paper's "reaches the same reward level" is the
/// first epoch within 5 % of it, its "keeps fluctuating" the spread over the last half and
/// whether that half still drifts. The mean over seeds is smoother than any one seed, so
/// each seed's own epochs are settled too, against its own level.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Settling {
    pub point: String,
    /// Seeds behind the epochs (the fewest over the epochs).
    pub seeds: usize,
    /// The last half: its first and last epoch.
    pub from_epoch: u32,
    pub to_epoch: u32,
    /// The reward over seeds: its level, when the epochs reached and held it.
    #[serde(flatten)]
    pub level: Level,
    /// The last half's mean and standard deviation over its epochs, of the saving and the
    /// time outside 71–74 °F in points.
    pub saving_pct: f64,
    pub saving_sd: f64,
    pub violation_pct: f64,
    pub violation_sd: f64,
    /// The same reward figures of each seed that trained every epoch, against its own
    /// level; empty with one seed.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub by_seed: Vec<SeedLevel>,
}

/// One seed's [`Level`].
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SeedLevel {
    pub seed: u64,
    #[serde(flatten)]
    pub level: Level,
}

/// Where a reward per epoch settled: the mean of its last half and how the epochs reached
/// and held it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Level {
    /// Mean reward per step over the last half.
    pub reward: f64,
    /// The first epoch whose reward is within 5 % of `reward`.
    pub reached_epoch: Option<u32>,
    /// The first epoch from which every later epoch stays within 5 % of `reward`.
    pub held_epoch: Option<u32>,
    /// Standard deviation of the reward over the last half's epochs, as % of `reward`.
    pub reward_sd_pct: f64,
    /// The last half's second half against its first: the change of their mean rewards as %
    /// of `reward`, positive when the reward still rises. Noise around a level leaves it
    /// near 0 whatever `reward_sd_pct` is; a reward still climbing or falling does not.
    pub reward_drift_pct: f64,
    /// After `reached_epoch`: how many epochs leave the 5 % again, and the furthest one's
    /// distance from `reward` as % of it; `None` if the level is never reached. Held late
    /// can be one stray epoch or a reward that never sits still; these tell which.
    pub strayed_epochs: Option<usize>,
    pub strayed_furthest_pct: Option<f64>,
}

impl Level {
    /// The level of `rewards`, a reward per epoch from epoch `first`.
    fn of(first: u32, rewards: &[f64]) -> Level {
        let n = rewards.len();
        let last = &rewards[n / 2..];
        let (reward, sd) = mean_sd(last.iter().copied());
        let (earlier, later) = last.split_at(last.len() / 2);
        let drift = mean_sd(later.iter().copied()).0 - mean_sd(earlier.iter().copied()).0;
        // The comparison's convergence tolerance, against the last half's mean.
        let near = |r: f64| (r - reward).abs() <= CONVERGED_WITHIN * reward.abs();
        let epoch = |k: usize| first + k as u32;
        let reached = rewards.iter().position(|r| near(*r));
        // After the last epoch outside the tolerance; none if the last epoch is outside.
        let held_epoch = match rewards.iter().rposition(|r| !near(*r)) {
            None => Some(first),
            Some(k) => (k + 1 < n).then(|| epoch(k + 1)),
        };
        let after = reached.map(|k| &rewards[k..]);
        let off_pct = |r: &f64| 100.0 * (r - reward).abs() / reward.abs();
        Level {
            reward,
            reached_epoch: reached.map(epoch),
            held_epoch,
            reward_sd_pct: 100.0 * sd / reward.abs(),
            reward_drift_pct: 100.0 * drift / reward.abs(),
            strayed_epochs: after.map(|a| a.iter().filter(|r| !near(**r)).count()),
            strayed_furthest_pct: after.map(|a| a.iter().map(off_pct).fold(0.0, f64::max)),
        }
    }
}

/// Mean and standard deviation (over n, the epochs themselves) of the finite values.
fn mean_sd(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// The settling of each point that trained [`SETTLING_EPOCHS`] epochs or more.
fn settling(over_epochs: &[EpochRow], points: &[Point]) -> Vec<Settling> {
    points
        .iter()
        .filter_map(|point| {
            let epochs: Vec<&EpochRow> =
                over_epochs.iter().filter(|r| r.point == point.id).collect();
            let n = epochs.len();
            if n < SETTLING_EPOCHS as usize {
                return None;
            }
            let first = epochs[0].epoch;
            let rewards: Vec<f64> = epochs.iter().map(|r| r.mean_reward.mean).collect();
            let last = &epochs[n / 2..];
            let (saving_pct, saving_sd) = mean_sd(last.iter().map(|r| r.saving_pct.mean));
            let (violation_pct, violation_sd) = mean_sd(last.iter().map(|r| r.violation_pct.mean));
            // Each seed's own rewards (a value per seed at every epoch, in `seed_order`),
            // of the seeds that reached the last epoch; none with one seed.
            let seeds = &epochs[0].seed_order;
            let own = |i: usize| -> Vec<f64> {
                let value = |r: &EpochRow| r.mean_reward.values.get(i).copied();
                epochs
                    .iter()
                    .map(|r| value(r).unwrap_or(f64::NAN))
                    .collect()
            };
            let by_seed = seeds
                .iter()
                .enumerate()
                .filter(|_| seeds.len() > 1)
                .map(|(i, &seed)| (seed, own(i)))
                .filter(|(_, own)| own[n - 1].is_finite())
                .map(|(seed, own)| SeedLevel {
                    seed,
                    level: Level::of(first, &own),
                })
                .collect();
            Some(Settling {
                point: point.id.clone(),
                seeds: epochs.iter().map(|r| r.seeds).min().unwrap_or(0),
                from_epoch: last[0].epoch,
                to_epoch: epochs[n - 1].epoch,
                level: Level::of(first, &rewards),
                saving_pct,
                saving_sd,
                violation_pct,
                violation_sd,
                by_seed,
            })
        })
        .collect()
}

/// The settling table of the study's Markdown.
fn settling_markdown(settling: &[Settling]) -> String {
    if settling.is_empty() {
        return String::new();
    }
    let mut t = format!(
        "\nTraining over epochs (the runs under training, exploring; means over seeds): the \
         settled figures are the means over the last half of each point's epochs, sd their \
         standard deviation over those epochs; reached is the first epoch whose reward is \
         within {:.0} % of the settled reward, held the first from which every later one is; \
         drift is the change of the mean reward from the first to the second half of those \
         epochs, as % of the settled reward (positive: still rising); left it after counts \
         the epochs from reached on that are outside that again, furthest after the largest \
         distance of those epochs from the settled reward, as % of it.\n\n\
         | point | seeds | settled over epochs | reward/step, settled | sd % | drift % | reached at epoch | held from epoch | left it after | furthest after, % | saving %, settled | sd | outside 71-74 F %, settled | sd |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        100.0 * CONVERGED_WITHIN
    );
    // The reward's cells, from the settled reward to the furthest after reaching it.
    let level = |l: &Level| {
        let epoch = |e: Option<u32>| e.map_or_else(|| "never".into(), |e| e.to_string());
        let strayed = l
            .strayed_epochs
            .map_or_else(|| "-".into(), |n| n.to_string());
        let furthest = l
            .strayed_furthest_pct
            .map_or_else(|| "-".into(), |p| format!("{p:.1}"));
        format!(
            "{:.3} | {:.1} | {:+.1} | {} | {} | {strayed} | {furthest}",
            l.reward,
            l.reward_sd_pct,
            l.reward_drift_pct,
            epoch(l.reached_epoch),
            epoch(l.held_epoch),
        )
    };
    for s in settling {
        t.push_str(&format!(
            "| {} | {} | {}-{} | {} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
            s.point,
            s.seeds,
            s.from_epoch,
            s.to_epoch,
            level(&s.level),
            s.saving_pct,
            s.saving_sd,
            s.violation_pct,
            s.violation_sd
        ));
    }
    if settling.iter().any(|s| !s.by_seed.is_empty()) {
        t.push_str(
            "\nEach seed against its own level (the mean over seeds is smoother than any one \
             of them; seeds still training are left out):\n\n\
             | point | seed | reward/step, settled | sd % | drift % | reached at epoch | held from epoch | left it after | furthest after, % |\n\
             |---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        );
        for s in settling {
            for b in &s.by_seed {
                t.push_str(&format!(
                    "| {} | {} | {} |\n",
                    s.point,
                    b.seed,
                    level(&b.level)
                ));
            }
        }
    }
    t
}

/// `epochs.csv`: a row per point and epoch.
pub fn epochs_csv(table: &Table) -> Result<String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "point",
        "epoch",
        "seeds",
        "mean_reward",
        "mean_reward_half_range",
        "saving_pct",
        "saving_pct_half_range",
        "violation_pct",
        "violation_pct_half_range",
        "violation_relaxed_pct",
        "violation_relaxed_pct_half_range",
    ])?;
    for r in &table.over_epochs {
        let mut cells = vec![r.point.clone(), r.epoch.to_string(), r.seeds.to_string()];
        for s in [
            &r.mean_reward,
            &r.saving_pct,
            &r.violation_pct,
            &r.violation_relaxed_pct,
        ] {
            cells.push(csv_number(s.mean));
            cells.push(csv_number(s.half_range));
        }
        w.write_record(&cells)?;
    }
    csv_text(w)
}

/// The text a `csv::Writer` into memory wrote.
fn csv_text(w: csv::Writer<Vec<u8>>) -> Result<String> {
    let bytes = w.into_inner().context("cannot finish a CSV table")?;
    String::from_utf8(bytes).context("a CSV table is not UTF-8")
}

/// The points' names in a legend: `label=value` of the fields whose values differ between
/// the points (`location=miami` when every point is also on plan B), labelled as in their
/// ids. A point with no such field (the only one, or all alike) keeps its whole id.
fn legend_names(paths: &[String], points: &[Point]) -> Vec<String> {
    let value = |p: &Point, path: &str| {
        p.values
            .iter()
            .find(|(q, _)| q == path)
            .map(|(_, v)| show_value(v))
    };
    let labels = labels(paths);
    let varying: Vec<(&String, &String)> = paths
        .iter()
        .zip(&labels)
        .filter(|(path, _)| {
            points
                .iter()
                .any(|p| value(p, path) != value(&points[0], path))
        })
        .collect();
    points
        .iter()
        .map(|p| {
            let parts: Vec<String> = varying
                .iter()
                .filter_map(|(path, label)| Some(format!("{label}={}", value(p, path)?)))
                .collect();
            if parts.is_empty() {
                p.id.clone()
            } else {
                parts.join(",")
            }
        })
        .collect()
}

/// The figure over epochs: reward, saving and both violations, a line per point, the
/// seeds' range as its band; `None` with fewer than two epochs.
fn epochs_figure(study: &Study, table: &Table) -> Option<Sweep> {
    if study.epochs < 2 {
        return None;
    }
    let names = legend_names(&study.paths, &study.points);
    let panel = |y_label: &str, get: fn(&EpochRow) -> &Stat| SweepPanel {
        y_label: y_label.into(),
        series: study
            .points
            .iter()
            .zip(&names)
            .map(|(p, name)| SweepSeries {
                name: name.clone(),
                points: table
                    .over_epochs
                    .iter()
                    .filter(|r| r.point == p.id)
                    .map(|r| SweepPoint {
                        x: f64::from(r.epoch),
                        y: get(r).mean,
                        spread: get(r).spread(),
                    })
                    .collect(),
            })
            .filter(|s| !s.points.is_empty())
            .collect(),
    };
    let figure = Sweep {
        title: format!(
            "{}: training over epochs, {} (band: the seeds' range)",
            study.name,
            where_trained(study)
        ),
        x_label: "epoch".into(),
        panels: vec![
            panel("Reward per step", |r| &r.mean_reward),
            panel("Saving (%)", |r| &r.saving_pct),
            panel("Outside 71–74 °F (%)", |r| &r.violation_pct),
            panel("Outside 68–77 °F (%)", |r| &r.violation_relaxed_pct),
        ],
        spread: SpreadStyle::Band,
    };
    figure.panels[0]
        .series
        .iter()
        .any(|s| s.points.len() >= 2)
        .then_some(figure)
}

/// An operating point and the row chosen for it: the point whose mean CCR at its training
/// location is nearest the one aimed at (`None` while no point is evaluated).
#[derive(Debug, Clone, Serialize)]
pub struct Chosen {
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
        let summary = crate::train::read_json(&dir.join("summary.json")).unwrap_or_default();
        let e = &summary["kpis"]["episodes"][0];
        let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
        let (mut n, mut sum_f, mut max_f, mut min_f, mut sum_rh) =
            (0u64, 0.0, f64::NEG_INFINITY, f64::INFINITY, 0.0);
        // Only the two weather columns, found by name. A row whose weather is missing, does
        // not parse or is not finite is left out of the means rather than failing the table.
        #[derive(Deserialize)]
        struct Weather {
            #[serde(deserialize_with = "csv::invalid_option")]
            outdoor_c: Option<f64>,
            #[serde(deserialize_with = "csv::invalid_option")]
            outdoor_rh: Option<f64>,
        }
        if let Ok(mut reader) = csv::Reader::from_path(dir.join("steps.csv")) {
            for row in reader.deserialize::<Weather>().flatten() {
                if let (Some(c), Some(h)) = (row.outdoor_c, row.outdoor_rh)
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
            offset_f: f(&e["comfort"]["mean_offset_f"]),
            variance_f2: f(&e["heat_transfer"]["variance_f2"]),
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
pub fn collect(study: &Study, out: &Path, beside: Option<&beside::Wanted>) -> Result<Table> {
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
    let over_epochs = over_epochs(study, out);
    Ok(Table {
        name: study.name.clone(),
        epochs: study.epochs,
        seeds: study.seeds.clone(),
        paths: study.paths.clone(),
        settling: settling(&over_epochs, &study.points),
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
pub fn markdown(table: &Table) -> String {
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
    t.push_str(&settling_markdown(&table.settling));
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
fn csv_number(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// The CSV table: a column per field the points set, then mean and half range of each
/// figure, then the paper's.
pub fn csv(table: &Table) -> Result<String> {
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
pub fn write(study: &Study, table: &Table, out: &Path) -> Result<String> {
    let write_text = |name: &str, text: &str| {
        let path = out.join(name);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))
    };
    let md = markdown(table);
    write_text("study.md", &md)?;
    write_text("study.csv", &csv(table)?)?;
    write_json(&out.join("study.json"), table)?;
    write_text("epochs.csv", &epochs_csv(table)?)?;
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
    if let Some(figure) = epochs_figure(study, table)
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

    /// A point's epochs of these rewards, each saving 20 % at 5 % outside 71-74 F but the
    /// epochs in `off`, which save 10 % at 15 %.
    fn epochs(point: &str, rewards: &[f64], off: &[u32]) -> Vec<EpochRow> {
        (1..)
            .zip(rewards)
            .map(|(epoch, &reward)| {
                let bad = off.contains(&epoch);
                EpochRow {
                    point: point.into(),
                    epoch,
                    seeds: 1,
                    seed_order: vec![1],
                    mean_reward: stat(reward),
                    saving_pct: stat(if bad { 10.0 } else { 20.0 }),
                    violation_pct: stat(if bad { 15.0 } else { 5.0 }),
                    violation_relaxed_pct: stat(0.1),
                }
            })
            .collect()
    }

    #[test]
    fn settling_finds_when_training_reached_and_held_its_last_half() {
        let point = |id: &str| Point {
            id: id.into(),
            values: Default::default(),
            trained_in: "greenville".into(),
        };
        // Steady from epoch 4 at -10.
        let mut steady = vec![-30.0, -20.0, -15.0];
        steady.extend([-10.0; 9]);
        // At -10 from epoch 2, but epoch 11 of 12 falls to -20 and epoch 12 is back.
        let mut flicker = vec![-30.0];
        flicker.extend([-10.0; 9]);
        flicker.extend([-20.0, -10.0]);
        // Still falling at the end: its last epoch is off its last half's mean.
        let falling: Vec<f64> = (0..12).map(|k| -10.0 - 2.0 * f64::from(k)).collect();
        let mut rows = epochs("steady", &steady, &[1]);
        rows.extend(epochs("flicker", &flicker, &[11]));
        rows.extend(epochs("falling", &falling, &[]));
        rows.extend(epochs("short", &[-1.0; 9], &[]));
        let points: Vec<Point> = ["steady", "flicker", "falling", "short"]
            .into_iter()
            .map(point)
            .collect();
        let s = settling(&rows, &points);
        // Nine epochs are too few to call anything settled.
        assert_eq!(s.len(), 3);
        let (steady, flicker, falling) = (&s[0], &s[1], &s[2]);
        assert_eq!((steady.from_epoch, steady.to_epoch), (7, 12));
        assert_eq!(steady.level.reward, -10.0);
        assert_eq!(
            (steady.level.reward_sd_pct, steady.level.reward_drift_pct),
            (0.0, 0.0)
        );
        assert_eq!(
            (steady.level.reached_epoch, steady.level.held_epoch),
            (Some(4), Some(4))
        );
        assert_eq!(steady.level.strayed_epochs, Some(0));
        assert_eq!(steady.level.strayed_furthest_pct, Some(0.0));
        assert_eq!((steady.saving_pct, steady.saving_sd), (20.0, 0.0));
        // Epochs 7-12 hold -10 five times and -20 once: mean -11.67, and -10 lies 1.67 off,
        // beyond 5 % (0.58), so no epoch reaches it; the spread shows the flicker.
        assert!((flicker.level.reward + 70.0 / 6.0).abs() < 1e-9);
        assert!(flicker.level.reward_sd_pct > 30.0, "{flicker:?}");
        assert_eq!(
            (flicker.level.reached_epoch, flicker.level.held_epoch),
            (None, None)
        );
        assert_eq!(flicker.level.strayed_epochs, None);
        assert_eq!(flicker.level.strayed_furthest_pct, None);
        assert!(flicker.saving_sd > 3.0 && flicker.violation_sd > 3.0);
        // -22 .. -32 over epochs 7-12, mean -27: within 5 % are -26 and -28 (epochs 9, 10).
        assert_eq!(
            (falling.level.reached_epoch, falling.level.held_epoch),
            (Some(9), None)
        );
        // From epoch 9 on, -30 and -32 leave it again, -32 by 5 of 27.
        assert_eq!(falling.level.strayed_epochs, Some(2));
        let furthest = falling.level.strayed_furthest_pct.unwrap();
        assert!((furthest - 500.0 / 27.0).abs() < 1e-9, "{falling:?}");
        // Epochs 10-12 average -30 against 7-9's -24: 6 of the settled 27 lower, still falling.
        assert!(
            (falling.level.reward_drift_pct + 600.0 / 27.0).abs() < 1e-9,
            "{falling:?}"
        );
    }

    /// Two seeds, one steady and one flipping: their mean flips too, and only settling each
    /// seed against its own level shows that one of them holds; a seed still training is
    /// left out of that.
    #[test]
    fn settling_of_each_seed_against_its_own_level() {
        let point = Point {
            id: "two".into(),
            values: Default::default(),
            trained_in: "greenville".into(),
        };
        // Seed 1 steady at -10 from epoch 2; seed 2 flips between -8 and -12 to the end,
        // so their mean flips between -9 and -11.
        let one: Vec<f64> = (1..=12)
            .map(|e| if e == 1 { -30.0 } else { -10.0 })
            .collect();
        let two: Vec<f64> = (1..=12)
            .map(|e| match e {
                1 => -30.0,
                _ if e % 2 == 0 => -8.0,
                _ => -12.0,
            })
            .collect();
        let rows = |second: &[f64]| -> Vec<EpochRow> {
            let mut rows = epochs("two", &one, &[]);
            for (r, v) in rows
                .iter_mut()
                .zip(second.iter().copied().chain(std::iter::repeat(f64::NAN)))
            {
                r.seed_order = vec![1, 2];
                r.mean_reward = Stat::of(vec![r.mean_reward.mean, v]);
                r.seeds = if v.is_nan() { 1 } else { 2 };
            }
            rows
        };
        let s = settling(&rows(&two), std::slice::from_ref(&point));
        let s = &s[0];
        assert_eq!(s.seeds, 2);
        // Over seeds: -9 and -11 alternate from epoch 2 around -10, 10 % off, never within 5 %.
        assert_eq!(s.level.reward, -10.0);
        assert_eq!((s.level.reached_epoch, s.level.held_epoch), (None, None));
        let seeds: Vec<u64> = s.by_seed.iter().map(|b| b.seed).collect();
        assert_eq!(seeds, [1, 2]);
        let (a, b) = (&s.by_seed[0].level, &s.by_seed[1].level);
        assert_eq!((a.reward, a.reward_sd_pct), (-10.0, 0.0));
        assert_eq!((a.reached_epoch, a.held_epoch), (Some(2), Some(2)));
        assert_eq!(b.reward, -10.0);
        assert!((b.reward_sd_pct - 20.0).abs() < 1e-9, "{b:?}");
        assert_eq!((b.reached_epoch, b.held_epoch), (None, None));
        let md = settling_markdown(std::slice::from_ref(s));
        // Epochs 7-12 of seed 2 end on -8 twice in their second half: +1.33 of 10, rising.
        assert!((b.reward_drift_pct - 40.0 / 3.0).abs() < 1e-9, "{b:?}");
        assert!(
            md.contains("| two | 1 | -10.000 | 0.0 | +0.0 | 2 | 2 | 0 | 0.0 |"),
            "{md}"
        );
        assert!(
            md.contains("| two | 2 | -10.000 | 20.0 | +13.3 | never | never | - | - |"),
            "{md}"
        );
        // Seed 2 at its 11th epoch of 12: only seed 1 is settled on its own.
        let s = settling(&rows(&two[..11]), std::slice::from_ref(&point));
        assert_eq!(s[0].seeds, 1);
        let seeds: Vec<u64> = s[0].by_seed.iter().map(|b| b.seed).collect();
        assert_eq!(seeds, [1]);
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
    fn legends_leave_out_what_every_point_shares() {
        use toml::Value;
        // Points of (id, [(path, value)]), the paths in order of first use.
        let legend = |points: &[(&str, &[(&str, Value)])]| {
            let mut paths: Vec<String> = Vec::new();
            for (path, _) in points.iter().flat_map(|(_, values)| values.iter()) {
                if !paths.iter().any(|q| q == path) {
                    paths.push((*path).to_string());
                }
            }
            let points: Vec<Point> = points
                .iter()
                .map(|(id, values)| Point {
                    id: (*id).into(),
                    values: values
                        .iter()
                        .map(|(path, v)| ((*path).to_string(), v.clone()))
                        .collect(),
                    trained_in: "greenville".into(),
                })
                .collect();
            legend_names(&paths, &points)
        };
        let s = |v: &str| Value::String(v.into());
        let i = Value::Integer;
        let (location, plan) = ("scenario.location", "scenario.plan");
        assert_eq!(
            legend(&[
                (
                    "location=miami,plan=plan-b",
                    &[(location, s("miami")), (plan, s("plan-b"))]
                ),
                (
                    "location=boston,plan=plan-b",
                    &[(location, s("boston")), (plan, s("plan-b"))]
                ),
            ]),
            ["location=miami", "location=boston"]
        );
        let (e, t) = ("controller.reward.eta_e", "controller.reward.eta_t");
        assert_eq!(
            legend(&[
                ("eta_e=5,eta_t=1", &[(e, i(5)), (t, i(1))]),
                ("eta_e=5,eta_t=2", &[(e, i(5)), (t, i(2))]),
                ("eta_e=1,eta_t=1", &[(e, i(1)), (t, i(1))]),
            ]),
            ["eta_e=5,eta_t=1", "eta_e=5,eta_t=2", "eta_e=1,eta_t=1"]
        );
        // One point, or points alike but for nothing shown: the whole id.
        assert_eq!(
            legend(&[("plan=plan-b", &[(plan, s("plan-b"))])]),
            ["plan=plan-b"]
        );
        assert_eq!(
            legend(&[
                ("a=1,b=2", &[("a", i(1)), ("b", i(2))]),
                ("a=1", &[("a", i(1))])
            ]),
            ["b=2", "a=1"]
        );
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
            r#"{"kpis":{"episodes":[{"comfort":{"mean_offset_f":0.25},"heat_transfer":{"variance_f2":0.5}}]}}"#,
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
