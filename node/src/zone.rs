//! A zone agent process: turns its zone's sensors into zone state, and the controller's
//! command into the set points the plant (or a real gateway) applies. The logic — validation,
//! the safe band, the fall-back schedule — is `vavswarm_agents::ZoneAgent`; this loop
//! only moves messages and keeps the deadline.

use std::ops::Deref;
use std::path::Path;
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

use anyhow::Result;
use vavswarm_agents::ZoneAgent;
use vavswarm_proto::Topic;
use vavswarm_proto::v1::episode_control::Kind;
use vavswarm_proto::v1::zone_journal_entry::Entry;
use vavswarm_proto::v1::{ZoneCommand, ZoneJournalEntry, ZoneSensors, ZoneState};

use crate::bus::{Bus, Incoming};
use crate::field::FieldZone;
use crate::journal::Journal;
use crate::{Presence, PresenceChange, Role};
use vavswarm_swarm::{Waits, ZoneNodeConfig};

/// How long the agent stays up without hearing anything before it decides the run is over.
const IDLE_EXIT: Duration = Duration::from_secs(600);

/// The agent and its journal: everything the agent is given, and each time it acts, goes to
/// the journal first, so that a restarted agent is given it all again and is the agent that
/// stopped (the policy in force, which a learning controller's state and reward read).
struct JournaledAgent {
    agent: ZoneAgent,
    journal: Journal<ZoneJournalEntry>,
}

/// Reading the agent needs no journal.
impl Deref for JournaledAgent {
    type Target = ZoneAgent;
    fn deref(&self) -> &ZoneAgent {
        &self.agent
    }
}

impl JournaledAgent {
    fn note(&mut self, entry: Entry) -> Result<()> {
        self.journal
            .append(&ZoneJournalEntry { entry: Some(entry) })
    }

    fn start_episode(&mut self, episode: u32) -> Result<()> {
        self.note(Entry::EpisodeStarted(episode))?;
        self.agent.start_episode(episode);
        Ok(())
    }

    fn on_sensors(&mut self, sensors: &ZoneSensors) -> Result<Option<ZoneState>> {
        // As for commands: only this run's, episode's and zone's are journaled.
        if self.agent.is_ours(sensors.header.as_ref(), sensors.zone) {
            self.note(Entry::Sensors(sensors.clone()))?;
        }
        Ok(self.agent.on_sensors(sensors))
    }

    fn on_command(&mut self, command: &ZoneCommand) -> Result<bool> {
        // Another run's, episode's or zone's: counted, not journaled (a flood of them would
        // fill the disk, and replaying them changes nothing but the count).
        if self.agent.is_ours(command.header.as_ref(), command.zone) {
            self.note(Entry::Command(command.clone()))?;
        }
        Ok(self.agent.on_command(command))
    }

    /// Publishes the agent's actuation for its current step, and writes it to the zone's
    /// field device if it has one.
    fn act(&mut self, bus: &Bus, field: &mut Option<FieldZone>) -> Result<()> {
        self.note(Entry::Acted(true))?;
        let actuation = self.agent.actuation();
        bus.put(&Topic::ZoneActuation(actuation.zone), &actuation)?;
        if let Some(field) = field {
            field.apply(&actuation);
        }
        Ok(())
    }

    /// Counts an undecodable message (a counter only; not journaled).
    fn count_undecodable(&mut self) {
        self.agent.count_undecodable();
    }

    /// Gives the agent what its predecessor was given; returns whether it is in an episode
    /// and the state it last published.
    fn replay(&mut self, entries: &[ZoneJournalEntry]) -> (bool, Option<ZoneState>) {
        let (mut in_episode, mut last_state) = (false, None);
        for entry in entries.iter().filter_map(|e| e.entry.as_ref()) {
            match entry {
                Entry::EpisodeStarted(episode) => {
                    self.agent.start_episode(*episode);
                    in_episode = true;
                }
                Entry::Sensors(sensors) => {
                    if let Some(state) = self.agent.on_sensors(sensors) {
                        last_state = Some(state);
                    }
                }
                Entry::Command(command) => {
                    self.agent.on_command(command);
                }
                Entry::Acted(_) => {
                    self.agent.actuation();
                }
            }
        }
        (in_episode, last_state)
    }
}

/// Answers the current step's sensors: acts at once when its command is in, or when there
/// is no command to wait for (`wait` is `None`: the held command or the schedule); otherwise
/// returns when to act without it.
fn answer(
    agent: &mut JournaledAgent,
    bus: &Bus,
    field: &mut Option<FieldZone>,
    wait: Option<Duration>,
) -> Result<Option<Instant>> {
    match wait {
        Some(wait) if !agent.command_ready() => Ok(Some(Instant::now() + wait)),
        _ => {
            agent.act(bus, field)?;
            Ok(None)
        }
    }
}

/// What zone `zone`'s agent subscribes to (besides the liveliness tokens): its sensors, the
/// commanding controller's commands to it and the episode, and nothing else (no shadow's
/// commands: those are never applied).
pub(crate) fn subscriptions(keys: &vavswarm_proto::Keys, zone: u32) -> [String; 3] {
    [
        keys.key(&Topic::ZoneSensors(zone)),
        keys.key(&Topic::ZoneCommand(zone)),
        keys.key(&Topic::Episode),
    ]
}

/// How often a zone on a field device looks whether it was asked to end.
const TERMINATION_CHECK: Duration = Duration::from_millis(200);

pub(crate) fn run(node: &ZoneNodeConfig, run_dir: &Path, link: &super::Link) -> Result<()> {
    let zone = node.zone;
    let node_dir = run_dir.join(Role::Zone(zone).name());
    // A gateway zone: its field device, polled on a timer of its own, and handed back on every
    // way out that runs code: the episode's end, an error, SIGTERM or SIGINT, its launcher
    // gone. (A zone killed outright is handed back by its launcher.)
    let mut field = match &node.field {
        Some(device) => {
            super::hand_back_on_termination()?;
            Some(FieldZone::of(device, &node.bus.run_id, zone)?)
        }
        None => None,
    };
    let served = serve(node, run_dir, link, &mut field);
    if let Some(f) = field.as_mut() {
        if let Err(e) = &served {
            tracing::error!(zone, "{e:#}: handing the device back before ending");
        }
        let stopped = f.stop(&node_dir);
        if served.is_ok() {
            return stopped;
        }
        if let Err(e) = stopped {
            tracing::error!(zone, "{e:#}");
        }
    }
    served
}

/// The zone agent's loop, until the episode ends, an error, or it is asked to end.
fn serve(
    node: &ZoneNodeConfig,
    run_dir: &Path,
    link: &super::Link,
    field: &mut Option<FieldZone>,
) -> Result<()> {
    let zone = node.zone;
    let (run_id, mut bus, tx, events) = super::join(&node.bus, link)?;
    for key in subscriptions(&bus.keys, zone) {
        bus.subscribe(&key, tx.clone())?;
    }
    bus.watch_alive(tx)?;
    let reads = node.field.is_some().then_some(Topic::ZoneReading(zone));
    bus.declare_publishers(
        [Topic::ZoneActuation(zone), Topic::ZoneState(zone)]
            .into_iter()
            .chain(reads),
    )?;
    bus.declare_alive(&Role::Zone(zone).name())?;

    let (journal, given) = Journal::<ZoneJournalEntry>::open_if(
        node.bus.durable,
        &run_dir.join(Role::Zone(zone).name()).join("journal.pb"),
    )?;
    let mut agent = JournaledAgent {
        agent: ZoneAgent::new(node.agent.clone()),
        journal,
    };
    // A zone restarted mid-episode is the agent that stopped; one that missed the episode's
    // start joins the episode of the sensors.
    let (mut in_episode, mut last_state) = agent.replay(&given);
    if !given.is_empty() {
        tracing::warn!(
            entries = given.len(),
            step = agent.current_step(),
            "restarted: the agent was given its journal again"
        );
    }
    let controller_expected = node.controller_expected;
    let controller = Role::Controller.name();
    let mut presence = Presence::default();
    // How long to wait for the step's command: not at all without a controller, or once it
    // was seen leave for good (one not heard of yet, by a zone just started, is waited for).
    let waits_for_command = |presence: &Presence| {
        (controller_expected && presence.awaited(&controller)).then(|| node.timeouts.command_wait())
    };
    // `last_state`: the state of the current step, to send again to a controller that starts
    // again.
    // Set while the current step waits for its command: act at this instant without one.
    let mut deadline: Option<Instant> = None;
    let mut last_heard = Instant::now();
    loop {
        if field.is_some() && super::terminating() {
            tracing::warn!(zone, "asked to end: handing the device back");
            return Ok(());
        }
        if let Some(f) = field.as_mut()
            && f.until_due().is_zero()
        {
            f.poll(&bus)?;
        }
        let wait = deadline
            .map(|d| d.saturating_duration_since(Instant::now()))
            .unwrap_or(IDLE_EXIT);
        let poll_in = field.as_ref().map_or(IDLE_EXIT, FieldZone::until_due);
        let woken = Instant::now() + wait.min(poll_in);
        // A zone on a field device wakes often enough to see that it was asked to end.
        let nap = match field {
            Some(_) => wait.min(poll_in).min(TERMINATION_CHECK),
            None => wait.min(poll_in),
        };
        let event = match super::next_event(&events, nap) {
            Ok(event) => {
                last_heard = Instant::now();
                event
            }
            // Awake only to look for a request to end.
            Err(RecvTimeoutError::Timeout) if Instant::now() < woken => continue,
            // Only the device's poll is due.
            Err(RecvTimeoutError::Timeout) if poll_in < wait => continue,
            Err(RecvTimeoutError::Timeout) if deadline.is_some() => {
                // No command in time: hold the last one, or fall back to the schedule.
                if node.timeouts.waits == Waits::Presence {
                    tracing::warn!(
                        step = agent.current_step(),
                        "the controller is alive but sent no command within timeouts.stall_s"
                    );
                }
                agent.act(&bus, field)?;
                deadline = None;
                continue;
            }
            Err(_) if last_heard.elapsed() >= IDLE_EXIT => {
                tracing::warn!("nothing heard for {} s; exiting", IDLE_EXIT.as_secs());
                return Ok(());
            }
            Err(_) => continue,
        };
        match event {
            Incoming::Sensors(key_zone, sensors) if key_zone == zone => {
                let again = sensors.header.as_ref().is_some_and(|h| {
                    in_episode
                        && h.episode == agent.episode()
                        && Some(h.step) == agent.current_step()
                });
                if again {
                    // The current step's sensors again (a plant that started again): the
                    // same answers again, nothing counted twice.
                    if let Some(state) = &last_state {
                        bus.put(&Topic::ZoneState(zone), state)?;
                    }
                    if !agent.awaiting_actuation() {
                        agent.act(&bus, field)?;
                    } else if deadline.is_none() {
                        // Restarted before it acted on this step: as if the sensors were new.
                        deadline = answer(&mut agent, &bus, field, waits_for_command(&presence))?;
                    }
                    continue;
                }
                if !in_episode && let Some(h) = &sensors.header {
                    agent.start_episode(h.episode)?;
                    in_episode = true;
                }
                if deadline.is_some() {
                    // A new step before the old one was answered: answer it first.
                    agent.act(&bus, field)?;
                }
                if let Some(state) = agent.on_sensors(&sensors)? {
                    bus.put(&Topic::ZoneState(zone), &state)?;
                    last_state = Some(state);
                    deadline = answer(&mut agent, &bus, field, waits_for_command(&presence))?;
                }
            }
            Incoming::Command(key_zone, command) if key_zone == zone => {
                let accepted = agent.on_command(&command)?;
                if accepted && deadline.is_some() {
                    agent.act(&bus, field)?;
                    deadline = None;
                }
            }
            Incoming::Undecodable { key } => {
                tracing::debug!(key, "undecodable message dropped");
                agent.count_undecodable();
            }
            Incoming::Episode(e) if e.header.as_ref().is_none_or(|h| h.run_id != run_id) => {
                tracing::warn!("an episode message of another run was ignored");
            }
            Incoming::Episode(e) => match e.kind() {
                Kind::Start => {
                    agent.start_episode(e.header.map(|h| h.episode).unwrap_or(0))?;
                    in_episode = true;
                }
                Kind::Stop => {
                    tracing::info!(counters = ?agent.counters(), "episode over");
                    return Ok(());
                }
                // A stop request is the plant's to act on; its STOP follows.
                Kind::Reset | Kind::Unspecified => {}
            },
            other => match presence.update(&other) {
                // Nobody left to command this step: act now (held command or schedule).
                Some(PresenceChange::Gone(node)) if node == controller && deadline.is_some() => {
                    agent.act(&bus, field)?;
                    deadline = None;
                }
                // A controller that started again needs this step's state.
                Some(PresenceChange::Arrived(node)) if node == controller && deadline.is_some() => {
                    if let Some(state) = &last_state {
                        bus.put(&Topic::ZoneState(zone), state)?;
                    }
                }
                _ => {}
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use zenoh::key_expr::KeyExpr;

    /// A flood of another run's sensors and commands on a zone's keys: counted, and the
    /// journal holds only the zone's own messages.
    #[test]
    fn only_the_zones_own_messages_are_journaled() {
        use vavswarm_agents::ZoneAgentConfig;
        use vavswarm_proto::v1::{Header, SimTime};
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("journal.pb");
        let header = |run: &str, step| Header {
            run_id: run.into(),
            episode: 1,
            step,
            sim_hours: 0.0,
        };
        let sensors = |run: &str, zone, step| ZoneSensors {
            header: Some(header(run, step)),
            zone,
            temperature_c: 21.0,
            rh_pct: 40.0,
            time: Some(SimTime {
                hour_of_day: 9.0,
                day_of_week: 2,
                ..Default::default()
            }),
            ..Default::default()
        };
        {
            let (journal, _) = Journal::<ZoneJournalEntry>::open_if(true, &path).unwrap();
            let mut agent = JournaledAgent {
                agent: ZoneAgent::new(ZoneAgentConfig {
                    run_id: "ours".into(),
                    zone: 1,
                    fallback_after_steps: 3,
                    schedule: Default::default(),
                }),
                journal,
            };
            agent.start_episode(1).unwrap();
            for step in 0..1_000 {
                agent.on_sensors(&sensors("someone-else", 1, step)).unwrap();
                agent.on_sensors(&sensors("ours", 2, step)).unwrap();
                agent
                    .on_command(&ZoneCommand {
                        header: Some(header("someone-else", step)),
                        zone: 1,
                        ..Default::default()
                    })
                    .unwrap();
            }
            assert!(agent.on_sensors(&sensors("ours", 1, 0)).unwrap().is_some());
            let dropped = agent.counters().dropped;
            assert_eq!(
                (dropped.foreign_run, dropped.wrong_zone),
                (2_000, 1_000),
                "{dropped:?}"
            );
        }
        let (_, given) = Journal::<ZoneJournalEntry>::open_if(true, &path).unwrap();
        assert_eq!(
            given.len(),
            2,
            "the episode's start and the zone's own sensors"
        );
    }

    #[test]
    fn no_zone_hears_a_shadow() {
        let keys = vavswarm_proto::Keys::new("run-1").unwrap();
        let shadows = KeyExpr::try_from(keys.all_shadows()).unwrap();
        let commands = KeyExpr::try_from(keys.all_zones("command")).unwrap();
        let a_shadow = keys.key(&Topic::ZoneShadow(2, "pid".into()));
        assert!(shadows.intersects(&KeyExpr::try_from(a_shadow.as_str()).unwrap()));
        assert!(
            !commands.intersects(&shadows),
            "the recorder tells them apart"
        );
        for zone in 0..6 {
            for key in subscriptions(&keys, zone) {
                let key = KeyExpr::try_from(key.as_str()).unwrap();
                assert!(!key.intersects(&shadows), "zone {zone} hears {key}");
            }
        }
        for key in [keys.all_alive(), keys.all_supervised()] {
            assert!(!KeyExpr::try_from(key).unwrap().intersects(&shadows));
        }
    }
}
