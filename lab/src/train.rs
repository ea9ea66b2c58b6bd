//! `vavswarm train` and `vavswarm evaluate`: a learning controller (DQN, MADDPG, MPC) on the
//! live swarm, one launch per epoch (a full run period each, resumed from the last epoch's
//! checkpoint), then the frozen greedy policy against the building schedule, measured in the
//! same harness.
//!
//! Layout of a training folder:
//! - `baseline/`: the schedule's run of the same scenario (the saving is against it);
//! - `epoch-<n>/`: one launch each (steps.csv, summary.json, controller.json,
//!   `checkpoint/`, `figures/`); an epoch with a summary and a checkpoint is done, so
//!   running `train` again resumes after the last one;
//! - `epochs.csv`, `epochs.json`, `figures/epochs.{png,svg}`.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use vavswarm_plant::model::FloorPlan;
use vavswarm_plant::scenario::MonthDay;
use vavswarm_report::{epochs, floor, week};

use vavswarm_run::{write_json, write_whole};
use vavswarm_swarm::controllers::ControllerSpec;
use vavswarm_swarm::{ControllerSection, SwarmFile};

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// The swarm file: scenario, bus, timeouts and the learning controller (`[controller]` with
    /// kind = "dqn", "maddpg" or "mpc"; a file without one trains the DQN).
    pub swarm: PathBuf,
    /// Epochs, each one full run period of the scenario.
    #[arg(long, default_value_t = 5)]
    pub epochs: u32,
    /// The training folder (default: runs/<name>-train).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Which epochs' checkpoints keep the replay buffer.
    #[arg(long, value_enum, default_value_t = KeepReplay::All)]
    pub(crate) keep_replay: KeepReplay,
    #[command(flatten)]
    pub(crate) run: RunOptions,
}

/// Which epochs' checkpoints keep the DQN's replay buffer (15 MB for a year of six zones,
/// the largest file of a checkpoint).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum KeepReplay {
    /// Every epoch's: training can start again from any of them as it was.
    #[default]
    All,
    /// Only the newest finished epoch's, which is all resuming needs (a study's tasks use
    /// this). The older checkpoints keep their networks and optimiser: they evaluate as
    /// before, and training from one starts with an empty buffer.
    Last,
}

#[derive(Args, Debug)]
pub struct EvaluateArgs {
    /// The swarm file of the training (its scenario is the training scenario).
    pub swarm: PathBuf,
    /// The checkpoint to evaluate, e.g. runs/x-train/epoch-5/checkpoint.
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Locations to evaluate on, comma-separated; the swarm file's own comes first if missing.
    #[arg(long, value_delimiter = ',', default_value = "greenville,phoenix")]
    pub locations: Vec<String>,
    /// The evaluation folder (default: <checkpoint's epoch folder>/../evaluation).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) run: RunOptions,
}

/// How the runs of train, evaluate and compare are shown.
#[derive(Args, Debug, Clone)]
pub(crate) struct RunOptions {
    /// First day of the week shown in each run's monitor figure (MM-DD; default: the
    /// second week of the run period).
    #[arg(long)]
    pub week: Option<MonthDay>,
    /// Copy the nodes' output to the console.
    #[arg(long)]
    pub verbose_nodes: bool,
    /// Run each launch in one process with no bus (`vavswarm launch --in-process`): the same
    /// nodes' logic and run folders, several times faster, without the swarm's processes.
    #[arg(long)]
    pub in_process: bool,
    /// A folder of schedule runs shared by many trainings and evaluations (a study gives each
    /// task `<study>/baselines`): each scenario's schedule year runs there once, one run at a
    /// time under a lock, and each run's `baseline` folder is a link to it.
    #[arg(long, value_name = "DIR")]
    pub baselines: Option<PathBuf>,
}

/// Whether `dir` holds a run that went to the end of its period. A run stopped part-way (its
/// `train` or `compare` killed, or the machine going down) still writes its summary and
/// checkpoint with the records it has; its plant says it stopped early, and it is not reused.
pub(crate) fn finished(dir: &Path) -> bool {
    dir.join("summary.json").is_file()
        && vavswarm_run::PlantReport::read(dir).is_ok_and(|plant| !plant.stopped_early)
}

/// What one launch measured (from its summary.json and controller.json).
#[derive(Debug, Clone, Serialize)]
pub(crate) struct RunFigures {
    pub run_folder: PathBuf,
    pub hvac_mj: f64,
    pub saving_pct: Option<f64>,
    pub temperature_violation_pct: f64,
    pub temperature_violation_relaxed_pct: f64,
    pub humidity_violation_pct: f64,
    pub signal_changes: u64,
    pub discomfort_kh: f64,
    pub mean_reward: f64,
    pub missed_zone_steps: u64,
    pub steps: u64,
    pub seconds: f64,
    /// The controller's parameter count (learning controllers).
    pub parameters: Option<u64>,
}

pub(crate) use vavswarm_run::{absolute, read_json};

impl RunFigures {
    /// The figures of the run in `dir`, its saving against the baseline energy `baseline_mj`.
    pub(crate) fn read(dir: &Path, baseline_mj: Option<f64>, seconds: f64) -> Result<RunFigures> {
        let path = dir.join("summary.json");
        let summary = vavswarm_run::Summary::read(&path)?;
        let e = summary
            .episode()
            .with_context(|| format!("{} holds no episode", path.display()))?;
        let hvac_mj = e.energy.hvac_mj.unwrap_or(f64::NAN);
        let parameters = vavswarm_run::ControllerReport::read(dir)
            .ok()
            .and_then(|c| c.parameters());
        Ok(RunFigures {
            run_folder: dir.to_path_buf(),
            hvac_mj,
            saving_pct: baseline_mj.map(|b| vavswarm_agents::saving_pct(hvac_mj, b)),
            temperature_violation_pct: e.comfort.violation_pct,
            temperature_violation_relaxed_pct: e.relaxed.violation_pct,
            humidity_violation_pct: e.humidity_violation_pct,
            signal_changes: e.signal_changes,
            discomfort_kh: e.discomfort_kh,
            mean_reward: summary.reward.mean_per_step,
            missed_zone_steps: e.missed_zone_steps,
            steps: e.steps,
            seconds,
            parameters,
        })
    }
}

/// Runs `swarm` as a child `vavswarm launch` into `dir` (which must not hold a run yet);
/// returns its wall time. The child's progress bar shows on this terminal.
pub(crate) fn launch(swarm: &SwarmFile, dir: &Path, run: &RunOptions) -> Result<f64> {
    if dir.exists() {
        // A run that did not finish: start it again from scratch.
        std::fs::remove_dir_all(dir)
            .with_context(|| format!("cannot clear the unfinished run {}", dir.display()))?;
    }
    let parent = dir.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent)?;
    let input = parent.join(format!(
        "{}.toml",
        dir.file_name().unwrap_or_default().to_string_lossy()
    ));
    std::fs::write(&input, toml::to_string_pretty(swarm)?)
        .with_context(|| format!("cannot write {}", input.display()))?;
    let mut command = Command::new(std::env::current_exe()?);
    command
        .arg("launch")
        .arg("--stop-with-parent")
        .arg("--out")
        .arg(dir);
    if !run.verbose_nodes {
        command.arg("--quiet");
    }
    if run.in_process {
        command.arg("--in-process");
    }
    let started = Instant::now();
    let output = command
        .arg(&input)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .output()
        .context("cannot start vavswarm launch")?;
    let seconds = started.elapsed().as_secs_f64();
    // The launch's own KPI table, kept beside the run.
    let _ = std::fs::write(dir.join("launch.txt"), &output.stdout);
    if !output.status.success() {
        bail!(
            "the run in {} did not complete ({}); see its logs/ folder",
            dir.display(),
            output.status
        );
    }
    Ok(seconds)
}

/// The week of the monitor figure: `week` or the run period's second week (its first if the
/// period is shorter), clipped to the run period.
fn week_of(swarm: &SwarmFile, week: Option<MonthDay>) -> (u32, u32) {
    let period = &swarm.scenario.run_period;
    let (begin, days) = (period.begin.day_of_year(), period.days());
    let first = match week {
        Some(d) => d.day_of_year(),
        None if days >= 14 => begin + 7,
        None => begin,
    };
    let first = first.clamp(begin, begin + days.saturating_sub(1));
    (first, 7.min(begin + days - first))
}

/// The monitor week and the floor map of a run, into `<dir>/figures`. A figure that cannot
/// be drawn is reported, not fatal: the run's numbers stand without it.
pub(crate) fn draw_run_figures(swarm: &SwarmFile, dir: &Path, week: Option<MonthDay>, title: &str) {
    let figures = dir.join("figures");
    let plan = FloorPlan::builtin(&swarm.scenario.plan)
        .or_else(|_| FloorPlan::load(&swarm.scenario.plan))
        .ok();
    let names: Vec<String> = match &plan {
        Some(p) => p.zones.iter().map(|z| z.name.clone()).collect(),
        None => (0..swarm.zones.count)
            .map(|i| format!("zone {i}"))
            .collect(),
    };
    let (first, days) = week_of(swarm, week);
    let drawn = week::from_steps_csv(dir.join("steps.csv"), first, days, &names)
        .map_err(anyhow::Error::from)
        .and_then(|mut series| {
            series.start_label = format!("{title}, from day {first}");
            week::draw(&figures, "week", &series)?;
            Ok(series)
        });
    match drawn {
        Ok(series) => {
            if let Some(plan) = &plan {
                let means = vavswarm_report::mean_temperatures(&series, true);
                if let Err(e) = floor::draw(
                    &figures,
                    "floor",
                    plan,
                    &means,
                    &format!(
                        "{title}: mean zone temperature in working hours, days {first}-{}",
                        first + days - 1
                    ),
                ) {
                    eprintln!("vavswarm: no floor figure for {}: {e}", dir.display());
                }
            }
        }
        Err(e) => eprintln!("vavswarm: no week figure for {}: {e:#}", dir.display()),
    }
}

/// The schedule's run of `swarm`'s scenario in `dir`, reused when it is already there; with
/// `--baselines`, `dir` is a link to the shared run of the same scenario.
pub(crate) fn baseline(swarm: &SwarmFile, dir: &Path, run: &RunOptions) -> Result<f64> {
    if !finished(dir) {
        let mut base = swarm.clone();
        base.name = format!("{}-baseline", swarm.name);
        base.run_id = None;
        // The building's own schedule, as the zones know it.
        base.controller = ControllerSection::of(ControllerSpec::Schedule(swarm.zones.schedule));
        match &run.baselines {
            Some(shared) => shared_baseline(base, dir, shared, run)?,
            None => {
                eprintln!("vavswarm: baseline: the building schedule on the same scenario");
                launch(&base, dir, run)?;
            }
        }
    }
    RunFigures::read(dir, None, 0.0)
        .map(|f| f.hvac_mj)
        .with_context(|| format!("the baseline run in {} has no energy figure", dir.display()))
}

/// Runs the schedule `base` in the shared folder `shared` unless a run of the same swarm file
/// (its name aside) finished there, then links `dir` to it. Runs of one scenario take turns
/// on a lock file beside it, so tasks started together run it once.
fn shared_baseline(mut base: SwarmFile, dir: &Path, shared: &Path, run: &RunOptions) -> Result<()> {
    use std::hash::Hasher;
    base.name = "baseline".to_owned();
    let mut hash = fnv::FnvHasher::default();
    hash.write(toml::to_string(&base)?.as_bytes());
    hash.write_u8(u8::from(run.in_process));
    let key = format!(
        "{}-{:016x}",
        location_folder(&base.scenario.location),
        hash.finish()
    );
    // Absolute: the link must resolve from the run's own folder.
    let shared = &absolute(shared)?;
    let ran_in = shared.join(&key);
    std::fs::create_dir_all(shared)
        .with_context(|| format!("cannot create {}", shared.display()))?;
    let lock_path = shared.join(format!("{key}.lock"));
    let lock = std::fs::File::create(&lock_path)
        .with_context(|| format!("cannot create {}", lock_path.display()))?;
    // Blocks while another task runs this schedule; the lock goes with the process.
    lock.lock()
        .with_context(|| format!("cannot lock {}", lock_path.display()))?;
    if finished(&ran_in) {
        eprintln!(
            "vavswarm: baseline: the schedule's run of the same scenario in {}",
            ran_in.display()
        );
    } else {
        eprintln!(
            "vavswarm: baseline: the building schedule on the same scenario, shared in {}",
            ran_in.display()
        );
        launch(&base, &ran_in, run)?;
    }
    drop(lock);
    // An unfinished run of this task's own, or a link to another, makes way for the link.
    if let Ok(meta) = std::fs::symlink_metadata(dir) {
        if meta.is_dir() {
            std::fs::remove_dir_all(dir)
        } else {
            std::fs::remove_file(dir)
        }
        .with_context(|| format!("cannot replace {}", dir.display()))?;
    }
    if let Some(parent) = dir.parent() {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create {}", parent.display()))?;
    }
    std::os::unix::fs::symlink(&ran_in, dir)
        .with_context(|| format!("cannot link {} to {}", dir.display(), ran_in.display()))
}

/// Trains `template`'s controller for `epochs` epochs into `out/epoch-<n>` (resuming after the
/// epochs already done), each against the baseline energy `baseline_mj`; writes the history
/// and its figure. With [`KeepReplay::Last`], each finished epoch removes the replay buffer
/// from the epoch before it. Returns each epoch's figures and the last checkpoint.
pub(crate) fn train_epochs(
    template: &SwarmFile,
    out: &Path,
    epochs: u32,
    baseline_mj: f64,
    keep: KeepReplay,
    run: &RunOptions,
) -> Result<(Vec<RunFigures>, PathBuf)> {
    let mut history: Vec<RunFigures> = Vec::new();
    let mut previous: Option<PathBuf> = template.controller.checkpoint.clone();
    let kind = template.controller.spec.kind();
    let Some(meta_file) = template.controller.spec.checkpoint_file() else {
        bail!("controller.kind {kind:?} does not learn");
    };
    let replay_file = template.controller.spec.replay_file();
    if let (Some(given), Some(replay)) = (&previous, replay_file)
        && given.join(meta_file).is_file()
        && !given.join(replay).exists()
    {
        eprintln!(
            "vavswarm: {} has no replay buffer (`--keep-replay last` keeps it only in the newest epoch); \
             training starts from its networks with an empty buffer",
            given.display()
        );
    }
    for epoch in 1..=epochs {
        let dir = out.join(format!("epoch-{epoch}"));
        let done = finished(&dir) && dir.join("checkpoint").join(meta_file).exists();
        let seconds = if done {
            eprintln!(
                "vavswarm: {} is already done; resuming after it",
                dir.display()
            );
            read_json(&dir.join("epoch.json"))
                .ok()
                .and_then(|v| v["seconds"].as_f64())
                .unwrap_or(f64::NAN)
        } else {
            let mut swarm = template.clone();
            swarm.name = format!("{}-e{epoch}", template.name);
            swarm.controller.spec.set_training(true);
            swarm.controller.checkpoint = previous.clone();
            swarm.controller.save_to = None;
            eprintln!("vavswarm: {kind} epoch {epoch}/{epochs}");
            launch(&swarm, &dir, run)?
        };
        let figures = RunFigures::read(&dir, Some(baseline_mj), seconds)?;
        write_json(&dir.join("epoch.json"), &figures)?;
        println!(
            "{kind} epoch {epoch}: saving {:.2} %, outside 71-74 F {:.2} %, outside 68-77 F {:.2} %, humidity {:.2} %, reward {:.3}/step, {:.0} s",
            figures.saving_pct.unwrap_or(f64::NAN),
            figures.temperature_violation_pct,
            figures.temperature_violation_relaxed_pct,
            figures.humidity_violation_pct,
            figures.mean_reward,
            seconds
        );
        draw_run_figures(template, &dir, run.week, &format!("epoch {epoch}"));
        history.push(figures);
        let checkpoint = dir.join("checkpoint");
        if let (KeepReplay::Last, Some(replay), Some(older)) = (keep, replay_file, &previous)
            && older.starts_with(out)
            && checkpoint.join(meta_file).is_file()
        {
            // This epoch's checkpoint is whole (its meta file is written last), so the one
            // before it is no longer needed to resume. A checkpoint given from outside the
            // training folder is never touched.
            let file = older.join(replay);
            if file.exists() {
                std::fs::remove_file(&file)
                    .with_context(|| format!("cannot remove {}", file.display()))?;
            }
        }
        previous = Some(checkpoint);
        write_history(out, &history)?;
        let max_epochs = template
            .controller
            .spec
            .learning()
            .and_then(|l| l.max_epochs);
        if max_epochs.is_some_and(|most| epoch >= most) {
            // It has learned all it can (the MPC's identification is its only epoch).
            break;
        }
    }
    let last = previous.context("no epoch ran")?;
    Ok((history, last))
}

/// The frozen controller of `checkpoint` run once into `dir` (reused if already there).
pub(crate) fn evaluate_frozen(
    template: &SwarmFile,
    checkpoint: &Path,
    dir: &Path,
    baseline_mj: f64,
    run: &RunOptions,
) -> Result<RunFigures> {
    let seconds = if finished(dir) {
        read_json(&dir.join("epoch.json"))
            .ok()
            .and_then(|v| v["seconds"].as_f64())
            .unwrap_or(f64::NAN)
    } else {
        let mut swarm = template.clone();
        swarm.name = format!("{}-eval", template.name);
        swarm.controller.spec.set_training(false);
        swarm.controller.checkpoint = Some(checkpoint.to_path_buf());
        swarm.controller.save_to = None;
        eprintln!(
            "vavswarm: frozen {} in {}",
            template.controller.spec.kind(),
            template.scenario.location
        );
        launch(&swarm, dir, run)?
    };
    let figures = RunFigures::read(dir, Some(baseline_mj), seconds)?;
    write_json(&dir.join("epoch.json"), &figures)?;
    draw_run_figures(
        template,
        dir,
        run.week,
        &format!(
            "frozen {}, {}",
            template.controller.spec.kind(),
            template.scenario.location
        ),
    );
    Ok(figures)
}

/// The swarm file of a training: its controller must learn (dqn, maddpg or mpc); a file whose
/// controller is the building's schedule (or that has none) trains the DQN.
fn learning_swarm(file: &Path) -> Result<SwarmFile> {
    let mut swarm = SwarmFile::load(file)?;
    if swarm.controller.spec == ControllerSpec::default() {
        swarm.controller.spec = ControllerSpec::Dqn(Default::default());
    }
    if !swarm.controller.spec.learns() {
        bail!(
            "{}: controller.kind is {:?}, which does not learn; use dqn, maddpg or mpc",
            file.display(),
            swarm.controller.spec.kind()
        );
    }
    swarm.run_id = None;
    Ok(swarm)
}

/// The folder name of a location's runs: its short name, or an EPW path made one name.
pub(crate) fn location_folder(location: &str) -> String {
    location.replace(['/', '\\', '.'], "_")
}

pub fn train(args: TrainArgs) -> Result<()> {
    if args.epochs == 0 {
        bail!("--epochs must be at least 1");
    }
    let template = learning_swarm(&args.swarm)?;
    let out = absolute(
        &args
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from("runs").join(format!("{}-train", template.name))),
    )?;
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let baseline_mj = baseline(&template, &out.join("baseline"), &args.run)?;
    eprintln!(
        "vavswarm: training {} epochs into {} (baseline {:.0} MJ)",
        args.epochs,
        out.display(),
        baseline_mj
    );

    let (_, last) = train_epochs(
        &template,
        &out,
        args.epochs,
        baseline_mj,
        args.keep_replay,
        &args.run,
    )?;
    println!(
        "trained: {} (checkpoint of the last epoch: {})",
        out.display(),
        last.display()
    );
    Ok(())
}

/// `epochs.csv`, `epochs.json` and the epochs figure of a training folder.
fn write_history(out: &Path, history: &[RunFigures]) -> Result<()> {
    write_json(&out.join("epochs.json"), &history)?;
    let mut csv = String::from(
        "epoch,hvac_mj,saving_pct,violation_pct,violation_relaxed_pct,humidity_violation_pct,signal_changes,mean_reward,seconds\n",
    );
    for (i, f) in history.iter().enumerate() {
        csv.push_str(&format!(
            "{},{:.1},{:.3},{:.3},{:.3},{:.3},{},{:.4},{:.1}\n",
            i + 1,
            f.hvac_mj,
            f.saving_pct.unwrap_or(f64::NAN),
            f.temperature_violation_pct,
            f.temperature_violation_relaxed_pct,
            f.humidity_violation_pct,
            f.signal_changes,
            f.mean_reward,
            f.seconds
        ));
    }
    write_whole(&out.join("epochs.csv"), csv.as_bytes())?;
    let points: Vec<epochs::EpochPoint> = history
        .iter()
        .enumerate()
        .map(|(i, f)| epochs::EpochPoint {
            epoch: i as u32 + 1,
            energy_saving_pct: f.saving_pct.unwrap_or(f64::NAN),
            temperature_violation_pct: f.temperature_violation_pct,
            temperature_violation_relaxed_pct: f.temperature_violation_relaxed_pct,
            humidity_violation_pct: f.humidity_violation_pct,
            mean_reward: Some(f.mean_reward),
            evaluation: false,
        })
        .collect();
    if let Err(e) = epochs::draw(out.join("figures"), "epochs", &points) {
        eprintln!("vavswarm: no epochs figure: {e}");
    }
    Ok(())
}

/// One row of the evaluation table.
#[derive(Debug, Serialize)]
struct EvaluationRow {
    location: String,
    baseline: RunFigures,
    frozen: RunFigures,
}

/// The baseline run a training folder already holds for `swarm`'s scenario: the checkpoint
/// `<train>/epoch-<n>/checkpoint` comes with `<train>/baseline/`, which is reused when it ran
/// the same scenario (a year of the schedule need not run twice).
fn trained_baseline(checkpoint: &Path, swarm: &SwarmFile) -> Option<PathBuf> {
    let dir = checkpoint.parent()?.parent()?.join("baseline");
    let ran = SwarmFile::load(&dir.join("swarm.toml")).ok()?;
    (ran.scenario == swarm.scenario && finished(&dir)).then_some(dir)
}

pub fn evaluate(args: EvaluateArgs) -> Result<()> {
    let template = learning_swarm(&args.swarm)?;
    let checkpoint_dir = absolute(&args.checkpoint)?;
    let kind = template.controller.spec.kind();
    let meta_file = template
        .controller
        .spec
        .checkpoint_file()
        .unwrap_or_default();
    if !checkpoint_dir.join(meta_file).is_file() {
        bail!(
            "{} holds no {kind} checkpoint (no {meta_file})",
            checkpoint_dir.display()
        );
    }
    let out = absolute(&args.out.clone().unwrap_or_else(|| {
        checkpoint_dir
            .parent()
            .and_then(Path::parent)
            .unwrap_or(Path::new("runs"))
            .join("evaluation")
    }))?;
    let mut locations = args.locations.clone();
    if !locations.contains(&template.scenario.location) {
        locations.insert(0, template.scenario.location.clone());
    }
    eprintln!(
        "vavswarm: evaluating the frozen {kind} of {} on {} into {}",
        checkpoint_dir.display(),
        locations.join(", "),
        out.display()
    );
    let mut rows = Vec::new();
    for location in &locations {
        let mut swarm = template.clone();
        swarm.scenario.location = location.clone();
        swarm.scenario.validate()?;
        let here = out.join(location_folder(location));
        let base_dir =
            trained_baseline(&checkpoint_dir, &swarm).unwrap_or_else(|| here.join("baseline"));
        let baseline_mj = baseline(&swarm, &base_dir, &args.run)?;
        let base = RunFigures::read(&base_dir, Some(baseline_mj), f64::NAN)?;
        let frozen = evaluate_frozen(
            &swarm,
            &checkpoint_dir,
            &here.join("dqn"),
            baseline_mj,
            &args.run,
        )?;
        rows.push(EvaluationRow {
            location: location.clone(),
            baseline: base,
            frozen,
        });
    }
    let table = evaluation_table(&rows, &template.scenario.location, kind);
    std::fs::create_dir_all(&out)?;
    write_whole(&out.join("evaluation.md"), table.as_bytes())?;
    write_json(&out.join("evaluation.json"), &rows)?;
    print!("{table}");
    Ok(())
}

fn evaluation_table(rows: &[EvaluationRow], trained_on: &str, kind: &str) -> String {
    let frozen_name = format!("{kind}, frozen");
    let mut t = String::from(
        "| location | controller | HVAC MJ | saving % | outside 71-74 F % | outside 68-77 F % | humidity % | policy flips | K.h per zone |\n|---|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for row in rows {
        let place = if row.location == trained_on {
            format!("{} (trained)", row.location)
        } else {
            format!("{} (unseen)", row.location)
        };
        for (name, f) in [
            ("schedule", &row.baseline),
            (frozen_name.as_str(), &row.frozen),
        ] {
            t.push_str(&format!(
                "| {place} | {name} | {:.0} | {} | {:.2} | {:.2} | {:.2} | {} | {:.1} |\n",
                f.hvac_mj,
                if name == "schedule" {
                    "-".to_string()
                } else {
                    format!("{:.2}", f.saving_pct.unwrap_or(f64::NAN))
                },
                f.temperature_violation_pct,
                f.temperature_violation_relaxed_pct,
                f.humidity_violation_pct,
                f.signal_changes,
                f.discomfort_kh
            ));
        }
    }
    t
}
