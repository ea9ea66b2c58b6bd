//! One point x seed: its folder, its state, and running it as the two commands a user runs,
//! `vavswarm train` then `vavswarm evaluate`, as child processes. A local job and a Slurm
//! array task both come here.
//!
//! A task folder holds `swarm.toml` (the point's swarm file with its seed), `train/` (the
//! training folder, which `train` resumes after its last finished epoch), `evaluation/`,
//! the children's output in `train.log` and `evaluate.log`, and `point.json`, written last:
//! a task with it (for the same epochs and locations) is done. Its schedule runs are links
//! into the study's `baselines/`, where each scenario's schedule year runs once.

use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

use super::file::{Study, Task};
use vavswarm_run::{write_json, write_whole};
use vavswarm_swarm::SwarmFile;

/// How each point runs.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunMode {
    /// Through the swarm's processes and bus instead of in one process.
    pub swarm: bool,
}

/// Where a task stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum State {
    /// Nothing ran yet.
    New,
    /// Training or evaluation began (and resumes where it stopped).
    Started,
    /// Evaluated for the study's epochs and locations.
    Done,
}

/// What `point.json` records of a finished task.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Finished {
    pub point: String,
    pub seed: u64,
    pub epochs: u32,
    pub locations: Vec<String>,
    /// The evaluated checkpoint, relative to the task folder.
    pub checkpoint: PathBuf,
    /// Wall time of this task's last `train` and `evaluate`, s (0 for parts done before).
    pub train_seconds: f64,
    pub evaluate_seconds: f64,
}

/// What the evaluation was started with (`evaluating.json`): an evaluation folder of
/// another checkpoint or other locations is cleared before evaluating again.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
struct Evaluating {
    checkpoint: PathBuf,
    locations: Vec<String>,
}

/// How a task ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// It was done already.
    Skipped,
    Ran(Finished),
}

pub(super) const SWARM_FILE: &str = "swarm.toml";
pub(super) const FINISHED_FILE: &str = "point.json";
/// The study folder's shared schedule runs (`train --baselines`).
pub(super) const BASELINES: &str = "baselines";

impl Task {
    /// Where the task stands in `dir`.
    pub(super) fn state(&self, study: &Study, dir: &Path) -> State {
        if finished(study, self, dir).is_some() {
            State::Done
        } else if dir.join("train").exists() {
            State::Started
        } else {
            State::New
        }
    }

    /// Units of the study's progress this task has done: one per finished epoch and one
    /// for the evaluation.
    pub(super) fn units_done(&self, study: &Study, dir: &Path) -> u64 {
        if finished(study, self, dir).is_some() {
            return units(study);
        }
        (1..=study.epochs)
            .filter(|&k| epoch_done(&dir.join("train"), k))
            .count() as u64
    }
}

/// Each task's state in `out`, and the indices of those not done: what a run of the study
/// runs.
pub(super) fn pending(study: &Study, out: &Path) -> (Vec<State>, Vec<usize>) {
    let states: Vec<State> = study
        .tasks
        .iter()
        .map(|t| t.state(study, &study.task_dir(out, t)))
        .collect();
    let todo = study
        .tasks
        .iter()
        .filter(|t| states[t.index] != State::Done)
        .map(|t| t.index)
        .collect();
    (states, todo)
}

/// Units of one task: its epochs and its evaluation.
pub(super) fn units(study: &Study) -> u64 {
    u64::from(study.epochs) + 1
}

/// The task's record if it finished for the study's epochs and locations.
pub(super) fn finished(study: &Study, task: &Task, dir: &Path) -> Option<Finished> {
    let point = &study.points[task.point];
    let text = std::fs::read_to_string(dir.join(FINISHED_FILE)).ok()?;
    let f: Finished = serde_json::from_str(&text).ok()?;
    (f.epochs == study.epochs
        && f.locations == study.locations_of(point)
        && dir.join("evaluation").join("evaluation.json").is_file())
    .then_some(f)
}

/// An epoch of a training folder is done when it ran to the end and has its checkpoint (as
/// `train` itself decides).
fn epoch_done(train: &Path, epoch: u32) -> bool {
    let dir = train.join(format!("epoch-{epoch}"));
    crate::train::finished(&dir) && dir.join("checkpoint").is_dir()
}

/// Writes the task's swarm file into its folder (checked by loading it as a swarm file) and
/// returns its path. A folder that ran another swarm file is an error: its records would
/// mix two setups.
pub fn prepare(study: &Study, task: &Task, out: &Path) -> Result<PathBuf> {
    let dir = study.task_dir(out, task);
    let file = dir.join(SWARM_FILE);
    match std::fs::read_to_string(&file) {
        Ok(text) if text == task.swarm_text => {}
        Ok(_) if task.state(study, &dir) != State::New => bail!(
            "{} ran another swarm file than the study now gives (its study file or base changed): remove {} to run the point again, or give another --out",
            file.display(),
            dir.display()
        ),
        _ => {
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            write_whole(&file, task.swarm_text.as_bytes())?;
        }
    }
    SwarmFile::load(&file)?;
    Ok(file)
}

/// Runs the task into its folder: trains (resuming), evaluates the last checkpoint, records
/// `point.json`. A task already done is skipped.
pub(super) fn run(study: &Study, task: &Task, out: &Path, mode: RunMode) -> Result<Outcome> {
    let file = prepare(study, task, out)?;
    let dir = study.task_dir(out, task);
    if task.state(study, &dir) == State::Done {
        return Ok(Outcome::Skipped);
    }
    let point = &study.points[task.point].id;
    let what = format!("point {point}, seed {}", task.seed);
    let in_process = (!mode.swarm).then_some("--in-process");
    // Every task of the study shares each scenario's schedule year: one run, not one a task.
    let baselines = out.join(BASELINES);

    let train_dir = dir.join("train");
    let train_seconds = child(
        &what,
        &dir.join("train.log"),
        [
            "train".as_ref(),
            file.as_os_str(),
            "--epochs".as_ref(),
            study.epochs.to_string().as_ref(),
            "--out".as_ref(),
            train_dir.as_os_str(),
            "--baselines".as_ref(),
            baselines.as_os_str(),
            // Resuming needs only the newest epoch's replay buffer: 15 MB an epoch saved.
            "--keep-replay".as_ref(),
            "last".as_ref(),
        ]
        .into_iter()
        .chain(in_process.map(std::ffi::OsStr::new)),
    )?;
    let Some(epoch) = (1..=study.epochs)
        .rev()
        .find(|&k| epoch_done(&train_dir, k))
    else {
        bail!(
            "{what}: training ended with no finished epoch in {}; see {}",
            train_dir.display(),
            dir.join("train.log").display()
        );
    };
    let checkpoint = PathBuf::from("train")
        .join(format!("epoch-{epoch}"))
        .join("checkpoint");

    let evaluation = dir.join("evaluation");
    let marker = dir.join("evaluating.json");
    let locations = study.locations_of(&study.points[task.point]);
    let evaluating = Evaluating {
        checkpoint: checkpoint.clone(),
        locations: locations.clone(),
    };
    let same = std::fs::read_to_string(&marker)
        .ok()
        .and_then(|t| serde_json::from_str::<Evaluating>(&t).ok())
        .is_some_and(|e| e == evaluating);
    if !same && evaluation.exists() {
        // Frozen runs of another checkpoint would be reused by `evaluate`.
        std::fs::remove_dir_all(&evaluation)
            .with_context(|| format!("cannot clear the stale {}", evaluation.display()))?;
    }
    write_json(&marker, &evaluating)?;
    let listed = locations.join(",");
    let checkpoint_abs = dir.join(&checkpoint);
    let evaluate_seconds = child(
        &what,
        &dir.join("evaluate.log"),
        [
            "evaluate".as_ref(),
            file.as_os_str(),
            "--checkpoint".as_ref(),
            checkpoint_abs.as_os_str(),
            "--locations".as_ref(),
            listed.as_ref(),
            "--out".as_ref(),
            evaluation.as_os_str(),
            "--baselines".as_ref(),
            baselines.as_os_str(),
        ]
        .into_iter()
        .chain(in_process.map(std::ffi::OsStr::new)),
    )?;
    let done = Finished {
        point: point.clone(),
        seed: task.seed,
        epochs: study.epochs,
        locations,
        checkpoint,
        train_seconds,
        evaluate_seconds,
    };
    write_json(&dir.join(FINISHED_FILE), &done)?;
    Ok(Outcome::Ran(done))
}

/// Runs this `vavswarm` with `args`, its output appended to `log` (so its progress bars,
/// which draw only on a terminal, stay hidden); returns its wall time.
fn child<'a>(
    what: &str,
    log: &Path,
    args: impl IntoIterator<Item = &'a std::ffi::OsStr>,
) -> Result<f64> {
    let args: Vec<&std::ffi::OsStr> = args.into_iter().collect();
    let exe = std::env::current_exe().context("cannot find the vavswarm executable")?;
    let mut file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .with_context(|| format!("cannot open {}", log.display()))?;
    let shown: Vec<String> = args
        .iter()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    writeln!(file, "== vavswarm {}", shown.join(" "))?;
    let started = Instant::now();
    let status = Command::new(&exe)
        .args(&args)
        .stdin(Stdio::null())
        .stdout(file.try_clone()?)
        .stderr(file)
        .status()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    let seconds = started.elapsed().as_secs_f64();
    if !status.success() {
        bail!(
            "{what}: `vavswarm {}` failed ({status}); its output is in {}:\n{}",
            shown.first().map_or("", String::as_str),
            log.display(),
            tail(log, 8)
        );
    }
    Ok(seconds)
}

/// The last `n` lines of a file, for an error message.
fn tail(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..]
        .iter()
        .map(|l| format!("  | {l}"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two points x two seeds of `epochs` epochs, evaluated in Greenville and Phoenix.
    fn study(dir: &Path, epochs: u32) -> Study {
        std::fs::write(
            dir.join("base.toml"),
            "name = \"b\"\n[controller]\nkind = \"dqn\"\n",
        )
        .unwrap();
        let file = dir.join("s.toml");
        std::fs::write(
            &file,
            format!(
                "base = \"base.toml\"\nseeds = 2\nepochs = {epochs}\nlocations = [\"phoenix\"]\n[grid]\n\"controller.reward.eta_e\" = [1, 5]\n"
            ),
        )
        .unwrap();
        Study::load(&file).unwrap()
    }

    /// What `run` leaves in a finished task's folder.
    fn finish(study: &Study, out: &Path, task: &Task) {
        let dir = study.task_dir(out, task);
        std::fs::create_dir_all(dir.join("evaluation")).unwrap();
        std::fs::write(dir.join("evaluation").join("evaluation.json"), "[]").unwrap();
        let done = Finished {
            point: study.points[task.point].id.clone(),
            seed: task.seed,
            epochs: study.epochs,
            locations: study.locations_of(&study.points[task.point]),
            checkpoint: "train/epoch-2/checkpoint".into(),
            train_seconds: 1.0,
            evaluate_seconds: 1.0,
        };
        write_json(&dir.join(FINISHED_FILE), &done).unwrap();
    }

    /// The plant's report of a run that went to the end, or stopped early.
    fn plant_json(dir: &Path, stopped_early: bool) {
        vavswarm_run::PlantReport {
            steps: 576,
            records: 576,
            zones: Vec::new(),
            hvac_energy_j: 1.0,
            records_energy_j: 1.0,
            missed_zone_steps: 0,
            fallback_zone_steps: 0,
            stopped_early,
            resumed_at_step: None,
            planned_steps: 576,
            stop_request: None,
            refused_actuations: 0,
            foreign_stops: 0,
            lost_records: Vec::new(),
            recorder_holds: 576,
            barrier_wait_p50_us: 0.0,
            barrier_wait_p99_us: 0.0,
            seconds: 1.0,
        }
        .write(dir)
        .unwrap();
    }

    /// An epoch as `train` leaves it.
    fn epoch(study: &Study, out: &Path, task: &Task, k: u32) {
        let dir = study
            .task_dir(out, task)
            .join("train")
            .join(format!("epoch-{k}"));
        std::fs::create_dir_all(dir.join("checkpoint")).unwrap();
        std::fs::write(dir.join("summary.json"), "{}").unwrap();
        plant_json(&dir, false);
    }

    #[test]
    fn a_finished_task_is_skipped_and_the_rest_run() {
        let tmp = tempfile::tempdir().unwrap();
        let s = study(tmp.path(), 2);
        assert_eq!(s.locations_of(&s.points[1]), ["greenville", "phoenix"]);
        let out = tmp.path().join("out");
        for t in &s.tasks {
            prepare(&s, t, &out).unwrap();
        }
        let (states, todo) = pending(&s, &out);
        assert_eq!(states, [State::New; 4]);
        assert_eq!(todo, [0, 1, 2, 3]);

        finish(&s, &out, &s.tasks[0]);
        epoch(&s, &out, &s.tasks[2], 1);
        let (states, todo) = pending(&s, &out);
        assert_eq!(
            states,
            [State::Done, State::New, State::Started, State::New]
        );
        assert_eq!(todo, [1, 2, 3]);
        // Done is skipped without starting anything.
        assert_eq!(
            run(&s, &s.tasks[0], &out, RunMode::default()).unwrap(),
            Outcome::Skipped
        );
        // Progress counts finished epochs, and the evaluation.
        assert_eq!(s.tasks[0].units_done(&s, &s.task_dir(&out, &s.tasks[0])), 3);
        assert_eq!(s.tasks[2].units_done(&s, &s.task_dir(&out, &s.tasks[2])), 1);
        assert_eq!(s.tasks[3].units_done(&s, &s.task_dir(&out, &s.tasks[3])), 0);
        // An epoch without its checkpoint is not finished.
        let half = s.task_dir(&out, &s.tasks[2]).join("train").join("epoch-2");
        std::fs::create_dir_all(&half).unwrap();
        std::fs::write(half.join("summary.json"), "{}").unwrap();
        plant_json(&half, false);
        assert_eq!(s.tasks[2].units_done(&s, &s.task_dir(&out, &s.tasks[2])), 1);
        // Nor is one stopped part-way, with its summary and checkpoint.
        std::fs::create_dir_all(half.join("checkpoint")).unwrap();
        plant_json(&half, true);
        assert_eq!(s.tasks[2].units_done(&s, &s.task_dir(&out, &s.tasks[2])), 1);
        // Nor one whose plant report is cut short (a crash while it was written).
        std::fs::write(half.join("plant.json"), r#"{"stopped_early": false}"#).unwrap();
        assert_eq!(s.tasks[2].units_done(&s, &s.task_dir(&out, &s.tasks[2])), 1);
        plant_json(&half, false);
        assert_eq!(s.tasks[2].units_done(&s, &s.task_dir(&out, &s.tasks[2])), 2);
        std::fs::remove_dir_all(&half).unwrap();

        // More epochs than the record's: the finished task runs again (and resumes).
        let more = study(tmp.path(), 3);
        let (states, todo) = pending(&more, &out);
        assert_eq!(states[0], State::New);
        assert_eq!(todo, [0, 1, 2, 3]);
    }

    #[test]
    fn a_folder_that_ran_another_swarm_file_is_an_error() {
        let tmp = tempfile::tempdir().unwrap();
        let s = study(tmp.path(), 1);
        let out = tmp.path().join("out");
        let file = prepare(&s, &s.tasks[1], &out).unwrap();
        assert_eq!(
            std::fs::read_to_string(&file).unwrap(),
            s.tasks[1].swarm_text
        );
        // Not started: the study's file replaces it.
        std::fs::write(&file, "name = \"old\"\n").unwrap();
        prepare(&s, &s.tasks[1], &out).unwrap();
        assert_eq!(
            std::fs::read_to_string(&file).unwrap(),
            s.tasks[1].swarm_text
        );
        // Started: an error naming the folder.
        epoch(&s, &out, &s.tasks[1], 1);
        std::fs::write(&file, "name = \"old\"\n").unwrap();
        let err = format!("{:#}", prepare(&s, &s.tasks[1], &out).unwrap_err());
        assert!(err.contains("ran another swarm file"), "{err}");
        assert!(err.contains("eta_e=1/seed-2"), "{err}");
    }
}
