//! The plant node: EnergyPlus behind the bus. Each control step it publishes the site and
//! every zone's sensors, waits until every zone's actuation of that step has arrived (the
//! lock-step barrier: as long as the zone is present, or until the deadline in real-time
//! runs) — a zone that is gone has its previous set points held, and the record says so —,
//! applies them, and publishes the record of the step before.
//!
//! Nothing is lost when a node dies:
//! - every step's actuations go to the plant's journal before they are applied, so a plant
//!   restarted after a crash re-runs the episode up to where it stopped, applying them again
//!   and publishing nothing (EnergyPlus is deterministic in a process of its own), then
//!   carries on: the other nodes see a pause;
//! - the plant keeps every record until the recorder says it is written (`RecordAck`), and
//!   sends the ones a restarted recorder lacks again; at most `recorder.backlog_steps` of
//!   them, beyond which the oldest are lost and the report names them.

use std::collections::VecDeque;
use std::path::Path;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use anyhow::{Result, anyhow};
use vavswarm_plant::energyplus::{self, Decision, Engine, Observation, StepHandler, ZoneInfo};
use vavswarm_proto::Topic;
use vavswarm_proto::v1::*;

use crate::bus::{Bus, Incoming};
use crate::core::plant::{EPISODE, PlantLedger, refusal, site_message, step_messages};
use crate::journal::Journal;
use crate::{Presence, PresenceChange, Role};
use vavswarm_run::PlantReport;
use vavswarm_swarm::{PlantNodeConfig, Waits};

/// How long a present zone is waited for before its sensors are sent again.
const RESEND_AFTER: Duration = Duration::from_secs(1);

/// The records the recorder has not yet said are written, oldest first.
struct Backlog {
    records: VecDeque<StepRecord>,
    capacity: usize,
    /// The first step the recorder does not hold, as it last said.
    acked: u64,
    /// Whether the recorder has said anything to this plant yet.
    heard: bool,
    /// Steps whose records were dropped unacknowledged because the backlog was full, as
    /// ranges (the recorder may have written the first few before it went: its summary's
    /// `missing` says which it lacks).
    lost: Vec<(u64, u64)>,
    /// Send everything unacknowledged again at the next acknowledgement (this plant has just
    /// re-run the episode and does not know what the recorder holds).
    resend_at_next_ack: bool,
    /// The recorder wrote its summary after the episode's end.
    finished: bool,
}

impl Backlog {
    /// A backlog of at most `capacity` records, or none unless `durable` (records are sent
    /// once).
    fn new(capacity: usize, durable: bool) -> Self {
        Backlog {
            records: VecDeque::new(),
            capacity: if durable { capacity.max(1) } else { 0 },
            acked: 0,
            heard: false,
            lost: Vec::new(),
            resend_at_next_ack: false,
            finished: false,
        }
    }

    /// Keeps `record` until acknowledged, dropping the oldest when full (and saying so, unless
    /// it is a record re-made while re-running the journal: that one reached the recorder
    /// from the plant that made it first, or not, and the recorder's summary tells).
    fn push(&mut self, record: StepRecord, replayed: bool) {
        if step_of(&record) < self.acked || self.capacity == 0 {
            return;
        }
        if self.records.len() == self.capacity
            && let Some(old) = self.records.pop_front()
            && !replayed
        {
            let step = step_of(&old);
            match self.lost.last_mut() {
                Some((_, last)) if *last + 1 == step => *last = step,
                _ => self.lost.push((step, step)),
            }
            tracing::error!(
                step,
                "the recorder is {} steps behind: its record of step {step} is lost",
                self.capacity
            );
        }
        self.records.push_back(record);
    }

    /// The first step whose record the backlog still holds (`step`, if it holds none before).
    fn from(&self, step: u64) -> u64 {
        self.records.front().map_or(step, step_of).min(step)
    }

    /// Takes the recorder's word; returns the records to send it again.
    fn ack(&mut self, ack: &RecordAck) -> Vec<StepRecord> {
        let next = ack.header.as_ref().map_or(0, |h| h.step);
        self.acked = next;
        self.heard = true;
        while self.records.front().is_some_and(|r| step_of(r) < next) {
            self.records.pop_front();
        }
        self.finished |= ack.finished;
        if ack.resume || std::mem::take(&mut self.resend_at_next_ack) {
            self.records.iter().cloned().collect()
        } else {
            Vec::new()
        }
    }

    /// The records to send after re-running the journal: all those the recorder did not say
    /// it holds, once it has said anything (until then, at its first word).
    fn after_replay(&mut self) -> Vec<StepRecord> {
        if self.heard {
            self.resend_at_next_ack = false;
            self.records.iter().cloned().collect()
        } else {
            self.resend_at_next_ack = true;
            Vec::new()
        }
    }
}

fn step_of(record: &StepRecord) -> u64 {
    record.header.as_ref().map_or(0, |h| h.step)
}

/// The plant's side of the lock-step, whoever drives it: EnergyPlus (this node) or the site
/// node's clock (`nodes::site`).
pub(crate) struct PlantNode {
    bus: Bus,
    events: Receiver<Incoming>,
    run_id: String,
    barrier: bool,
    waits: Waits,
    /// The longest wait for a zone's actuation (its deadline, or the stall bound).
    actuation_wait: Duration,
    zones: usize,
    /// Zone agents the swarm file starts.
    expected_zones: usize,
    /// The set points in force and the record of the step being simulated.
    ledger: PlantLedger,
    presence: Presence,
    backlog: Backlog,
    journal: Journal<PlantJournalStep>,
    /// Steps the journal holds from a plant that stopped: re-run before going on.
    replay: Vec<PlantJournalStep>,
    waits_us: Vec<f64>,
    /// Why the episode is to end early, when a stop request came (its `reason`).
    stop_request: Option<String>,
    /// STOPs put on the bus by someone else (the plant's own STOP ends the episode).
    foreign_stops: u64,
    /// Whether this plant has announced the episode's end (its STOP is on the bus).
    stop_announced: bool,
    /// Actuations refused before they were journaled ([`refusal`]).
    refused_actuations: u64,
    error: Option<anyhow::Error>,
    /// Zones that sit the current step out (a gateway zone whose device is offline): no
    /// sensors are published for them and their actuation is not waited for.
    pub(crate) sitting_out: Vec<bool>,
    /// Where the outdoor conditions of the current step came from.
    pub(crate) outdoor_source: OutdoorSource,
}

impl PlantNode {
    /// The plant side of the lock-step on `bus`, with the journal a restarted plant re-runs
    /// (`replay`).
    pub(crate) fn new(
        config: &PlantNodeConfig,
        (bus, events, run_id): (Bus, Receiver<Incoming>, String),
        presence: Presence,
        journal: Journal<PlantJournalStep>,
        replay: Vec<PlantJournalStep>,
    ) -> Self {
        let mut backlog = Backlog::new(config.backlog_steps as usize, config.bus.durable);
        backlog.resend_at_next_ack = !replay.is_empty();
        PlantNode {
            bus,
            events,
            run_id,
            barrier: config.barrier,
            waits: config.timeouts.waits,
            actuation_wait: config.timeouts.actuation_wait(),
            zones: 0,
            expected_zones: config.bus.zones as usize,
            ledger: PlantLedger::default(),
            presence,
            backlog,
            journal,
            replay,
            waits_us: Vec::new(),
            stop_request: None,
            foreign_stops: 0,
            stop_announced: false,
            refused_actuations: 0,
            error: None,
            sitting_out: Vec::new(),
            outdoor_source: OutdoorSource::Simulator,
        }
    }

    /// Whether a stop was asked for (Ctrl-C), after taking what has arrived.
    pub(crate) fn stop_requested(&mut self) -> bool {
        self.drain();
        self.stop_request.is_some()
    }

    /// Closes the current step's record with `energy` (the last step of a site's episode).
    pub(crate) fn ledger_close(
        &mut self,
        energy: &vavswarm_plant::energyplus::StepEnergy,
    ) -> Option<StepRecord> {
        self.ledger.close(energy)
    }

    /// Records completed so far.
    pub(crate) fn records(&self) -> u64 {
        self.ledger.records()
    }

    /// The first error met, if any.
    pub(crate) fn take_error(&mut self) -> Result<()> {
        self.error.take().map_or(Ok(()), Err)
    }

    /// Keeps the record the ledger completed, if any, and publishes it unless re-running.
    pub(crate) fn record(&mut self, record: Option<StepRecord>, publish: bool) {
        let Some(record) = record else { return };
        self.backlog.push(record.clone(), !publish);
        if publish {
            let record = StepRecord {
                backlog_from: self.backlog.from(step_of(&record)),
                ..record
            };
            if let Err(e) = self.bus.put(&Topic::Record, &record) {
                self.error.get_or_insert(e);
            }
        }
    }

    /// Publishes `records` (again).
    fn send_again(&mut self, records: Vec<StepRecord>) {
        if let Some(first) = records.first() {
            tracing::info!(
                from = step_of(first),
                records = records.len(),
                "sending the recorder the records it lacks"
            );
        }
        for record in records {
            let record = StepRecord {
                backlog_from: self.backlog.from(step_of(&record)),
                ..record
            };
            if let Err(e) = self.bus.put(&Topic::Record, &record) {
                self.error.get_or_insert(e);
            }
        }
    }

    /// Handles an event that is not a zone's actuation.
    fn handle(&mut self, event: &Incoming) {
        match event {
            // A request to end the episode (the launcher's, on Ctrl-C): only of this run. A
            // STOP is the plant's own word, never a request: one from elsewhere is ignored.
            Incoming::Episode(e) if e.kind() == episode_control::Kind::Reset => {
                if e.header.as_ref().is_some_and(|h| h.run_id == self.run_id) {
                    if self.stop_request.is_none() {
                        tracing::warn!(reason = e.reason, "asked to end the episode");
                    }
                    self.stop_request.get_or_insert_with(|| e.reason.clone());
                } else {
                    tracing::warn!("a request to end another run's episode was ignored");
                }
            }
            // Its own STOP comes back to it once it has announced the end.
            Incoming::Episode(e)
                if e.kind() == episode_control::Kind::Stop && !self.stop_announced =>
            {
                self.foreign_stops += 1;
                if self.foreign_stops == 1 {
                    tracing::warn!(
                        reason = e.reason,
                        "a STOP that is not this plant's was put on the bus; ignored"
                    );
                }
            }
            Incoming::RecordAck(ack)
                if ack.header.as_ref().is_some_and(|h| h.run_id == self.run_id) =>
            {
                let again = self.backlog.ack(ack);
                self.send_again(again);
            }
            _ => {
                self.presence.update(event);
            }
        }
    }

    /// Handles whatever has arrived, without waiting.
    fn drain(&mut self) {
        while let Ok(event) = self.events.try_recv() {
            self.handle(&event);
        }
    }

    /// Collects the actuations of `step`: all of them (barrier) or what has come (free run).
    /// A zone is waited for while it is present (or until the deadline); one that arrives
    /// again (restarted) is sent its sensors again, and a controller that does, the site
    /// observation (the zones send it their states again themselves).
    fn gather(
        &mut self,
        step: u64,
        site: &SiteObservation,
        sensors: &[ZoneSensors],
    ) -> Vec<Option<ZoneActuation>> {
        let mut got: Vec<Option<ZoneActuation>> = vec![None; self.zones];
        let started = Instant::now();
        let deadline = started + self.actuation_wait;
        let mut resent = started;
        let names: Vec<String> = (0..self.zones as u32)
            .map(|i| Role::Zone(i).name())
            .collect();
        loop {
            let waiting = (0..self.zones).any(|i| {
                got[i].is_none()
                    && !self.sitting_out.get(i).copied().unwrap_or(false)
                    && (self.waits == Waits::Deadline || self.presence.present(&names[i]))
            });
            // A step waited on for a second (a zone alive but silent): every zone present is
            // sent its sensors again, and the controller the site observation. A message
            // put while a router was coming back (a host's router restarted, a cable back)
            // can have found no route yet: the silent zone's sensors, or the state of a zone
            // that did answer, which the controller still waits for. Both take the same
            // step again as the same step.
            if self.barrier && waiting && resent.elapsed() >= RESEND_AFTER {
                resent = Instant::now();
                for i in 0..self.zones {
                    if self.presence.present(&names[i])
                        && let Err(e) = self.bus.put(&Topic::ZoneSensors(i as u32), &sensors[i])
                    {
                        self.error.get_or_insert(e);
                    }
                }
                if self.presence.present(&Role::Controller.name())
                    && let Err(e) = self.bus.put(&Topic::Site, site)
                {
                    self.error.get_or_insert(e);
                }
            }
            let event = if self.barrier && waiting {
                let wait = deadline
                    .saturating_duration_since(Instant::now())
                    .min(RESEND_AFTER.saturating_sub(resent.elapsed()));
                match super::next_event(&self.events, wait) {
                    Ok(event) => event,
                    Err(RecvTimeoutError::Timeout) if Instant::now() < deadline => continue,
                    Err(RecvTimeoutError::Timeout) => {
                        if self.waits == Waits::Presence {
                            tracing::warn!(
                                step,
                                seconds = self.actuation_wait.as_secs_f64(),
                                "zones alive but silent: holding their set points (timeouts.stall_s)"
                            );
                        }
                        break;
                    }
                    Err(RecvTimeoutError::Disconnected) => break,
                }
            } else {
                match self.events.try_recv() {
                    Ok(event) => event,
                    Err(_) => break,
                }
            };
            match event {
                Incoming::Actuation(zone, a) => {
                    let ours = a.header.as_ref().is_some_and(|h| {
                        h.run_id == self.run_id
                            && h.episode == EPISODE
                            && (h.step == step || !self.barrier)
                    });
                    let zone = zone as usize;
                    if ours && zone < self.zones && a.zone as usize == zone {
                        if let Some(why) = refusal(&a) {
                            // Refused before it is journaled: the zone is handled as one
                            // whose actuation did not come, and its real one still can.
                            self.refused_actuations += 1;
                            if self.refused_actuations <= 10 {
                                tracing::warn!(
                                    step,
                                    zone,
                                    why,
                                    "an actuation was refused (counted in plant.json)"
                                );
                            }
                        } else if got[zone].is_none() || !self.barrier {
                            // Lock-step: the step's first valid actuation stands (a zone's
                            // own repeats are the same); free-running: the latest.
                            got[zone] = Some(a);
                        }
                    }
                }
                other => {
                    let arrived = match self.presence.update(&other) {
                        Some(PresenceChange::Arrived(node)) => Some(node),
                        Some(_) => None,
                        None => {
                            self.handle(&other);
                            None
                        }
                    };
                    // A zone that started again missed its sensors: send them again.
                    if let Some(node) = &arrived
                        && let Some(i) = names.iter().position(|n| n == node)
                        && got[i].is_none()
                        && let Err(e) = self.bus.put(&Topic::ZoneSensors(i as u32), &sensors[i])
                    {
                        self.error.get_or_insert(e);
                    }
                    // A controller that started again missed this step's site observation.
                    if arrived.is_some_and(|node| node == Role::Controller.name())
                        && got.iter().any(Option::is_none)
                        && let Err(e) = self.bus.put(&Topic::Site, site)
                    {
                        self.error.get_or_insert(e);
                    }
                }
            }
        }
        if self.barrier {
            self.waits_us.push(started.elapsed().as_secs_f64() * 1e6);
        }
        got
    }

    /// Re-runs a journaled step: the same actuations, nothing published.
    fn replay_step(&mut self, obs: &Observation, entry: &PlantJournalStep) -> Decision {
        let site = site_message(&self.run_id, obs);
        let actuations: Vec<Option<ZoneActuation>> = entry
            .zones
            .iter()
            .map(|z| if z.missed { None } else { z.actuation.clone() })
            .collect();
        if actuations.len() != self.zones || entry.step != obs.step {
            self.error = Some(anyhow!(
                "the plant's journal does not fit this run at step {} (its step {}, {} zones): was the swarm file changed?",
                obs.step,
                entry.step,
                actuations.len()
            ));
            return Decision::Stop;
        }
        Decision::Act(self.ledger.apply(&site, obs, &actuations))
    }
}

impl StepHandler for PlantNode {
    fn start(&mut self, zones: &[ZoneInfo]) {
        if zones.len() != self.expected_zones {
            // Stop at the first step rather than run a year with zones nobody controls.
            self.error = Some(anyhow!(
                "the model has {} controllable zones ({}) but the swarm file starts {} zone agents: set zones.count = {}",
                zones.len(),
                zones
                    .iter()
                    .map(|z| z.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                self.expected_zones,
                zones.len()
            ));
        }
        self.zones = zones.len();
        self.ledger = PlantLedger::new(zones.len());
    }

    fn decide(&mut self, obs: &Observation) -> Decision {
        let replaying = (obs.step as usize) < self.replay.len();
        let record = self.ledger.close(&obs.last_step_energy);
        self.record(record, !replaying);
        if self.error.is_some() {
            return Decision::Stop;
        }
        self.drain();
        if replaying {
            let entry = self.replay[obs.step as usize].clone();
            return self.replay_step(obs, &entry);
        }
        if obs.step as usize == self.replay.len() && !self.replay.is_empty() {
            tracing::info!(step = obs.step, "re-ran the journal; carrying on");
            let again = self.backlog.after_replay();
            self.send_again(again);
        }
        if self.stop_request.is_some() {
            return Decision::Stop;
        }
        let (mut site, sensors) = step_messages(&self.run_id, obs);
        site.outdoor_source = self.outdoor_source as i32;
        let mut sent = self.bus.put(&Topic::Site, &site);
        for (i, zone) in sensors.iter().enumerate() {
            if !self.sitting_out.get(i).copied().unwrap_or(false) {
                sent = sent.and(self.bus.put(&Topic::ZoneSensors(i as u32), zone));
            }
        }
        if let Err(e) = sent {
            self.error = Some(e);
            return Decision::Stop;
        }
        let got = self.gather(obs.step, &site, &sensors);
        let entry = PlantJournalStep {
            step: obs.step,
            zones: got
                .iter()
                .map(|a| JournalZone {
                    missed: a.is_none(),
                    actuation: a.clone(),
                })
                .collect(),
        };
        if let Err(e) = self.journal.append(&entry) {
            self.error = Some(e);
            return Decision::Stop;
        }
        let applied = self.ledger.apply(&site, obs, &got);
        self.ledger.mark_offline(&self.sitting_out);
        Decision::Act(applied)
    }
}

/// What the stepper (the plant, or the site in its place) publishes, declared before it is
/// alive ([`crate::bus::Bus::declare_publishers`]).
pub(crate) fn publishes(zones: u32) -> impl Iterator<Item = Topic> {
    [Topic::Site, Topic::Record, Topic::Episode]
        .into_iter()
        .chain((0..zones).map(Topic::ZoneSensors))
}

/// Runs the plant node until the episode ends; writes `plant.json` into `run_dir`.
pub(crate) fn run(config: &PlantNodeConfig, run_dir: &Path, link: &super::Link) -> Result<()> {
    let (journal, replay) = Journal::<PlantJournalStep>::open_if(
        config.bus.durable,
        &run_dir.join("plant").join("journal.pb"),
    )?;
    let resuming = !replay.is_empty();
    let (run_id, mut bus, tx, events) = super::join(&config.bus, link)?;
    bus.subscribe(&bus.keys.all_zones("actuation"), tx.clone())?;
    bus.subscribe(&bus.keys.key(&Topic::Episode), tx.clone())?;
    bus.subscribe(&bus.keys.key(&Topic::RecordAck), tx.clone())?;
    bus.watch_alive(tx)?;
    bus.declare_publishers(publishes(config.bus.zones))?;
    bus.declare_alive(&Role::Plant.name())?;

    let engine = Engine::find_or_provision()?;
    let scenario = &config.scenario;
    let prepared = scenario.prepare(&engine)?;
    let presence = super::wait_for_swarm(&events, config)?;

    let total_steps = config.planned_steps;
    // `total_steps`: the episode's length at START, the records published at STOP (fewer
    // when the run was stopped early).
    let episode = |kind, reason: &str, step, total_steps| {
        episode_message(&run_id, kind, reason, step, total_steps)
    };
    if resuming {
        // The others are in the middle of the episode: no new START, only a pause.
        tracing::warn!(
            steps = replay.len(),
            "restarted: re-running the episode from the plant's journal"
        );
    } else {
        bus.put(
            &Topic::Episode,
            &episode(episode_control::Kind::Start, "started", 0, total_steps),
        )?;
        tracing::info!(total_steps, "episode started");
    }

    let node = PlantNode::new(
        config,
        (bus, events, run_id.clone()),
        presence,
        journal,
        replay,
    );
    let started = Instant::now();
    let spec = prepared.run_spec(run_dir.join("energyplus"));
    let (summary, mut node) = energyplus::run(&engine, spec, node)?;
    let last = node.ledger.close_last(&summary);
    node.record(last, true);
    if let Some(e) = node.error.take() {
        return Err(e);
    }
    let reason = if summary.stopped_early {
        "stopped"
    } else {
        "completed"
    };
    let stop = episode(
        episode_control::Kind::Stop,
        reason,
        summary.steps,
        node.ledger.records(),
    );
    let ended = Ended {
        steps: summary.steps,
        zones: summary.zones.clone(),
        hvac_energy_j: summary.energy.hvac_j,
        stopped_early: summary.stopped_early,
        resumed_at_step: resuming.then_some(node.replay.len() as u64),
        seconds: started.elapsed().as_secs_f64(),
        planned_steps: total_steps,
    };
    conclude(&mut node, config, run_dir, &stop, ended)
}

/// The plant's episode START or STOP: `total_steps` is the episode's length at START, the
/// records published at STOP (fewer when the run was stopped early).
pub(crate) fn episode_message(
    run_id: &str,
    kind: episode_control::Kind,
    reason: &str,
    step: u64,
    total_steps: u64,
) -> EpisodeControl {
    EpisodeControl {
        header: Some(Header {
            run_id: run_id.to_string(),
            episode: EPISODE,
            step,
            sim_hours: 0.0,
        }),
        kind: kind as i32,
        reason: reason.to_string(),
        total_steps,
    }
}

/// How an episode ended, as its driver knows it.
pub(crate) struct Ended {
    pub steps: u64,
    pub zones: Vec<ZoneInfo>,
    /// The driver's own total of the HVAC electricity (EnergyPlus's, the meter's), J.
    pub hvac_energy_j: f64,
    pub stopped_early: bool,
    pub resumed_at_step: Option<u64>,
    pub seconds: f64,
    /// The steps the episode was to have (0: until stopped).
    pub planned_steps: u64,
}

/// Announces the episode's end (`stop`), waits for the recorder to hold every record, and
/// writes `plant.json`.
pub(crate) fn conclude(
    node: &mut PlantNode,
    config: &PlantNodeConfig,
    run_dir: &Path,
    stop: &EpisodeControl,
    ended: Ended,
) -> Result<()> {
    finish(node, config.bus.startup, stop)?;
    let mut waits = std::mem::take(&mut node.waits_us);
    waits.sort_by(f64::total_cmp);
    let report = PlantReport {
        steps: ended.steps,
        records: node.ledger.records(),
        zones: ended.zones,
        hvac_energy_j: ended.hvac_energy_j,
        records_energy_j: node.ledger.recorded_energy_j(),
        missed_zone_steps: node.ledger.missed(),
        fallback_zone_steps: node.ledger.fallback(),
        stopped_early: ended.stopped_early,
        resumed_at_step: ended.resumed_at_step,
        planned_steps: ended.planned_steps,
        stop_request: node.stop_request.clone(),
        refused_actuations: node.refused_actuations,
        foreign_stops: node.foreign_stops,
        lost_records: node.backlog.lost.clone(),
        recorder_holds: node.backlog.acked,
        barrier_wait_p50_us: vavswarm_run::percentile(&waits, 0.5).unwrap_or(0.0),
        barrier_wait_p99_us: vavswarm_run::percentile(&waits, 0.99).unwrap_or(0.0),
        seconds: ended.seconds,
    };
    report.write(run_dir)?;
    tracing::info!(steps = ended.steps, reason = stop.reason, "episode ended");
    // Give the last messages time to leave before the session closes.
    std::thread::sleep(Duration::from_millis(200));
    Ok(())
}

/// Announces the episode's end and waits until the recorder has every record and has written
/// its summary, sending it what it lacks (a recorder restarted at the end gets the records
/// and the STOP again); at most the start-up timeout after it was last heard from.
fn finish(node: &mut PlantNode, patience: Duration, stop: &EpisodeControl) -> Result<()> {
    node.stop_announced = true;
    node.bus.put(&Topic::Episode, stop)?;
    let mut last_heard = Instant::now();
    let recorder = Role::Recorder.name();
    while !node.backlog.finished {
        if !node.presence.present(&recorder) {
            tracing::error!(
                holds = node.backlog.acked,
                "the recorder is gone: the records it lacks are lost"
            );
            break;
        }
        match node.events.recv_timeout(Duration::from_millis(100)) {
            Ok(event) => {
                last_heard = Instant::now();
                if let Some(PresenceChange::Arrived(who)) = node.presence.update(&event)
                    && who == Role::Recorder.name()
                {
                    node.bus.put(&Topic::Episode, stop)?;
                }
                node.handle(&event);
            }
            Err(RecvTimeoutError::Timeout) if last_heard.elapsed() < patience => {}
            Err(_) => {
                tracing::error!(
                    holds = node.backlog.acked,
                    "the recorder did not confirm every record within timeouts.startup_s"
                );
                break;
            }
        }
        if let Some(e) = node.error.take() {
            return Err(e);
        }
    }
    Ok(())
}
