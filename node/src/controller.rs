//! The controller node: gathers each step's site observation and zone states, asks the
//! controller (plain Rust behind `vavswarm_agents::Controller`), and publishes one
//! command per zone. A step whose zone states do not all arrive in time is decided with the
//! last known state of the missing zones.
//!
//! What it is given goes to its journal before it decides: a controller restarted after a
//! crash is built as the first one was (from the same checkpoint, with the same seed), given
//! the journal's episode starts and steps again, and so is exactly the controller that
//! stopped, its learning included (a learning controller's transitions count once), before it
//! decides the next step.

use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

use std::path::Path;

use anyhow::Result;
use vavswarm_agents::{CompleteStep, Controller, StepCollector, StepInputs, commands};
use vavswarm_proto::Topic;
use vavswarm_proto::v1::controller_journal_entry::Entry;
use vavswarm_proto::v1::episode_control::Kind;
use vavswarm_proto::v1::{
    ControllerJournalEntry, DecidedStep, EpisodeControl, ZoneCommand, ZoneState,
};

use crate::bus::Incoming;
use crate::core::controller::{controller_of, finish};
use crate::journal::Journal;
use crate::{Presence, Role};
use vavswarm_swarm::{ControllerNodeConfig, Gathering, Waits};

const IDLE_EXIT: Duration = Duration::from_secs(600);

/// The last step decided and its commands.
type Decided = (u64, Vec<ZoneCommand>);

/// Gives a new controller what the journal says its predecessor was given; returns the last
/// step decided and its commands, as the predecessor sent them.
fn replay(
    run_id: &str,
    controller: &mut dyn Controller,
    collector: &mut StepCollector,
    entries: &[ControllerJournalEntry],
) -> Option<Decided> {
    let mut last = None;
    for entry in entries {
        match &entry.entry {
            Some(Entry::EpisodeStarted(episode)) => {
                controller.start_episode(*episode);
                collector.start_episode(*episode);
            }
            Some(Entry::Decided(DecidedStep {
                site: Some(site),
                zones,
            })) => {
                collector.replay(site, zones);
                let decisions = controller.decide(&StepInputs { site, zones });
                controller.after_decision();
                last = Some((site.header.clone().unwrap_or_default(), decisions));
            }
            _ => {}
        }
    }
    // Only the last step's commands can be asked for again.
    last.map(|(head, decisions)| {
        let sent = commands(run_id, &head, &decisions, controller.name());
        (head.step, sent)
    })
}

/// What [`StepGatherer::next`] hands its node.
pub(crate) enum Gathered {
    /// A step to decide: its site and one state per zone, in zone order.
    Step(CompleteStep),
    /// An episode control message (start, stop).
    Episode(EpisodeControl),
    /// Nothing more will come: the bus is gone, or nothing was heard for a long while.
    Done,
}

/// Gathers each step's site and zone states from a node's events, the way the controller
/// decides on them: a complete step at once; a partial one once `patience` has passed (or,
/// in presence runs, once every zone still missing is gone for good), with the missing zones'
/// last known states. The controller node and the shadows node both decide on what it gives.
pub(crate) struct StepGatherer {
    run_id: String,
    collector: StepCollector,
    presence: Presence,
    zone_names: Vec<String>,
    waits: Waits,
    patience: Duration,
    oldest_open: Option<(u64, Instant)>,
    last_heard: Instant,
    /// Whether a newer step's site gives up the open step (the commanding controller's: the
    /// plant moves on only once it has this controller's commands or has stopped waiting for
    /// them). Not the shadows': nobody waits for them, so a newer site can come before the
    /// last state of a step they are still gathering (the mesh has no order between senders).
    gives_up_passed_steps: bool,
}

impl StepGatherer {
    pub(crate) fn new(gathering: &Gathering, run_id: &str, gives_up_passed_steps: bool) -> Self {
        let timeouts = &gathering.timeouts;
        // Decide a step on partial inputs once this long has passed: half the zones' command
        // wait (deadline runs), or the stall bound (presence runs, where a step is otherwise
        // decided without a zone only once that zone is gone).
        let patience = match timeouts.waits {
            Waits::Deadline => timeouts.command() / 2,
            Waits::Presence => timeouts.command_wait(),
        };
        StepGatherer {
            run_id: run_id.to_string(),
            collector: StepCollector::new(run_id),
            presence: Presence::default(),
            zone_names: (0..gathering.zones).map(|i| Role::Zone(i).name()).collect(),
            waits: timeouts.waits,
            patience,
            oldest_open: None,
            last_heard: Instant::now(),
            gives_up_passed_steps,
        }
    }

    pub(crate) fn collector(&mut self) -> &mut StepCollector {
        &mut self.collector
    }

    /// The next step to decide, or episode message. `answered` is shown each zone state of
    /// this run first, with the collector's episode; one it returns `true` for (it answered
    /// it itself) is not collected.
    pub(crate) fn next(
        &mut self,
        events: &std::sync::mpsc::Receiver<Incoming>,
        mut answered: impl FnMut(&ZoneState, u32) -> Result<bool>,
    ) -> Result<Gathered> {
        loop {
            if let Some(step) = self.without_the_gone() {
                return Ok(self.decide(step));
            }
            let wait = self
                .oldest_open
                .map(|(_, since)| (since + self.patience).saturating_duration_since(Instant::now()))
                .unwrap_or(IDLE_EXIT);
            let event = match super::next_event(events, wait) {
                Ok(event) => {
                    self.last_heard = Instant::now();
                    Some(event)
                }
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => return Ok(Gathered::Done),
            };
            let complete = match event {
                Some(Incoming::Site(site)) => {
                    let step = site.header.as_ref().map(|h| h.step);
                    // A newer step's site: the plant went on without the open one (its zones
                    // were held), so waiting for it any longer is waiting for nothing.
                    if let (Some((open, _)), Some(step)) = (self.oldest_open, step)
                        && self.gives_up_passed_steps
                        && step > open
                        && self.collector.abandon_before(step)
                    {
                        tracing::warn!(
                            step = open,
                            newer = step,
                            "the plant went on: step given up"
                        );
                        self.oldest_open = None;
                    }
                    let done = self.collector.add_site(site);
                    if let (None, Some(step)) = (self.oldest_open, step) {
                        self.oldest_open = Some((step, Instant::now()));
                    }
                    done
                }
                Some(Incoming::State(key_zone, state)) if key_zone == state.zone => {
                    if answered(&state, self.collector.episode())? {
                        None
                    } else {
                        self.collector.add_state(state)
                    }
                }
                // The episode's START and STOP, of this run only.
                Some(Incoming::Episode(e))
                    if e.header.as_ref().is_some_and(|h| h.run_id == self.run_id) =>
                {
                    return Ok(Gathered::Episode(e));
                }
                Some(Incoming::Episode(_)) => {
                    tracing::warn!("an episode message of another run was ignored");
                    None
                }
                Some(other) => {
                    self.presence.update(&other);
                    None
                }
                None => match self.oldest_open {
                    Some((step, _)) => {
                        let partial = self.collector.take_partial(step);
                        if let Some((_, _, missing)) = &partial {
                            tracing::warn!(step, ?missing, "deciding without every zone's state");
                        }
                        partial.map(|(site, states, _)| (site, states))
                    }
                    None if self.last_heard.elapsed() >= IDLE_EXIT => return Ok(Gathered::Done),
                    None => None,
                },
            };
            if let Some(step) = complete {
                return Ok(self.decide(step));
            }
        }
    }

    fn decide(&mut self, step: CompleteStep) -> Gathered {
        self.oldest_open = None;
        Gathered::Step(step)
    }

    /// The open step, if every zone it still lacks is gone (seen leave for good): nobody to
    /// wait for. A step decided without a zone that was there would not be the step a
    /// predecessor decided.
    fn without_the_gone(&mut self) -> Option<CompleteStep> {
        let (step, _) = self.oldest_open?;
        let missing = self.collector.missing(step)?;
        let waiting = missing.iter().any(|&z| {
            self.zone_names
                .get(z as usize)
                .is_some_and(|name| self.presence.awaited(name))
        });
        if waiting || self.waits == Waits::Deadline {
            return None;
        }
        tracing::warn!(step, ?missing, "deciding without the zones that are gone");
        self.collector
            .take_partial(step)
            .map(|(site, states, _)| (site, states))
    }
}

pub(crate) fn run(node: &ControllerNodeConfig, run_dir: &Path, link: &super::Link) -> Result<()> {
    let mut controller = controller_of(&node.controller)?;
    let (mut journal, given) = Journal::<ControllerJournalEntry>::open_if(
        node.bus.durable,
        &run_dir.join("controller").join("journal.pb"),
    )?;
    let (run_id, mut bus, tx, events) = super::join(&node.bus, link)?;
    let mut gatherer = StepGatherer::new(&node.gathering, &run_id, true);
    // The last step decided and its commands, to answer a zone that asks again (it started
    // again, or the plant did, or this controller did).
    let mut last: Option<Decided> = None;
    if !given.is_empty() {
        let started = Instant::now();
        last = replay(&run_id, controller.as_mut(), gatherer.collector(), &given);
        tracing::warn!(
            entries = given.len(),
            through_step = last.as_ref().map(|(s, _)| *s),
            seconds = started.elapsed().as_secs_f64(),
            "restarted: the controller was given its journal again; it says it is back now"
        );
    }
    bus.subscribe(&bus.keys.key(&Topic::Site), tx.clone())?;
    bus.subscribe(&bus.keys.all_zones("state"), tx.clone())?;
    bus.subscribe(&bus.keys.key(&Topic::Episode), tx.clone())?;
    bus.watch_alive(tx)?;
    bus.declare_publishers((0..node.bus.zones).map(Topic::ZoneCommand))?;
    bus.declare_alive(&Role::Controller.name())?;

    let (mut decide_us, mut learn_us) = (Vec::new(), Vec::new());
    loop {
        // A zone asking again for the step last decided is sent its command again.
        let gathered = gatherer.next(&events, |state, episode| {
            let step = state.header.as_ref().map(|h| (h.step, h.episode));
            match (&last, step) {
                (Some((decided, commands)), Some((step, at)))
                    if step == *decided && at == episode =>
                {
                    if let Some(command) = commands.get(state.zone as usize) {
                        bus.put(&Topic::ZoneCommand(command.zone), command)?;
                    }
                    Ok(true)
                }
                _ => Ok(false),
            }
        })?;
        let (site, states) = match gathered {
            Gathered::Step(step) => step,
            Gathered::Done => return Ok(()),
            Gathered::Episode(e) => match e.kind() {
                Kind::Start => {
                    let episode = e.header.map(|h| h.episode).unwrap_or(0);
                    journal.append(&ControllerJournalEntry {
                        entry: Some(Entry::EpisodeStarted(episode)),
                    })?;
                    controller.start_episode(episode);
                    continue;
                }
                Kind::Stop => {
                    return finish(
                        &node.controller,
                        run_dir,
                        controller.as_ref(),
                        &mut decide_us,
                        &mut learn_us,
                    );
                }
                // A stop request is the plant's to act on; its STOP follows.
                Kind::Reset | Kind::Unspecified => continue,
            },
        };
        let head = site.header.clone().unwrap_or_default();
        let started = Instant::now();
        // On record before it is acted on: a restarted controller is given it again.
        journal.append(&ControllerJournalEntry {
            entry: Some(Entry::Decided(DecidedStep {
                site: Some(site.clone()),
                zones: states.clone(),
            })),
        })?;
        let decisions = controller.decide(&StepInputs {
            site: &site,
            zones: &states,
        });
        let sent = commands(&run_id, &head, &decisions, controller.name());
        for command in &sent {
            bus.put(&Topic::ZoneCommand(command.zone), command)?;
        }
        last = Some((head.step, sent));
        let published = Instant::now();
        // The commands are out: learn while the swarm simulates the step.
        controller.after_decision();
        decide_us.push((published - started).as_secs_f64() * 1e6);
        learn_us.push(published.elapsed().as_secs_f64() * 1e6);
    }
}
