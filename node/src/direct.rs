//! `vavswarm launch --in-process`: the same run with no bus. The plant, the six zone agents,
//! the controller and the recorder are the swarm's own code (the messages are the same
//! protobuf structs), called one after another in this process instead of crossing zenoh.
//! The run folder is the swarm's (steps.csv, summary.json, controller.json, plant.json,
//! the checkpoint), so train, evaluate and compare read either.
//!
//! What it leaves out is what the bus is for: separate processes, restarts, timeouts and
//! real gateways. What it keeps is the speed of the plant: the controller runs on a thread of
//! its own, so a learning controller's gradient step overlaps EnergyPlus's simulation of the
//! step, as it does in the swarm.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Instant;

use anyhow::{Result, anyhow};
use indicatif::ProgressBar;
use vavswarm_agents::{Controller, StepInputs, ZoneAgent, ZoneDecision, commands};
use vavswarm_plant::energyplus::handoff::Handoff;
use vavswarm_plant::energyplus::{self, Decision, Engine, Observation, ZoneInfo, ZoneSetpoints};
use vavswarm_proto::v1::{SiteObservation, StepRecord, ZoneState};

use crate::core::plant::{EPISODE, PlantLedger, step_messages};
use crate::core::recorder::RecordSink;
use vavswarm_run::PlantReport;
use vavswarm_swarm::SwarmFile;

/// A step for the controller thread to decide.
struct Ask {
    site: SiteObservation,
    states: Vec<ZoneState>,
}

/// What the controller thread hands back: the controller, its decide and learning times, µs.
pub(crate) type Finished = (Box<dyn Controller>, Vec<f64>, Vec<f64>);

/// The controller on its own thread: it answers an [`Ask`] at once, then runs its
/// `after_decision` (learning) while the plant simulates; the next ask waits for it. Both
/// directions are spinning hand-offs: waking a sleeping thread on each one costs more than
/// the steps own work (docs/benchmarks.md).
struct ControllerThread {
    /// The controller's name, which its commands carry.
    name: String,
    /// Closed when dropped: the thread then ends, also when the run stops on an error.
    asks: CloseOnDrop<Ask>,
    answers: Arc<Handoff<Vec<ZoneDecision>>>,
    handle: JoinHandle<Finished>,
}

/// Closes a hand-off when dropped, so the other side stops waiting even if this one panics.
struct CloseOnDrop<T>(Arc<Handoff<T>>);

impl<T> Drop for CloseOnDrop<T> {
    fn drop(&mut self) {
        self.0.close();
    }
}

impl ControllerThread {
    fn start(mut controller: Box<dyn Controller>) -> Self {
        let name = controller.name().to_string();
        let asks = Arc::new(Handoff::<Ask>::default());
        let answers = Arc::new(Handoff::<Vec<ZoneDecision>>::default());
        let (ask_rx, answer_tx) = (asks.clone(), CloseOnDrop(answers.clone()));
        let handle = std::thread::spawn(move || {
            controller.start_episode(EPISODE);
            let (mut decide_us, mut learn_us) = (Vec::new(), Vec::new());
            while let Some(ask) = ask_rx.recv() {
                let started = Instant::now();
                let decisions = controller.decide(&StepInputs {
                    site: &ask.site,
                    zones: &ask.states,
                });
                let decided = Instant::now();
                if answer_tx.0.send(decisions).is_err() {
                    break;
                }
                controller.after_decision();
                decide_us.push((decided - started).as_secs_f64() * 1e6);
                learn_us.push(decided.elapsed().as_secs_f64() * 1e6);
            }
            (controller, decide_us, learn_us)
        });
        ControllerThread {
            name,
            asks: CloseOnDrop(asks),
            answers,
            handle,
        }
    }
}

/// The run as one EnergyPlus controller: zone agents, controller and recorder in a row.
struct DirectRun {
    run_id: String,
    agents: Vec<ZoneAgent>,
    controller: Option<ControllerThread>,
    sink: RecordSink,
    /// The set points in force and the record of the step being simulated.
    ledger: PlantLedger,
    progress: ProgressBar,
    first_day: u32,
    /// Set by Ctrl-C: stop after this step, with the records so far written.
    interrupted: Arc<AtomicBool>,
    error: Option<anyhow::Error>,
}

impl DirectRun {
    /// Hands the record the ledger completed, if any, to the recorder's sink.
    fn sink(&mut self, record: Option<StepRecord>) {
        if let Some(record) = record
            && let Err(e) = self.sink.add(&record)
        {
            self.error.get_or_insert(e);
        }
    }

    fn step(&mut self, obs: &Observation) -> Result<Vec<Option<ZoneSetpoints>>> {
        let (site, sensors) = step_messages(&self.run_id, obs);
        let mut states = Vec::with_capacity(sensors.len());
        for (agent, sensors) in self.agents.iter_mut().zip(&sensors) {
            // The plant's own readings: a zone agent that rejects one is a bug, not noise.
            let state = agent.on_sensors(sensors).ok_or_else(|| {
                anyhow!(
                    "zone {} rejected the plant's sensors at step {}: {:?}",
                    sensors.zone,
                    obs.step,
                    agent.counters()
                )
            })?;
            states.push(state);
        }
        if let Some(controller) = &self.controller {
            let head = site.header.clone().unwrap_or_default();
            controller
                .asks
                .0
                .send(Ask {
                    site: site.clone(),
                    states,
                })
                .map_err(|_| anyhow!("the controller thread ended early"))?;
            let decisions = controller
                .answers
                .recv()
                .ok_or_else(|| anyhow!("the controller thread ended early"))?;
            for command in commands(&self.run_id, &head, &decisions, &controller.name) {
                if let Some(agent) = self.agents.get_mut(command.zone as usize) {
                    agent.on_command(&command);
                }
            }
        }
        let actuations: Vec<_> = self
            .agents
            .iter_mut()
            .map(|a| Some(a.actuation()))
            .collect();
        let applied = self.ledger.apply(&site, obs, &actuations);
        if let Some(t) = site.time {
            self.progress
                .set_position(u64::from(t.day_of_year.saturating_sub(self.first_day)));
        }
        Ok(applied)
    }
}

impl energyplus::StepHandler for DirectRun {
    fn start(&mut self, zones: &[ZoneInfo]) {
        if zones.len() != self.agents.len() {
            self.error = Some(anyhow!(
                "the model has {} controllable zones but the swarm file has {}: set zones.count = {}",
                zones.len(),
                self.agents.len(),
                zones.len()
            ));
        }
        self.ledger = PlantLedger::new(zones.len());
    }

    fn decide(&mut self, obs: &Observation) -> Decision {
        let record = self.ledger.close(&obs.last_step_energy);
        self.sink(record);
        if self.error.is_some() || self.interrupted.load(Ordering::SeqCst) {
            return Decision::Stop;
        }
        match self.step(obs) {
            Ok(applied) => Decision::Act(applied),
            Err(e) => {
                self.error = Some(e);
                Decision::Stop
            }
        }
    }
}

/// What an in-process run hands back.
pub struct Outcome {
    /// Whether the run period completed (false: stopped by the interrupt flag).
    pub completed: bool,
    /// The controller after the run, with its decide and learning times per step, µs.
    pub controller: Option<Finished>,
}

/// Runs `swarm` in this process into `run_dir` (which must exist) with the controller its
/// file names; writes the swarm's run files, `controller.json` and the checkpoint included.
/// Returns whether the run period completed (false: stopped by `interrupted`).
pub fn run(
    swarm: &SwarmFile,
    run_dir: &Path,
    show_progress: bool,
    interrupted: Arc<AtomicBool>,
) -> Result<bool> {
    let node = &swarm.controller;
    let controller = node.spec.build(node.checkpoint.as_deref())?;
    let outcome = run_controller(swarm, run_dir, controller, show_progress, interrupted)?;
    if let Some((controller, mut decide_us, mut learn_us)) = outcome.controller {
        crate::core::controller::finish(
            &swarm.controller,
            run_dir,
            controller.as_ref(),
            &mut decide_us,
            &mut learn_us,
        )?;
    }
    Ok(outcome.completed)
}

/// [`run`] with a given controller (or none: the zone agents' fall-back schedule), which
/// comes back in the [`Outcome`] instead of being saved.
pub fn run_controller(
    swarm: &SwarmFile,
    run_dir: &Path,
    controller: Option<Box<dyn Controller>>,
    show_progress: bool,
    interrupted: Arc<AtomicBool>,
) -> Result<Outcome> {
    if !swarm.shadow.is_empty() {
        anyhow::bail!(
            "[[shadow]] controllers run on the bus only (a node of their own beside the swarm): run without --in-process, or leave the [[shadow]] entries out"
        );
    }
    let run_id = swarm.run_id.clone().unwrap_or_else(|| swarm.name.clone());
    let engine = Engine::find_or_provision()?;
    let prepared = swarm.scenario.prepare(&engine)?;
    let controller = controller.map(ControllerThread::start);
    let agents = (0..swarm.zones.count)
        .map(|zone| {
            let mut agent = ZoneAgent::new(swarm.zone_agent(&run_id, zone));
            agent.start_episode(EPISODE);
            agent
        })
        .collect();
    let days = swarm.scenario.run_period.days();
    let node = DirectRun {
        run_id: run_id.clone(),
        agents,
        controller,
        sink: RecordSink::new(
            &run_id,
            run_dir,
            swarm.zones.count,
            swarm.kpi_config(),
            swarm.controller.spec.reward(),
        )?,
        ledger: PlantLedger::default(),
        progress: vavswarm_run::console::day_progress(days, &run_id, show_progress),
        first_day: swarm.scenario.run_period.begin.day_of_year(),
        interrupted,
        error: None,
    };
    let started = Instant::now();
    let (summary, mut node) =
        energyplus::run(&engine, prepared.run_spec(run_dir.join("energyplus")), node)?;
    node.progress.finish_and_clear();
    let last = node.ledger.close_last(&summary);
    node.sink(last);
    if let Some(e) = node.error.take() {
        return Err(e);
    }
    let steps = node.ledger.records();
    node.sink.finish(run_dir, 0, steps, &[], 0, None)?;
    let controller = match node.controller.take() {
        Some(thread) => {
            drop(thread.asks);
            Some(
                thread
                    .handle
                    .join()
                    .map_err(|_| anyhow!("the controller thread panicked"))?,
            )
        }
        None => None,
    };
    let report = PlantReport {
        steps: summary.steps,
        records: node.ledger.records(),
        zones: summary.zones.clone(),
        hvac_energy_j: summary.energy.hvac_j,
        records_energy_j: node.ledger.recorded_energy_j(),
        missed_zone_steps: node.ledger.missed(),
        fallback_zone_steps: node.ledger.fallback(),
        stopped_early: summary.stopped_early,
        resumed_at_step: None,
        planned_steps: swarm.planned_steps(),
        stop_request: summary.stopped_early.then(|| "interrupted".to_string()),
        refused_actuations: 0,
        foreign_stops: 0,
        lost_records: Vec::new(),
        recorder_holds: node.ledger.records(),
        barrier_wait_p50_us: 0.0,
        barrier_wait_p99_us: 0.0,
        seconds: started.elapsed().as_secs_f64(),
    };
    report.write(run_dir)?;
    Ok(Outcome {
        completed: !summary.stopped_early,
        controller,
    })
}
