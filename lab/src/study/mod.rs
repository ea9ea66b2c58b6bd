//! `vavswarm study FILE`: many trainings from one study file (docs/studies.md). Each point of
//! its grid x each seed is a task: `vavswarm train` then `vavswarm evaluate` on the point's
//! swarm file, as child processes, in its own folder `<out>/<point id>/seed-<s>/`. Tasks run
//! here (`--jobs` at once) or as a Slurm job array (`--slurm`); a task already done is
//! skipped and an interrupted one resumes from its last checkpoint. The result is a table
//! (Markdown, CSV, JSON) and figures, built from the task folders (`--collect` alone).

mod beside;
use beside::Wanted;
mod collect;
mod epochs;
pub mod file;
pub mod local;
mod slurm;
pub mod task;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;

use file::Study;
use task::{RunMode, State};
use vavswarm_run::write_json;

#[derive(Args, Debug)]
pub struct StudyArgs {
    /// The study file: a base swarm file, a grid of fields or a list of points, seeds,
    /// epochs and the locations to evaluate on (docs/studies.md).
    pub file: PathBuf,
    /// Run only the first N of the study file's seeds: a first look, whose tasks the full
    /// study reuses later. Give the same value with --task, --collect and --slurm.
    #[arg(long, value_name = "N")]
    pub seeds: Option<usize>,
    /// The study folder, one subfolder per point and seed (default: runs/<name>-study).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Tasks run at once (default: the number of cores). With --slurm, the job array's
    /// concurrency limit (default: none, the cluster decides).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run each point through the swarm's processes and bus instead of in one process.
    #[arg(long)]
    pub swarm: bool,
    /// Write a Slurm job array (one task per point x seed not yet done) and submit it with
    /// sbatch; `--collect` builds the tables once it has run.
    #[arg(long, conflicts_with_all = ["task", "collect"])]
    pub slurm: bool,
    /// Check the study and write its task folders (and with --slurm the job script), but run
    /// and submit nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// With --slurm: wait until the job has ended (sbatch --wait), showing progress, then
    /// build the tables.
    #[arg(long, requires = "slurm", conflicts_with = "dry_run")]
    pub wait: bool,
    /// With --slurm: CPUs of each array task.
    #[arg(long, requires = "slurm", default_value_t = 1)]
    pub cpus_per_task: u32,
    /// With --slurm: memory of each array task (sbatch --mem, e.g. 4G).
    #[arg(long, requires = "slurm")]
    pub mem: Option<String>,
    /// With --slurm: time limit of each array task (sbatch --time, e.g. 2:00:00).
    #[arg(long, requires = "slurm")]
    pub time: Option<String>,
    /// With --slurm: the partition to run in.
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// Run only the task of this index (0-based, point-major; what each Slurm array task
    /// runs; `--dry-run` lists them).
    #[arg(long, conflicts_with_all = ["collect", "dry_run"])]
    pub task: Option<usize>,
    /// Build the tables and figures from the task folders; run nothing.
    #[arg(long, conflicts_with = "dry_run")]
    pub collect: bool,
    /// A `vavswarm compare` folder of the scenario the points train in: its controllers go on
    /// the trade-off figure with the points, under one Pareto front, and below the table.
    #[arg(long, value_name = "DIR")]
    pub beside: Option<PathBuf>,
    /// With --beside: only these of its controllers, by name (default: all).
    #[arg(long, value_delimiter = ',', requires = "beside")]
    pub beside_controllers: Vec<String>,
}

/// One line of `tasks.json`: which point and seed an index (a Slurm array task) is.
#[derive(Debug, Serialize)]
struct TaskEntry<'a> {
    index: usize,
    point: &'a str,
    seed: u64,
    folder: PathBuf,
}

/// The study folder: `--out` or `runs/<name>-study`, absolute.
fn out_dir(study: &Study, out: Option<&Path>) -> Result<PathBuf> {
    let out = out.map_or_else(
        || PathBuf::from("runs").join(format!("{}-study", study.name)),
        Path::to_path_buf,
    );
    vavswarm_run::absolute(&out)
}

pub fn run(args: StudyArgs) -> Result<()> {
    let mut study = Study::load(&args.file)?;
    if let Some(n) = args.seeds {
        study.keep_first_seeds(n)?;
    }
    let out = out_dir(&study, args.out.as_deref())?;
    let mode = RunMode { swarm: args.swarm };
    if args.jobs == Some(0) {
        bail!("--jobs 0: give at least 1");
    }
    if let Some(index) = args.task {
        return run_task(&study, &out, index, mode);
    }
    let beside = args
        .beside
        .as_deref()
        .map(|dir| Wanted::new(dir, &args.beside_controllers));
    let beside = beside.as_ref();
    if args.collect {
        return collect(&study, &out, beside).map(|_| ());
    }

    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    // Every folder first: a bad point or a folder of another setup stops the study before
    // anything runs.
    for t in &study.tasks {
        task::prepare(&study, t, &out)?;
    }
    let entries: Vec<TaskEntry> = study
        .tasks
        .iter()
        .map(|t| TaskEntry {
            index: t.index,
            point: &study.points[t.point].id,
            seed: t.seed,
            folder: study.task_dir(Path::new(""), t),
        })
        .collect();
    write_json(&out.join("tasks.json"), &entries)?;
    let (states, todo) = task::pending(&study, &out);
    eprintln!(
        "vavswarm: study {}: {} x {} = {} of {}, {} done, {} to run; into {}",
        study.name,
        count(study.points.len(), "point"),
        count(study.seeds.len(), "seed"),
        count(study.tasks.len(), "task"),
        count(study.epochs as usize, "epoch"),
        study.tasks.len() - todo.len(),
        todo.len(),
        out.display()
    );

    if args.slurm {
        return slurm(&study, &out, &todo, &args, beside, mode);
    }
    if args.dry_run {
        print_plan(&study, &out, &states);
        return Ok(());
    }
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let results = local::run(&study, &out, &todo, jobs, mode);
    let failed: Vec<String> = results
        .iter()
        .filter_map(|(_, r)| r.as_ref().err().map(|e| format!("{e:#}")))
        .collect();
    collect(&study, &out, beside)?;
    if !failed.is_empty() {
        bail!(
            "{} of {} tasks failed (run the study again to retry them):\n{}",
            failed.len(),
            todo.len(),
            failed.join("\n")
        );
    }
    Ok(())
}

/// `3 epochs`, `1 epoch`.
pub fn count(n: usize, what: &str) -> String {
    if n == 1 {
        format!("1 {what}")
    } else {
        format!("{n} {what}s")
    }
}

/// `--task N`: one task, in the foreground.
fn run_task(study: &Study, out: &Path, index: usize, mode: RunMode) -> Result<()> {
    let Some(t) = study.tasks.get(index) else {
        bail!(
            "--task {index}: the study has {} tasks (0 to {})",
            study.tasks.len(),
            study.tasks.len().saturating_sub(1)
        );
    };
    let started = std::time::Instant::now();
    let point = &study.points[t.point].id;
    match task::run(study, t, out, mode)? {
        task::Outcome::Skipped => {
            println!("task {index} ({point} seed {}) was done already", t.seed)
        }
        task::Outcome::Ran(_) => println!(
            "task {index}: {}",
            local::outcome_line(study, t, out, started.elapsed().as_secs_f64())
        ),
    }
    Ok(())
}

/// The tables and figures from the task folders (with a comparison's controllers beside the
/// points if given), printed and written.
fn collect(study: &Study, out: &Path, beside: Option<&Wanted>) -> Result<collect::Table> {
    if !out.is_dir() {
        bail!(
            "{} holds no study: run it first (or give its folder with --out)",
            out.display()
        );
    }
    let table = collect::collect(study, out, beside)?;
    let done = study.tasks.len() - table.missing.len();
    if done == 0 {
        bail!(
            "no task of the study is done in {} yet ({} to run)",
            out.display(),
            study.tasks.len()
        );
    }
    let md = collect::write(study, &table, out)?;
    print!("{md}");
    if !table.missing.is_empty() {
        let which: Vec<String> = table
            .missing
            .iter()
            .map(|m| format!("{} seed {}", m.point, m.seed))
            .collect();
        eprintln!(
            "vavswarm: {} of {} tasks not done yet: {}",
            table.missing.len(),
            study.tasks.len(),
            which.join("; ")
        );
    }
    eprintln!(
        "vavswarm: tables {}/study.{{md,csv,json}}, figures in {}",
        out.display(),
        out.join("figures").display()
    );
    Ok(table)
}

/// `--dry-run` without --slurm: the tasks and where each stands.
fn print_plan(study: &Study, out: &Path, states: &[State]) {
    println!("| task | point | seed | state | folder |\n|---:|---|---:|---|---|");
    for t in &study.tasks {
        let dir = study.task_dir(out, t);
        let state = match states[t.index] {
            State::New => "to run".to_string(),
            State::Started => match t.units_done(study, &dir) {
                n if n >= u64::from(study.epochs) => "to evaluate (every epoch trained)".into(),
                n => format!("to resume ({n} of {} epochs trained)", study.epochs),
            },
            State::Done => "done".into(),
        };
        println!(
            "| {} | {} | {} | {state} | {} |",
            t.index,
            study.points[t.point].id,
            t.seed,
            dir.display()
        );
    }
}

/// `--slurm`: the job script, submitted unless `--dry-run`.
fn slurm(
    study: &Study,
    out: &Path,
    todo: &[usize],
    args: &StudyArgs,
    beside: Option<&Wanted>,
    mode: RunMode,
) -> Result<()> {
    if todo.is_empty() {
        eprintln!("vavswarm: every task is done; nothing to submit");
        return collect(study, out, beside).map(|_| ());
    }
    let resources = slurm::Resources {
        jobs: args.jobs,
        cpus_per_task: args.cpus_per_task,
        mem: args.mem.clone(),
        time: args.time.clone(),
        partition: args.partition.clone(),
    };
    let exe = std::env::current_exe().context("cannot find the vavswarm executable")?;
    let cwd = std::env::current_dir().context("cannot read the current folder")?;
    let text = slurm::script(study, out, todo, &resources, mode, &exe, &cwd)?;
    let path = slurm::write(study, out, &text)?;
    if args.dry_run {
        println!("{}", path.display());
        eprintln!(
            "vavswarm: wrote the job script {}; submit it with `sbatch {}`, then `vavswarm study {} --out {} --collect`",
            path.display(),
            path.display(),
            study.file.display(),
            out.display()
        );
        return Ok(());
    }
    if !args.wait {
        let id = slurm::submit(&path, false, |_| {})?;
        println!("{id}");
        eprintln!(
            "vavswarm: submitted Slurm job {id}, {} array tasks (`squeue -j {id}` shows them); when it has run: `vavswarm study {} --out {} --collect`",
            todo.len(),
            study.file.display(),
            out.display()
        );
        return Ok(());
    }
    let tasks: Vec<&file::Task> = todo.iter().map(|&i| &study.tasks[i]).collect();
    let progress = local::Progress::new(study, out, tasks, true);
    let submitted = slurm::submit(&path, true, |ended| progress.watch(ended));
    progress.bar.finish_and_clear();
    let table = collect(study, out, beside);
    let id = submitted?;
    let table = table?;
    if !table.missing.is_empty() {
        bail!(
            "Slurm job {id} ended with {} tasks not done; see the logs in {}",
            table.missing.len(),
            out.join("slurm").display()
        );
    }
    eprintln!("vavswarm: Slurm job {id} done");
    Ok(())
}
