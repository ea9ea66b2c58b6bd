//! `vavswarm bench study`: the local backend's throughput, tasks an hour with one job and
//! with two on the same short study, in one run. The study issue's goal: two jobs give at
//! least 1.7x on a 2-core machine.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;
use vavswarm_plant::scenario::MonthDay;

use vavswarm_lab::study::file::Study;
use vavswarm_lab::study::local;
use vavswarm_lab::study::task::{self, RunMode};
use vavswarm_run::{print_json, write_json};

/// The goal of two jobs' throughput against one's.
pub(crate) const GOAL_RATIO: f64 = 1.7;

#[derive(Debug, Serialize)]
struct StudyBench {
    tasks: usize,
    days: u32,
    epochs: u32,
    cores: usize,
    jobs_1_s: f64,
    jobs_2_s: f64,
    tasks_per_hour_1: f64,
    tasks_per_hour_2: f64,
    ratio: f64,
    goal_ratio: f64,
}

/// The bench's study: the DQN trained for one epoch from 4 January to `end`, `tasks` seeds,
/// evaluated where it trained.
fn write_study(out: &Path, tasks: u32, end: MonthDay) -> Result<std::path::PathBuf> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let base = format!(
        "# The bench's base: written by `vavswarm bench study`.\nname = \"bench-study\"\n\n[scenario]\nrun_period = {{ begin = \"01-04\", end = \"{end}\" }}\n\n[controller]\nkind = \"dqn\"\n"
    );
    std::fs::write(out.join("base.toml"), base)?;
    let study = format!(
        "# Written by `vavswarm bench study`: {tasks} seeds of one point, one epoch each.\nname = \"bench-study\"\nbase = \"base.toml\"\nseeds = {tasks}\nepochs = 1\n"
    );
    let path = out.join("study.toml");
    std::fs::write(&path, study)?;
    Ok(path)
}

/// Runs the whole study into `dir` (cleared first) with `jobs` jobs; its wall time, s.
fn timed(study: &Study, dir: &Path, jobs: usize) -> Result<f64> {
    if dir.exists() {
        std::fs::remove_dir_all(dir).with_context(|| format!("cannot clear {}", dir.display()))?;
    }
    for t in &study.tasks {
        task::prepare(study, t, dir)?;
    }
    let all: Vec<usize> = (0..study.tasks.len()).collect();
    eprintln!("vavswarm: bench study: {} tasks, --jobs {jobs}", all.len());
    let started = Instant::now();
    let results = local::run(study, dir, &all, jobs, RunMode::default());
    let seconds = started.elapsed().as_secs_f64();
    for (i, r) in results {
        r.with_context(|| format!("task {i} of the bench failed"))?;
    }
    Ok(seconds)
}

pub(crate) fn run(tasks: u32, end: MonthDay, out: &Path, json: bool) -> Result<()> {
    if tasks < 2 {
        bail!("--tasks {tasks}: two jobs need at least 2 tasks to share");
    }
    let out = vavswarm_run::absolute(out)?;
    let file = write_study(&out, tasks, end)?;
    let study = Study::load(&file)?;
    let jobs_1_s = timed(&study, &out.join("jobs-1"), 1)?;
    let jobs_2_s = timed(&study, &out.join("jobs-2"), 2)?;
    let per_hour = |s: f64| study.tasks.len() as f64 * 3600.0 / s;
    let days = end.day_of_year().saturating_sub(3);
    let bench = StudyBench {
        tasks: study.tasks.len(),
        days,
        epochs: study.epochs,
        cores: std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get),
        jobs_1_s,
        jobs_2_s,
        tasks_per_hour_1: per_hour(jobs_1_s),
        tasks_per_hour_2: per_hour(jobs_2_s),
        ratio: jobs_1_s / jobs_2_s,
        goal_ratio: GOAL_RATIO,
    };
    write_json(&out.join("bench-study.json"), &bench)?;
    if json {
        return print_json(&bench);
    }
    println!(
        "study of {} tasks ({} days, {} epoch each, in process, {} cores):",
        bench.tasks, bench.days, bench.epochs, bench.cores
    );
    println!(
        "  --jobs 1: {:.1} s, {:.0} tasks an hour",
        bench.jobs_1_s, bench.tasks_per_hour_1
    );
    println!(
        "  --jobs 2: {:.1} s, {:.0} tasks an hour",
        bench.jobs_2_s, bench.tasks_per_hour_2
    );
    println!(
        "  two jobs: {:.2}x one (goal: at least {GOAL_RATIO}x)",
        bench.ratio
    );
    Ok(())
}
