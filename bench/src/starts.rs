//! `vavswarm bench starts`: whether a swarm starts every time. Many short launches of the
//! process swarm, a few at a time, each bounded at start-up: how many completed, how many
//! never started (a hang, its run folder kept to look at), and how long the starts took.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::{Result, bail};
use serde::Serialize;
use vavswarm_plant::scenario::MonthDay;

use super::{Harness, bench_swarm, timed_launch_of, until};
use vavswarm_run::{percentile, print_json, write_json};
use vavswarm_swarm::BusMode;
use vavswarm_swarm::controllers::ControllerSpec;

/// What the plant logs once every node is alive and the episode has begun.
const STARTED: &str = "episode started";
/// What the launcher (a mesh node never alive) or the plant (any node missing at its wait)
/// says when a start-up ran out of `timeouts.startup_s`.
const NOT_ALIVE: &str = "did not come alive within";

#[derive(Debug, Serialize)]
struct StartsBench {
    bus: BusMode,
    days: u32,
    /// Launches asked for, and run at once.
    launches: u64,
    at_once: u32,
    /// Each launch's `timeouts.startup_s`.
    startup_s: f64,
    launched: u64,
    completed: u64,
    /// Never started within `startup_s`: a node never came alive.
    hung: u64,
    /// Failed some other way (before or after starting).
    failed: u64,
    /// From the launch to the plant's start of the episode (every node alive), over the
    /// launches that started.
    startup_p50_s: f64,
    startup_p99_s: f64,
    startup_max_s: f64,
    /// The run folders kept: the hung launches', then the failed ones' with why.
    hung_runs: Vec<PathBuf>,
    failed_runs: Vec<FailedRun>,
    seconds: f64,
}

#[derive(Debug, Serialize)]
struct FailedRun {
    run: PathBuf,
    error: String,
}

/// How one launch went.
enum Outcome {
    Completed,
    Hung,
    Failed(String),
}

/// When the plant of the run in `dir` began the episode, from its log.
fn started_at(dir: &Path) -> Option<jiff::Timestamp> {
    let log = std::fs::read_to_string(dir.join("logs").join("plant.log")).ok()?;
    let line = log.lines().find(|line| line.contains(STARTED))?;
    line.split_whitespace().next()?.parse().ok()
}

pub(crate) fn run(
    bus: BusMode,
    launches: u64,
    at_once: u32,
    startup_s: f64,
    end: MonthDay,
    out: &Path,
    json: bool,
) -> Result<()> {
    if !(startup_s > 0.0 && startup_s.is_finite()) {
        bail!("--startup-s {startup_s}: give a positive number of seconds");
    }
    let at_once = at_once.max(1);
    let scenario = until(end);
    let days = scenario.run_period.days();
    let mut file = bench_swarm(&scenario, ControllerSpec::default(), Harness::swarm(bus))?;
    file.timeouts.startup_s = startup_s;
    file.validate()?;
    let _ = std::fs::remove_dir_all(out);
    std::fs::create_dir_all(out)?;
    let bus_name = format!("{bus:?}").to_lowercase();
    eprintln!(
        "bench: {launches} launches of {days} day(s) on the {bus_name} bus, {at_once} at a time, each to start within {startup_s} s"
    );

    let started = Instant::now();
    let next = AtomicU64::new(0);
    // (launch, outcome, start-up seconds if it started)
    let results: Mutex<Vec<(u64, Outcome, Option<f64>)>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..at_once {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= launches {
                        return;
                    }
                    let dir = out.join(format!("launch-{i:05}"));
                    let mut this = file.clone();
                    this.run_id = Some(format!("starts-{i}"));
                    let at = jiff::Timestamp::now();
                    let result = timed_launch_of(&this, &dir, Harness::swarm(bus));
                    let startup = started_at(&dir).map(|t| t.duration_since(at).as_secs_f64());
                    let outcome = match result {
                        Ok(_) => Outcome::Completed,
                        Err(e) if startup.is_none() && format!("{e:#}").contains(NOT_ALIVE) => {
                            Outcome::Hung
                        }
                        Err(e) => Outcome::Failed(format!("{e:#}")),
                    };
                    let mut results = results.lock().unwrap_or_else(|e| e.into_inner());
                    let done = results.len() + 1;
                    match &outcome {
                        Outcome::Completed => {
                            // Only the launches that went wrong are kept.
                            let _ = std::fs::remove_dir_all(&dir);
                            let _ = std::fs::remove_file(dir.with_extension("toml"));
                            if done.is_multiple_of(50) {
                                eprintln!("  {done} of {launches} launched");
                            }
                        }
                        Outcome::Hung => eprintln!(
                            "  launch {i} ({done} of {launches}) never started: {}",
                            dir.display()
                        ),
                        Outcome::Failed(e) => eprintln!(
                            "  launch {i} ({done} of {launches}) failed: {}: {e}",
                            dir.display()
                        ),
                    }
                    results.push((i, outcome, startup));
                }
            });
        }
    });
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.sort_by_key(|(i, ..)| *i);
    let dir_of = |i: u64| out.join(format!("launch-{i:05}"));
    let mut startups: Vec<f64> = results.iter().filter_map(|(.., s)| *s).collect();
    startups.sort_by(f64::total_cmp);
    let quantile = |q| percentile(&startups, q).unwrap_or(f64::NAN);
    let report = StartsBench {
        bus,
        days,
        launches,
        at_once,
        startup_s,
        launched: results.len() as u64,
        completed: count(&results, |o| matches!(o, Outcome::Completed)),
        hung: count(&results, |o| matches!(o, Outcome::Hung)),
        failed: count(&results, |o| matches!(o, Outcome::Failed(_))),
        startup_p50_s: quantile(0.5),
        startup_p99_s: quantile(0.99),
        startup_max_s: startups.last().copied().unwrap_or(f64::NAN),
        hung_runs: results
            .iter()
            .filter(|(_, o, _)| matches!(o, Outcome::Hung))
            .map(|(i, ..)| dir_of(*i))
            .collect(),
        failed_runs: results
            .iter()
            .filter_map(|(i, o, _)| match o {
                Outcome::Failed(error) => Some(FailedRun {
                    run: dir_of(*i),
                    error: error.clone(),
                }),
                _ => None,
            })
            .collect(),
        seconds: started.elapsed().as_secs_f64(),
    };
    write_json(&out.join("bench-starts.json"), &report)?;
    if json {
        return print_json(&report);
    }
    println!(
        "{} launches of {days} day(s) on the {bus_name} bus, {at_once} at a time ({:.0} s)",
        report.launched, report.seconds
    );
    println!("  completed                 {}", report.completed);
    println!(
        "  never started in {:>4.0} s  {}",
        report.startup_s, report.hung
    );
    println!("  failed otherwise          {}", report.failed);
    println!(
        "  start-up p50 / p99 / max  {:.2} / {:.2} / {:.2} s",
        report.startup_p50_s, report.startup_p99_s, report.startup_max_s
    );
    for run in &report.hung_runs {
        println!("  hung: {}", run.display());
    }
    for run in &report.failed_runs {
        println!("  failed: {}: {}", run.run.display(), run.error);
    }
    Ok(())
}

fn count(results: &[(u64, Outcome, Option<f64>)], which: impl Fn(&Outcome) -> bool) -> u64 {
    results.iter().filter(|(_, o, _)| which(o)).count() as u64
}
