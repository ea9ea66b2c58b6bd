//! Training over epochs: each point's reward and KPIs per epoch over its seeds (from each
//! task's `train/epochs.json`), how its reward settled (over seeds and per seed), and
//! `epochs.csv`, the settling table of `study.md` and `figures/epochs`.

use std::path::Path;

use anyhow::Result;
use serde::{Deserialize, Serialize};
use vavswarm_report::sweep::{SpreadStyle, Sweep, SweepPanel, SweepPoint, SweepSeries};

use super::collect::{Stat, csv_number, csv_text, where_trained};
use super::file::{Point, Study, labels, show_value};
use crate::compare::CONVERGED_WITHIN;

/// One training epoch of one point, over the seeds that have it (each task's
/// `train/epochs.json`, written by `vavswarm train`): the run under training, exploring.
#[derive(Debug, Clone, Serialize)]
pub(super) struct EpochRow {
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
pub(super) fn over_epochs(study: &Study, out: &Path) -> Vec<EpochRow> {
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
pub(super) const SETTLING_EPOCHS: u32 = 10;

/// How one point's training settled, from its epochs' means over seeds. Settled means the
/// mean over the last half of the epochs; the paper's "reaches the same reward level" is the
/// first epoch within 5 % of it, its "keeps fluctuating" the spread over the last half and
/// whether that half still drifts. The mean over seeds is smoother than any one seed, so
/// each seed's own epochs are settled too, against its own level.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub(super) struct Settling {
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
pub(super) struct SeedLevel {
    pub seed: u64,
    #[serde(flatten)]
    pub level: Level,
}

/// Where a reward per epoch settled: the mean of its last half and how the epochs reached
/// and held it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub(super) struct Level {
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
pub(super) fn settling(over_epochs: &[EpochRow], points: &[Point]) -> Vec<Settling> {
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
pub(super) fn settling_markdown(settling: &[Settling]) -> String {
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
pub(super) fn csv(rows: &[EpochRow]) -> Result<String> {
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
    for r in rows {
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
pub(super) fn figure(study: &Study, rows: &[EpochRow]) -> Option<Sweep> {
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
                points: rows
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

#[cfg(test)]
mod tests {
    use super::*;

    fn stat(v: f64) -> Stat {
        Stat::of(vec![v])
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
}
