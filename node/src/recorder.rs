//! The recorder node: writes every step record that crossed the bus to `steps.csv`, and the
//! KPIs computed from them alone to `summary.json`, when the episode ends. With `[[shadow]]`
//! controllers it also writes `shadows.csv`: each shadow's command to each zone at each step
//! beside the commanding controller's, and each shadow's agreement into `summary.json`. Those
//! commands are not journaled: a restarted recorder starts `shadows.csv` again.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use vavswarm_agents::{ShadowLog, ShadowRow};
use vavswarm_proto::Topic;
use vavswarm_proto::v1::episode_control::Kind;
use vavswarm_proto::v1::{Header, RecordAck, StepRecord, ZoneCommand};

use crate::bus::Incoming;
use crate::core::plant::EPISODE;
use crate::core::recorder::RecordSink;
use crate::journal::Journal;
use crate::{Presence, PresenceChange, Role};
use vavswarm_swarm::RecorderNodeConfig;

const IDLE_EXIT: Duration = Duration::from_secs(600);

/// How often a recorder still waiting for the first record it lacks asks for them again.
const RESUME_AGAIN: Duration = Duration::from_millis(250);

/// `shadows.csv` being written: the rows of [`ShadowLog`] as they are released.
struct ShadowSink {
    log: ShadowLog,
    csv: csv::Writer<std::fs::File>,
    path: std::path::PathBuf,
}

impl ShadowSink {
    /// A sink for the swarm's shadows; `None` without any.
    fn open(node: &RecorderNodeConfig, run_id: &str, run_dir: &Path) -> Result<Option<Self>> {
        if node.shadows.is_empty() {
            return Ok(None);
        }
        let names = node.shadows.clone();
        let path = run_dir.join("shadows.csv");
        let csv = csv::Writer::from_path(&path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(Some(ShadowSink {
            log: ShadowLog::new(run_id, EPISODE, node.bus.zones as usize, names),
            csv,
            path,
        }))
    }

    fn write(&mut self, rows: Vec<ShadowRow>) -> Result<()> {
        for row in rows {
            self.csv
                .serialize(row)
                .with_context(|| format!("cannot write {}", self.path.display()))?;
        }
        Ok(())
    }

    fn commanding(&mut self, command: &ZoneCommand) -> Result<()> {
        let rows = self.log.add_commanding(command);
        self.write(rows)
    }

    fn shadow(&mut self, name: &str, command: &ZoneCommand) -> Result<()> {
        let rows = self.log.add_shadow(name, command);
        self.write(rows)
    }

    /// Writes what is still open; returns what `summary.json` says of the shadows.
    fn finish(mut self) -> Result<serde_json::Value> {
        let rows = self.log.finish();
        self.write(rows)?;
        self.csv
            .flush()
            .with_context(|| format!("cannot write {}", self.path.display()))?;
        Ok(serde_json::json!({
            "agreement": self.log.agreement(),
            "agrees_within_c": vavswarm_agents::AGREE_C,
            "dropped_commands": self.log.drops(),
        }))
    }
}

/// The recorder's records, bus side: every record goes to the journal before the sink, in
/// step order (records that come early wait for the ones before them), so a restarted
/// recorder starts from exactly what it had.
struct RecordStore {
    run_id: String,
    journal: Journal<StepRecord>,
    sink: RecordSink,
    /// The first step not yet written.
    next: u64,
    /// Records that came before the ones ahead of them.
    early: BTreeMap<u64, StepRecord>,
    /// Records of steps already written that came again (a plant handing over its backlog).
    repeated: u64,
    /// Steps whose records were lost for good (the plant no longer had them), as ranges.
    lost: Vec<(u64, u64)>,
}

impl RecordStore {
    /// Opens the run's journal and replays what it holds into a new sink.
    fn open(node: &RecorderNodeConfig, run_id: &str, run_dir: &Path) -> Result<Self> {
        let (journal, held) = Journal::<StepRecord>::open_if(
            node.bus.durable,
            &run_dir.join("recorder").join("records.pb"),
        )?;
        let mut sink = RecordSink::new(
            run_id,
            run_dir,
            node.bus.zones,
            node.kpis.clone(),
            node.reward.clone(),
        )?;
        for record in &held {
            sink.add(record)?;
        }
        // After a gap (records lost for good) the journal goes on past it.
        let next = held.last().map_or(0, |r| step_of(r) + 1);
        Ok(RecordStore {
            run_id: run_id.to_string(),
            journal,
            sink,
            next,
            early: BTreeMap::new(),
            repeated: 0,
            lost: Vec::new(),
        })
    }

    /// Takes a record of this run's episode; writes it and any it releases.
    fn add(&mut self, record: StepRecord) -> Result<()> {
        let Some(h) = record.header.as_ref() else {
            return Ok(());
        };
        if h.run_id != self.run_id || h.episode != EPISODE {
            // Counted by the KPIs as foreign, as before.
            return self.sink.add(&record);
        }
        if h.step < self.next || self.early.contains_key(&h.step) {
            self.repeated += 1;
            return Ok(());
        }
        // The steps before the plant's backlog that this recorder lacks are lost for good:
        // go on without them.
        if record.backlog_from > self.next {
            let lost = (self.next, record.backlog_from - 1);
            tracing::error!(
                ?lost,
                "these steps' records were lost while the recorder was away"
            );
            self.lost.push(lost);
            self.release_until(record.backlog_from)?;
        }
        self.early.insert(h.step, record);
        while let Some(record) = self.early.remove(&self.next) {
            self.journal.append(&record)?;
            self.sink.add(&record)?;
            self.next += 1;
        }
        Ok(())
    }

    /// What the recorder holds, as the plant is told.
    fn ack(&self, resume: bool, finished: bool) -> RecordAck {
        RecordAck {
            header: Some(Header {
                run_id: self.run_id.clone(),
                episode: EPISODE,
                step: self.next,
                sim_hours: 0.0,
            }),
            resume,
            finished,
        }
    }

    /// Writes the early records below `until` in step order (the gaps between them will not
    /// be filled), then carries on from `until`.
    fn release_until(&mut self, until: u64) -> Result<()> {
        while let Some(entry) = self.early.first_entry() {
            if *entry.key() >= until {
                break;
            }
            let record = entry.remove();
            self.journal.append(&record)?;
            self.sink.add(&record)?;
        }
        self.next = self.next.max(until);
        Ok(())
    }

    /// The episode is over: writes the records still waiting for ones before them that will
    /// not come.
    fn flush_early(&mut self) -> Result<()> {
        let end = self
            .early
            .last_key_value()
            .map_or(self.next, |(s, _)| s + 1);
        self.release_until(end)
    }

    /// The steps below `total` it does not hold, as ranges.
    fn missing(&self, total: u64) -> Vec<(u64, u64)> {
        let mut missing: Vec<(u64, u64)> = self.lost.clone();
        for step in self.next..total {
            if self.early.contains_key(&step) {
                continue;
            }
            match missing.last_mut() {
                Some((_, last)) if *last + 1 == step => *last = step,
                _ => missing.push((step, step)),
            }
        }
        missing
    }
}

fn step_of(record: &StepRecord) -> u64 {
    record.header.as_ref().map_or(0, |h| h.step)
}

/// Records written between two acknowledgements to the plant, at most.
const ACK_EVERY: u64 = 256;

/// Records written between two acknowledgements: a quarter of the plant's backlog (at most
/// [`ACK_EVERY`]), so the plant hears of every record it holds long before it must drop one
/// to make room, however small `recorder.backlog_steps` is.
fn ack_interval(backlog_steps: u32) -> u64 {
    (u64::from(backlog_steps) / 4).clamp(1, ACK_EVERY)
}

pub(crate) fn run(node: &RecorderNodeConfig, run_dir: &Path, link: &super::Link) -> Result<()> {
    let (run_id, mut bus, tx, events) = super::join(&node.bus, link)?;
    let mut store = RecordStore::open(node, &run_id, run_dir)?;
    if store.next > 0 {
        tracing::warn!(
            records = store.next,
            "restarted: carrying on from the records already written"
        );
    }
    let mut shadows = ShadowSink::open(node, &run_id, run_dir)?;
    bus.subscribe(&bus.keys.key(&Topic::Record), tx.clone())?;
    bus.subscribe(&bus.keys.key(&Topic::Episode), tx.clone())?;
    if shadows.is_some() {
        bus.subscribe(&bus.keys.all_shadows(), tx.clone())?;
        bus.subscribe(&bus.keys.all_zones("command"), tx.clone())?;
    }
    bus.watch_alive(tx)?;
    bus.declare_publishers([Topic::RecordAck])?;
    bus.declare_alive(&Role::Recorder.name())?;
    // Whoever holds the records this recorder lacks hands them over. Said again until the first
    // of them comes: on the mesh a restarted recorder's first word can go out before the nodes that
    // dial it have dialled again, and a plant that never hears it never sends the records
    // put while the recorder was away.
    bus.put(&Topic::RecordAck, &store.ack(true, false))?;
    let mut resume_said = Some(Instant::now());

    let mut presence = Presence::default();
    let mut undecodable = 0u64;
    let mut acked = store.next;
    let ack_every = ack_interval(node.backlog_steps);
    let mut stop: Option<(Instant, u64)> = None; // (when STOP came, steps it announced)
    let mut last_heard = Instant::now();
    let patience = node.bus.startup;
    let plant = node.stepper.name();
    loop {
        if let Some((since, total)) = stop {
            // Every record is in, or nobody is left to send the rest; and every shadow's
            // command, or the shadows are gone (a moment after, for what was on its way).
            let gone = !presence.present(&plant) || since.elapsed() >= patience;
            let shadows_in = shadows.as_ref().is_none_or(|s| s.log.settled())
                || !presence.present(&Role::Shadows.name())
                    && since.elapsed() >= Duration::from_millis(500);
            if (store.next >= total && shadows_in) || gone {
                break;
            }
        }
        if store.next >= acked + ack_every {
            bus.put(&Topic::RecordAck, &store.ack(false, false))?;
            acked = store.next;
        }
        if resume_said.is_some_and(|at| at.elapsed() >= RESUME_AGAIN) {
            bus.put(&Topic::RecordAck, &store.ack(true, false))?;
            resume_said = Some(Instant::now());
        }
        // No spinning here (unlike the nodes of the round): a record is on no one's critical
        // path, and a spinning recorder took CPU from the nodes that are.
        let wait = if stop.is_some() {
            Duration::from_millis(50)
        } else if resume_said.is_some() {
            RESUME_AGAIN
        } else {
            IDLE_EXIT
        };
        let event = match events.recv_timeout(wait) {
            Ok(e) => {
                last_heard = Instant::now();
                e
            }
            Err(RecvTimeoutError::Timeout)
                if stop.is_some() || last_heard.elapsed() < IDLE_EXIT =>
            {
                continue;
            }
            Err(_) => break,
        };
        match event {
            Incoming::Record(record) => {
                let gap = (store.next, store.lost.len());
                store.add(record)?;
                // Answered: the first record it lacked came, or word that it is lost.
                if (store.next, store.lost.len()) != gap {
                    resume_said = None;
                }
            }
            Incoming::Command(zone, command) if zone == command.zone => {
                if let Some(shadows) = &mut shadows {
                    shadows.commanding(&command)?;
                }
            }
            Incoming::Shadow(zone, name, command) if zone == command.zone => {
                if let Some(shadows) = &mut shadows {
                    shadows.shadow(&name, &command)?;
                }
            }
            // The plant's word that the episode is over, with the number of records it sent:
            // of this run, and never more steps than the episode has.
            Incoming::Episode(e) if e.kind() == Kind::Stop => {
                if e.header.as_ref().is_none_or(|h| h.run_id != run_id) {
                    tracing::warn!("a STOP of another run was ignored");
                    continue;
                }
                let planned = node.planned_steps;
                if planned > 0 && e.total_steps > planned {
                    tracing::warn!(
                        announced = e.total_steps,
                        planned,
                        "a STOP announced more steps than the episode has: bounded"
                    );
                }
                let total = match planned {
                    0 => e.total_steps,
                    _ => e.total_steps.min(planned),
                };
                stop = Some((Instant::now(), total));
                bus.put(&Topic::RecordAck, &store.ack(false, false))?;
                acked = store.next;
            }
            Incoming::Undecodable { .. } => undecodable += 1,
            other => {
                // A plant that started again learns at once what is written.
                if let Some(PresenceChange::Arrived(node)) = presence.update(&other)
                    && node == plant
                {
                    bus.put(&Topic::RecordAck, &store.ack(false, false))?;
                    acked = store.next;
                }
            }
        }
    }
    let total = stop.map_or(store.next, |(_, total)| total);
    let missing = store.missing(total);
    store.flush_early()?;
    if !missing.is_empty() {
        tracing::error!(?missing, "the summary lacks these steps' records");
    }
    let done = RecordAck {
        finished: true,
        ..store.ack(false, false)
    };
    let repeated = store.repeated;
    let shadows = shadows.map(ShadowSink::finish).transpose()?;
    store
        .sink
        .finish(run_dir, undecodable, total, &missing, repeated, shadows)?;
    bus.put(&Topic::RecordAck, &done)?;
    // Give the last message time to leave before the session closes.
    std::thread::sleep(Duration::from_millis(100));
    Ok(())
}
