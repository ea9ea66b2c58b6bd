//! The local backend: up to `jobs` tasks at once on this machine, one progress bar over the
//! whole study, and the progress watch the Slurm backend shares when it waits.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::Result;
use indicatif::{HumanDuration, ProgressBar};

use super::file::{Study, Task};
use super::task::{self, Outcome, RunMode};

/// How often the bar looks at the task folders.
const WATCH: Duration = Duration::from_millis(300);

/// A task's result, by its index.
pub(super) type Results = Vec<(usize, Result<Outcome>)>;

/// A line above the bar, or on stderr when there is no bar (no terminal).
pub(super) fn say(bar: &ProgressBar, line: &str) {
    if bar.is_hidden() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

/// The bar over the units (epochs and evaluations) that `tasks` have still to run. With
/// no terminal to draw it on (a log file, `nohup`, a Slurm job's output) a line says each
/// unit done instead, so a log shows progress between tasks that take an hour.
pub(super) struct Progress<'a> {
    study: &'a Study,
    out: &'a Path,
    tasks: Vec<&'a Task>,
    at_start: Vec<u64>,
    pub bar: ProgressBar,
    /// The position the last line said, without a terminal.
    said: AtomicU64,
}

impl<'a> Progress<'a> {
    pub(super) fn new(study: &'a Study, out: &'a Path, tasks: Vec<&'a Task>, show: bool) -> Self {
        let at_start: Vec<u64> = tasks
            .iter()
            .map(|t| t.units_done(study, &study.task_dir(out, t)))
            .collect();
        let total = tasks.len() as u64 * task::units(study) - at_start.iter().sum::<u64>();
        let bar = vavswarm_run::console::count_progress(total, "run", &study.name, show);
        Progress {
            study,
            out,
            tasks,
            at_start,
            bar,
            said: AtomicU64::new(0),
        }
    }

    /// Moves the bar to what the task folders show.
    pub(super) fn update(&self) {
        let done: u64 = self
            .tasks
            .iter()
            .zip(&self.at_start)
            .map(|(t, start)| {
                t.units_done(self.study, &self.study.task_dir(self.out, t))
                    .saturating_sub(*start)
            })
            .sum();
        self.bar.set_position(done);
        if self.bar.is_hidden() && self.said.swap(done, Ordering::Relaxed) != done {
            let total = self.bar.length().unwrap_or(0);
            let left = if done < total {
                format!(", about {} left", HumanDuration(self.bar.eta()))
            } else {
                String::new()
            };
            eprintln!(
                "vavswarm: study {}: {done} of {total} epochs and evaluations done, {} in{left}",
                self.study.name,
                HumanDuration(self.bar.elapsed()),
            );
        }
    }

    /// Updates the bar until `finished` says so.
    pub(super) fn watch(&self, mut finished: impl FnMut() -> bool) {
        while !finished() {
            self.update();
            std::thread::sleep(WATCH);
        }
        self.update();
    }
}

/// One line about a finished task: its figures at the training location.
pub(super) fn outcome_line(study: &Study, task: &Task, out: &Path, seconds: f64) -> String {
    let dir = study.task_dir(out, task);
    let what = format!("{} seed {}", study.points[task.point].id, task.seed);
    let figures = vavswarm_run::read_json(&dir.join("evaluation").join("evaluation.json"))
        .ok()
        .and_then(|rows| rows.get(0).map(|r| r["frozen"].clone()));
    match figures {
        Some(f) => {
            let n = |k: &str| f[k].as_f64().unwrap_or(f64::NAN);
            format!(
                "{what}: saving {:.2} %, outside 71-74 F {:.2} %, outside 68-77 F {:.2} % in {} ({:.0} s)",
                n("saving_pct"),
                n("temperature_violation_pct"),
                n("temperature_violation_relaxed_pct"),
                study.points[task.point].trained_in,
                seconds
            )
        }
        None => format!("{what}: done ({seconds:.0} s)"),
    }
}

/// Runs `todo` (indices into the study's tasks), `jobs` at a time, each task as its two child
/// commands; a failed task does not stop the others.
pub fn run(study: &Study, out: &Path, todo: &[usize], jobs: usize, mode: RunMode) -> Results {
    let tasks: Vec<&Task> = todo.iter().map(|&i| &study.tasks[i]).collect();
    let progress = Progress::new(study, out, tasks.clone(), true);
    let next = AtomicUsize::new(0);
    let workers = jobs.clamp(1, todo.len().max(1));
    let running = AtomicUsize::new(workers);
    let results = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(t) = tasks.get(k) else { break };
                    let started = Instant::now();
                    let result = task::run(study, t, out, mode);
                    let line = match &result {
                        Ok(_) => outcome_line(study, t, out, started.elapsed().as_secs_f64()),
                        Err(e) => format!("failed: {e:#}"),
                    };
                    say(&progress.bar, &line);
                    results
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .push((t.index, result));
                }
                running.fetch_sub(1, Ordering::SeqCst);
            });
        }
        progress.watch(|| running.load(Ordering::SeqCst) == 0);
    });
    progress.bar.finish_and_clear();
    let mut results = results
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    results.sort_by_key(|(i, _)| *i);
    results
}
