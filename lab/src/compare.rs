//! `vavswarm compare`: every controller on the same scenario through the same swarm — the
//! schedule and the PID once, the learning ones (MPC, MADDPG, DQN) trained and then
//! evaluated frozen, with several seeds — and the paper's comparison table with our row
//! beside theirs.
//!
//! Layout: `<out>/baseline/` (the schedule), `<out>/pid/`, and per learning controller and
//! seed `<out>/<kind>/seed-<s>/{epoch-<n>,frozen}/`; the table as `compare.md`, `.csv`,
//! `.json`, and `figures/compare.{png,svg}`. With `--locations`, each further location gets
//! the same layout under `<out>/<location>/` (its own schedule as baseline, every controller
//! frozen as trained in the file's location, never retrained), and `locations.md` sets the
//! locations side by side. Runs already in the folder are reused, so an interrupted
//! comparison resumes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use vavswarm_report::compare::{self as figure, CompareRow};
use vavswarm_report::pareto::{self, Goal, Scatter, ScatterPoint, ScatterSeries};

use crate::train::{self, RunFigures};
use vavswarm_run::{write_json, write_whole};
use vavswarm_swarm::controllers::ControllerSpec;
use vavswarm_swarm::{ControllerSection, NamedController, SwarmFile};

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The swarm file giving the scenario, bus and timeouts, and the controllers to compare
    /// as `[[compare]]` entries (without any: schedule, PID, MPC, MADDPG and DQN with their
    /// defaults).
    pub swarm: PathBuf,
    /// Only these entries, by name, in this order (default: every entry, in file order).
    #[arg(long, value_delimiter = ',')]
    pub controllers: Vec<String>,
    /// Training epochs of MADDPG and the DQN (the MPC identifies once).
    #[arg(long, default_value_t = 5)]
    pub epochs: u32,
    /// Seeds of each learning controller (1, 2, ...).
    #[arg(long, default_value_t = 3)]
    pub seeds: u32,
    /// The comparison folder (default: runs/<name>-compare).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Further locations, comma-separated, where every controller runs again as trained in
    /// the file's location (learning ones frozen, never retrained), beside each location's
    /// own schedule.
    #[arg(long, value_delimiter = ',')]
    pub locations: Vec<String>,
    /// Which training epochs' checkpoints keep the replay buffer.
    #[arg(long, value_enum, default_value_t = train::KeepReplay::All)]
    pub(crate) keep_replay: train::KeepReplay,
    #[command(flatten)]
    pub(crate) run: train::RunOptions,
}

/// A figure over seeds: their mean and half their range (0 with one seed).
#[derive(Debug, Clone, Copy, Serialize)]
pub(crate) struct Spread {
    pub mean: f64,
    pub half_range: f64,
}

impl Spread {
    pub(crate) fn of(values: impl IntoIterator<Item = f64>) -> Spread {
        let v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return Spread {
                mean: f64::NAN,
                half_range: f64::NAN,
            };
        }
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(*x), hi.max(*x))
            });
        Spread {
            mean,
            half_range: (hi - lo) / 2.0,
        }
    }

    pub(crate) fn show(&self, digits: usize) -> String {
        if !self.mean.is_finite() {
            "-".into()
        } else if self.half_range > 0.0 {
            format!(
                "{:.digits$} ± {:.digits$}",
                self.mean,
                self.half_range,
                digits = digits
            )
        } else {
            format!("{:.digits$}", self.mean, digits = digits)
        }
    }

    /// [`Spread::show`] of a count: whole numbers with thousands separators.
    pub(crate) fn show_count(&self) -> String {
        use vavswarm_run::thousands;
        if !self.mean.is_finite() {
            "-".into()
        } else if self.half_range > 0.0 {
            format!("{} ± {}", thousands(self.mean), thousands(self.half_range))
        } else {
            thousands(self.mean)
        }
    }
}

/// One row of our table.
#[derive(Debug, Serialize)]
pub(crate) struct Row {
    /// The entry's name.
    pub controller: String,
    /// Its kind (the paper's row of that kind goes beside it).
    pub kind: &'static str,
    /// Whether it is the building's own schedule (the baseline: no saving).
    pub baseline: bool,
    pub seeds: usize,
    pub saving_pct: Spread,
    pub violation_pct: Spread,
    pub violation_relaxed_pct: Spread,
    pub humidity_violation_pct: Spread,
    pub signal_changes: Spread,
    /// Discomfort per zone, K·h.
    pub discomfort_kh: Spread,
    /// Wall time of one training epoch (the run itself for non-learning controllers), min.
    pub epoch_minutes: Spread,
    /// Epochs trained.
    pub epochs: u32,
    /// Training time until the epoch whose reward is within 5 % of the last one, min.
    pub convergence_minutes: Spread,
    pub parameters: Option<u64>,
    /// The evaluated (frozen) runs behind the row.
    pub runs: Vec<RunFigures>,
}

/// How near a reward must be to the one training converges to, as a share of it: 5 %.
pub(crate) const CONVERGED_WITHIN: f64 = 0.05;

/// The first epoch whose mean reward is within 5 % of the last epoch's, and the training
/// minutes up to it.
fn convergence_minutes(history: &[RunFigures]) -> f64 {
    let Some(last) = history.last() else {
        return f64::NAN;
    };
    let target = last.mean_reward;
    let mut minutes = 0.0;
    for epoch in history {
        minutes += epoch.seconds / 60.0;
        if (epoch.mean_reward - target).abs() <= CONVERGED_WITHIN * target.abs() {
            return minutes;
        }
    }
    minutes
}

fn row(
    entry: &NamedController,
    epochs: u32,
    runs: Vec<RunFigures>,
    epoch_s: Vec<f64>,
    conv: Vec<f64>,
) -> Row {
    let over = |f: &dyn Fn(&RunFigures) -> f64| Spread::of(runs.iter().map(f));
    Row {
        controller: entry.name.clone(),
        kind: entry.spec.kind(),
        baseline: false,
        seeds: runs.len(),
        saving_pct: over(&|r| r.saving_pct.unwrap_or(f64::NAN)),
        violation_pct: over(&|r| r.temperature_violation_pct),
        violation_relaxed_pct: over(&|r| r.temperature_violation_relaxed_pct),
        humidity_violation_pct: over(&|r| r.humidity_violation_pct),
        signal_changes: over(&|r| r.signal_changes as f64),
        discomfort_kh: over(&|r| r.discomfort_kh),
        epoch_minutes: Spread::of(epoch_s.into_iter().map(|s| s / 60.0)),
        epochs,
        convergence_minutes: Spread::of(conv),
        parameters: runs.iter().find_map(|r| r.parameters),
        runs,
    }
}

/// The controllers of the comparison: the swarm file's `[[compare]]` entries (all of them, or
/// those `only` names), or the five kinds with their defaults.
fn entries(template: &SwarmFile, only: &[String]) -> Result<Vec<NamedController>> {
    let all = if template.compare.is_empty() {
        ["schedule", "pid", "mpc", "maddpg", "dqn"]
            .into_iter()
            .map(|kind| {
                Ok(NamedController {
                    name: kind.to_string(),
                    spec: ControllerSpec::of_kind(kind)?,
                })
            })
            .collect::<Result<Vec<_>>>()?
    } else {
        template.compare.clone()
    };
    if only.is_empty() {
        return Ok(all);
    }
    only.iter()
        .map(|name| {
            all.iter()
                .find(|e| &e.name == name)
                .cloned()
                .with_context(|| {
                    format!(
                        "--controllers: no controller named {name:?}; the comparison has {}",
                        all.iter()
                            .map(|e| e.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                })
        })
        .collect()
}

pub fn run(args: CompareArgs) -> Result<()> {
    let template = {
        let mut s = SwarmFile::load(&args.swarm)?;
        s.run_id = None;
        s
    };
    let entries = entries(&template, &args.controllers)?;
    if args.seeds == 0 || args.epochs == 0 {
        bail!("--seeds and --epochs must be at least 1");
    }
    let mut unseen = Vec::new();
    for location in &args.locations {
        let known = unseen
            .iter()
            .any(|s: &SwarmFile| s.scenario.location == *location);
        if *location != template.scenario.location && !known {
            let mut s = template.clone();
            s.scenario.location = location.clone();
            s.scenario
                .validate()
                .with_context(|| format!("--locations: {location:?}"))?;
            unseen.push(s);
        }
    }
    let out = train::absolute(
        &args
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-compare", template.name))),
    )?;
    std::fs::create_dir_all(&out)?;

    // The file's own location: learning controllers train here.
    let mut trained = Trained::default();
    let rows = location_rows(&template, &entries, &out, &args, &mut trained)?;
    write_outputs(&out, &template, &rows, true)?;
    let mut tables = vec![(template.scenario.location.clone(), rows)];
    for swarm in &unseen {
        let location = swarm.scenario.location.clone();
        eprintln!("vavswarm: compare: every controller in {location}, as trained");
        let here = out.join(train::location_folder(&location));
        std::fs::create_dir_all(&here)?;
        let rows = location_rows(swarm, &entries, &here, &args, &mut trained)?;
        write_outputs(&here, swarm, &rows, false)?;
        tables.push((location, rows));
    }
    if tables.len() > 1 {
        let md = locations_table(&template, &tables);
        write_whole(&out.join("locations.md"), md.as_bytes())?;
        print!("\n{md}");
    }
    Ok(())
}

/// The last checkpoint of each learning entry and seed, and its training's figures, from the
/// pass over the file's own location: by entry name and seed.
type Trained = BTreeMap<(String, u64), (PathBuf, Vec<RunFigures>)>;

/// Every entry on `scenario`'s location into `out`, beside that location's schedule. Where
/// `trained` has no checkpoint of a learning entry yet, it trains here and keeps the
/// checkpoint; otherwise the trained controller is evaluated frozen here.
fn location_rows(
    scenario: &SwarmFile,
    entries: &[NamedController],
    out: &Path,
    args: &CompareArgs,
    trained: &mut Trained,
) -> Result<Vec<Row>> {
    let baseline_dir = out.join("baseline");
    let baseline_mj = train::baseline(scenario, &baseline_dir, &args.run)?;
    let with = |entry: &NamedController| {
        let mut s = scenario.clone();
        s.controller = ControllerSection {
            restart: scenario.controller.restart,
            ..ControllerSection::of(entry.spec.clone())
        };
        s.compare.clear();
        s.name = format!("{}-{}", scenario.name, entry.name);
        s
    };
    let location = &scenario.scenario.location;
    let mut rows = Vec::new();
    for entry in entries {
        let name = entry.name.as_str();
        eprintln!("vavswarm: compare: {name} in {location}");
        let building = ControllerSpec::Schedule(scenario.zones.schedule);
        if entry.spec == building {
            // The building's own schedule is the baseline run itself.
            let base = RunFigures::read(&baseline_dir, Some(baseline_mj), f64::NAN)?;
            let seconds = run_seconds(&baseline_dir);
            rows.push(Row {
                baseline: true,
                ..row(entry, 0, vec![base], vec![seconds], vec![])
            });
        } else if !entry.spec.learns() {
            let dir = out.join(name);
            if !train::finished(&dir) {
                train::launch(&with(entry), &dir, &args.run)?;
            }
            // The plant's own recorded time, whether the run was made now or is reused: the
            // launch's wall time also counts starting the processes, and would change the
            // table between the call that ran it and every later one.
            let seconds = run_seconds(&dir);
            let figures = RunFigures::read(&dir, Some(baseline_mj), seconds)?;
            train::draw_run_figures(scenario, &dir, args.run.week, name);
            rows.push(row(entry, 0, vec![figures], vec![seconds], vec![]));
        } else {
            let (mut runs, mut epoch_s, mut conv) = (Vec::new(), Vec::new(), Vec::new());
            for seed in 1..=u64::from(args.seeds) {
                let mut swarm = with(entry);
                swarm.controller.spec.set_seed(seed);
                let here = out.join(name).join(format!("seed-{seed}"));
                // Trained once, where the file's own location runs; frozen everywhere.
                let key = (name.to_string(), seed);
                let frozen_dir = if trained.contains_key(&key) {
                    here.clone()
                } else {
                    let (history, last) = train::train_epochs(
                        &swarm,
                        &here,
                        args.epochs,
                        baseline_mj,
                        args.keep_replay,
                        &args.run,
                    )?;
                    trained.insert(key.clone(), (last, history));
                    here.join("frozen")
                };
                let (checkpoint, history) = &trained[&key];
                epoch_s.extend(history.iter().map(|h| h.seconds));
                conv.push(convergence_minutes(history));
                let frozen = train::evaluate_frozen(
                    &swarm,
                    checkpoint,
                    &frozen_dir,
                    baseline_mj,
                    &args.run,
                )?;
                runs.push(frozen);
            }
            let epochs = match entry.spec.learning().and_then(|l| l.max_epochs) {
                Some(most) => args.epochs.min(most),
                None => args.epochs,
            };
            rows.push(row(entry, epochs, runs, epoch_s, conv));
        }
    }
    Ok(rows)
}

/// The wall time a finished run's plant recorded (`plant.json`), NaN if it has none.
fn run_seconds(dir: &Path) -> f64 {
    vavswarm_run::PlantReport::read(dir).map_or(f64::NAN, |p| p.seconds)
}

/// The paper's table (Wang et al., comparison of methods): saving %, temperature violation
/// %, humidity violation %, total signal change, time per epoch (min), time to convergence
/// (min), parameters.
/// controller, saving, violation, humidity, signal change, min/epoch, min to converge, parameters.
type PaperRow = (
    &'static str,
    &'static str,
    &'static str,
    &'static str,
    &'static str,
    &'static str,
    &'static str,
    &'static str,
);

const PAPER: &[PaperRow] = &[
    ("schedule", "-", "3.68", "2.42", "9,776", "2.09", "-", "-"),
    ("pid", "28.64", "2.30", "2.94", "41,076", "3.18", "-", "-"),
    ("mpc", "38.16", "1.77", "2.68", "46,022", "66.34", "-", "-"),
    (
        "maddpg",
        "31.15",
        "1.11",
        "2.71",
        "30,676",
        "47.66",
        "142.98",
        "17,410 × 12",
    ),
    (
        "dqn", "37.48", "0.64", "2.45", "36,057", "7.75", "38.75", "18,818",
    ),
];

/// The table, its files and figures of one location's rows in `out`; with `paper`, the
/// paper's rows (measured in Greenville) go beside ours.
fn write_outputs(out: &Path, template: &SwarmFile, rows: &[Row], paper: bool) -> Result<()> {
    let s = &template.scenario;
    let mut md = format!(
        "# Controller comparison: {} ({}), {}, {}–{}, {} steps an hour\n\n\
         Saving against the building schedule of the same scenario and harness; violations are \
         shares of working-hour zone-steps outside 71–74 °F (and 68–77 °F); learning controllers \
         are evaluated frozen after training; ± is half the range over seeds.\n\n\
         | controller | source | saving % | outside 71-74 °F % | outside 68-77 °F % | K·h per zone | humidity % | signal changes | min/epoch | epochs | min to converge | parameters |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        s.plan,
        s.variant
            .map(|v| format!("{v:?}").to_lowercase())
            .unwrap_or_else(|| "the plan's own variant".into()),
        s.location,
        s.run_period.begin,
        s.run_period.end,
        s.steps_per_hour
    );
    let mut csv = String::from(
        "controller,seeds,saving_pct,saving_spread,violation_pct,violation_relaxed_pct,discomfort_kh,humidity_violation_pct,signal_changes,epoch_minutes,epochs,convergence_minutes,parameters\n",
    );
    for (index, r) in rows.iter().enumerate() {
        md.push_str(&format!(
            "| {} | vavswarm ({} seed{}) | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.controller,
            r.seeds,
            if r.seeds == 1 { "" } else { "s" },
            if r.baseline {
                "-".into()
            } else {
                r.saving_pct.show(2)
            },
            r.violation_pct.show(2),
            r.violation_relaxed_pct.show(2),
            r.discomfort_kh.show(1),
            r.humidity_violation_pct.show(2),
            r.signal_changes.show_count(),
            r.epoch_minutes.show(2),
            r.epochs,
            r.convergence_minutes.show(2),
            r.parameters
                .map(|p| vavswarm_run::thousands(p as f64))
                .unwrap_or_else(|| "-".into())
        ));
        // The paper's row of the kind, after the first of our rows of that kind.
        let first_of_kind = paper && rows.iter().position(|o| o.kind == r.kind) == Some(index);
        if let Some(p) = PAPER.iter().find(|p| p.0 == r.kind && first_of_kind) {
            md.push_str(&format!(
                "| {} | paper | {} | {} | - | - | {} | {} | {} | - | {} | {} |\n",
                p.0, p.1, p.2, p.3, p.4, p.5, p.6, p.7
            ));
        }
        csv.push_str(&format!(
            "{},{},{:.3},{:.3},{:.3},{:.3},{:.2},{:.3},{:.0},{:.2},{},{:.2},{}\n",
            r.controller,
            r.seeds,
            r.saving_pct.mean,
            r.saving_pct.half_range,
            r.violation_pct.mean,
            r.violation_relaxed_pct.mean,
            r.discomfort_kh.mean,
            r.humidity_violation_pct.mean,
            r.signal_changes.mean,
            r.epoch_minutes.mean,
            r.epochs,
            r.convergence_minutes.mean,
            r.parameters.map(|p| p.to_string()).unwrap_or_default()
        ));
    }
    if paper {
        md.push_str(
            "\nThe paper's violation column is its only one; which band it used is not stated \
             (its figures match the relaxed band best). Its times are on an i9 with an RTX 3090.\n",
        );
    }
    md.push_str(&best_on_each_measure(rows));
    write_whole(&out.join("compare.md"), md.as_bytes())?;
    write_whole(&out.join("compare.csv"), csv.as_bytes())?;
    write_json(&out.join("compare.json"), &rows)?;
    let bars: Vec<CompareRow> = rows
        .iter()
        .map(|r| CompareRow {
            name: r.controller.clone(),
            energy_saving_pct: if r.baseline { 0.0 } else { r.saving_pct.mean },
            saving_spread: (r.seeds > 1).then_some(r.saving_pct.half_range),
            temperature_violation_pct: r.violation_pct.mean,
            temperature_violation_relaxed_pct: r.violation_relaxed_pct.mean,
        })
        .collect();
    if let Err(e) = figure::draw(out.join("figures"), "compare", &bars) {
        eprintln!("vavswarm: no comparison figure: {e}");
    }
    if let Err(e) = pareto::draw(out.join("figures"), "tradeoff", &tradeoff(template, rows)) {
        eprintln!("vavswarm: no trade-off figure: {e}");
    }
    print!("{md}");
    Ok(())
}

/// A measure a controller can be best on: its name, a row's figure, and which way is better.
struct Measure {
    name: &'static str,
    of: fn(&Row) -> f64,
    goal: Goal,
}

impl Measure {
    fn better(&self, a: &Row, b: &Row) -> bool {
        let (a, b) = ((self.of)(a), (self.of)(b));
        match self.goal {
            Goal::Max => a > b,
            Goal::Min => a < b,
        }
    }
}

/// The measures a controller is compared on: saving, both bands, discomfort.
const MEASURES: [Measure; 4] = [
    Measure {
        name: "saving %",
        of: |r| if r.baseline { 0.0 } else { r.saving_pct.mean },
        goal: Goal::Max,
    },
    Measure {
        name: "outside 71-74 °F %",
        of: |r| r.violation_pct.mean,
        goal: Goal::Min,
    },
    Measure {
        name: "outside 68-77 °F %",
        of: |r| r.violation_relaxed_pct.mean,
        goal: Goal::Min,
    },
    Measure {
        name: "K·h per zone",
        of: |r| r.discomfort_kh.mean,
        goal: Goal::Min,
    },
];

/// The controllers no other beats on every measure of [`MEASURES`] (at least as good on each
/// and better on one), in table order, joined by commas.
fn pareto_front(rows: &[Row]) -> String {
    let figures: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| MEASURES.iter().map(|m| (m.of)(r)).collect())
        .collect();
    let goals = MEASURES.map(|m| m.goal);
    let on = pareto::front(&figures, &goals);
    let names: Vec<&str> = rows
        .iter()
        .zip(on)
        .filter_map(|(r, on)| on.then_some(r.controller.as_str()))
        .collect();
    names.join(", ")
}

/// For each measure the best controller, and the Pareto front over all of them.
fn best_on_each_measure(rows: &[Row]) -> String {
    let mut md = String::from("\nBest on each measure (means over seeds):\n\n");
    for m in &MEASURES {
        let best = rows
            .iter()
            .filter(|r| (m.of)(r).is_finite())
            .reduce(|best, r| if m.better(r, best) { r } else { best });
        if let Some(best) = best {
            md.push_str(&format!(
                "- {}: {} ({:.2})\n",
                m.name,
                best.controller,
                (m.of)(best)
            ));
        }
    }
    md.push_str(&format!(
        "- on the Pareto front of those four (no other controller at least as good on each and \
         better on one): {}\n",
        pareto_front(rows)
    ));
    md
}

/// The controllers in every location side by side: saving and both bands' violation, and
/// each location's Pareto front.
fn locations_table(template: &SwarmFile, tables: &[(String, Vec<Row>)]) -> String {
    let s = &template.scenario;
    let mut md = format!(
        "# Controllers across locations: {}, trained in {}, {}–{}\n\n\
         Each location's saving is against its own schedule; learning controllers were trained \
         in {} only and run frozen everywhere; ± is half the range over seeds.\n\n| controller |",
        s.plan, s.location, s.run_period.begin, s.run_period.end, s.location
    );
    let mut rule = String::from("|---|");
    for (i, (location, _)) in tables.iter().enumerate() {
        let seen = if i == 0 { "trained" } else { "unseen" };
        md.push_str(&format!(
            " {location} ({seen}) saving % | outside 71-74 °F % | outside 68-77 °F % |"
        ));
        rule.push_str("---:|---:|---:|");
    }
    md.push_str(&format!("\n{rule}\n"));
    for (index, first) in tables[0].1.iter().enumerate() {
        md.push_str(&format!("| {} |", first.controller));
        for (_, rows) in tables {
            let r = &rows[index];
            md.push_str(&format!(
                " {} | {} | {} |",
                if r.baseline {
                    "-".into()
                } else {
                    r.saving_pct.show(2)
                },
                r.violation_pct.show(2),
                r.violation_relaxed_pct.show(2)
            ));
        }
        md.push('\n');
    }
    md.push_str("\nPareto front (saving, both bands, K·h) in each location:\n\n");
    for (location, rows) in tables {
        md.push_str(&format!("- {location}: {}\n", pareto_front(rows)));
    }
    md
}

/// Saving against the strict and the relaxed band's violation, a point per controller (its
/// seeds' mean, half their range as bars), with each band's Pareto front: which controllers
/// no other beats on both.
fn tradeoff(template: &SwarmFile, rows: &[Row]) -> Scatter {
    let series = |name: &str, x: fn(&Row) -> Spread| ScatterSeries {
        name: name.into(),
        points: rows
            .iter()
            .map(|r| {
                let (x, y) = (x(r), r.saving_pct);
                ScatterPoint {
                    label: r.controller.clone(),
                    x: x.mean,
                    y: if r.baseline { 0.0 } else { y.mean },
                    x_spread: (r.seeds > 1).then_some(x.half_range),
                    y_spread: (r.seeds > 1 && !r.baseline).then_some(y.half_range),
                }
            })
            .collect(),
    };
    let s = &template.scenario;
    Scatter {
        title: format!(
            "Saving against comfort: {}, {}, frozen controllers",
            s.plan, s.location
        ),
        x_label: "Working-hour zone-steps outside the band (%)".into(),
        y_label: "HVAC electricity saving (%)".into(),
        x_goal: Goal::Min,
        y_goal: Goal::Max,
        series: vec![
            series("outside 71–74 °F", |r| r.violation_pct),
            series("outside 68–77 °F", |r| r.violation_relaxed_pct),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_is_mean_and_half_range() {
        let s = Spread::of([30.0, 34.0, 32.0, f64::NAN]);
        assert_eq!((s.mean, s.half_range), (32.0, 2.0));
        assert_eq!(s.show(1), "32.0 ± 2.0");
        assert_eq!(Spread::of([5.0]).show(2), "5.00");
        assert_eq!(Spread::of([]).show(2), "-");
        assert_eq!(
            Spread::of([30_000.0, 32_000.0]).show_count(),
            "31,000 ± 1,000"
        );
        assert_eq!(Spread::of([9776.0]).show_count(), "9,776");
    }

    fn epoch(reward: f64, seconds: f64) -> RunFigures {
        RunFigures {
            run_folder: PathBuf::new(),
            hvac_mj: 0.0,
            saving_pct: None,
            temperature_violation_pct: 0.0,
            temperature_violation_relaxed_pct: 0.0,
            humidity_violation_pct: 0.0,
            signal_changes: 0,
            discomfort_kh: 0.0,
            mean_reward: reward,
            missed_zone_steps: 0,
            steps: 0,
            seconds,
            parameters: None,
        }
    }

    fn scored(name: &str, saving: f64, strict: f64, relaxed: f64, kh: f64) -> Row {
        let one = |x: f64| Spread::of([x]);
        Row {
            controller: name.into(),
            kind: "schedule",
            baseline: false,
            seeds: 1,
            saving_pct: one(saving),
            violation_pct: one(strict),
            violation_relaxed_pct: one(relaxed),
            humidity_violation_pct: one(0.0),
            signal_changes: one(0.0),
            discomfort_kh: one(kh),
            epoch_minutes: one(1.0),
            epochs: 0,
            convergence_minutes: one(f64::NAN),
            parameters: None,
            runs: vec![],
        }
    }

    #[test]
    fn the_front_keeps_whoever_no_other_beats_on_every_measure() {
        let rows = [
            scored("rule", 25.0, 2.5, 0.0, 10.0),
            // Saves more, worse on comfort: on the front.
            scored("mpc", 26.0, 16.0, 0.4, 90.0),
            // Beaten by the rule on all four.
            scored("dqn", 24.0, 9.0, 0.3, 40.0),
            // Equal to the rule on three, worse on one: beaten.
            scored("copy", 25.0, 2.5, 0.0, 11.0),
            // The same figures as the rule: neither beats the other.
            scored("twin", 25.0, 2.5, 0.0, 10.0),
        ];
        assert_eq!(pareto_front(&rows), "rule, mpc, twin");
        let md = best_on_each_measure(&rows);
        assert!(md.contains("- saving %: mpc (26.00)"), "{md}");
        assert!(md.contains("- outside 71-74 °F %: rule (2.50)"), "{md}");
        assert!(md.contains("front of those four"), "{md}");
    }

    #[test]
    fn convergence_is_the_first_epoch_near_the_last_reward() {
        let history = [
            epoch(-20.0, 60.0),
            epoch(-12.0, 60.0),
            epoch(-10.2, 60.0),
            epoch(-10.0, 60.0),
        ];
        // -10.2 is within 5 % of -10.0: three epochs, three minutes.
        assert_eq!(convergence_minutes(&history), 3.0);
        assert!(convergence_minutes(&[]).is_nan());
    }
}
